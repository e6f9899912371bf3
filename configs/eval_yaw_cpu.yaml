# configs/eval_cpu.yaml with the building turned any way at every episode, not moved (scene.yaw_deg): the
# placement table's row that separates the yaw from the offset (docs/studies/placement.md).
base: eval_cpu.yaml
scene: {yaw_deg: 180.0}
