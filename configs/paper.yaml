# The paper's semantics (docs/paper.md): its continuous action inside the released code's bounds, the drone
# teleported to each pose, the released camera and grid, the supplement's occupancy constants. This preset
# states the paper's values, nbvtai's defaults among them, so that they read in one place
# (configs/train_paper.yaml takes its env from here). Keys left out keep nbvtai's defaults, which are the
# paper's or leave off what nbvtai adds; every value that differs from the paper says why.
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
