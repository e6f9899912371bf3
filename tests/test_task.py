"""The env class as a registry entry (``env.task``): a task subclass trains and evaluates through the CLI."""

from __future__ import annotations

import csv

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from cli.main import app
from nbvtai.config import EnvConfig, merge
from nbvtai.envs import BatchedNBVEnv, make_env, register_task
from nbvtai.envs.registry import task_class, task_names
from nbvtai.reporting.reports import read_report

runner = CliRunner()

TWO_MOVES_REWARD = 0.25
"""The reward of every step of :class:`TwoMoves`."""


@register_task("two-moves")
class TwoMoves(BatchedNBVEnv):
    """A survey of exactly two moves (three views) whatever the coverage or a collision, rewarded
    ``TWO_MOVES_REWARD`` per move; counts the calls of its hooks."""

    calls = {"compute_reward": 0, "evaluate": 0}

    def evaluate(self):
        TwoMoves.calls["evaluate"] += 1
        outcome = super().evaluate()
        outcome["terminated"] = self.step_count >= 3
        outcome["truncated"] = np.zeros(self.num_envs, bool)
        return outcome

    def compute_reward(self, coverage_gain, steps_taken, completed, collided):
        TwoMoves.calls["compute_reward"] += 1
        return np.full(self.num_envs, TWO_MOVES_REWARD)


def test_the_default_task_is_the_batched_env_and_a_subclass_is_registered_by_name():
    assert EnvConfig().task == "nbv" and task_class("nbv") is BatchedNBVEnv
    assert task_class("two-moves") is TwoMoves and task_names()[:1] == ["nbv"]
    assert register_task("two-moves")(TwoMoves) is TwoMoves  # the same class again: a module imported twice
    with pytest.raises(ValueError, match="'two-moves' is registered already"):
        register_task("two-moves")(type("Other", (BatchedNBVEnv,), {}))
    with pytest.raises(TypeError, match="not a BatchedNBVEnv subclass"):
        register_task("dict")(dict)


def test_an_unknown_task_is_a_one_line_error_naming_the_key_and_the_tasks(nbv_dataset, tmp_path):
    with pytest.raises(ValueError) as error:
        make_env(nbv_dataset, "train", num_envs=1, config=merge(EnvConfig(), {"task": "survey"}))
    message = str(error.value)
    assert "\n" not in message and "'task'" in message and "'survey'" in message and "nbv, two-moves" in message
    config = tmp_path / "env.yaml"
    config.write_text("task: survey\n")
    result = runner.invoke(app, ["eval", "--policy", "random", "--dataset", str(nbv_dataset), "--views", "3",
                                 "--config", str(config), "--out", str(tmp_path / "r.json")])  # fmt: skip
    assert result.exit_code == 2 and "no env class is registered as 'survey'" in result.output


def test_a_task_subclass_trains_with_nbv_train_and_evaluates_with_nbv_eval(nbv_dataset, tmp_path, tiny_train_config):
    config = tiny_train_config(nbv_dataset)
    config["env"]["task"] = "two-moves"
    path, run = tmp_path / "train.yaml", tmp_path / "run"
    path.write_text(yaml.safe_dump(config))
    before = dict(TwoMoves.calls)
    result = runner.invoke(app, ["train", "--config", str(path), "--out", str(run)])
    assert result.exit_code == 0, result.output
    assert TwoMoves.calls["compute_reward"] > before["compute_reward"]
    # Every training episode is two moves of TWO_MOVES_REWARD each: SB3's monitor logs exactly that.
    with open(run / "logs" / "progress.csv", newline="") as handle:
        rows = [row for row in csv.DictReader(handle) if row.get("rollout/ep_rew_mean")]
    assert rows
    for row in rows:
        assert float(row["rollout/ep_len_mean"]) == 2.0
        assert float(row["rollout/ep_rew_mean"]) == pytest.approx(2 * TWO_MOVES_REWARD, abs=1e-6)

    # nbv eval of the checkpoint takes the task from the run's config: its episodes end after three views.
    calls = TwoMoves.calls["evaluate"]
    out = tmp_path / "eval.json"
    result = runner.invoke(app, ["eval", "--checkpoint", str(run / "checkpoints" / "last.safetensors"), "--dataset",
                                 str(nbv_dataset), "--split", "test", "--views", "6", "--out", str(out)])  # fmt: skip
    assert result.exit_code == 0, result.output
    report = read_report(out)
    assert report["config"]["task"] == "two-moves" and TwoMoves.calls["evaluate"] > calls
    assert report["episodes"] and all(len(episode["poses_m_rad"]) == 3 for episode in report["episodes"])
