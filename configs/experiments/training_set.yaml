# Which training set the orbit policy generalises from: the shipped recipe (configs/train_cpu.yaml) on the
# 256 training houses alone, against the policy shipped at the time, trained on the mixed set (the 256 houses
# and the 128 training objects) with the same settings, seed and budget (results/training/orbit_coarse_camera/).
# Both train with the camera of that time (96 x 96 depth, 0.3 m voxels; configs/train_cpu.yaml has trained
# with the evaluation camera since configs/experiments/training_camera.yaml).
# The policy shipped before that one was trained on the houses alone and scores higher on both test splits and on the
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
    overrides: {train_scenes: 256, env: {camera: {depth_width: 96, depth_height: 96}, coverage: {voxel_size_m: 0.3}}}
