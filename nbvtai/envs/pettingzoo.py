"""PettingZoo face: a ``ParallelEnv`` over one scene with A cooperating drones (``drone_0`` ...)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from pettingzoo import ParallelEnv

from nbvtai.config import EnvConfig
from nbvtai.envs.core import BatchedNBVEnv
from nbvtai.envs.registry import make_env

_DRONE_COLOURS = np.array(
    [[230, 60, 50], [50, 130, 230], [60, 190, 80], [240, 170, 40], [170, 80, 200], [40, 200, 200]], np.uint8
)


class NBVParallelEnv(ParallelEnv):
    """A cooperative next-best-view episode: A drones share one scene's occupancy grid and coverage.

    Args:
        dataset, split, config, seed, **overrides: as for :class:`BatchedNBVEnv` (with N = 1).
        num_drones: A, the number of agents.
        render_mode: None or ``"rgb_array"``: a top view of the occupancy map with the drones, beside
            each drone's last grayscale view.
    """

    metadata = {"render_modes": ["rgb_array"], "name": "nbvtai_nbv_v0"}

    def __init__(
        self,
        dataset: str | Path,
        split: str = "train",
        num_drones: int = 1,
        config: str | Path | EnvConfig | None = None,
        seed: int | None = None,
        render_mode: str | None = None,
        **overrides: Any,
    ):
        self.core = make_env(dataset, split, 1, num_drones, config, seed, **overrides)
        self.possible_agents = list(self.core.possible_agents)
        self.agents: list[str] = []
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self._observation_spaces = {agent: self.core.observation_space(agent) for agent in self.possible_agents}
        self._action_spaces = {agent: self.core.action_space(agent) for agent in self.possible_agents}

    def observation_space(self, agent: str):
        return self._observation_spaces[agent]

    def action_space(self, agent: str):
        return self._action_spaces[agent]

    @staticmethod
    def _first(batched: dict[str, Any]) -> dict[str, Any]:
        return {key: value[0] for key, value in batched.items()}

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None):
        scene = None if not options or "scene_id" not in options else [int(options["scene_id"])]
        obs, infos = self.core.reset(seed=seed, scene_ids=scene)
        self.agents = list(self.possible_agents)
        return (
            {agent: self._first(obs[agent]) for agent in self.agents},
            {agent: _plain(self._first(infos[agent])) for agent in self.agents},
        )

    def step(self, actions: dict[str, Any]):
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        batched = {}
        for agent in self.possible_agents:
            if agent not in actions:
                raise ValueError(f"actions: no action for {agent}")
            batched[agent] = np.asarray(actions[agent], np.float64).reshape(1, self.core.pose_space.action_dims)
        obs, rewards, terminations, truncations, infos = self.core.step(batched)
        live = self.agents
        out = (
            {agent: self._first(obs[agent]) for agent in live},
            {agent: float(rewards[agent][0]) for agent in live},
            {agent: bool(terminations[agent][0]) for agent in live},
            {agent: bool(truncations[agent][0]) for agent in live},
            {agent: _plain(self._first(infos[agent])) for agent in live},
        )
        # Drones of one scene finish together: the episode is the scene's.
        if bool(terminations[live[0]][0]) or bool(truncations[live[0]][0]):
            self.agents = []
        return out

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        return top_view(self.core, env=0)

    def close(self) -> None:
        self.core.close()


def top_view(core: BatchedNBVEnv, env: int = 0, cell_px: int = 12) -> np.ndarray:
    """An RGB picture: occupancy map seen from above (occupied dark, free light, unknown grey) with the
    drones' positions, beside each drone's last grayscale view."""
    states = core.occupancy.states()[env]  # (X, Y, Z) int8
    occupied = (states == 1).any(axis=2)
    free = (states == -1).all(axis=2)
    top = np.full(occupied.shape + (3,), 150, np.uint8)
    top[free] = 235
    top[occupied] = 40
    # Image rows run along -y (north up), columns along +x.
    top = np.flip(top.transpose(1, 0, 2), axis=0)
    top = np.repeat(np.repeat(top, cell_px, axis=0), cell_px, axis=1)
    lo, hi = core.occupancy.bounds[env]
    h, w = top.shape[:2]
    for a in range(core.num_drones):
        x, y = core.poses[env, a, :2]
        col = int(np.clip((x - lo[0]) / (hi[0] - lo[0]) * w, 2, w - 3))
        row = int(np.clip((hi[1] - y) / (hi[1] - lo[1]) * h, 2, h - 3))
        top[row - 2 : row + 3, col - 2 : col + 3] = _DRONE_COLOURS[a % len(_DRONE_COLOURS)]
    views = []
    for a in range(core.num_drones):
        gray = core.gray_stack[env, a, -1]
        scale = max(1, h // gray.shape[0])
        view = np.repeat(np.repeat(gray, scale, axis=0), scale, axis=1)[:h, :h]
        canvas = np.zeros((h, view.shape[1], 3), np.uint8)
        canvas[: view.shape[0]] = view[..., None]
        canvas[:3] = _DRONE_COLOURS[a % len(_DRONE_COLOURS)]
        views.append(canvas)
    return np.concatenate([top] + views, axis=1)


def _plain(info: dict[str, Any]) -> dict[str, Any]:
    return {key: (value.item() if isinstance(value, np.generic) else value) for key, value in info.items()}
