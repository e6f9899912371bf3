"""nbv train: a smoke run writes checkpoints that nbv eval loads; --resume continues the step count."""

import json

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from cli.main import app
from nbvtai.data import Dataset
from nbvtai.reporting.reports import read_report

runner = CliRunner()


def _config(tmp_path, dataset, tiny_train_config):
    config = tiny_train_config(dataset)
    path = tmp_path / "train.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def _auc_of(checkpoint, dataset, split, tmp_path):
    """The mean AUC of ``nbv eval`` of a checkpoint on a split, with the smoke config's 4 views."""
    out = tmp_path / f"{checkpoint.stem}_{split}.json"
    args = ["eval", "--checkpoint", str(checkpoint), "--dataset", str(dataset), "--split", split]
    result = runner.invoke(app, [*args, "--views", "4", "--out", str(out)])
    assert result.exit_code == 0, result.output
    report = read_report(out)
    return report["summary"]["auc"]["mean"], {e["scene"] for e in report["episodes"]}


def test_train_smoke_checkpoint_eval_and_resume(nbv_dataset, tmp_path, tiny_train_config):
    config, run = _config(tmp_path, nbv_dataset, tiny_train_config), tmp_path / "run"
    result = runner.invoke(app, ["train", "--config", str(config), "--out", str(run)])
    assert result.exit_code == 0, result.output
    names = ("config.yaml", "best.safetensors", "checkpoints/last.safetensors", "eval.csv", "logs/progress.csv",
             "summary.yaml")  # fmt: skip
    for name in names:
        assert (run / name).is_file(), name
    summary = yaml.safe_load((run / "summary.yaml").read_text())
    assert summary["steps"] == 128 and summary["eval_split"] == "val"  # TrainConfig's default
    assert summary["provenance"]["versions"]["stable_baselines3"] and "command" in summary["provenance"]
    assert len((run / "eval.csv").read_text().splitlines()) >= 2
    assert "val AUC" in result.output and "test AUC" not in result.output
    # The periodic evaluations ran on val, and best.safetensors is the checkpoint of the best of them: nbv eval
    # of it on val gives the best AUC of eval.csv again, and on test another number.
    aucs = [float(row.split(",")[1]) for row in (run / "eval.csv").read_text().splitlines()[1:]]
    best, scenes = _auc_of(run / "best.safetensors", nbv_dataset, "val", tmp_path)
    assert scenes == set(Dataset(nbv_dataset).scenes("val"))
    assert best == pytest.approx(max(aucs), abs=1e-5) and summary["best_auc"] == pytest.approx(max(aucs), abs=1e-9)
    assert _auc_of(run / "best.safetensors", nbv_dataset, "test", tmp_path)[0] != pytest.approx(best, abs=1e-3)

    # A second run into the same folder must not overwrite it.
    result = runner.invoke(app, ["train", "--config", str(config), "--out", str(run)])
    assert result.exit_code == 2 and "--resume" in result.output

    result = runner.invoke(app, ["train", "--config", str(config), "--out", str(run), "--resume", "--steps", "192"])
    assert result.exit_code == 0, result.output
    summary = yaml.safe_load((run / "summary.yaml").read_text())
    assert summary["steps"] == 192 and summary["steps_this_run"] == 64

    picture = tmp_path / "training.png"
    result = runner.invoke(app, ["plot-training", str(run), "--out", str(picture)])
    assert result.exit_code == 0, result.output
    assert picture.read_bytes()[:4] == b"\x89PNG"

    exported = tmp_path / "shipped" / "policy.safetensors"
    result = runner.invoke(app, ["export-policy", str(run / "best.safetensors"), "--out", str(exported)])
    assert result.exit_code == 0, result.output
    # float16 tensors without the optimizer's: under half of a checkpoint that has Adam's state. (best.safetensors
    # may have none: the first evaluation runs before PPO's first update, and val can rank it best.)
    assert exported.stat().st_size < (run / "checkpoints" / "last.safetensors").stat().st_size / 2
    assert exported.with_suffix(".yaml").is_file()

    report_path = tmp_path / "learned.json"
    result = runner.invoke(
        app,
        ["eval", "--checkpoint", str(exported), "--dataset", str(nbv_dataset), "--views", "4",
         "--out", str(report_path)],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    report = read_report(report_path)
    assert report["policy"] == "policy" and len(report["episodes"]) == 2
    # The checkpoint's own env config (32 x 32 depth) is used when no --config is given.
    assert report["depth_resolution"] == [32, 32]


def test_training_on_a_dataset_without_its_eval_split_says_how_to_add_it(nbv_dataset, tmp_path, tiny_train_config):
    manifest = json.loads((nbv_dataset / "manifest.json").read_text())
    del manifest["splits"]["val"]
    manifest["recipe"] = {"path": "datasets/tiny.yaml", "name": "tiny"}
    old = tmp_path / "old"
    old.mkdir()
    (old / "manifest.json").write_text(json.dumps(manifest))
    config = _config(tmp_path, old, tiny_train_config)
    result = runner.invoke(app, ["train", "--config", str(config), "--out", str(tmp_path / "run")])
    assert result.exit_code == 2
    message = " ".join(result.output.split())
    assert f"{old}: no scenes in eval_split 'val' (splits: test, train)" in message
    assert f"nbv preprocess --recipe datasets/tiny.yaml --out {old}" in message and "val: N" in message
    assert not (tmp_path / "run").exists()  # failed before anything was written


@pytest.mark.slow  # four training runs with their envs (about 2 minutes); `pytest -m slow` runs it
def test_resume_gives_the_weights_of_an_uninterrupted_run(nbv_dataset, tmp_path, tiny_train_config):
    import torch

    from nbvtai.policies.learned import load_policy
    from nbvtai.workflows.train import train

    config = _config(tmp_path, nbv_dataset, tiny_train_config)
    # Three rollouts of 64 steps, with episodes of 8 views running across the rollout boundaries.
    train(config, tmp_path / "whole", progress=False, total_timesteps=192)
    train(config, tmp_path / "split", progress=False, total_timesteps=128)
    assert (tmp_path / "split" / "checkpoints" / "last_state.json").is_file()
    train(config, tmp_path / "split", resume=True, progress=False, total_timesteps=192)
    whole = load_policy(tmp_path / "whole" / "checkpoints" / "last.safetensors")[0].network.state_dict()
    split = load_policy(tmp_path / "split" / "checkpoints" / "last.safetensors")[0].network.state_dict()
    assert whole.keys() == split.keys()
    for name in whole:
        assert torch.equal(whole[name], split[name]), name
    # Resuming without the training state still works, with fresh episodes (and says so).
    (tmp_path / "split" / "checkpoints" / "last_state.json").unlink()
    with pytest.warns(UserWarning, match="fresh episodes"):
        summary = train(config, tmp_path / "split", resume=True, progress=False, total_timesteps=256)
    assert summary["steps"] == 256


def test_a_resume_drops_the_log_rows_after_the_checkpoint_and_one_at_its_budget_trains_nothing(
    nbv_dataset, tmp_path, tiny_train_config
):
    import csv

    from nbvtai.workflows.train import train

    config = _config(tmp_path, nbv_dataset, tiny_train_config)
    run = tmp_path / "run"
    train(config, run, progress=False, total_timesteps=64)
    # A run killed after another rollout and evaluation but before its checkpoint leaves rows past step 64.
    for name, column in (("logs/progress.csv", "time/total_timesteps"), ("eval.csv", "step")):
        with open(run / name, newline="") as handle:
            rows = list(csv.DictReader(handle))
        with open(run / name, "a", newline="") as handle:
            csv.DictWriter(handle, fieldnames=list(rows[-1])).writerow(rows[-1] | {column: "96"})
    train(config, run, resume=True, progress=False, total_timesteps=128)

    def steps(path, column):
        with open(path, newline="") as handle:
            return [int(float(row[column])) for row in csv.DictReader(handle) if row[column]]

    assert steps(run / "logs" / "progress_000000064.csv", "time/total_timesteps")[-1] == 64
    assert steps(run / "logs" / "progress.csv", "time/total_timesteps")[-1] == 128
    assert steps(run / "eval.csv", "step") == [64, 128]
    # Resumed at its budget (an experiment whose budget was cut to where a variant stopped): nothing is
    # trained or evaluated again, the last evaluation is the final one, and the log keeps its two segments.
    logs = sorted(path.name for path in (run / "logs").glob("progress*.csv"))
    summary = train(config, run, resume=True, progress=False, total_timesteps=128)
    assert (summary["steps"], summary["steps_this_run"], summary["final_eval"]["step"]) == (128, 0, 128)
    assert steps(run / "eval.csv", "step") == [64, 128]
    assert sorted(path.name for path in (run / "logs").glob("progress*.csv")) == logs


def test_the_training_rollout_buffer_samples_what_sb3s_does_without_aliasing_its_storage():
    import gymnasium
    import numpy as np
    import torch
    from stable_baselines3.common.buffers import DictRolloutBuffer

    from nbvtai.workflows.train import _rollout_buffer_class

    space = gymnasium.spaces.Dict(
        {
            "gray": gymnasium.spaces.Box(0, 255, shape=(2, 4, 4), dtype=np.uint8),
            "grid": gymnasium.spaces.Box(-1.0, 1.0, shape=(3, 3, 3, 2), dtype=np.float32),
        }
    )
    action_space = gymnasium.spaces.Box(-1.0, 1.0, shape=(3,), dtype=np.float32)
    buffers = [cls(8, space, action_space, n_envs=2) for cls in (DictRolloutBuffer, _rollout_buffer_class())]
    rng = np.random.default_rng(0)
    for _ in range(8):
        step = {key: np.stack([sub.sample() for _ in range(2)]) for key, sub in space.spaces.items()}
        action, reward, start = rng.uniform(-1, 1, (2, 3)), rng.normal(size=2), rng.random(2) < 0.2
        value, log_prob = torch.as_tensor(rng.normal(size=2)), torch.as_tensor(rng.normal(size=2))
        for buffer in buffers:
            buffer.add(step, action, reward, start, value, log_prob)
    for buffer in buffers:
        buffer.compute_returns_and_advantage(torch.zeros(2), np.zeros(2, bool))
    np.random.seed(0)  # the minibatch order: np.random.permutation in get()
    reference = list(buffers[0].get(batch_size=5))
    np.random.seed(0)
    gathered = list(buffers[1].get(batch_size=5))
    assert len(reference) == len(gathered) == 4
    for ours, theirs in zip(gathered, reference):
        for key in space.spaces:
            assert ours.observations[key].dtype == theirs.observations[key].dtype
            assert torch.equal(ours.observations[key], theirs.observations[key]), key
        for field in ("actions", "old_values", "old_log_prob", "advantages", "returns"):
            assert torch.equal(getattr(ours, field), getattr(theirs, field)), field
    # The minibatch is the gather's own memory: writing to it leaves the rollout untouched.
    stored = buffers[1].observations["grid"].copy()
    gathered[0].observations["grid"].fill_(7.0)
    assert np.array_equal(buffers[1].observations["grid"], stored)


def test_time_to_quality_stitches_a_resumed_runs_clock(tmp_path):
    from nbvtai.reporting.plotting import minutes_to_auc, periodic_evaluations

    run = tmp_path / "run"
    run.mkdir()
    # Two segments: the second's clock restarts at its resume (time_s falls from 240 to 30).
    (run / "eval.csv").write_text(
        "step,auc,final_coverage,time_s\n100,0.80,0.90,60\n200,0.85,0.92,240\n300,0.84,0.93,30\n400,0.88,0.95,90\n"
    )
    evaluations = periodic_evaluations(run)
    np.testing.assert_allclose(evaluations["minutes"], [1.0, 4.0, 4.5, 5.5])
    assert evaluations["step"].tolist() == [100, 200, 300, 400]
    assert minutes_to_auc(run, 85.0) == 4.0 and minutes_to_auc(run, 86.0) == 5.5
    assert minutes_to_auc(run, 90.0) is None
    picture = tmp_path / "q.png"
    result = runner.invoke(
        app, ["plot-time-to-quality", str(run), "--target-auc", "86", "--label", "recipe", "--out", str(picture)]
    )
    assert result.exit_code == 0, result.output
    assert "86.00 % AUC after 5.5 min" in result.output and picture.stat().st_size > 0
