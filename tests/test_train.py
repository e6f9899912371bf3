"""nbv train: a smoke run writes checkpoints that nbv eval loads; --resume continues the step count."""

import json

import pytest
import yaml
from typer.testing import CliRunner

from cli.main import app

runner = CliRunner()


def _config(tmp_path, dataset):
    config = {
        "dataset": str(dataset),
        "num_envs": 2,
        "total_timesteps": 128,
        "checkpoint_every": 64,
        "eval_every": 64,
        "eval_views": 4,
        "device": "cpu",
        "env": {
            "arch": "cpu",
            "camera": {"depth_width": 32, "depth_height": 32, "gray_size": 16},
            "coverage": {"voxel_size_m": 0.4},
            "episode": {"max_steps": 8, "gray_history": 2},
        },
        "ppo": {"n_steps": 32, "batch_size": 32, "n_epochs": 1},
        "policy": {"embed_dim": 32, "head_layers": [32]},
    }
    path = tmp_path / "train.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def test_train_smoke_checkpoint_eval_and_resume(nbv_dataset, tmp_path):
    config, run = _config(tmp_path, nbv_dataset), tmp_path / "run"
    result = runner.invoke(app, ["train", "--config", str(config), "--out", str(run)])
    assert result.exit_code == 0, result.output
    names = ("config.yaml", "best.safetensors", "checkpoints/last.safetensors", "eval.csv", "logs/progress.csv",
             "summary.yaml")  # fmt: skip
    for name in names:
        assert (run / name).is_file(), name
    assert yaml.safe_load((run / "summary.yaml").read_text())["steps"] == 128
    assert len((run / "eval.csv").read_text().splitlines()) >= 2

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
    assert exported.stat().st_size < (run / "best.safetensors").stat().st_size / 2
    assert exported.with_suffix(".yaml").is_file()

    report_path = tmp_path / "learned.json"
    result = runner.invoke(
        app,
        ["eval", "--checkpoint", str(exported), "--dataset", str(nbv_dataset), "--views", "4",
         "--out", str(report_path)],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    report = json.loads(report_path.read_text())
    assert report["policy"] == "policy" and len(report["episodes"]) == 2
    # The checkpoint's own env config (32 x 32 depth) is used when no --config is given.
    assert report["depth_resolution"] == [32, 32]


@pytest.mark.slow  # four training runs with their envs (about 2 minutes); `pytest -m slow` runs it
def test_resume_gives_the_weights_of_an_uninterrupted_run(nbv_dataset, tmp_path):
    import torch

    from nbvtai.policies.learned import load_policy
    from nbvtai.train import train

    config = _config(tmp_path, nbv_dataset)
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
