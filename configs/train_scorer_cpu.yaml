# The learned view scorer (nbvtai.policies.scorer), trained on a 2-core CPU: `nbv train --config
# configs/train_scorer_cpu.yaml --out runs/scorer`. The `scorer:` section makes this a scorer run
# (nbvtai.config.ScorerTrainConfig); keys left out keep its defaults.
# - Scenes: the default dataset's 384 training houses and objects and the 256 random shapes of
#   datasets/shapes.yaml, drawn without replacement, `scenes_per_round` per round, one episode each.
# - Labels: each state's allowed candidates, 48 at random, rendered at 64 x 64 against the real mesh and
#   counted as the GT voxels each would newly observe (training only: the policy never reads the GT).
# - Round 0 flies the baselines; round 1 flies the scorer of round 0 (DAgger), a random allowed candidate
#   in one step of five. `rounds` may be raised on a finished run folder: a rerun goes on from its last round.
# - Selection: the round with the largest AUC on the default dataset's val split (32 houses, 16 objects,
#   T = 30). The test splits are measured once, after, with `nbv eval`.
# - The camera and voxel are the evaluation's (configs/eval_cpu.yaml: 200 x 200 depth, 0.2 m voxels).
# The scorer's own settings are ScorerConfig's defaults (260 candidates, a 32^3 map, 32 x 32 fans).
scorer: {}
train_sources: ["data/default:train", "data/shapes:train"]
rounds: 2
scenes_per_round: 96
label_image_size: 64
env:
  arch: cpu
  camera: {depth_width: 200, depth_height: 200}
  coverage: {voxel_size_m: 0.2}
  episode: {max_steps: 30}
