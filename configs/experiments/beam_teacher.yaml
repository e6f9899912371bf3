# A planner that orders its views as a teacher for the orbit policy: the shipped recipe
# (configs/train_cpu.yaml) warm-started by imitation of `oracle-beam` before PPO. oracle-beam sees the
# ground truth: a teacher for training only; the student sees what every policy sees. Where the teacher of
# configs/experiments/orbit_teacher.yaml (oracle-greedy) takes the largest gain now, oracle-beam plans the
# order of all views; on the unseen canopies it looks low first, where the shipped policy starts at 37-41
# degrees (README "How far from the best order of views"). Its views are hemisphere candidates looking at
# the centre, which the orbit action reaches but for azimuth steps beyond its range (clipped to the range's
# nearer end) and the top ring at 85 degrees (clipped to 75).
# No DAgger rounds: oracle-beam plans the episode once, from the first view, so on states that the clone
# reached off its plan it would label the plan's next view, not the best one from there.
# Same seed, training set, camera and budget as the first 307,200 steps of the `evaluation_camera` variant
# of configs/experiments/training_camera.yaml (trained from scratch; its val curve is the first segment of
# nbvtai/policies/pretrained/training/eval.csv), so only the warm-started run is trained here.
# CPU study: `nbv experiment configs/experiments/beam_teacher.yaml --out runs/beam_teacher --budget 307200`
# (the teacher's episodes, about 10 minutes on 2 cores, the fit and PPO). The record in results/beam_teacher/
# was stopped at 102,400 steps, 0.61 points of val AUC behind the run from scratch, and finished there with
# `--budget 102400 --force`. Selection is on val, all 48 scenes (the periodic evaluations and this one); the
# test splits are evaluated with `nbv eval` after the choice.
base: ../train_cpu.yaml
eval: {config: ../eval_cpu.yaml, views: 30, splits: [val], seeds: [0], scenes: 0}
variants:
  oracle_beam_teacher:
    overrides:
      imitation: {teacher: oracle-beam, episodes: 12, learning_rate: 0.001}
