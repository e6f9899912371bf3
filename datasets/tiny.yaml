# A small dataset for tests and smoke runs: 16 training and 8 test houses, few points.
#   .venv/bin/nbv preprocess --recipe datasets/tiny.yaml --out data/tiny
name: tiny
description: procedural houses, 16 train + 8 test, 20k points
procedural:
  kind: houses
  train: 16
  test: 8
seed: 0
points: 20000
voxel_m: 0.1
sdf_cell_m: 0.25
sampler: blue-noise
