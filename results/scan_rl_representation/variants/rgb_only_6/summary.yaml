steps: 100352
steps_this_run: 100352
wall_time_s: 283.0710666179657
steps_per_second: 354.51168216861817
eval_split: val
final_eval:
  step: 100352
  auc: 0.8135331564823286
  final_coverage: 0.9218705752364335
  time_s: 289.98747873306274
best_auc: 0.8154452721531141
