# Evaluation camera for CPU machines: 200 x 200 depth (a pixel at 12 m covers 0.12 m), so coverage is
# scored on 0.2 m voxels (docs/design.md's rule). The paper's camera (400 x 400, 0.1 m) is configs/default.yaml.
camera: {depth_width: 200, depth_height: 200}
coverage: {voxel_size_m: 0.2}
