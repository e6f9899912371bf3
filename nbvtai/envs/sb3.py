"""Stable-Baselines3 face: a ``VecEnv`` over all N x A drones of one :class:`BatchedNBVEnv`.

Sub-environment ``k = n * A + a`` is drone ``a`` of scene ``n``. There are no process copies: Taichi
objects cannot be pickled, and copies would throw the batching away. Episodes end per scene, so all
drones of a scene finish together and are reset together, in the same step (SB3's auto-reset), with
``terminal_observation`` and ``TimeLimit.truncated`` in their infos.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from nbvtai.config import EnvConfig
from nbvtai.data import Dataset, SceneSources
from nbvtai.envs.core import BatchedNBVEnv
from nbvtai.envs.registry import make_env


class NBVVecEnv(VecEnv):
    """SB3 ``VecEnv`` with ``num_envs = N x A`` over a batched NBV core.

    Args:
        dataset, split, num_envs, num_drones, config, seed, **overrides: as for :class:`BatchedNBVEnv`
            (built by :func:`nbvtai.envs.registry.make_env`, of the config's task); ``num_envs`` counts
            scenes, so SB3 sees ``num_envs * num_drones`` sub-environments.
        core: wrap an existing core instead of building one.
    """

    def __init__(
        self,
        dataset: str | Path | Dataset | SceneSources | None = None,
        split: str = "train",
        num_envs: int = 16,
        num_drones: int = 1,
        config: str | Path | EnvConfig | None = None,
        seed: int | None = 0,
        core: BatchedNBVEnv | None = None,
        **overrides: Any,
    ):
        if core is None:
            if dataset is None:
                raise ValueError("NBVVecEnv needs a dataset folder (or an existing core)")
            core = make_env(dataset, split, num_envs, num_drones, config, seed, **overrides)
        self.core = core
        self._drones = core.num_drones
        self._actions: np.ndarray | None = None
        self._pending_seed: int | None = seed
        self.render_mode = None
        agent = core.possible_agents[0]
        super().__init__(core.num_envs * core.num_drones, core.observation_space(agent), core.action_space(agent))

    # The core is keyed by agent with (N, ...) values; SB3 wants (N * A, ...) per observation key.
    def flatten_obs(self, obs: dict[str, dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
        keys = obs[self.core.possible_agents[0]].keys()
        return {
            key: np.stack([obs[agent][key] for agent in self.core.possible_agents], axis=1).reshape(
                (self.num_envs,) + obs[self.core.possible_agents[0]][key].shape[1:]
            )
            for key in keys
        }

    def reset(self) -> dict[str, np.ndarray]:
        obs, _ = self.core.reset(seed=self._pending_seed)
        self._pending_seed = None
        self._reset_seeds = [None for _ in range(self.num_envs)]
        return self.flatten_obs(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait called before step_async")
        n, a = self.core.num_envs, self._drones
        acts = self._actions.reshape(n, a, -1)
        obs, rewards, terminations, truncations, infos = self.core.step(acts)
        self._actions = None
        agents = self.core.possible_agents
        flat_obs = self.flatten_obs(obs)
        reward = np.stack([rewards[agent] for agent in agents], axis=1).reshape(-1).astype(np.float32)
        terminated = np.stack([terminations[agent] for agent in agents], axis=1).reshape(-1)
        truncated = np.stack([truncations[agent] for agent in agents], axis=1).reshape(-1)
        dones = terminated | truncated
        info_list: list[dict[str, Any]] = []
        for k in range(self.num_envs):
            env, drone = divmod(k, a)
            agent_info = infos[agents[drone]]
            info = {key: _item(value[env]) for key, value in agent_info.items()}
            info["TimeLimit.truncated"] = bool(truncated[k] and not terminated[k])
            info_list.append(info)
        done_envs = np.nonzero(dones.reshape(n, a).any(axis=1))[0]
        if done_envs.size:
            for k in np.nonzero(dones)[0]:
                info_list[k]["terminal_observation"] = {key: value[k].copy() for key, value in flat_obs.items()}
            reset_obs, _ = self.core.reset(env_idx=done_envs)
            flat_obs = self.flatten_obs(reset_obs)
        return flat_obs, reward, dones, info_list

    def close(self) -> None:
        self.core.close()

    def get_state(self) -> dict[str, Any]:
        """The core's state (see ``BatchedNBVEnv.get_state``) and the seed of the next reset."""
        return {"core": self.core.get_state(), "pending_seed": self._pending_seed}

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a state saved by :meth:`get_state`."""
        self.core.set_state(state["core"])
        self._pending_seed = state["pending_seed"]

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the scene draws of the next reset; returns one seed per sub-environment, as SB3 does."""
        self._pending_seed = seed
        return [None if seed is None else seed + k for k in range(self.num_envs)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        frame = self.core.last_frame
        if frame is None:
            return [None] * self.num_envs
        gray = frame["gray"].reshape((self.num_envs,) + frame["gray"].shape[2:])
        return [np.repeat(g[..., None], 3, axis=-1) for g in gray]

    # SB3's attribute protocol: every sub-environment shares the one core.
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.core, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        setattr(self.core, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        method = getattr(self.core, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


def _item(value: Any) -> Any:
    """numpy scalars to Python scalars so infos read like a single env's."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        return value.item()
    if isinstance(value, np.generic):
        return value.item()
    return value
