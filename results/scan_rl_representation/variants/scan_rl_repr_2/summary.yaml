steps: 100352
steps_this_run: 100352
wall_time_s: 668.9888663291931
steps_per_second: 150.00548596666664
eval_split: val
final_eval:
  step: 100352
  auc: 0.6634824216464604
  final_coverage: 0.7472392517914649
  time_s: 684.1146514415741
best_auc: 0.667679593505659
