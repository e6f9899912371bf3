# configs/eval_cpu.yaml with the building moved at every episode: x and y each uniform in [-2, 2] m and
# any yaw (scene.offset_m, scene.yaw_deg). The placement robustness table (docs/studies/placement.md), as
# Hestia tests its planner with the object moved.
base: eval_cpu.yaml
scene: {offset_m: 2.0, yaw_deg: 180.0}
