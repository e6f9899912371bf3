steps: 307200
steps_this_run: 307200
wall_time_s: 2050.675506591797
steps_per_second: 149.80429571256911
eval_split: val
final_eval:
  step: 307200
  auc: 0.861212667010629
  final_coverage: 0.9498021971842632
  time_s: 2035.2057683467865
best_auc: 0.861212667010629
