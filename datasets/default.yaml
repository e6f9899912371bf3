# The default dataset: 256 training houses from six families and 50 test houses from two families that
# training never sees (as Houses3K's test batch). Build it with all cores:
#   .venv/bin/nbv preprocess --recipe datasets/default.yaml --out data/default --workers 2
name: default
description: procedural houses, 256 train (6 families) + 50 test (2 unseen families)
procedural:
  kind: houses
  train: 256
  test: 50
seed: 0
size_m: [15.0, 15.0, 8.0]
points: 100000
voxel_m: 0.1
sdf_cell_m: 0.25
# blue-noise: uniform oversampling thinned to blue noise, ~10x faster than Open3D's Poisson-disk
# elimination; benchmarks/sampler.py checks that coverage ratios agree within 0.5 percentage points.
sampler: blue-noise
