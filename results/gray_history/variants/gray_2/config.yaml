dataset: data/default
train_split: train
train_scenes: 0
train_sources: []
eval_split: val
num_envs: 16
num_drones: 1
total_timesteps: 100000
seed: 0
device: cpu
checkpoint_every: 50000
eval_every: 50000
eval_views: 30
eval_scenes: 0
env:
  arch: cpu
  camera:
    depth_width: 200
    depth_height: 200
    fov_deg: 90.0
    gray_size: 64
    near_m: 0.001
    far_m: 50.0
    rgb: false
  occupancy:
    shape:
    - 20
    - 20
    - 20
    bounds: scene
    margin_m: 0.5
    l_free: -0.01
    l_occ: 0.2
    occupancy_ratio: null
    l_min: -2.0
    l_max: 3.5
    occupied_threshold: 0.5
    free_threshold: 0.0
    integrate_ground: false
    carve_misses: false
    observation: state
  coverage:
    voxel_size_m: 0.2
    completion_ratio: 0.99
  action:
    kind: orbit
    x_m:
    - -12.0
    - 12.0
    y_m:
    - -12.0
    - 12.0
    z_m:
    - 0.1
    - 12.0
    pitch_deg:
    - -90.0
    - 90.0
    yaw_deg:
    - -180.0
    - 180.0
    position_step_m: 0.2
    pitch_step_deg: 15.0
    yaw_step_deg: 30.0
    orbit_azimuth_step_deg:
    - -30.0
    - 150.0
    orbit_elevation_deg:
    - 10.0
    - 75.0
    orbit_radius_scale:
    - 0.9
    - 1.3
    orbit_offset_deg: 30.0
  reward:
    coverage_gain_scale: 20.0
    step_penalty_after: 30
    first_step_penalty: -0.1
    step_penalty: -0.2
    completion_bonus: 1.0
    collision_penalty: -1.0
  episode:
    max_steps: 30
    start_pose:
    - 0.0
    - 0.0
    - 10.1
    - 90.0
    - 0.0
    random_start: false
    gray_history: 2
    rgb_history: 0
    include_depth: false
    depth_obs_size: 64
  collision:
    check: path
    drone_radius_m: 0.3
    on_collision: terminate
    sdf_cell_m: 0.25
  drones:
    min_separation_m: 2.0
  scene:
    offset_m: 0.0
    yaw_deg: 0.0
  task: nbv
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
policy:
  network: gennbv
  use_grid: false
  use_gray: true
  use_poses: false
  embed_dim: 256
  grid_channels:
  - 16
  - 32
  gray_channels:
  - 16
  - 32
  head_layers:
  - 256
  - 256
  - 256
  pose_encoding: distinct
  extractor_precision: float32
imitation:
  teacher: null
  episodes: 8
  epochs: 10
  batch_size: 256
  learning_rate: 0.0003
  value_weight: 0.5
  dagger_rounds: 0
  dagger_episodes: 4
  freeze_batch_norm: true
