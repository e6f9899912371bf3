"""Warm start by behaviour cloning: the fitted policy acts like its teacher; nbv train records the warm start."""

import json

import numpy as np
import yaml
from typer.testing import CliRunner

from cli.main import app
from nbvtai.config import PolicyConfig
from nbvtai.envs.sb3 import NBVVecEnv
from nbvtai.policies.learned import build_network
from nbvtai.workflows.imitation import collect_demonstrations, fit_policy

runner = CliRunner()

SMALL_ENV = {
    "arch": "cpu",
    "camera": {"depth_width": 32, "depth_height": 32, "gray_size": 16},
    "coverage": {"voxel_size_m": 0.4},
    "episode": {"max_steps": 6, "gray_history": 2},
}


def _vec_env(dataset):
    from nbvtai.config import EnvConfig, from_dict

    return NBVVecEnv(dataset, "train", num_envs=3, config=from_dict(EnvConfig, SMALL_ENV), seed=0)


def _mse_to_teacher(policy, demos):
    predicted, _ = policy.predict(demos["observations"], deterministic=True)
    return float(np.mean((np.asarray(predicted) - demos["actions"]) ** 2))


def test_cloned_policy_acts_like_its_teacher(nbv_dataset):
    vec = _vec_env(nbv_dataset)
    demos = collect_demonstrations(vec, "uniform-hemisphere", episodes=2, gamma=0.9, seed=0)
    # 3 envs x 2 episodes x 5 actions, fewer only where an episode ended early.
    assert 0 < demos["actions"].shape[0] <= 30
    assert demos["observations"]["grid"].shape[0] == demos["actions"].shape[0]
    assert np.all(np.abs(demos["actions"]) <= 1.0)
    policy = build_network(PolicyConfig(embed_dim=32, head_layers=(32,)), vec.observation_space, vec.action_space)
    before = _mse_to_teacher(policy, demos)
    history = fit_policy(policy, demos, epochs=200, batch_size=16, learning_rate=1e-3, value_weight=0.5)
    after = _mse_to_teacher(policy, demos)
    assert after < 0.25 * before, (before, after)
    assert history[-1]["action_mse"] < history[0]["action_mse"]


def test_returns_are_discounted_rewards_to_go(nbv_dataset):
    vec = _vec_env(nbv_dataset)
    demos = collect_demonstrations(vec, "uniform-hemisphere", episodes=1, gamma=0.5, seed=3)
    # The same episode flown again by hand: the teacher and the env are deterministic in the seed.
    from nbvtai.policies.registry import make_planner

    core, planner = vec.core, make_planner("uniform-hemisphere")
    obs, _ = core.reset(seed=3 * 1_000_003)
    planner.reset(core, seed=3 * 1_000_003)
    rewards, alive = [], []
    for _ in range(core.max_steps - 1):
        alive.append(~core.episode_over)
        obs, reward, _, _, _ = core.step(planner.act(core, obs))
        rewards.append(reward["drone_0"].astype(np.float64))
    expected = []
    for t in range(len(rewards)):
        total = sum(0.5**k * rewards[t + k] for k in range(len(rewards) - t))
        expected.append(total[alive[t]])
    np.testing.assert_allclose(demos["returns"], np.concatenate(expected), rtol=1e-5, atol=1e-6)


def test_dagger_labels_the_students_states_with_the_teachers_actions(nbv_dataset):
    from nbvtai.policies.registry import make_planner

    vec = _vec_env(nbv_dataset)
    core = vec.core
    flier = make_planner("random-hemisphere")

    def student(flat):
        return flier.act(core, None).reshape(-1, 5)

    seed = 2 * 1_000_003
    flier.reset(core, seed=seed)  # collect_demonstrations resets the env; the student's planner is reset here
    demos = collect_demonstrations(vec, "greedy-ig", episodes=1, gamma=0.9, seed=2, student=student)
    # The same episode by hand: the random-hemisphere planner flies, greedy-ig says what it would do.
    teacher = make_planner("greedy-ig")
    obs, _ = core.reset(seed=seed)
    teacher.reset(core, seed=seed)
    flier.reset(core, seed=seed)
    labels, flown = [], []
    for _ in range(core.max_steps - 1):
        alive = np.repeat(~core.episode_over, core.num_drones)
        label = teacher.act(core, obs).reshape(-1, 5)
        labels.append(label[alive])
        act = flier.act(core, obs)
        flown.append(act.reshape(-1, 5)[alive])
        obs, _, _, _, _ = core.step(act)
    np.testing.assert_array_equal(demos["actions"], np.concatenate(labels))
    # The student flew elsewhere than the teacher would have: its moves are not the labels.
    assert not np.allclose(np.concatenate(flown), demos["actions"])
    teacher_flown = collect_demonstrations(vec, "greedy-ig", episodes=1, gamma=0.9, seed=2)
    assert not np.array_equal(teacher_flown["actions"], demos["actions"])


def test_train_with_a_teacher_records_the_warm_start(nbv_dataset, tmp_path, tiny_train_config):
    config = tiny_train_config(
        nbv_dataset,
        total_timesteps=64,
        env=SMALL_ENV,
        imitation={
            "teacher": "uniform-hemisphere",
            "episodes": 1,
            "epochs": 2,
            "batch_size": 8,
            "dagger_rounds": 1,
            "dagger_episodes": 1,
        },  # fmt: skip
    )
    path = tmp_path / "train.yaml"
    path.write_text(yaml.safe_dump(config))
    result = runner.invoke(app, ["train", "--config", str(path), "--out", str(tmp_path / "run")])
    assert result.exit_code == 0, result.output
    record = json.loads((tmp_path / "run" / "imitation.json").read_text())
    assert record["teacher"] == "uniform-hemisphere" and len(record["epochs"]) == 4
    assert [r["flown_by"] for r in record["rounds"]] == ["teacher", "clone"]
    assert record["samples"] == sum(r["samples_added"] for r in record["rounds"]) > 0

    config["imitation"]["teacher"] = "no-such-planner"
    path.write_text(yaml.safe_dump(config))
    result = runner.invoke(app, ["train", "--config", str(path), "--out", str(tmp_path / "run2")])
    assert result.exit_code == 2 and "imitation.teacher" in result.output


def test_yaw_is_fitted_on_the_circle(nbv_dataset):
    """Views from behind the building (yaw near +-180 degrees, actions near -1 and +1) must not average to 0."""
    from nbvtai.workflows.imitation import action_periods

    vec = _vec_env(nbv_dataset)
    one = vec.reset()
    count = 64
    observations = {key: np.repeat(value[:1], count, axis=0) for key, value in one.items()}
    actions = np.zeros((count, 5), np.float32)
    # -172.8 and +165.6 degrees, 21.6 degrees apart across the wrap; their plain mean, -0.02, is the
    # antipode of their circular mean, so a loss with a false minimum there fails too.
    actions[:, 4] = np.where(np.arange(count) % 2 == 0, -0.96, 0.92)
    demos = {"observations": observations, "actions": actions, "returns": np.zeros(count, np.float32)}
    periods = action_periods(vec.core.config)
    assert periods.tolist() == [0.0, 0.0, 0.0, 0.0, 2.0]
    for wrap, expect_behind in ((periods, True), (np.zeros(5), False)):
        policy = build_network(PolicyConfig(embed_dim=32, head_layers=(32,)), vec.observation_space, vec.action_space)
        fit_policy(policy, demos, epochs=60, batch_size=64, learning_rate=6e-3, value_weight=0.0, periods=wrap)
        predicted, _ = policy.predict({k: v[:1] for k, v in observations.items()}, deterministic=True)
        yaw = float(np.clip(predicted[0, 4], -1.0, 1.0))
        # Behind: within 0.1 of the box's ends (18 degrees of +-180); the plain squared error lands near 0.
        assert (abs(yaw) > 0.9) == expect_behind, yaw
