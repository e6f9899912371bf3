# GenNBV's released training set-up (docs/paper.md) on the paper's semantics: the env block is
# configs/paper.yaml. Needs a GPU (env.arch: cuda) to finish in about a day. Keys left out keep nbvtai's
# defaults (TrainConfig, PPOConfig, PolicyConfig in nbvtai/config.py), which are the released training
# settings and the paper's network:
# - 256 envs, 32.8 M steps; PPO with n_steps 128, batch 128, 5 epochs, lr 1e-4, gamma 0.99, entropy 0.01.
# - The paper's full model: the grid, grayscale-view (the released model leaves this branch out) and pose
#   branches, 256 wide, and 3-layer MLP heads of 256 (the released code: linear heads).
# - One difference from the paper, and why: the paper encodes the poses with sine and cosine;
#   policy.pose_encoding 'distinct' keeps that periodic code and adds one under which the two ends of every
#   range (x = -8 and +8 m, pitch -90 and +90 degrees) differ, and masks the history's empty slots.
checkpoint_every: 1000000
eval_every: 1000000
env:
  base: paper.yaml
