# OmniObject3D's house category (Wu et al., CVPR 2023), GenNBV's cross-dataset test: a policy trained on
# Houses3K (datasets/houses3k.yaml) is evaluated on these houses, which it has never seen (GenNBV used 43).
# nbvtai cannot ship OmniObject3D; build it from your download with
#   .venv/bin/nbv preprocess --recipe datasets/omniobject3d_houses.yaml --root ~/OmniObject3D/raw --out data/omniobject3d_houses
# and evaluate on its test split (nbv eval --dataset data/omniobject3d_houses --split test).
#
# The download. github.com/omniobject3d/OmniObject3D (README.md, "Download the dataset" and "Dataset
# format"): OpenXLab's `openxlab dataset get --dataset-repo omniobject3d/OmniObject3D-New` (or the Google
# Drive copy; untar with the repository's batch_untar.sh) gives raw_scans/<category>/<object_id>/Scan/Scan.obj
# (with Scan.mtl and Scan.jpg), beside blender_renders/, videos_processed/ and point_clouds/. The OpenXLab
# download puts these folders under raw/ (the README's example path is /raw/point_clouds/ply_files), so
# --root is the folder that holds raw_scans. Only the raw scans are read: the object ids of a category
# start with its name (house_001, ...), and the category folder read here is `house`.
#
# Up axis and size as the paper: the scans are +y up (OmniObject3D's own evaluation, tools/mesh_eval.py,
# turns them with (x, y, z) -> (x, -z, y) before using them z-up), and every house is rescaled uniformly into
# the 15 x 15 x 8 m box as GenNBV's houses are. Parameters not named here are the defaults of
# nbvtai.data.PreprocessParams (100,000 Poisson-disk GT points, 0.1 m GT voxels, seed 0).
name: omniobject3d_houses
description: OmniObject3D raw scans of the house category, all in test (the cross-dataset test)
up_axis: y
size_m: [15.0, 15.0, 8.0]
files:
  - {split: test, path: "raw_scans/house/*/Scan/Scan.obj"}
