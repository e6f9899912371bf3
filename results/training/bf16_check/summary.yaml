steps: 102400
steps_this_run: 102400
wall_time_s: 569.661771774292
steps_per_second: 179.75578680847892
eval_split: val
final_eval:
  step: 102400
  auc: 0.8431550580478188
  final_coverage: 0.9317418703987238
  time_s: 564.5911819934845
best_auc: 0.8431550580478188
