"""The env classes by task name (``env.task``), and the one factory that builds an env from a config.

A task variant is a subclass of :class:`BatchedNBVEnv` that overrides its task hooks (another reward,
another ending); registered under a name, it is chosen by an env config's ``task`` key, so that
``nbv train`` and ``nbv eval`` (and every face: SB3, PettingZoo, Gymnasium) run it::

    @register_task("fixed-budget")
    class FixedBudget(BatchedNBVEnv):
        def compute_reward(self, coverage_gain, steps_taken, completed, collided):
            return 20.0 * coverage_gain

``BatchedNBVEnv`` itself is registered under the default of ``EnvConfig.task``.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import Any, TypeVar

from nbvtai.config import EnvConfig, resolve_config
from nbvtai.envs.core import BatchedNBVEnv

EnvClass = TypeVar("EnvClass", bound=type[BatchedNBVEnv])

_TASKS: dict[str, type[BatchedNBVEnv]] = {EnvConfig.task: BatchedNBVEnv}


def register_task(name: str) -> Callable[[EnvClass], EnvClass]:
    """A class decorator that registers a :class:`BatchedNBVEnv` subclass as the env of task ``name``.

    Registering the same class again under its name is allowed (a module imported twice); another class under a
    taken name is a ValueError.
    """

    def add(env_class: EnvClass) -> EnvClass:
        if not (isinstance(env_class, type) and issubclass(env_class, BatchedNBVEnv)):
            raise TypeError(f"task {name!r}: {env_class!r} is not a BatchedNBVEnv subclass")
        known = _TASKS.get(name)
        if known is not None and known is not env_class:
            raise ValueError(f"task {name!r} is registered already, as {known.__module__}.{known.__qualname__}")
        _TASKS[name] = env_class
        return env_class

    return add


def task_names() -> list[str]:
    """The registered task names, in the order they were registered."""
    return list(_TASKS)


def task_class(name: str) -> type[BatchedNBVEnv]:
    """The env class of task ``name``; a one-line ValueError names the key and the registered tasks."""
    if name not in _TASKS:
        raise ValueError(
            f"env config key 'task': no env class is registered as {name!r}; registered: {', '.join(_TASKS)} "
            "(nbvtai.envs.register_task adds one)"
        )
    return _TASKS[name]


def make_env(*args: Any, **kwargs: Any) -> BatchedNBVEnv:
    """The env of its config's task (``config.task``), built from :class:`BatchedNBVEnv`'s arguments (dataset,
    split, num_envs, num_drones, config, seed, scenes, keep_points and keyword overrides such as
    ``depth_size=64``), which every task class takes."""
    bound = inspect.signature(BatchedNBVEnv).bind(*args, **kwargs)
    # The overrides are folded into the config once, so the task is read from the config the env will have.
    config = resolve_config(bound.arguments.get("config"), **bound.arguments.pop("overrides", {}))
    bound.arguments["config"] = config
    return task_class(config.task)(*bound.args, **bound.kwargs)
