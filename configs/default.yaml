# The paper's defaults (GenNBV supplement and released code); every key is optional.
arch: auto
camera:
  depth_width: 400
  depth_height: 400
  fov_deg: 90.0
  gray_size: 64
occupancy:
  shape: [20, 20, 20]
  l_free: -0.01
  l_occ: 0.2
  occupied_threshold: 0.5
  free_threshold: 0.0
coverage:
  voxel_size_m: 0.1
episode:
  max_steps: 100
  start_pose: [0.0, 0.0, 10.1, 90.0, 0.0]
  gray_history: 5
