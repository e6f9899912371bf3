steps: 100352
steps_this_run: 100352
wall_time_s: 2219.7576508522034
steps_per_second: 45.20853885174047
eval_split: val
final_eval:
  step: 100352
  auc: 0.8676208708508247
  final_coverage: 0.9478963406665345
  time_s: 2245.427730321884
best_auc: 0.8676208708508247
