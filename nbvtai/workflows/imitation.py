"""Warm start of a PPO policy by behaviour cloning of a baseline planner (``TrainConfig.imitation``).

A Gaussian policy over the paper's free 5-D pose box starts at the box centre: with zero mean its first
views are taken from inside or beside the building, nearly every move collides, and the reward that
would teach it to fly around the building is rare. PPO then needs tens of millions of steps (the paper's
32.8 M). Cloning a teacher first (a baseline planner, e.g. ``uniform-hemisphere``) starts PPO from the
teacher's views: the policy's mean is fitted to the teacher's actions and its value head to the returns
of the teacher's episodes, so that the first PPO updates improve a policy that already covers the
building instead of searching the box for it.

The teacher flies in the training envs themselves (the SB3 VecEnv's core), so it sees exactly the scenes,
camera and reward that PPO will; SB3 resets the envs when learning starts.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from nbvtai.config import EnvConfig, TrainConfig
from nbvtai.files import write_json_atomically
from nbvtai.policies.base import policy_inputs
from nbvtai.policies.registry import make_planner

IMITATION_LOG = "imitation.json"
"""The warm start's record in the run folder: teacher, samples, loss per epoch."""


def collect_demonstrations(vec_env: Any, teacher: str, episodes: int, gamma: float, seed: int = 0,
                           on_episode: Any = None, student: Any = None) -> dict[str, Any]:  # fmt: skip
    """Fly ``episodes`` episodes in every env of ``vec_env`` (an ``NBVVecEnv``), labelled by the planner ``teacher``.

    Without ``student`` the teacher flies. With ``student`` (a callable from SB3's flattened observation
    dict to (N x A, D) actions) the student flies and the teacher only labels (DAgger): each sample is a
    state the student reached, with the action the teacher takes there; the teacher's own bookkeeping
    (e.g. the views it has visited) follows its labels.

    Returns a dict with ``observations`` (SB3's flattened observation dict, one sample per action),
    ``actions`` (S, D) float32, the teacher's, in the env's action space, ``returns`` (S,) float32
    discounted returns of the rest of each flown episode (``gamma`` per step; 0 after its end) and
    ``final_coverage`` (episodes, N x A) the coverage ratio each flown episode ended with.
    """
    core = vec_env.core
    planner = make_planner(teacher)
    # The teacher acts on the env's view; an oracle teacher (privileged) is given the ground truth too.
    view, ground_truth = policy_inputs(planner, core)
    steps = core.max_steps - 1  # the first view is taken at reset
    n, a = core.num_envs, core.num_drones
    observations: dict[str, list[np.ndarray]] = {}
    actions, returns, final = [], [], []
    for episode in range(episodes):
        episode_seed = seed * 1_000_003 + episode
        obs, _ = core.reset(seed=episode_seed)
        planner.reset(view, seed=episode_seed, ground_truth=ground_truth)
        rewards = np.zeros((steps, n * a), np.float64)
        alive = np.zeros((steps, n * a), bool)
        episode_obs: list[dict[str, np.ndarray]] = []
        episode_actions = []
        for t in range(steps):
            alive[t] = np.repeat(~core.episode_over, a)
            act = planner.act(view, obs)
            flat = vec_env.flatten_obs(obs)
            episode_obs.append(flat)
            episode_actions.append(np.asarray(act, np.float32).reshape(n * a, -1))
            if student is not None:
                act = np.asarray(student(flat), np.float32).reshape(np.shape(act))
            obs, reward, _, _, _ = core.step(act)
            rewards[t] = np.stack([reward[agent] for agent in core.possible_agents], axis=1).reshape(-1)
        # Discounted reward-to-go of each step, within its episode (frozen envs earn 0 after their end).
        to_go = np.zeros_like(rewards)
        running = np.zeros(n * a)
        for t in reversed(range(steps)):
            running = rewards[t] + gamma * running * alive[t]
            to_go[t] = running
        for t in range(steps):
            keep = alive[t]
            for key, value in episode_obs[t].items():
                observations.setdefault(key, []).append(value[keep])
            actions.append(episode_actions[t][keep])
            returns.append(to_go[t][keep])
        final.append(np.repeat(core.coverage.ratio(), a))
        if on_episode is not None:
            on_episode(episode + 1)
    return {
        "observations": {key: np.concatenate(parts) for key, parts in observations.items()},
        "actions": np.concatenate(actions).astype(np.float32),
        "returns": np.concatenate(returns).astype(np.float32),
        "final_coverage": np.array(final),
    }


def action_periods(config: EnvConfig) -> np.ndarray:
    """(D,) period of each action component in action units (0: not periodic), D values per action.

    The continuous box maps yaw linearly onto [-1, 1]; when the yaw bounds span 360 degrees, -1 and +1 are
    one heading, so yaw is periodic with period 2. A squared error without the wrap would pull the mean
    of a view from behind the building (yaw near +-180 degrees) to 0, the opposite heading. The hemisphere
    action's azimuth spans the full circle the same way.
    """
    a = config.action
    if a.kind == "hemisphere":
        return np.array([2.0, 0.0, 0.0])
    periods = np.zeros(5)
    if a.kind == "continuous" and math.isclose(a.yaw_deg[1] - a.yaw_deg[0], 360.0):
        periods[4] = 2.0
    return periods


def fit_policy(policy: Any, demos: dict[str, Any], epochs: int, batch_size: int, learning_rate: float,
               value_weight: float, seed: int = 0, periods: np.ndarray | None = None,
               on_epoch: Any = None) -> list[dict[str, float]]:  # fmt: skip
    """Fit SB3's actor-critic ``policy`` (a Box action space) to demonstrations of :func:`collect_demonstrations`.

    The Gaussian's mean is fitted by squared error to the teacher's actions, the value head to the returns;
    the log standard deviation is left as it is. A component with a period (``periods``, action units, see
    :func:`action_periods`) is compared on the circle, and a mean beyond the box is pulled back (the env
    clips actions to [-1, 1]). Returns one dict of mean losses per epoch.
    """
    import torch
    from gymnasium import spaces

    if not isinstance(policy.action_space, spaces.Box):
        raise ValueError(f"imitation: the warm start fits a Gaussian mean, the action space is {policy.action_space}")
    parameters = [p for name, p in policy.named_parameters() if name != "log_std"]
    optimizer = torch.optim.Adam(parameters, lr=learning_rate)
    generator = np.random.default_rng(seed)
    count = demos["actions"].shape[0]
    device = policy.device
    periods = np.zeros(demos["actions"].shape[1]) if periods is None else np.asarray(periods, np.float64)
    wrap = torch.as_tensor(periods > 0, device=device)
    period = torch.as_tensor(np.where(periods > 0, periods, 1.0), dtype=torch.float32, device=device)
    history = []
    policy.set_training_mode(True)
    for epoch in range(epochs):
        order = generator.permutation(count)
        totals = {"action_mse": 0.0, "value_mse": 0.0}
        for start in range(0, count, batch_size):
            index = order[start : start + batch_size]
            obs = {key: torch.as_tensor(value[index], device=device) for key, value in demos["observations"].items()}
            target = torch.as_tensor(demos["actions"][index], device=device)
            returns = torch.as_tensor(demos["returns"][index], device=device)
            features = policy.extract_features(obs)
            if policy.share_features_extractor:
                latent_pi, latent_vf = policy.mlp_extractor(features)
            else:
                latent_pi = policy.mlp_extractor.forward_actor(features[0])
                latent_vf = policy.mlp_extractor.forward_critic(features[1])
            mean = policy.action_net(latent_pi)
            value = policy.value_net(latent_vf).flatten()
            error = mean - target
            squared = error**2
            if wrap.any():
                # On the circle: period^2 / (2 pi^2) x (1 - cos(2 pi error / period)), which is error^2 near 0
                # and, unlike the squared error wrapped into half a period, has one minimum per period (the
                # circular mean of the targets) and no false one at their plain mean.
                circular = period**2 / (2.0 * math.pi**2) * (1.0 - torch.cos(2.0 * math.pi * error / period))
                beyond = torch.relu(mean.abs() - 1.0) ** 2
                squared = torch.where(wrap, circular + beyond, squared)
            action_loss = torch.mean(squared)
            value_loss = torch.mean((value - returns) ** 2)
            loss = action_loss + value_weight * value_loss
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            totals["action_mse"] += action_loss.item() * len(index)
            totals["value_mse"] += value_loss.item() * len(index)
        row = {"epoch": epoch + 1, **{key: value / count for key, value in totals.items()}}
        history.append(row)
        if on_epoch is not None:
            on_epoch(row)
    policy.set_training_mode(False)
    return history


def merge_demonstrations(first: dict[str, Any], second: dict[str, Any]) -> dict[str, Any]:
    """The samples of two :func:`collect_demonstrations` results together (DAgger's aggregate)."""
    return {
        "observations": {
            key: np.concatenate([value, second["observations"][key]]) for key, value in first["observations"].items()
        },  # fmt: skip
        "actions": np.concatenate([first["actions"], second["actions"]]),
        "returns": np.concatenate([first["returns"], second["returns"]]),
        "final_coverage": np.concatenate([first["final_coverage"], second["final_coverage"]]),
    }


def warm_start(model: Any, vec_env: Any, config: TrainConfig, out: Path, progress: bool = True) -> dict[str, Any]:
    """Clone ``config.imitation.teacher`` into ``model.policy`` (a fresh SB3 PPO) and record it in ``out``.

    The teacher flies first; then each of ``imitation.dagger_rounds`` rounds lets the clone fly, has the
    teacher label the states it reached, and fits again on all samples so far.
    """
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    settings = config.imitation
    periods = action_periods(config.env)

    def student(flat: dict[str, np.ndarray]) -> np.ndarray:
        return model.policy.predict(flat, deterministic=True)[0]

    rounds = []
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  disable=not progress, transient=True) as bar:  # fmt: skip
        demos: dict[str, Any] | None = None
        history: list[dict[str, float]] = []
        for round_index in range(settings.dagger_rounds + 1):
            flier = settings.teacher if round_index == 0 else "the clone"
            episodes = settings.episodes if round_index == 0 else settings.dagger_episodes
            task = bar.add_task(f"round {round_index}, {flier} flies: episodes", total=episodes)
            batch = collect_demonstrations(
                vec_env, settings.teacher, episodes, config.ppo.gamma, seed=config.seed + round_index,
                on_episode=lambda done, task=task: bar.update(task, completed=done),
                student=None if round_index == 0 else student,
            )  # fmt: skip
            demos = batch if demos is None else merge_demonstrations(demos, batch)
            fit = bar.add_task(f"round {round_index}, fit: epochs", total=settings.epochs)
            epochs = fit_policy(
                model.policy, demos, settings.epochs, settings.batch_size, settings.learning_rate,
                settings.value_weight, seed=config.seed + round_index, periods=periods,
                on_epoch=lambda row, fit=fit: bar.update(fit, advance=1),
            )  # fmt: skip
            history.extend({**row, "round": round_index} for row in epochs)
            rounds.append({
                "round": round_index,
                "flown_by": "teacher" if round_index == 0 else "clone",
                "episodes_per_env": episodes,
                "samples_added": int(batch["actions"].shape[0]),
                "final_coverage_mean": float(np.mean(batch["final_coverage"])),
            })  # fmt: skip
    assert demos is not None
    record = {
        "teacher": settings.teacher,
        "episodes_per_env": settings.episodes,
        "samples": int(demos["actions"].shape[0]),
        "teacher_final_coverage_mean": rounds[0]["final_coverage_mean"],
        "rounds": rounds,
        "epochs": history,
    }
    write_json_atomically(out / IMITATION_LOG, record)
    return record
