# The supplement's Table 1, upper half: the threshold above which a voxel of the occupancy grid counts as
# occupied (nbvtai reads it as a log-odds, `occupancy.occupied_threshold`, 0.5 by default as in the paper).
# CPU study: `nbv experiment configs/experiments/occupancy_threshold.yaml --out runs/occupancy_threshold
# --budget 100000` (about 20 minutes per variant on 2 idle cores, on configs/train_cpu.yaml).
# The published figures are on Houses3K; nbvtai's test split holds two building families training never sees.
base: ../train_cpu.yaml
eval: {config: ../eval_cpu.yaml, views: 30, splits: [val, test, test_objects], seeds: [0], scenes: 0}
paper: {source: "GenNBV supplement, Table 1 (occupancy threshold)"}
variants:
  threshold_0.5:
    overrides: {env: {occupancy: {occupied_threshold: 0.5}}}
    paper: {auc: 87.39, fcr: 95.63}
  threshold_1.0:
    overrides: {env: {occupancy: {occupied_threshold: 1.0}}}
    paper: {auc: 84.41, fcr: 93.43}
  threshold_1.5:
    overrides: {env: {occupancy: {occupied_threshold: 1.5}}}
    paper: {auc: 84.84, fcr: 95.20}
  threshold_2.5:
    overrides: {env: {occupancy: {occupied_threshold: 2.5}}}
    paper: {auc: 54.77, fcr: 58.70}
