# Scan-RL (Peralta et al., ECCV 2020 workshops) as GenNBV's Table 1 compares it: an RL policy that picks
# the next view on the hemisphere (the 3-D action: azimuth, elevation, distance; env.action.kind:
# hemisphere) from the history of its last 6 RGB views alone (env.episode.rgb_history, the supplement's 6
# frames; policy.network: scan-rl, Scan-RL's released encoder, nbvtai.policies.scan_rl).
# What differs from Scan-RL, and why:
# - Learner: the project's PPO with the same settings as configs/train_cpu.yaml (Scan-RL trained DDQN on
#   a discrete hemisphere grid, and DDPG for its continuous variant), so that the comparison with the
#   GenNBV policies is about the representation and the action, not the learner; no warm start, as
#   Scan-RL had none.
# - Hemisphere: the orbit action's elevation range (10 to 75 degrees) and distance (0.9 to 1.3 x the
#   scene's hemisphere radius), the same rings the hemisphere baselines fly; moves fly an arc around the
#   building (collision.check: path), as the orbit policy's do.
# - Views: 32 x 32 colour views (camera.gray_size; Scan-RL's were 84 x 84). Scan-RL's first convolution
#   runs at full resolution (8 x 8 kernels, no stride): at 64 x 64 one PPO minibatch (256 samples of 6
#   views) took 9 s forward and backward on 2 cores, 11 x the GenNBV network's, about 5 env steps/s for
#   training; at 32 x 32 it is 4 x cheaper.
# - Camera, coverage voxel, episode length: otherwise those of configs/train_cpu.yaml.
dataset: data/default
num_envs: 16
total_timesteps: 1000000
seed: 0
device: cpu
checkpoint_every: 50000
eval_every: 50000
eval_views: 30
# Every val scene (datasets/default.yaml's 32 houses and 16 objects), as configs/train_cpu.yaml.
eval_scenes: 0
eval_split: val
env:
  arch: cpu
  camera: {depth_width: 96, depth_height: 96, fov_deg: 90.0, gray_size: 32, rgb: true}
  coverage: {voxel_size_m: 0.3}
  action: {kind: hemisphere}
  episode: {max_steps: 30, gray_history: 5, rgb_history: 6}
policy: {network: scan-rl}
ppo:
  n_steps: 128
  batch_size: 256
  n_epochs: 5
  learning_rate: 0.0001
  gamma: 0.95
  gae_lambda: 0.95
  clip_range: 0.2
  vf_coef: 0.8
  ent_coef: 0.0
  max_grad_norm: 1.0
  target_kl: 0.05
  log_std_init: -1.6
