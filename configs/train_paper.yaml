# GenNBV's released training set-up (docs/paper.md) on the paper's semantics (configs/paper.yaml, inlined
# below as env: a training config has no include). 256 envs, the paper's 400 x 400 camera, 0.1 m coverage
# voxels, n_steps 128, batch 128, 5 epochs, lr 1e-4, 32.8 M steps. Needs a GPU (env.arch: cuda) to finish in
# about a day. Every value that differs from the paper says why.
dataset: data/default
num_envs: 256
total_timesteps: 32768000
seed: 0
device: auto
checkpoint_every: 1000000
eval_every: 1000000
eval_views: 30
env:
  arch: auto
  camera: {depth_width: 400, depth_height: 400, fov_deg: 90.0, gray_size: 64, near_m: 0.001, far_m: 50.0}
  occupancy:
    shape: [20, 20, 20]
    # The paper fits the grid to the bounding box; 0.5 m around it keeps walls and roof off the grid's
    # boundary, so the free space just outside them is in the grid.
    margin_m: 0.5
    l_free: -0.01                 # |log p(z|v=0)| = 0.01
    occupancy_ratio: 20.0         # C' = 20: the hit voxel gets 20 x 0.01 = 0.2
    # The clamp is not published; it bounds how sure a voxel gets, so later rays can still change its state.
    l_min: -2.0
    l_max: 3.5
    occupied_threshold: 0.5       # the supplement's threshold
    free_threshold: 0.0           # not published; the released code's (free below 0)
    # The supplement's last channel is the "occupancy possibility"; the released code gives -1 / 0 / 1.
    observation: probability
  coverage: {voxel_size_m: 0.1, completion_ratio: 0.99}
  action:
    kind: continuous              # the paper's Gaussian policy over the 5-D box
    # The released code's bounds (its grid: 0.2 m, 15 and 30 degree steps; the multidiscrete kind uses them).
    x_m: [-8.0, 8.0]
    y_m: [-8.0, 8.0]
    z_m: [0.1, 10.1]
    pitch_deg: [-90.0, 90.0]
    yaw_deg: [0.0, 360.0]
    position_step_m: 0.2
    pitch_step_deg: 15.0
    yaw_step_deg: 30.0
  reward:
    coverage_gain_scale: 20.0
    step_penalty_after: 30
    first_step_penalty: -0.1
    step_penalty: -0.2
    completion_bonus: 1.0
    # The paper penalises collisions without giving the value (the released code has no penalty).
    collision_penalty: -1.0
  episode:
    max_steps: 100
    start_pose: [0.0, 0.0, 10.1, 90.0, 0.0]
    # 5 as in the paper's network description; its RGB study finds 2 views enough.
    gray_history: 5
  collision:
    check: pose                   # the drone is teleported to the pose: only the new pose is tested
    on_collision: terminate       # a collision ends the episode, as in the paper's training
    drone_radius_m: 0.3           # not published
ppo:
  n_steps: 128
  batch_size: 128
  n_epochs: 5
  learning_rate: 0.0001
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  vf_coef: 0.8
  ent_coef: 0.01
  max_grad_norm: 1.0
  target_kl: 0.05
policy:
  use_grid: true
  use_gray: true                # the paper's full model (the released model leaves this branch out)
  use_poses: true
  embed_dim: 256
  head_layers: [256, 256, 256]  # the paper's 3-layer MLP (the released code: linear heads)
  # The paper encodes the poses with sine and cosine; 'distinct' keeps that periodic code and adds one under
  # which the two ends of every range (x = -8 and +8 m, pitch -90 and +90 degrees) differ, and masks the
  # history's empty slots.
  pose_encoding: distinct
