# How the orbit policy codes its pose history: the shipped recipe (configs/train_cpu.yaml: the `distinct`
# code with the pose mask, nbvtai.policies.gennbv.encode_poses) against the `sincos` code of the houses-only
# policy (results/training/orbit_houses_only/: sin and cos of pi x each normalised value, where -1 and +1
# share a code and an empty slot reads as the box centre). That policy scored higher on the unseen object
# categories than the mixed-set policy shipped after it, and the code was the one difference between them
# that no study had measured. Same seed, training set, camera and budget as the `evaluation_camera` variant
# of configs/experiments/training_camera.yaml, which is this study's `distinct` run (its val report:
# results/training_camera/variants/evaluation_camera/eval_val.json), so only `sincos` is trained here.
# CPU study: `nbv experiment configs/experiments/pose_encoding.yaml --out runs/pose_encoding --budget 409600`
# (about 50 minutes on 2 idle cores). Selection is on val, all 48 scenes (the periodic evaluations and this
# one); the test splits are evaluated with `nbv eval` after the choice.
base: ../train_cpu.yaml
eval: {config: ../eval_cpu.yaml, views: 30, splits: [val], seeds: [0], scenes: 0}
variants:
  sincos:
    overrides: {policy: {pose_encoding: sincos}}
