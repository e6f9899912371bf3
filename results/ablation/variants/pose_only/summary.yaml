steps: 100352
steps_this_run: 100352
wall_time_s: 1686.9359097480774
steps_per_second: 59.48773715711957
eval_split: val
final_eval:
  step: 100352
  auc: 0.8651846293543626
  final_coverage: 0.9562073745184128
  time_s: 1728.8085629940033
best_auc: 0.8651846293543626
