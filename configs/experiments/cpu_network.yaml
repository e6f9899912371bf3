# A network sized for a CPU: on 2 cores PPO's update, not the simulator, sets the pace of training
# (benchmarks/train_step.py), and nearly all of its FLOPs are the two convolution branches and the Linear
# layers that read their flattened maps. The variants narrow both branches (half the channels, so the
# flattened maps halve too) and then the embedding and the heads; each trains the shipped recipe
# (configs/train_cpu.yaml) with the same seed and training set, and is chosen on val like any other
# hyper-parameter: the question is the val AUC reached per minute of wall time (the periodic evaluations'
# elapsed time in each run's progress.csv), not per env step.
# Update cost of each: `PYTHONPATH=$PWD .venv/bin/python benchmarks/train_step.py --experiment
# configs/experiments/cpu_network.yaml`. CPU study: `nbv experiment configs/experiments/cpu_network.yaml
# --out runs/cpu_network --budget 409600` on 2 idle cores, the shipped run's budget to 89.49 % val AUC.
base: ../train_cpu.yaml
eval: {config: ../eval_cpu.yaml, views: 30, splits: [val], seeds: [0], scenes: 0}
variants:
  released:
    overrides: {}
  half_width:
    overrides: {policy: {grid_channels: [8, 16], gray_channels: [8, 16]}}
  half_width_embed_128:
    overrides: {policy: {grid_channels: [8, 16], gray_channels: [8, 16], embed_dim: 128, head_layers: [128, 128, 128]}}
