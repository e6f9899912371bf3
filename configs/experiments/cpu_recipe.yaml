# A recipe sized for a CPU: the shipped orbit recipe (configs/train_cpu.yaml) reached 89.49 % val AUC after
# 358,400 env steps in 46 minutes on 2 cores (nbvtai/policies/pretrained/training/eval.csv); which recipe gets
# there in half that wall time? On 2 cores PPO's update, not the simulator, sets the pace of training
# (benchmarks/train_step.py), and nearly all of its FLOPs are the two convolution branches and the Linear
# layers that read their flattened maps. The variants narrow both branches (half the channels, so the
# flattened maps halve too) and the embedding and heads, then try that network with a larger learning rate
# (more progress per update), with minibatches twice as large (half the optimizer steps per update) and with
# 3 epochs over each rollout instead of 5 (three fifths of the update's passes).
# Each trains with the same seed and training set and is chosen on val like any other hyper-parameter: the
# measure is the val AUC reached per minute of wall time (the periodic evaluations' time_s in each run's
# eval.csv), not per env step: `nbv plot-time-to-quality runs/cpu_recipe/variants/*
# nbvtai/policies/pretrained/training --target-auc 89.485` draws the curves and prints when each got there.
# Update cost of each: `PYTHONPATH=$PWD .venv/bin/python benchmarks/train_step.py --experiment
# configs/experiments/cpu_recipe.yaml`. CPU study: `nbv experiment configs/experiments/cpu_recipe.yaml
# --out runs/cpu_recipe --budget 409600` on 2 idle cores, the shipped run's budget to 89.49 % val AUC.
base: ../train_cpu.yaml
eval: {config: ../eval_cpu.yaml, views: 30, splits: [val], seeds: [0], scenes: 0}
variants:
  released:
    overrides: {}
  half_width:
    overrides: {policy: {grid_channels: [8, 16], gray_channels: [8, 16]}}
  half_width_embed_128:
    overrides: {policy: {grid_channels: [8, 16], gray_channels: [8, 16], embed_dim: 128, head_layers: [128, 128, 128]}}
  half_width_embed_128_lr_3e-4:
    overrides:
      policy: {grid_channels: [8, 16], gray_channels: [8, 16], embed_dim: 128, head_layers: [128, 128, 128]}
      ppo: {learning_rate: 3.0e-4}
  half_width_embed_128_batch_512:
    overrides:
      policy: {grid_channels: [8, 16], gray_channels: [8, 16], embed_dim: 128, head_layers: [128, 128, 128]}
      ppo: {batch_size: 512}
  half_width_embed_128_epochs_3:
    overrides:
      policy: {grid_channels: [8, 16], gray_channels: [8, 16], embed_dim: 128, head_layers: [128, 128, 128]}
      ppo: {n_epochs: 3}
