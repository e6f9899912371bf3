# The shipped view scorer's recipe (configs/train_scorer_houses_objects_cpu.yaml) with the two surface features
# (ScorerConfig.surface_features: the unknown voxels next to an occupied one that each candidate would see),
# trained beside it to measure on val what they add: `nbv train --config configs/train_scorer_surface_cpu.yaml
# --out runs/scorer_surface`.
base: train_scorer_houses_objects_cpu.yaml
scorer: {surface_features: true}
