"""nbv eval and nbv plot-coverage on a tiny dataset, through the CLI."""

import gzip
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app
from nbvtai.metrics import coverage_auc, final_coverage
from nbvtai.reporting.reports import read_report

runner = CliRunner()


@pytest.fixture(scope="module")
def uniform_report(uniform_report_of):
    return uniform_report_of(8)


def test_eval_report_numbers_match_metrics_of_its_curves(uniform_report):
    report = read_report(uniform_report)
    assert report["views"] == 8 and report["split"] == "test" and report["policy"] == "uniform-hemisphere"
    assert len(report["episodes"]) == 2  # both test scenes, seed 0
    for episode in report["episodes"]:
        curve = episode["coverage_curve"]
        assert 1 <= len(curve) <= 8
        assert np.all(np.diff(curve) >= 0)
        assert episode["auc"] == pytest.approx(coverage_auc(curve, 8))
        assert episode["final_coverage"] == pytest.approx(final_coverage(curve, 8))
        assert episode["collisions"] == 0
    aucs = [e["auc"] for e in report["episodes"]]
    assert report["summary"]["auc"]["mean"] == pytest.approx(np.mean(aucs))
    assert report["summary"]["auc"]["std"] == pytest.approx(np.std(aucs))
    assert set(report["facts"]["hemisphere_radius_m"]) == {e["scene"] for e in report["episodes"]}
    assert report["dataset_content_sha256"] and report["wall_time_s"] > 0
    assert report["depth_resolution"] == [48, 48] and report["coverage_voxel_m"] == 0.4
    assert set(report["provenance"]) == {"commit", "dirty", "command", "versions"} and "code_version" not in report
    rows = gzip.decompress(uniform_report.with_suffix(".csv.gz").read_bytes()).decode().splitlines()
    assert len(rows) == 3 and rows[0].startswith("policy,scene,seed,auc")


def test_eval_random_policy_defaults_to_five_seeds(nbv_dataset, small_config, tmp_path):
    out = tmp_path / "random.json"
    result = runner.invoke(
        app,
        ["eval", "--policy", "random", "--dataset", str(nbv_dataset), "--views", "3", "--out", str(out),
         "--config", str(small_config)],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    report = read_report(out)
    assert report["seeds"] == [0, 1, 2, 3, 4] and len(report["episodes"]) == 10


def test_eval_builds_the_baseline_with_its_policy_options_and_names_them(nbv_dataset, small_config, tmp_path):
    out = tmp_path / "uniform.json"
    args = ["eval", "--policy", "uniform-hemisphere", "--dataset", str(nbv_dataset), "--views", "4",
            "--config", str(small_config)]  # fmt: skip
    result = runner.invoke(
        app, [*args, "--policy-option", "heights=2", "--policy-option", "descending=true", "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    report = read_report(out)
    assert report["policy"] == "uniform-hemisphere (heights=2, descending=True)"
    assert report["policy_options"] == {"heights": 2, "descending": True}
    # Two heights flown highest first: the second view lies on the top ring (75 degrees) of a radius-r hemisphere.
    second = np.array(report["episodes"][0]["poses_m_rad"][1][0][:3])
    elevation = np.degrees(np.arcsin(second[2] / np.linalg.norm(second)))
    assert elevation == pytest.approx(75.0, abs=0.01)
    for bad, message in (("heights", "KEY=VALUE"), ("beam_width=4", "unexpected keyword argument 'beam_width'")):
        result = runner.invoke(app, [*args, "--policy-option", bad, "--out", str(tmp_path / "bad.json")])
        assert result.exit_code == 2 and message in result.output, result.output


def test_eval_rejects_bad_arguments(nbv_dataset, tmp_path):
    result = runner.invoke(app, ["eval", "--dataset", str(nbv_dataset), "--out", str(tmp_path / "r.json")])
    assert result.exit_code == 2 and "exactly one of --policy" in result.output
    result = runner.invoke(
        app, ["eval", "--policy", "telepathy", "--dataset", str(nbv_dataset), "--out", str(tmp_path / "r.json")]
    )
    assert result.exit_code == 2 and "unknown policy 'telepathy'" in result.output
    result = runner.invoke(
        app, ["eval", "--policy", "random", "--dataset", str(tmp_path / "none"), "--out", str(tmp_path / "r.json")]
    )
    assert result.exit_code == 2 and "no such dataset folder" in result.output


def test_eval_checkpoint_needs_its_training_settings(nbv_dataset, tmp_path):
    shipped = Path(__file__).parent.parent / "nbvtai" / "policies" / "pretrained" / "gennbv_cpu.safetensors"
    lone = tmp_path / "policy.safetensors"
    shutil.copy(shipped, lone)
    args = ["eval", "--checkpoint", str(lone), "--dataset", str(nbv_dataset), "--views", "3", "--num-envs", "2"]
    result = runner.invoke(app, [*args, "--out", str(tmp_path / "r.json")])
    assert result.exit_code == 2 and "policy.safetensors: no config of its run" in result.output
    # A config that does not match the training settings is named, not a reshape error deep inside torch.
    config = tmp_path / "other.yaml"
    config.write_text("camera: {depth_width: 32, depth_height: 32}\nepisode: {max_steps: 7}\n")
    result = runner.invoke(app, [*args, "--config", str(config), "--out", str(tmp_path / "r.json")])
    # (T = 7 instead of the policy's 30: its pose history, or the mask over it, is the first entry to differ.)
    assert result.exit_code == 2 and "was trained on observation 'pose" in result.output
    assert "of shape (30" in result.output and "the env gives (7" in result.output
    assert not (tmp_path / "r.json").exists()


def test_plot_coverage_writes_a_png(uniform_report, tmp_path):
    out = tmp_path / "coverage.png"
    result = runner.invoke(
        app, ["plot-coverage", str(uniform_report), str(uniform_report), "--out", str(out), "--per-scene"]
    )
    assert result.exit_code == 0, result.output
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    result = runner.invoke(app, ["plot-coverage", str(bad), "--out", str(out)])
    assert result.exit_code == 2 and "bad.json" in result.output


def test_plot_coverage_names_the_camera_of_each_report_when_they_differ(uniform_report, tmp_path, monkeypatch):
    import nbvtai.reporting.plotting as plotting

    report = read_report(uniform_report)
    coarse = dict(report, policy="coarse", depth_resolution=[96, 96], coverage_voxel_m=0.3)
    figures = []
    monkeypatch.setattr(plotting, "save_figure", lambda figure, out, dpi=110: figures.append(figure) or Path(out))
    plotting.plot_coverage([report, report], tmp_path / "same.png")
    plotting.plot_coverage([report, coarse], tmp_path / "mixed.png")
    same, mixed = ([t.get_text() for t in f.axes[0].get_legend().get_texts()] for f in figures)
    assert not any("depth" in label for label in same) and "depth" in figures[0].axes[0].get_title()
    assert "depth 96x96, coverage voxel 0.3 m" in mixed[1] and "cameras differ" in figures[1].axes[0].get_title()
    depth = report["depth_resolution"]
    assert f"depth {depth[0]}x{depth[1]}" in mixed[0]


def test_eval_reuse_keeps_a_report_of_the_same_evaluation_and_redoes_another(nbv_dataset, small_config, tmp_path):
    out = tmp_path / "greedy.json"
    args = ["eval", "--policy", "greedy-ig", "--dataset", str(nbv_dataset), "--views", "3", "--scenes", "1",
            "--config", str(small_config), "--out", str(out), "--reuse"]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    first = read_report(out)
    assert len(first["evaluation_key_sha256"]) == 64
    again = runner.invoke(app, args)
    assert again.exit_code == 0 and "up to date" in again.output
    assert read_report(out)["wall_time_s"] == first["wall_time_s"]  # the file was left as it was
    # Another number of views is another evaluation: evaluated again, under another key.
    other = runner.invoke(app, [*args[:6], "4", *args[7:]])
    assert other.exit_code == 0 and "up to date" not in other.output, other.output
    redone = read_report(out)
    assert redone["views"] == 4 and redone["evaluation_key_sha256"] != first["evaluation_key_sha256"]


def test_the_evaluation_key_names_what_the_episodes_depend_on(nbv_dataset, small_config):
    from dataclasses import replace

    from nbvtai.workflows.evaluate import EvalSpec, plan_evaluation

    spec = EvalSpec(dataset=nbv_dataset, split="test", views=3, policy="greedy-ig", config=small_config, num_envs=2)
    plan = plan_evaluation(spec)
    assert plan.key["policy"] == "greedy-ig" and plan.key["views"] == 3 and plan.key["seeds"] == [0]
    assert plan.key["scenes"] == plan.scenes and plan.key["config"]["camera"]["depth_width"] == 48
    same = plan_evaluation(replace(spec))
    assert same.key_sha256 == plan.key_sha256
    for change in ({"views": 4}, {"seeds": (1,)}, {"num_envs": 1}, {"policy_options": {"azimuths": 8}}):
        assert plan_evaluation(replace(spec, **change)).key_sha256 != plan.key_sha256, change
