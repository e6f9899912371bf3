"""Evaluation reports on disk: the JSON with the episodes' CSV beside it, read back value for value, and the
provenance every record carries (nbvtai.reporting.reports, nbvtai.files.provenance)."""

import csv
import gzip
import hashlib
import io
import json
import math
import platform
import shutil
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

import nbvtai
from nbvtai.files import provenance, source_commit
from nbvtai.metrics import episode_metrics, summarize
from nbvtai.reporting.reports import REPORT_VERSION, episodes_path, read_report, write_report

VIEWS = 3


def _report(drones: int = 1) -> dict:
    """A report of two episodes of T = 3 views, as nbv eval builds it: the second ended after two views, and
    neither has a reconstruction (no Chamfer distance, NaN)."""
    rng = np.random.default_rng(0)
    episodes = []
    for seed, flown in ((0, 3), (1, 2)):
        curve = np.sort(rng.uniform(0.0, 1.0, flown))
        poses = rng.uniform(-12.0, 12.0, (flown, drones, 5)).astype(np.float32)
        episodes.append(episode_metrics(curve, VIEWS, poses, scene="house_chalet_0000", seed=seed))
    return {
        "report_version": REPORT_VERSION, "policy": "random", "dataset": "data/x", "gt": "all", "split": "test",
        "views": VIEWS, "seeds": [0, 1], "num_scenes": 1, "depth_resolution": [48, 48], "coverage_voxel_m": 0.4,
        "summary": summarize(episodes), "episodes": [asdict(e) for e in episodes], "facts": {},
        "config": {"collision": {"check": "path"}}, "provenance": {"commit": None, "command": "nbv eval"},
    }  # fmt: skip


def _csv_rows(path: Path) -> list[list[str]]:
    return list(csv.reader(io.StringIO(gzip.decompress(path.read_bytes()).decode())))


@pytest.mark.parametrize("drones", [1, 2])
def test_a_report_reads_back_value_for_value(tmp_path, drones):
    report = _report(drones)
    json_path, csv_path = write_report(report, tmp_path / "random.json")
    assert csv_path == tmp_path / "random.csv.gz" == episodes_path(json_path)
    back = read_report(json_path)
    # JSON has no NaN: a missing value reads as None, in the summary as in the episodes.
    expected = [e | {"chamfer_l1_m": None, "chamfer_squared_m2": None} for e in report["episodes"]]
    assert back["episodes"] == expected
    for episode, written in zip(back["episodes"], expected):
        assert [type(v) for v in episode.values()] == [type(v) for v in written.values()]
        # Each pose reads back as the very float32 the env flew.
        poses = np.asarray(episode["poses_m_rad"], np.float64)
        assert poses.shape == (len(episode["coverage_curve"]), drones, 5)
        np.testing.assert_array_equal(poses.astype(np.float32), np.asarray(written["poses_m_rad"], np.float32))
    assert back["summary"]["auc"] == report["summary"]["auc"] and back["summary"]["chamfer_l1_m"]["mean"] is None
    settings = {k: v for k, v in report.items() if k not in ("episodes", "summary")}
    assert {k: v for k, v in back.items() if k not in ("episodes", "summary")} == settings
    # The JSON holds no episode: they are in the CSV only.
    assert "episodes" not in json.loads(json_path.read_text())


def test_the_csv_has_the_metrics_then_the_curve_then_the_poses_and_blanks_after_an_early_end(tmp_path):
    first = np.array([[[0.0, 0.0, 10.1, math.pi / 2, 0.0]], [[3.0, -4.0, 5.0, 0.25, -1.0]]], np.float32)
    episode = episode_metrics([0.25, 0.5], VIEWS, first, scene="house_chalet_0000", seed=0)
    report = _report() | {"episodes": [asdict(episode)], "summary": summarize([episode])}
    _, csv_path = write_report(report, tmp_path / "r.json")
    header, row = _csv_rows(csv_path)
    assert header[:12] == ["policy", "scene", "seed", "auc", "final_coverage", "chamfer_l1_m", "chamfer_squared_m2",
                           "path_length_m", "collisions", "cr_1", "cr_2", "cr_3"]  # fmt: skip
    assert header[12:17] == ["pose_1_1_x_m", "pose_1_1_y_m", "pose_1_1_z_m", "pose_1_1_pitch_rad", "pose_1_1_yaw_rad"]
    assert header[-1] == "pose_3_1_yaw_rad" and len(header) == 12 + 3 * 5
    # AUC over T = 3 views of the curve padded with its last value: (0.25 + 0.5 + 0.5) / 3; path: one 7.14 m segment.
    assert row[:5] == ["random", "house_chalet_0000", "0", repr((0.25 + 0.5 + 0.5) / 3), "0.5"]
    assert row[5:7] == ["", ""] and float(row[7]) == pytest.approx(math.hypot(3.0, 4.0, 5.1)) and row[8] == "0"
    assert row[9:12] == ["0.25", "0.5", ""]
    # float32 poses as their shortest decimals; the third view, not flown, left blank.
    assert row[12:22] == ["0.0", "0.0", "10.1", "1.5707964", "0.0", "3.0", "-4.0", "5.0", "0.25", "-1.0"]
    assert row[22:] == [""] * 5


def test_a_report_of_another_version_is_refused_with_its_file_and_both_versions(tmp_path):
    json_path, _ = write_report(_report(), tmp_path / "old.json")
    document = json.loads(json_path.read_text())
    json_path.write_text(json.dumps(document | {"report_version": 2}))
    with pytest.raises(ValueError, match=rf"old\.json: report version 2 is not {REPORT_VERSION}\b") as caught:
        read_report(json_path)
    assert "\n" not in str(caught.value)
    json_path.write_text(json.dumps({k: v for k, v in document.items() if k != "config"}))
    with pytest.raises(ValueError, match=r"old\.json: the report lacks config"):
        read_report(json_path)


def test_a_truncated_or_foreign_csv_is_refused_with_its_file_named(tmp_path):
    json_path, csv_path = write_report(_report(), tmp_path / "r.json")
    packed = csv_path.read_bytes()
    csv_path.write_bytes(packed[: len(packed) // 2])
    with pytest.raises(ValueError, match=r"r\.csv\.gz: not a complete gzip file"):
        read_report(json_path)
    # One episode left out, in a file that is complete as gzip: not the CSV the report was written with.
    text = gzip.decompress(packed).decode()
    shorter = "".join(text.splitlines(keepends=True)[:-1]).encode()
    csv_path.write_bytes(gzip.compress(shorter))
    with pytest.raises(ValueError, match=r"r\.csv\.gz: not the CSV its report was written with"):
        read_report(json_path)
    # ... and with the report's hash made to match it, its row count differs.
    document = json.loads(json_path.read_text())
    json_path.write_text(json.dumps(document | {"episodes_sha256": hashlib.sha256(shorter).hexdigest()}))
    with pytest.raises(ValueError, match=r"r\.csv\.gz: 1 episodes, but its report has 2"):
        read_report(json_path)
    csv_path.unlink()
    with pytest.raises(ValueError, match=r"r\.csv\.gz: no such file"):
        read_report(json_path)


def test_provenance_names_the_command_the_versions_and_the_commit(monkeypatch):
    import open3d
    import stable_baselines3
    import taichi
    import torch

    argv = ["/opt/venv/bin/nbv", "eval", "--policy", "uniform-hemisphere", "--out", "a b.json"]
    monkeypatch.setattr("sys.argv", argv)
    made = provenance()
    assert made["command"] == "nbv eval --policy uniform-hemisphere --out 'a b.json'"
    assert made["versions"] == {
        "python": platform.python_version(), "nbvtai": nbvtai.__version__,
        "taichi": ".".join(map(str, taichi.__version__)), "torch": torch.__version__, "numpy": np.__version__,
        "stable_baselines3": stable_baselines3.__version__, "open3d": open3d.__version__,
    }  # fmt: skip
    package = Path(nbvtai.__file__).resolve().parent
    git = shutil.which("git")
    if git is None or not (package.parent / ".git").exists():
        pytest.skip("nbvtai does not run from a git checkout here")
    head = subprocess.run([git, "rev-parse", "HEAD"], cwd=package.parent, capture_output=True, text=True).stdout
    assert made["commit"] == head.strip() and isinstance(made["dirty"], bool)


def test_provenance_has_no_commit_outside_a_checkout_or_without_git(monkeypatch, tmp_path):
    (tmp_path / "nbvtai").mkdir()
    monkeypatch.setattr(nbvtai, "__file__", str(tmp_path / "nbvtai" / "__init__.py"))
    source_commit.cache_clear()
    try:
        assert source_commit() == (None, None)
        source_commit.cache_clear()
        monkeypatch.setenv("PATH", str(tmp_path))  # no git on it
        assert provenance()["commit"] is None and provenance()["dirty"] is None
    finally:
        source_commit.cache_clear()


def test_an_evaluation_report_records_its_provenance_and_the_datasets_content(tmp_path, monkeypatch):
    from nbvtai.config import EnvConfig
    from nbvtai.data import Dataset, preprocess
    from nbvtai.workflows.evaluate import EvalSpec, EvaluationPlan, evaluation_report

    preprocess([], tmp_path / "data", procedural_count=1, points=600, sampler="blue-noise", sdf_cell=1.0,
               progress=False)  # fmt: skip
    data = Dataset(tmp_path / "data")
    plan = EvaluationPlan(
        EvalSpec(data.path, split="train", views=VIEWS, num_envs=1), None, "uniform-hemisphere", (0,), EnvConfig(),
        data, data.scenes(),
    )  # fmt: skip
    poses = np.zeros((VIEWS, 1, 5), np.float32)
    episode = episode_metrics([0.2, 0.4, 0.6], VIEWS, poses, scene=data.scenes()[0], seed=0)
    monkeypatch.setattr("sys.argv", ["nbv", "eval", "--policy", "uniform-hemisphere"])
    report = evaluation_report(plan, [episode], {}, time.time())
    assert report["provenance"]["command"] == "nbv eval --policy uniform-hemisphere"
    assert report["provenance"]["versions"]["nbvtai"] == nbvtai.__version__ and "code_version" not in report
    assert report["dataset_content_sha256"] == data.content_sha256() == plan.key["dataset_content_sha256"]
    assert report["evaluation_key_sha256"] == plan.key_sha256
    json_path, _ = write_report(report, tmp_path / "uniform-hemisphere.json")
    back = read_report(json_path)
    assert back["provenance"] == report["provenance"] and back["episodes"][0]["coverage_curve"] == [0.2, 0.4, 0.6]


def test_reading_a_report_imports_neither_taichi_nor_torch(tmp_path):
    json_path, _ = write_report(_report(), tmp_path / "r.json")
    code = (
        "import sys; from nbvtai.reporting.reports import read_report; "
        f"read_report({str(json_path)!r}); print(sorted({{'taichi', 'torch'}} & set(sys.modules)))"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert run.stdout.strip() == "[]"
