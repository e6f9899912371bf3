# The supplement's Table 1, lower half: C', the ratio of the log-odds a ray adds to the voxel of its hit to
# what it subtracts from each voxel it passes (|log p(z|v=0)| = 0.01, occupancy.l_free's default, so the
# hit adds C' x 0.01): `occupancy.occupancy_ratio`.
# CPU study: `nbv experiment configs/experiments/occupancy_ratio.yaml --out runs/occupancy_ratio
# --budget 100000` (about 20 minutes per variant on 2 idle cores, on configs/train_cpu.yaml).
# The published figures are on Houses3K; nbvtai's test split holds two building families training never sees.
base: ../train_cpu.yaml
eval: {config: ../eval_cpu.yaml, views: 30, splits: [val, test, test_objects], seeds: [0], scenes: 0}
paper: {source: "GenNBV supplement, Table 1 (constant C')"}
variants:
  ratio_5:
    overrides: {env: {occupancy: {occupancy_ratio: 5.0}}}
    paper: {auc: 66.96, fcr: 71.92}
  ratio_10:
    overrides: {env: {occupancy: {occupancy_ratio: 10.0}}}
    paper: {auc: 80.75, fcr: 92.16}
  ratio_20:
    overrides: {env: {occupancy: {occupancy_ratio: 20.0}}}
    paper: {auc: 87.39, fcr: 95.63}
  ratio_40:
    overrides: {env: {occupancy: {occupancy_ratio: 40.0}}}
    paper: {auc: 86.97, fcr: 94.12}
