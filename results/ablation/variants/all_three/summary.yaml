steps: 100352
steps_this_run: 100352
wall_time_s: 1709.3543853759766
steps_per_second: 58.707545292269714
eval_split: val
final_eval:
  step: 100352
  auc: 0.8712316742838889
  final_coverage: 0.956208535263268
  time_s: 1707.9986579418182
best_auc: 0.8712316742838889
