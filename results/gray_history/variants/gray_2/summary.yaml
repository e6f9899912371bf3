steps: 100352
steps_this_run: 100352
wall_time_s: 944.1259055137634
steps_per_second: 106.29090825062322
eval_split: val
final_eval:
  step: 100352
  auc: 0.840316674867207
  final_coverage: 0.9159350467148345
  time_s: 974.793261051178
best_auc: 0.840316674867207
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
