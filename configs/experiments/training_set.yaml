# Which training set the orbit policy generalises from: the shipped recipe (configs/train_cpu.yaml) on the
# 256 training houses alone, against the shipped policy, trained on the mixed set (the 256 houses and the 128
# training objects) with the same settings, seed and budget (nbvtai/policies/pretrained/training/). The
# policy shipped before it was trained on the houses alone and scores higher on both test splits and on the
# real meshes, but it also differs in its pose encoding, its budget and its checkpoint choice (on test
# houses); this study changes the training set only. `train_scenes: 256` keeps the first 256 training
# scenes by name: the default dataset's houses sort before its objects.
# CPU study: `nbv experiment configs/experiments/training_set.yaml --out runs/training_set --budget 409600`
# (about 35 minutes on 2 idle cores, the shipped run's budget). Selection is on val, all 48 scenes (the
# periodic evaluations and this one); the test splits are evaluated with `nbv eval` after the choice.
base: ../train_cpu.yaml
eval: {config: ../eval_cpu.yaml, views: 30, splits: [val], seeds: [0], scenes: 0}
variants:
  houses_only:
    overrides: {train_scenes: 256}
