# 4,096 random training shapes (nbvtai.geometry.procedural.shapes), the same generator and seeds as
# datasets/shapes.yaml: shape k is the same here and there, so its 256 training shapes are this dataset's
# first 256 (and its 32 val shapes the next 32). Table 2's study past 640 training scenes reads its first
# 1,024 or all of it beside data/default (configs/experiments/training_objects.yaml, `train_sources`).
# Training only: no val or test split (the study chooses on data/default's val).
# Build it with all cores (about 2.5 hours and 8 GB on 2 cores; a rerun skips finished shapes, and copying
# data/shapes' folders in first skips those 288):
#   .venv/bin/nbv preprocess --recipe datasets/shapes_large.yaml --out data/shapes_large --workers 2
# The preprocessing parameters are those of datasets/default.yaml (its box, GT points, voxels and sampler).
name: shapes_large
description: 4096 random CSG shapes for training
shapes:
  train: 4096
sampler: blue-noise
