# The default dataset: 256 training houses from six families, 32 validation houses (new seeds of the same
# six families) and 50 test houses from two families that training never sees (as Houses3K's test batch),
# plus procedural objects that are not houses (nbvtai.geometry.procedural.objects): 128 training objects
# of seven categories (towers, arches, shelving, blobs, boxes, vehicles, terraces) and 16 more of them in
# val, and 50 objects of three unseen categories (rings, canopies, shells) in a second test split,
# test_objects (`nbv eval --split test_objects`). The house splits are those of the houses-only recipe:
# the same names, seeds and bytes, so on an existing data/default a rebuild adds the objects and skips
# the rest.
# Training picks its best checkpoint and hyper-parameters are chosen on val; test and test_objects are
# measured once, after.
# Build it with all cores (on an existing data/default this adds the new scenes and skips the rest):
#   .venv/bin/nbv preprocess --recipe datasets/default.yaml --out data/default --workers 2
# Parameters not named here are the defaults of nbvtai.data.PreprocessParams (as `nbv preprocess` has them):
# 15 x 15 x 8 m box, 100,000 GT points, 0.1 m GT voxels, 0.25 m distance-field cells, seed 0.
name: default
description: >-
  procedural houses, 256 train + 32 val (6 families) + 50 test (2 unseen families); procedural objects,
  128 train + 16 val (7 categories) + 50 test_objects (3 unseen categories)
procedural:
  kind: houses
  train: 256
  # 32: about five houses of each training family, enough to rank checkpoints, and a periodic evaluation
  # of 32 houses costs the training run little next to its rollouts.
  val: 32
  test: 50
objects:
  # 128: half as many as the houses, about 18 of each training category; the houses stay the bulk of
  # training, as the evaluation protocol (T = 30, the test houses) is theirs.
  train: 128
  # 16: two or three of each training category, so that val ranks checkpoints on objects too.
  val: 16
  test: 50
  test_split: test_objects
# Deliberately not the default sampler (poisson): blue-noise, uniform oversampling thinned to blue noise,
# is ~10x faster than Open3D's Poisson-disk elimination; benchmarks/sampler.py checks that coverage ratios
# agree within 0.5 percentage points.
sampler: blue-noise
