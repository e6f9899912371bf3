steps: 100352
steps_this_run: 100352
wall_time_s: 502.94241881370544
steps_per_second: 199.52979952794817
eval_split: val
final_eval:
  step: 100352
  auc: 0.820184315541438
  final_coverage: 0.920020717226274
  time_s: 509.72988057136536
best_auc: 0.820184315541438
