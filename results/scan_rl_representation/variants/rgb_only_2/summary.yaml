steps: 100352
steps_this_run: 100352
wall_time_s: 336.86243867874146
steps_per_second: 297.902017196116
eval_split: val
final_eval:
  step: 100352
  auc: 0.7265569163045594
  final_coverage: 0.8330459107144016
  time_s: 342.8761336803436
best_auc: 0.7265569163045594
