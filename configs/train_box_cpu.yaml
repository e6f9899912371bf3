# The paper's action on a 2-core CPU: a Gaussian policy over the free 5-D pose box (x, y, z, pitch, yaw),
# the drone teleported to each pose (collision.check: pose), PPO warm-started by imitation of the
# uniform-hemisphere baseline (docs/design.md, "Warm start of the box policy").
# What differs from configs/paper.yaml, and why:
# - Bounds: nbvtai's x, y in [-12, 12] m and z in [0.1, 12] m instead of the released [-8, 8] and
#   [0.1, 10.1]. The default dataset's houses fill the 15 x 15 x 8 m box; inside the released bounds a
#   drone stays within 0.5 m of the widest walls, and the hemisphere baselines' views are clipped to the
#   square (uniform-hemisphere on the first 24 training houses, configs/eval_cpu.yaml: AUC 88.2 % with
#   these bounds, 64.8 % with the released ones).
# - Budget, envs, episode length, selection and PPO settings: configs/train_cpu.yaml's, this file's base
#   (T = 30, gamma 0.95, sized for a CPU budget of about 1 M steps against the paper's 32.8 M); below is
#   what differs from it. Camera and coverage voxel: those configs/train_cpu.yaml had when this policy was
#   trained (a 96 x 96 depth camera scored on 0.3 m voxels; the orbit preset has trained with the
#   evaluation camera since).
# - Warm start: the teacher's views are the policy's starting point; the spread (log std -2.0: 0.135 of
#   the box, 1.6 m in x and y, 24 degrees of yaw) lets PPO explore around them. Two DAgger rounds let the
#   clone fly and the teacher label where it went: a clone fitted to the teacher's own episodes alone
#   started 3.9 points of val AUC below its teacher (results/training/box_cpu).
# - PPO learning rate 3e-5: fine-tuning a clone; at 1e-4 the first updates of a warm-started run reached
#   approximate KL 0.5 against target_kl 0.05 and were cut after their first minibatches.
base: train_cpu.yaml
checkpoint_every: 25000
eval_every: 25000
env:
  camera: {depth_width: 96, depth_height: 96}
  occupancy: {observation: probability, occupancy_ratio: 20.0}
  coverage: {voxel_size_m: 0.3}
  action: {kind: continuous}
  collision: {check: pose}
ppo:
  learning_rate: 0.00003
  log_std_init: -2.0
imitation: {teacher: uniform-hemisphere, episodes: 12, epochs: 15, learning_rate: 0.001, dagger_rounds: 2,
            dagger_episodes: 6}
