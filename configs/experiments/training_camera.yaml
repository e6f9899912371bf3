# Which camera the orbit policy learns from: the shipped recipe (configs/train_cpu.yaml), which trains with
# the evaluation camera and voxel (configs/eval_cpu.yaml: 200 x 200 depth, 0.2 m coverage voxels), against
# the same recipe, seed and budget with the coarser camera it used before (96 x 96 depth, 0.3 m voxels; by
# docs/design.md's rule a pixel at 12 m then covers 0.25 m). At 0.3 m voxels nearly every policy ends near
# 96 % coverage, so the reward (20 x the coverage gain) hardly tells the late views apart; at 0.2 m the parts
# a policy misses weigh more, and the reward is the score that evaluation reports. The finer camera costs
# little: the PPO update, not the env, bounds training on a CPU (results/benchmarks/cpu-2core.txt).
# The `evaluation_camera` variant is the shipped policy (nbvtai/policies/pretrained/training/, its val report
# in results/training_camera/); the `training_camera` variant is the policy shipped before it
# (results/training/orbit_coarse_camera/, its val report results/orbit_teacher/val_reference/gennbv_cpu.json).
# CPU study: `nbv experiment configs/experiments/training_camera.yaml --out runs/training_camera --budget 409600`
# (about 50 minutes per variant on 2 idle cores, the shipped run's budget). Selection is on val, all 48
# scenes (the periodic evaluations and this one); the test splits are evaluated with `nbv eval` after the
# choice.
base: ../train_cpu.yaml
eval: {config: ../eval_cpu.yaml, views: 30, splits: [val], seeds: [0], scenes: 0}
variants:
  training_camera:
    overrides: {env: {camera: {depth_width: 96, depth_height: 96}, coverage: {voxel_size_m: 0.3}}}
  evaluation_camera:
    overrides: {}
