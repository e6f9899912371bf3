steps: 102400
steps_this_run: 0
wall_time_s: 9.5367431640625e-07
steps_per_second: 0.0
eval_split: val
final_eval:
  step: 102400
  auc: 0.8769730123699558
  final_coverage: 0.9579374289621513
  time_s: 1787.4700219631195
best_auc: 0.8769730123699558
