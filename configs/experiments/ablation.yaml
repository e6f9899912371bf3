# GenNBV's ablation of the state embedding on Houses3K (docs/paper.md, "Ablation of the state embedding"):
# the policy sees the occupancy grid, the grayscale views and the pose history, alone and in pairs.
# CPU study: `nbv experiment configs/experiments/ablation.yaml --out runs/ablation --budget 100000`
# (100k env steps per variant on configs/train_cpu.yaml: about 10 minutes each on 2 idle cores, an hour and
# a bit for the six with their evaluations). Without --budget every variant trains for the base config's
# 1 M steps; `--base configs/train_paper.yaml` is the paper's set-up (a GPU's work).
# The published figures were measured on Houses3K's unseen test houses with the paper's camera; nbvtai's
# test split holds two building families that training never sees, measured with configs/eval_cpu.yaml.
base: ../train_cpu.yaml
eval: {config: ../eval_cpu.yaml, views: 30, splits: [val, test], seeds: [0], scenes: 0}
paper: {source: "GenNBV (CVPR 2024), ablation of the state embedding, Houses3K test set"}
variants:
  grid_only:
    overrides: {policy: {use_grid: true, use_gray: false, use_poses: false}}
    paper: {auc: 81.06, fcr: 84.56}
  pose_only:
    overrides: {policy: {use_grid: false, use_gray: false, use_poses: true}}
    paper: {auc: 69.53, fcr: 76.61}
  gray_only:
    overrides: {policy: {use_grid: false, use_gray: true, use_poses: false}}
    paper: {auc: 81.24, fcr: 87.90}
  grid_pose:
    overrides: {policy: {use_grid: true, use_gray: false, use_poses: true}}
    paper: {auc: 88.66, fcr: 96.67}
  grid_gray:
    overrides: {policy: {use_grid: true, use_gray: true, use_poses: false}}
    paper: {auc: 89.77, fcr: 95.31}
  all_three:
    overrides: {policy: {use_grid: true, use_gray: true, use_poses: true}}
    paper: {auc: 91.19, fcr: 98.26}
