steps: 100352
steps_this_run: 100352
wall_time_s: 1725.152354478836
steps_per_second: 58.16993481153499
eval_split: val
final_eval:
  step: 100352
  auc: 0.8830917982170008
  final_coverage: 0.9591483368081578
  time_s: 1744.4558050632477
best_auc: 0.8830917982170008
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
