# The supplement's Table 2 and Figure 1: how the number of training buildings decides generalisation, then
# how far more varied shapes carry it.
# - objects_1 ... objects_256: the paper's nine counts. Each trains on the first K houses of the default
#   dataset's training split (`train_scenes`; names sort, so its 256 houses come before its objects).
# - objects_384: every training scene of data/default, its 128 objects of seven categories too: the shipped
#   recipe itself, the run that Table 1's threshold_0.5 and ratio_20 are (training is deterministic: those two
#   agree on every split to the digit).
# - objects_640: those and the 256 random shapes of data/shapes (datasets/shapes.yaml; `train_sources`
#   reads both datasets in one env).
# - objects_1408, objects_4480: data/default's 384 and the first 1,024 or all 4,096 random shapes of
#   data/shapes_large (datasets/shapes_large.yaml, whose first 256 are data/shapes' training shapes). 100k
#   env steps are about 3,300 episodes of 30 views; drawn uniformly from 4,480 scenes, about seven in ten
#   of objects_4480's episodes meet a scene that no episode before them met.
# Each variant is chosen on val (data/default's houses and objects) and evaluated once on the unseen house
# families (test) and object categories (test_objects); coverage.png is the counterpart of Figure 1.
# CPU study: `nbv experiment configs/experiments/training_objects.yaml --out runs/training_objects
# --budget 100000` (about 25 minutes per variant on 2 idle cores, on configs/train_cpu.yaml); it needs
# data/default, data/shapes and data/shapes_large (`nbv preprocess --recipe datasets/shapes.yaml --out
# data/shapes`, the same for shapes_large).
# The published figures are on unseen OmniObject3D houses, trained on Houses3K.
base: ../train_cpu.yaml
eval: {config: ../eval_cpu.yaml, views: 30, splits: [val, test, test_objects], seeds: [0], scenes: 0}
paper: {source: "GenNBV supplement, Table 2 (number of training objects, unseen OmniObject3D houses)"}
variants:
  objects_1:
    overrides: {train_scenes: 1}
    paper: {auc: 61.76, fcr: 67.32}
  objects_2:
    overrides: {train_scenes: 2}
    paper: {auc: 71.03, fcr: 82.98}
  objects_4:
    overrides: {train_scenes: 4}
    paper: {auc: 70.72, fcr: 89.53}
  objects_8:
    overrides: {train_scenes: 8}
    paper: {auc: 73.71, fcr: 90.47}
  objects_16:
    overrides: {train_scenes: 16}
    paper: {auc: 73.73, fcr: 88.23}
  objects_32:
    overrides: {train_scenes: 32}
    paper: {auc: 82.39, fcr: 92.41}
  objects_64:
    overrides: {train_scenes: 64}
    paper: {auc: 82.09, fcr: 93.70}
  objects_128:
    overrides: {train_scenes: 128}
    paper: {auc: 87.21, fcr: 96.75}
  objects_256:
    overrides: {train_scenes: 256}
    paper: {auc: 88.63, fcr: 97.12}
  objects_384:
    overrides: {train_scenes: 0}
  objects_640:
    overrides: {train_scenes: 0, train_sources: ["data/default:train", "data/shapes:train"]}
  objects_1408:
    overrides: {train_scenes: 1408, train_sources: ["data/default:train", "data/shapes_large:train"]}
  objects_4480:
    overrides: {train_scenes: 0, train_sources: ["data/default:train", "data/shapes_large:train"]}
