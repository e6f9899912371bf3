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
# - Budget, envs, episode length, selection (every val scene) and PPO settings: configs/train_cpu.yaml's, this
#   file's base; below is what differs from it. Depth camera and coverage voxel: 96 x 96 on 0.3 m voxels,
#   the camera configs/train_cpu.yaml trained with when this preset was made (it has trained with the
#   evaluation camera since).
base: train_cpu.yaml
env:
  camera: {depth_width: 96, depth_height: 96, gray_size: 32, rgb: true}
  coverage: {voxel_size_m: 0.3}
  action: {kind: hemisphere}
  episode: {rgb_history: 6}
policy: {network: scan-rl}
