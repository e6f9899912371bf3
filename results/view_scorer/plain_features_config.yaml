scorer:
  elevations: 6
  azimuths: 16
  top_azimuths: 4
  off_centre: true
  off_centre_azimuths: 8
  map_shape:
  - 32
  - 32
  - 32
  fan_size: 32
  hidden: 64
  move_cost_per_m: 0.0
train_sources:
- data/default:train
eval_dataset: data/default
eval_split: val
eval_views: 30
num_envs: 16
rounds: 2
scenes_per_round: 96
label_image_size: 64
label_candidates: 48
explore: 0.2
epochs: 20
batch_states: 64
learning_rate: 0.001
temperature: 0.1
seed: 0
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
    kind: continuous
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
    gray_history: 5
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
  task: nbv
