# The supplement's Table 2 and Figure 1: how the number of training buildings decides generalisation.
# Each variant trains on the first K houses of the training split (`train_scenes`; names sort, so the
# default dataset's 256 houses come before its training objects) and is tested on the
# unseen families of the test split; coverage.png is the counterpart of Figure 1.
# CPU study: `nbv experiment configs/experiments/training_objects.yaml --out runs/training_objects
# --budget 100000` (about 20 minutes per variant on 2 idle cores, on configs/train_cpu.yaml).
# The published figures are on unseen OmniObject3D houses (trained on Houses3K); the paper's table also
# has K = 2, 8, 32 and 128, left out here to keep the study to five runs.
base: ../train_cpu.yaml
eval: {config: ../eval_cpu.yaml, views: 30, splits: [val, test], seeds: [0], scenes: 0}
paper: {source: "GenNBV supplement, Table 2 (number of training objects, unseen OmniObject3D houses)"}
variants:
  objects_1:
    overrides: {train_scenes: 1}
    paper: {auc: 61.76, fcr: 67.32}
  objects_4:
    overrides: {train_scenes: 4}
    paper: {auc: 70.72, fcr: 89.53}
  objects_16:
    overrides: {train_scenes: 16}
    paper: {auc: 73.73, fcr: 88.23}
  objects_64:
    overrides: {train_scenes: 64}
    paper: {auc: 82.09, fcr: 93.70}
  objects_256:
    overrides: {train_scenes: 256}
    paper: {auc: 88.63, fcr: 97.12}
