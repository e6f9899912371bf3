"""Environments: the batched core and its PettingZoo, Stable-Baselines3 and Gymnasium faces."""

# Imported by name first: importing the submodule nbvtai.envs.gymnasium rebinds "gymnasium" here.
from gymnasium.envs.registration import register, registry

from nbvtai.envs.core import BatchedNBVEnv, resolve_config
from nbvtai.envs.gymnasium import NBVEnv
from nbvtai.envs.pettingzoo import NBVParallelEnv
from nbvtai.envs.sb3 import NBVVecEnv

ENV_ID = "nbvtai/NBV-v0"
if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="nbvtai.envs.gymnasium:NBVEnv")

__all__ = ["ENV_ID", "BatchedNBVEnv", "NBVEnv", "NBVParallelEnv", "NBVVecEnv", "resolve_config"]
