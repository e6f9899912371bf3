"""nbv show: the poses a report records, their replay, and the picture, on a tiny evaluation."""

import copy
import gzip
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app
from nbvtai.data import Dataset
from nbvtai.geometry.cells import voxel_cells
from nbvtai.reporting.reports import OPTIONAL_COLUMNS, REPORT_VERSION, episodes_path, read_report, write_report
from nbvtai.reporting.show import check_replayed_curve, replay_episode, select_episode

runner = CliRunner()
VIEWS = 6


@pytest.fixture(scope="module")
def uniform_report(uniform_report_of):
    return uniform_report_of(VIEWS)


def test_report_records_the_poses_the_env_flew(uniform_report):
    report = read_report(uniform_report)
    assert report["report_version"] == REPORT_VERSION
    for episode in report["episodes"]:
        poses = np.asarray(episode["poses_m_rad"])
        assert poses.shape == (len(episode["coverage_curve"]), 1, 5)
        # View 1 is the fixed first view: (0, 0, 10.1) m looking straight down, yaw 0.
        np.testing.assert_allclose(poses[0, 0], [0.0, 0.0, 10.1, math.pi / 2, 0.0], atol=1e-6)
        # Later views are poses of the uniform schedule: on the scene's hemisphere radius, looking at the
        # centre. View 2 is on the lowest ring (10 degrees) at a multiple of 60 degrees of azimuth: the
        # schedule's first pose (azimuth 0), or a later one of the ring where the chord to it clips the house.
        radius = report["facts"]["hemisphere_radius_m"][episode["scene"]]
        x, y, z, pitch, yaw = poses[1:, 0].T.astype(np.float64)
        np.testing.assert_allclose(np.sqrt(x**2 + y**2 + z**2), radius, rtol=1e-5)
        np.testing.assert_allclose(pitch, np.arctan2(z, np.hypot(x, y)), atol=1e-5)
        np.testing.assert_allclose(np.cos(yaw - np.arctan2(-y, -x)), 1.0, atol=1e-9)
        low = math.radians(10.0)
        azimuth = math.atan2(y[0], x[0])
        expected = [radius * math.cos(low) * math.cos(azimuth), radius * math.cos(low) * math.sin(azimuth)]
        np.testing.assert_allclose([x[0], y[0], z[0]], expected + [radius * math.sin(low)], atol=1e-4)
        assert abs(math.remainder(azimuth, math.pi / 3)) < 1e-5
    # The CSV's columns: the metrics, the curve, the five numbers of each view's pose, then the quality scores.
    header = gzip.decompress(episodes_path(uniform_report).read_bytes()).decode().splitlines()[0].split(",")
    assert header[:9] == ["policy", "scene", "seed", "auc", "final_coverage", "chamfer_l1_m", "chamfer_squared_m2",
                          "path_length_m", "collisions"]  # fmt: skip
    assert header[9 : 9 + VIEWS] == [f"cr_{t}" for t in range(1, VIEWS + 1)]
    assert len(header) == 9 + VIEWS + 5 * VIEWS + len(OPTIONAL_COLUMNS)


def test_replay_gives_the_reports_curve_and_the_covered_points(uniform_report, nbv_dataset):
    report = read_report(uniform_report)
    episode = report["episodes"][1]
    replay = replay_episode(report, episode)
    np.testing.assert_array_equal(replay.coverage_curve, episode["coverage_curve"])
    np.testing.assert_array_equal(replay.gt_points, Dataset(nbv_dataset).gt_points(episode["scene"]))
    # The covered points fill the observed GT voxels: their share of the scene's voxels is the final ratio.
    voxel = report["coverage_voxel_m"]
    origin = np.full(3, 0.0025)
    covered = len(np.unique(voxel_cells(replay.gt_points[replay.covered], origin, voxel), axis=0))
    total = len(np.unique(voxel_cells(replay.gt_points, origin, voxel), axis=0))
    assert covered / total == pytest.approx(episode["coverage_curve"][-1], abs=1e-12)
    assert 0 < replay.covered.sum() < len(replay.covered)


def test_nbv_show_writes_the_picture(uniform_report, tmp_path):
    from matplotlib.image import imread

    scene = read_report(uniform_report)["episodes"][0]["scene"]
    out = tmp_path / "traj.png"
    result = runner.invoke(app, ["show", str(uniform_report), "--scene", scene, "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert f"wrote {out}" in result.output.replace("\n", "")
    image = imread(out)
    assert image.shape[:2] == (704, 1540)  # 14 x 6.4 inches at 110 dpi
    assert image[..., :3].std() > 0.05  # not a blank canvas


def test_old_report_without_poses_is_one_line(uniform_report, tmp_path):
    # A report converted from one written before the poses were recorded.
    report = read_report(uniform_report)
    for episode in report["episodes"]:
        episode["poses_m_rad"] = []
    old, _ = write_report(report, tmp_path / "old.json")
    result = runner.invoke(
        app, ["show", str(old), "--scene", report["episodes"][0]["scene"], "--out", str(tmp_path / "o.png")]
    )
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "records no poses" in lines[0] and "rerun nbv eval" in lines[0]
    assert not (tmp_path / "o.png").exists()


def test_unknown_scene_names_the_scenes(uniform_report, tmp_path):
    scenes = sorted(e["scene"] for e in read_report(uniform_report)["episodes"])
    result = runner.invoke(app, ["show", str(uniform_report), "--scene", "castle", "--out", str(tmp_path / "c.png")])
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and "'castle' is not in the report" in lines[0] and ", ".join(scenes) in lines[0]


def test_seed_picks_the_episode():
    report = {"episodes": [{"scene": s, "seed": seed} for seed in (0, 1) for s in ("a", "b")]}
    assert select_episode(report, "b") == {"scene": "b", "seed": 0}
    assert select_episode(report, "b", seed=1) == {"scene": "b", "seed": 1}
    with pytest.raises(ValueError, match="seeds: 0, 1"):
        select_episode(report, "a", seed=7)


def test_a_replay_that_differs_is_refused(uniform_report, nbv_dataset):
    report = read_report(uniform_report)
    episode = report["episodes"][0]
    data = Dataset(nbv_dataset)
    curve = np.asarray(episode["coverage_curve"])
    check_replayed_curve(curve + 1e-4, episode, report, data)  # within the tolerance: accepted
    changed = curve.copy()
    changed[2] += 0.05
    with pytest.raises(ValueError, match="at view 3.*changed since the report; rerun nbv eval"):
        check_replayed_curve(changed, episode, report, data)
    other = copy.deepcopy(report)
    other["dataset_content_sha256"] = "0" * 64
    with pytest.raises(ValueError, match="content hash differs"):
        check_replayed_curve(changed, episode, other, data)
