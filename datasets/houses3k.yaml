# Houses3K (Peralta et al., "Next-Best View Policy for 3D Reconstruction", ECCV Workshops 2020) as GenNBV
# trains and tests on it: 256 training houses, 50 test houses of another batch, plus 32 validation houses.
# nbvtai cannot ship Houses3K; build it from your download with
#   .venv/bin/nbv preprocess --recipe datasets/houses3k.yaml --root ~/Houses3K --out data/houses3k --workers 2
# A missing or differently arranged folder is one error naming each expected file pattern and what is there.
#
# The download. github.com/darylperalta/Houses3K (README.md): 3,000 houses in twelve batches of 50 house
# geometries, each batch with five textures (sets A to E), in FBX format from a Google Drive folder. nbv
# preprocess does not read FBX: convert the houses to OBJ (Blender's FBX import and OBJ export, as that
# README suggests) and keep their names and folders, so that --root holds
#   BATCH_<b>/SetA/BAT<b>_SETA_HOUSE<i>.obj            batch b = 1..12, house i = 1..50
# These are the names of the released files (BAT1_SETA_HOUSE48.fbx in public conversion scripts; GenNBV's
# ground truth is named BAT12_SETA_HOUSE<i>), with the folders of public loaders of the converted OBJs
# (BATCH_3/SetD/BAT3_SETD_HOUSE33.obj). Only set A is read: the other sets are the same geometries with
# other textures, and coverage does not depend on the texture.
#
# The splits. The paper says 256 training houses and 50 unseen test houses of another batch; GenNBV's
# released code (github.com/zjwzcx/GenNBV, gennbv/env/env_train_gennbv.py and gennbv/env/env_eval_gennbv.py)
# loads training house k = 0..255 as house_batch<k // 50 + 1>_setA_<k % 50 + 1> with batch 6 replaced by
# batch 11, i.e. set A of batches 1-5 (50 houses each) and houses 1-6 of batch 11, and tests on houses 1-50
# of batch 12, set A. The same houses here.
# val is nbvtai's reading (the paper has no validation split): houses 7-38 of batch 11, set A, 32 as in
# datasets/default.yaml. They are the only held-out geometries of a batch training draws from: training
# takes every geometry of batches 1-5, and their other sets B-E are those geometries again.
#
# Up axis and size as the paper: Blender writes OBJ files with +y up by default (its OBJ export's axis
# settings), turned to +z here; every house is rescaled uniformly into the 15 x 15 x 8 m box. Parameters not
# named here are the defaults of nbvtai.data.PreprocessParams: 100,000 Poisson-disk GT points (the paper's),
# 0.1 m GT voxels, 0.25 m distance-field cells, seed 0.
name: houses3k
description: Houses3K set A, 256 train (batches 1-5 and 11) + 32 val (batch 11) + 50 test (batch 12)
up_axis: y
size_m: [15.0, 15.0, 8.0]
files:
  - {split: train, path: "BATCH_1/SetA/BAT1_SETA_HOUSE{i}.obj", numbers: [1, 50]}
  - {split: train, path: "BATCH_2/SetA/BAT2_SETA_HOUSE{i}.obj", numbers: [1, 50]}
  - {split: train, path: "BATCH_3/SetA/BAT3_SETA_HOUSE{i}.obj", numbers: [1, 50]}
  - {split: train, path: "BATCH_4/SetA/BAT4_SETA_HOUSE{i}.obj", numbers: [1, 50]}
  - {split: train, path: "BATCH_5/SetA/BAT5_SETA_HOUSE{i}.obj", numbers: [1, 50]}
  - {split: train, path: "BATCH_11/SetA/BAT11_SETA_HOUSE{i}.obj", numbers: [1, 6]}
  - {split: val, path: "BATCH_11/SetA/BAT11_SETA_HOUSE{i}.obj", numbers: [7, 38]}
  - {split: test, path: "BATCH_12/SetA/BAT12_SETA_HOUSE{i}.obj", numbers: [1, 50]}
