# Random training shapes (nbvtai.geometry.procedural.shapes): unions and differences of boxes, cylinders and
# spheres with openings, cavities, overhangs, thin parts and holes through, in random proportions and scale.
# They are for training only (no test split): the learned view scorer trains on them beside the default
# dataset's houses and objects (configs/train_scorer_cpu.yaml), and 32 more seeds make a val split.
# Build it with all cores (about 10 minutes on 2 cores):
#   .venv/bin/nbv preprocess --recipe datasets/shapes.yaml --out data/shapes --workers 2
# The preprocessing parameters are those of datasets/default.yaml (its box, GT points, voxels and sampler).
name: shapes
description: random CSG shapes for training, 256 train + 32 val
shapes:
  train: 256
  val: 32
sampler: blue-noise
