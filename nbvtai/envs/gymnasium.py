"""Gymnasium face: one scene, one drone (N = 1, A = 1), registered as ``nbvtai/NBV-v0``."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

from nbvtai.config import EnvConfig
from nbvtai.envs.registry import make_env


class NBVEnv(gymnasium.Env):
    """A single-drone next-best-view episode on scenes drawn from a dataset split.

    Args:
        dataset: a dataset folder written by ``nbv preprocess``.
        split: the split to draw scenes from.
        config: a YAML path, an :class:`EnvConfig` or None (defaults); ``**overrides`` as for the core.
        render_mode: None or ``"rgb_array"`` (the last grayscale view as RGB).
    """

    metadata = {"render_modes": ["rgb_array"]}

    def __init__(
        self,
        dataset: str | Path,
        split: str = "train",
        config: str | Path | EnvConfig | None = None,
        render_mode: str | None = None,
        seed: int | None = None,
        **overrides: Any,
    ):
        self.core = make_env(dataset, split, num_envs=1, num_drones=1, config=config, seed=seed, **overrides)
        self._agent = self.core.possible_agents[0]
        self.observation_space = self.core.observation_space(self._agent)
        self.action_space = self.core.action_space(self._agent)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode

    def _single(self, batched: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        return {key: value[0] for key, value in batched.items()}

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        # The core's generator is re-seeded from Gymnasium's, so equal seeds give equal episodes.
        core_seed = None if seed is None else int(self.np_random.integers(2**31 - 1))
        scene = None if not options or "scene_id" not in options else [int(options["scene_id"])]
        obs, infos = self.core.reset(seed=core_seed, scene_ids=scene)
        return self._single(obs[self._agent]), _info(infos[self._agent])

    def step(self, action):
        obs, rewards, terminations, truncations, infos = self.core.step(np.asarray(action)[None, None])
        agent = self._agent
        return (
            self._single(obs[agent]),
            float(rewards[agent][0]),
            bool(terminations[agent][0]),
            bool(truncations[agent][0]),
            _info(infos[agent]),
        )

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        gray = self.core.gray_stack[0, 0, -1]
        return np.repeat(gray[..., None], 3, axis=-1)


def _info(batched: dict[str, np.ndarray]) -> dict[str, Any]:
    out = {}
    for key, value in batched.items():
        item = value[0]
        out[key] = item.item() if isinstance(item, np.generic) else item
    return out
