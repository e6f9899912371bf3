steps: 100352
steps_this_run: 100352
wall_time_s: 1674.996830701828
steps_per_second: 59.91175515117378
eval_split: val
final_eval:
  step: 100352
  auc: 0.8685413341776556
  final_coverage: 0.9518151256449706
  time_s: 1675.7834446430206
best_auc: 0.8685413341776556
