"""Environments: the batched core and its PettingZoo, Stable-Baselines3 and Gymnasium faces.

Names are imported lazily, so that ``import nbvtai.envs`` imports neither PettingZoo nor
Stable-Baselines3 (nor torch): only the face that is asked for loads its library. Every face builds its
core with :func:`nbvtai.envs.registry.make_env`, which picks the env class of the config's ``task``. The
Gymnasium id ``nbvtai/NBV-v0`` is registered on import, with its entry point as a string.
"""

from __future__ import annotations

import importlib
from typing import Any

from gymnasium.envs.registration import register, registry

_EXPORTS = {
    "BatchedNBVEnv": "nbvtai.envs.core",
    "PoseSpace": "nbvtai.envs.actions",
    "NBVEnv": "nbvtai.envs.gymnasium",
    "NBVParallelEnv": "nbvtai.envs.pettingzoo",
    "NBVVecEnv": "nbvtai.envs.sb3",
    "make_env": "nbvtai.envs.registry",
    "register_task": "nbvtai.envs.registry",
    "resolve_config": "nbvtai.config",
}

ENV_ID = "nbvtai/NBV-v0"
"""Gymnasium id of the single-drone env (``gymnasium.make(ENV_ID, dataset=...)``)."""
if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="nbvtai.envs.gymnasium:NBVEnv")

__all__ = ["ENV_ID", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'nbvtai.envs' has no attribute {name!r}")
