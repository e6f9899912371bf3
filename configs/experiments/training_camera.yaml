# Which camera the orbit policy learns from: the shipped recipe (configs/train_cpu.yaml) with the evaluation
# camera and voxel (configs/eval_cpu.yaml: 200 x 200 depth, 0.2 m coverage voxels) instead of the training
# camera (96 x 96 depth, 0.3 m voxels), against the shipped policy, trained with the same settings, seed and
# budget (nbvtai/policies/pretrained/training/). At 0.3 m voxels nearly every policy ends near 96 % coverage,
# so the reward (20 x the coverage gain) hardly tells the late views apart; at 0.2 m the parts a policy
# misses weigh more, and the reward is the score that evaluation reports. It costs little: the PPO update,
# not the env, bounds training on a CPU (a 200 x 200 run stepped 11 % slower than a 96 x 96 one).
# CPU study: `nbv experiment configs/experiments/training_camera.yaml --out runs/training_camera --budget 409600`
# (about 45 minutes on 2 idle cores, the shipped run's budget). Selection is on val, all 48 scenes (the
# periodic evaluations, which now use the evaluation camera, and this one); the test splits are evaluated
# with `nbv eval` after the choice.
base: ../train_cpu.yaml
eval: {config: ../eval_cpu.yaml, views: 30, splits: [val], seeds: [0], scenes: 0}
variants:
  evaluation_camera:
    overrides: {env: {camera: {depth_width: 200, depth_height: 200}, coverage: {voxel_size_m: 0.2}}}
