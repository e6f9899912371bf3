# GenNBV's supplement, "the effectiveness of 2D semantic representations": GenNBV's free 5-D action and
# training (configs/train_box_cpu.yaml: the pose box, teleported, warm-started from uniform-hemisphere)
# with Scan-RL's representation (its encoder of the last 2 or 6 RGB views, policy.network: scan-rl) against
# GenNBV's own semantic representation alone (the grayscale branch f^S on the last 2 or 6 views, "Ours
# (RGB-only)"). Scan-RL itself (its hemisphere action) is configs/train_scan_rl_cpu.yaml.
# CPU study: `nbv experiment configs/experiments/scan_rl_representation.yaml --out runs/scan_rl_repr
# --budget 100000`. Every variant sees 32 x 32 views (camera.gray_size, for the grayscale branch too, so
# that the two representations see the same pixels): Scan-RL's full-resolution first convolution makes
# 64 x 64 views about 4 x slower to train on a CPU (configs/train_scan_rl_cpu.yaml). The published
# figures are on Houses3K's test set; nbvtai's test split holds two building families training never sees.
base: ../train_box_cpu.yaml
eval: {config: ../eval_teleport_cpu.yaml, views: 30, splits: [val, test], seeds: [0], scenes: 0}
paper: {source: "GenNBV supplement, effectiveness of 2D semantic representations, Houses3K test set"}
variants:
  scan_rl_repr_2:
    overrides:
      policy: {network: scan-rl}
      env: {camera: {gray_size: 32, rgb: true}, episode: {rgb_history: 2}}
    paper: {auc: 76.31, fcr: 79.35}
  rgb_only_2:
    overrides:
      policy: {use_grid: false, use_gray: true, use_poses: false}
      env: {camera: {gray_size: 32}, episode: {gray_history: 2}}
    paper: {auc: 81.24, fcr: 87.90}
  scan_rl_repr_6:
    overrides:
      policy: {network: scan-rl}
      env: {camera: {gray_size: 32, rgb: true}, episode: {rgb_history: 6}}
    paper: {auc: 87.39, fcr: 95.63}
  rgb_only_6:
    overrides:
      policy: {use_grid: false, use_gray: true, use_poses: false}
      env: {camera: {gray_size: 32}, episode: {gray_history: 6}}
    paper: {auc: 87.95, fcr: 96.92}
