# The orbit policy (configs/train_cpu.yaml) warm-started by imitation of a teacher before PPO, against the
# policy trained from scratch with the same settings (results/training/orbit_coarse_camera/, shipped at the
# time). Both train with the camera of that time (96 x 96 depth, 0.3 m voxels; configs/train_cpu.yaml has
# trained with the evaluation camera since configs/experiments/training_camera.yaml).
# oracle-greedy sees the ground truth: a teacher for training only; the student sees what every policy
# sees. Its views are hemisphere candidates looking at the centre, which the orbit action reaches
# but for azimuth steps beyond its range (clipped to the range's nearer end) and the top ring at 85 degrees
# (clipped to 75). DAgger rounds label the states the clone itself reaches.
# CPU study: `nbv experiment configs/experiments/orbit_teacher.yaml --out runs/orbit_teacher --budget 307200`
# (about 35 minutes on 2 idle cores: the teacher's episodes, the fit and PPO). Selection is on val; the
# test splits are evaluated with `nbv eval` after the choice.
base: ../train_cpu.yaml
eval: {config: ../eval_cpu.yaml, views: 30, splits: [val], seeds: [0], scenes: 0}
variants:
  oracle_greedy_teacher:
    overrides:
      imitation: {teacher: oracle-greedy, learning_rate: 0.001, dagger_rounds: 2}
      env: {camera: {depth_width: 96, depth_height: 96}, coverage: {voxel_size_m: 0.3}}
