steps: 409600
steps_this_run: 409600
wall_time_s: 3097.049185037613
steps_per_second: 132.25492251748838
eval_split: val
final_eval:
  step: 409600
  auc: 0.8937961539227018
  final_coverage: 0.9705461114114202
  time_s: 3091.3444514274597
best_auc: 0.8948518975504519
