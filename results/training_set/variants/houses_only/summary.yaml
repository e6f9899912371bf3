steps: 409600
steps_this_run: 409600
wall_time_s: 2475.853689432144
steps_per_second: 165.43788582836044
eval_split: val
final_eval:
  step: 409600
  auc: 0.8580661453792615
  final_coverage: 0.9534909923982656
  time_s: 2462.403246641159
best_auc: 0.8580661453792615
