steps: 100352
steps_this_run: 49152
wall_time_s: 843.1875400543213
steps_per_second: 58.293081509284924
eval_split: val
final_eval:
  step: 100352
  auc: 0.8772811813641747
  final_coverage: 0.9520340933275021
  time_s: 966.4915153980255
best_auc: 0.8772811813641747
provenance:
  commit: db49cc0be3edb8ef24f07e684404b1d4087364e3
  dirty: false
  command: nbv experiment configs/experiments/occupancy_ratio.yaml --out /work/main/runs/occupancy_ratio
    --budget 100000
  versions:
    python: 3.11.7
    nbvtai: 0.1.0
    taichi: 1.7.4
    torch: 2.13.0+cpu
    numpy: 2.4.6
    stable_baselines3: 2.9.2
    open3d: 0.20.0
