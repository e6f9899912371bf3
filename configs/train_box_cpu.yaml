# The paper's action on a 2-core CPU: a Gaussian policy over the free 5-D pose box (x, y, z, pitch, yaw),
# the drone teleported to each pose (collision.check: pose), PPO warm-started by imitation of the
# uniform-hemisphere baseline (docs/design.md, "Warm start of the box policy").
# What differs from configs/paper.yaml, and why:
# - Bounds: nbvtai's x, y in [-12, 12] m and z in [0.1, 12] m instead of the released [-8, 8] and
#   [0.1, 10.1]. The default dataset's houses fill the 15 x 15 x 8 m box; inside the released bounds a
#   drone stays within 0.5 m of the widest walls, and the hemisphere baselines' views are clipped to the
#   square (uniform-hemisphere on the first 24 training houses, configs/eval_cpu.yaml: AUC 88.2 % with
#   these bounds, 64.8 % with the released ones).
# - Camera, coverage voxel, episode length and PPO settings: those configs/train_cpu.yaml had when this
#   policy was trained (a 96 x 96 depth camera scored on 0.3 m voxels, T = 30, gamma 0.95; the orbit
#   preset has trained with the evaluation camera since), sized for a CPU budget of about 1 M steps
#   against the paper's 32.8 M.
# - Warm start: the teacher's views are the policy's starting point; the spread (log std -2.0: 0.135 of
#   the box, 1.6 m in x and y, 24 degrees of yaw) lets PPO explore around them. Two DAgger rounds let the
#   clone fly and the teacher label where it went: a clone fitted to the teacher's own episodes alone
#   started 3.9 points of val AUC below its teacher (results/training/box_cpu).
# - PPO learning rate 3e-5: fine-tuning a clone; at 1e-4 the first updates of a warm-started run reached
#   approximate KL 0.5 against target_kl 0.05 and were cut after their first minibatches.
dataset: data/default
eval_split: val
num_envs: 16
total_timesteps: 1000000
seed: 0
device: cpu
checkpoint_every: 25000
eval_every: 25000
eval_views: 30
# Every val scene: datasets/default.yaml's 32 houses and 16 objects (3 batches of 16 episodes).
eval_scenes: 0
env:
  arch: cpu
  camera: {depth_width: 96, depth_height: 96, fov_deg: 90.0, gray_size: 64}
  occupancy: {observation: probability, occupancy_ratio: 20.0, l_free: -0.01}
  coverage: {voxel_size_m: 0.3}
  action: {kind: continuous}
  episode: {max_steps: 30, gray_history: 5}
  collision: {check: pose, on_collision: terminate}
ppo:
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  learning_rate: 0.00003
  gamma: 0.95
  gae_lambda: 0.95
  clip_range: 0.2
  vf_coef: 0.8
  ent_coef: 0.0
  max_grad_norm: 1.0
  target_kl: 0.05
  log_std_init: -2.0
imitation: {teacher: uniform-hemisphere, episodes: 12, epochs: 15, batch_size: 256, learning_rate: 0.001,
            dagger_rounds: 2, dagger_episodes: 6}
