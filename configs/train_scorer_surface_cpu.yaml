# The shipped view scorer (view_scorer_cpu): configs/train_scorer_houses_objects_cpu.yaml with the two surface
# features (ScorerConfig.surface_features: the unknown voxels next to an occupied one that each candidate would
# see), which raised the best round's val AUC over the twelve features alone (docs/studies/view_scorer.md):
# `nbv train --config configs/train_scorer_surface_cpu.yaml --out runs/scorer_surface`.
base: train_scorer_houses_objects_cpu.yaml
scorer: {surface_features: true}
