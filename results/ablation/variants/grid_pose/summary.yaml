steps: 100352
steps_this_run: 100352
wall_time_s: 1417.2373433113098
steps_per_second: 70.80818218177357
eval_split: val
final_eval:
  step: 100352
  auc: 0.8700616597884963
  final_coverage: 0.9522679439347307
  time_s: 1429.2155752182007
best_auc: 0.8700616597884963
