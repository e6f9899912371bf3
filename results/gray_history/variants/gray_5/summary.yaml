steps: 100352
steps_this_run: 100352
wall_time_s: 612.6075830459595
steps_per_second: 163.81122724769034
eval_split: val
final_eval:
  step: 100352
  auc: 0.8616165641601836
  final_coverage: 0.9297303579280012
  time_s: 641.3411498069763
best_auc: 0.8616165641601836
provenance:
  commit: 5d84dda977dac4b802a2268b209f0b1ed75afec3
  dirty: false
  command: nbv experiment configs/experiments/gray_history.yaml --out /work/main/runs/gray_history
    --budget 100000
  versions:
    python: 3.11.7
    nbvtai: 0.1.0
    taichi: 1.7.4
    torch: 2.13.0+cpu
    numpy: 2.4.6
    stable_baselines3: 2.9.2
    open3d: 0.20.0
