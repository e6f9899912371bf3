# configs/eval_cpu.yaml's camera with the paper's move rule: the drone is teleported to each pose, and only
# the new pose is checked against the building and the ground (collision.check: pose). The rule the box
# policy (configs/train_box_cpu.yaml) trains with; the baselines are evaluated with it too, so that its
# comparison table holds one rule.
arch: auto
camera: {depth_width: 200, depth_height: 200, fov_deg: 90.0, gray_size: 64}
coverage: {voxel_size_m: 0.2}
collision: {check: pose}
