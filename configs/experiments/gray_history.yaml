# The supplement's study of the semantic representation: a policy that sees only the grayscale views
# ("RGB only"), at the paper's 64 x 64 (`camera.gray_size`'s default), with the last 2, 5 or 6 of them
# stacked (`episode.gray_history`; 5 is the default of the full policy).
# CPU study: `nbv experiment configs/experiments/gray_history.yaml --out runs/gray_history --budget 100000`
# (about 20 minutes per variant on 2 idle cores, on configs/train_cpu.yaml).
# The published figures are on Houses3K's test set; nbvtai's test split holds two building families
# training never sees.
base: ../train_cpu.yaml
eval: {config: ../eval_cpu.yaml, views: 30, splits: [val, test, test_objects], seeds: [0], scenes: 0}
paper: {source: "GenNBV supplement, effectiveness of the 2D semantic representation (RGB only), Houses3K test set"}
variants:
  gray_2:
    overrides: {policy: {use_grid: false, use_gray: true, use_poses: false}, env: {episode: {gray_history: 2}}}
    paper: {auc: 81.24, fcr: 87.90}
  gray_5:
    overrides: {policy: {use_grid: false, use_gray: true, use_poses: false}, env: {episode: {gray_history: 5}}}
  gray_6:
    overrides: {policy: {use_grid: false, use_gray: true, use_poses: false}, env: {episode: {gray_history: 6}}}
    paper: {auc: 87.95, fcr: 96.92}
