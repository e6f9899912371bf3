steps: 409600
steps_this_run: 153600
wall_time_s: 1967.887348651886
steps_per_second: 78.05324837584055
eval_split: val
final_eval:
  step: 409600
  auc: 0.8954393768013874
  final_coverage: 0.9712486878104919
  time_s: 1951.1394124031067
best_auc: 0.8954393768013874
