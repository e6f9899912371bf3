steps: 100352
steps_this_run: 100352
wall_time_s: 2120.067679166794
steps_per_second: 47.3343379487957
eval_split: val
final_eval:
  step: 100352
  auc: 0.867975261078193
  final_coverage: 0.9518916428608291
  time_s: 2110.227611064911
best_auc: 0.867975261078193
