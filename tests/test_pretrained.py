"""The shipped policies load and act on an environment through nbv eval's code path."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from nbvtai.workflows.evaluate import evaluate

PRETRAINED = Path(__file__).parent.parent / "nbvtai" / "policies" / "pretrained"


# The orbit policy (configs/train_cpu.yaml), the box policy (configs/train_box_cpu.yaml, the paper's
# teleport rule, which its evaluation config names), Scan-RL (configs/train_scan_rl_cpu.yaml) and the learned
# view scorer (configs/train_scorer_surface_cpu.yaml).
@pytest.mark.parametrize("name, rule", [("gennbv_cpu", "path"), ("gennbv_box_cpu", "pose"), ("scan_rl_cpu", "path"),
                                        ("view_scorer_cpu", "path")])  # fmt: skip
def test_shipped_policy_evaluates_with_its_training_config(nbv_dataset, tmp_path, name, rule):
    shipped = PRETRAINED / f"{name}.safetensors"
    assert shipped.is_file() and shipped.with_suffix(".yaml").is_file()
    config = tmp_path / "eval.yaml"
    camera = "camera: {depth_width: 32, depth_height: 32}\ncoverage: {voxel_size_m: 0.4}\n"
    config.write_text(f"{camera}collision: {{check: {rule}}}\n")
    report = evaluate("", nbv_dataset, "test", views=4, config=config, num_envs=2, checkpoint=shipped)
    assert report["policy"] == name and len(report["episodes"]) == 2
    # The evaluation camera is the one asked for; the observation settings are the policy's own.
    assert report["depth_resolution"] == [32, 32]
    trained = yaml.safe_load(shipped.with_suffix(".yaml").read_text())["env"]
    assert report["config"]["episode"]["max_steps"] == trained["episode"]["max_steps"]
    assert report["config"]["camera"]["gray_size"] == trained["camera"]["gray_size"]
    assert report["config"]["action"] == trained["action"]
    assert report["config"]["collision"]["check"] == trained["collision"].get("check", "path") == rule
    assert all(np.isfinite(e["auc"]) for e in report["episodes"])
