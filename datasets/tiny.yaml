# A small dataset for tests and smoke runs: 16 training, 4 validation and 8 test houses, few points.
#   .venv/bin/nbv preprocess --recipe datasets/tiny.yaml --out data/tiny
# Parameters not named here are the defaults of nbvtai.data.PreprocessParams (as `nbv preprocess` has them).
name: tiny
description: procedural houses, 16 train + 4 val + 8 test, 20k points
procedural:
  kind: houses
  train: 16
  val: 4
  test: 8
# Deliberately fewer GT points than the default 100,000: a smoke run needs seconds, not minutes.
points: 20000
# Deliberately blue-noise instead of the default poisson, for speed (see datasets/default.yaml).
sampler: blue-noise
