"""The reconstruction as an output: nbv eval --export's files read back with Open3D and numpy, the scores after
budgets of views, and reports of the record without them."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app
from nbvtai.metrics import OPTIONAL_FIELDS, nearest_distances
from nbvtai.reporting.export import OCCUPANCY_FILE, POINTS_FILE, TRAJECTORY_COLUMNS, TRAJECTORY_FILE, episode_folder
from nbvtai.reporting.reports import read_report

RECORD = Path(__file__).parents[1] / "results"


@pytest.fixture(scope="module")
def exported(nbv_dataset, small_config, tmp_path_factory):
    """The random planner (seed 0) on the tiny test split at T = 5 and T = 6 in one env, the second exported."""
    from nbvtai.data import Dataset
    from nbvtai.policies.registry import make_planner
    from nbvtai.workflows.evaluate import evaluation_env, run_episodes

    data, planner = Dataset(nbv_dataset), make_planner("random")
    env = evaluation_env(planner, data, "test", 6, small_config, 2, len(data.scenes("test")))
    five, _ = run_episodes(planner, data, views=5, env=env)
    folder = tmp_path_factory.mktemp("export")
    six, _ = run_episodes(planner, data, views=6, env=env, export=folder)
    return {"five": five, "six": six, "folder": folder, "env": env}


def test_scores_after_a_budget_are_those_of_an_episode_of_that_length(exported):
    for short, long in zip(exported["five"], exported["six"]):
        assert (short.scene, short.seed) == (long.scene, long.seed)
        # The first five views are the same flights: the snapshot after 5 views is the T = 5 reconstruction.
        assert long.chamfer_l1_m_at_5_views == short.chamfer_l1_m == short.chamfer_l1_m_at_5_views
        assert long.coverage_at_5_views == short.final_coverage == short.coverage_curve[4]
        assert long.coverage_at_10_views is None and long.chamfer_l1_m_at_20_views is None  # beyond T
        assert 0.0 <= long.precision_5cm <= long.precision_10cm <= 1.0
        assert 0.0 <= long.recall_5cm <= long.recall_10cm <= 1.0
        assert long.completeness_m > 0.0


def test_the_exported_files_read_back_with_open3d_and_numpy(exported):
    import open3d as o3d

    env, episodes = exported["env"], exported["six"]
    assert sorted(p.name for p in exported["folder"].iterdir()) == sorted(f"{e.scene}_seed0" for e in episodes)
    for k, episode in enumerate(episodes):
        folder = episode_folder(exported["folder"], episode.scene, episode.seed)
        cloud = o3d.t.io.read_point_cloud(str(folder / POINTS_FILE))
        points = cloud.point.positions.numpy()
        view, drone, kind = (cloud.point[key].numpy().ravel() for key in ("view", "drone", "hit_kind"))
        assert points.dtype == np.float32 and view.dtype == np.int32 and kind.dtype == np.uint8
        assert set(view.tolist()) <= set(range(1, len(episode.coverage_curve) + 1)) and 1 in view
        assert set(drone.tolist()) == {1} and set(kind.tolist()) <= {1, 2}
        np.testing.assert_allclose(points[kind == 1, 2], 0.0, atol=1e-3)  # ground hits lie on z = 0
        # The building hits are the reconstruction before its 1 cm de-duplication (back-projected on the device
        # there, on the host here): each of either set lies within a 1 cm cell's diagonal of the other.
        reconstruction = env.coverage.reconstructed_points(k)
        assert nearest_distances(reconstruction, points[kind == 2]).max() < 0.02
        assert nearest_distances(points[kind == 2], reconstruction).max() < 0.02
        # Every point lies in front of the camera of the view it is labelled with (the trajectory's pose).
        rows = list(csv.DictReader(io.StringIO((folder / TRAJECTORY_FILE).read_text())))
        assert tuple(rows[0]) == TRAJECTORY_COLUMNS == ("view", "drone", "x_m", "y_m", "z_m", "pitch_rad", "yaw_rad",
                                                        "coverage")  # fmt: skip
        poses = np.array([[float(r[c]) for c in TRAJECTORY_COLUMNS[2:7]] for r in rows])
        np.testing.assert_array_equal(poses, np.asarray(episode.poses_m_rad)[:, 0])
        assert [float(r["coverage"]) for r in rows] == episode.coverage_curve
        assert [int(r["view"]) for r in rows] == list(range(1, len(rows) + 1))
        pitch, yaw = poses[view - 1, 3], poses[view - 1, 4]
        forward = np.stack([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), -np.sin(pitch)], axis=1)
        assert np.all(np.einsum("ij,ij->i", points - poses[view - 1, :3], forward) > 0.0)
        with np.load(folder / OCCUPANCY_FILE, allow_pickle=False) as grid:
            np.testing.assert_array_equal(grid["log_odds"], env.occupancy.log_odds()[k])
            np.testing.assert_array_equal(grid["state"], env.occupancy.states()[k])
            np.testing.assert_array_equal(grid["bounds_m"], env.occupancy.bounds[k])
            occupied = grid["log_odds"] > env.occupancy.occupied_threshold
            assert np.array_equal(grid["state"] == 1, occupied) and occupied.any()


def test_nbv_eval_export_writes_every_episode_and_the_report_its_new_columns(nbv_dataset, small_config, tmp_path):
    out, folder = tmp_path / "random.json", tmp_path / "export"
    args = ["eval", "--policy", "random", "--seeds", "0", "--dataset", str(nbv_dataset), "--views", "5",
            "--config", str(small_config), "--out", str(out)]  # fmt: skip
    result = CliRunner().invoke(app, [*args, "--export", str(folder)])
    assert result.exit_code == 0, result.output
    report = read_report(out)
    assert sorted(p.name for p in folder.iterdir()) == sorted(f"{e['scene']}_seed0" for e in report["episodes"])
    for episode in report["episodes"]:
        assert (folder / f"{episode['scene']}_seed0" / POINTS_FILE).is_file()
        assert episode["fscore_10cm"] is not None and episode["chamfer_l1_m_at_5_views"] == episode["chamfer_l1_m"]
        assert episode["coverage_at_10_views"] is None
    assert "fscore_5cm" in report["summary"] and "chamfer_l1_m_at_10_views" not in report["summary"]
    table = CliRunner().invoke(app, ["table", str(out), "--at-views", "5,10"])
    assert table.exit_code == 0, table.output
    mean_at_5 = np.mean([e["chamfer_l1_m"] for e in report["episodes"]])
    assert table.output.splitlines()[2].endswith(f"| {mean_at_5:.3f} | n/a |")
    refused = CliRunner().invoke(app, [*args, "--export", str(folder), "--reuse"])
    assert refused.exit_code == 2 and "without --ray and --reuse" in refused.output
    refused = CliRunner().invoke(app, ["table", str(out), "--at-views", "5,x"])
    assert refused.exit_code == 2 and "--at-views takes view counts" in refused.output


def test_a_report_of_the_record_reads_none_for_the_new_fields_and_prints_as_before(tmp_path):
    from nbvtai.reporting.reports import write_report
    from nbvtai.reporting.tables import budget_table

    report = read_report(RECORD / "uniform-hemisphere.json")
    assert all(episode[name] is None for episode in report["episodes"] for name in OPTIONAL_FIELDS)
    # Written back, it is the same file: no empty new columns are added.
    _, csv_path = write_report(report, tmp_path / "copy.json")
    assert csv_path.read_bytes() == (RECORD / "uniform-hemisphere.csv.gz").read_bytes()
    # Its coverage after 5 views comes from its curves; its Chamfer after 5 views was never measured.
    row = budget_table([report], [5]).splitlines()[2]
    coverage = 100 * np.mean([e["coverage_curve"][min(4, len(e["coverage_curve"]) - 1)] for e in report["episodes"]])
    assert row == f"| {report['policy']} | {coverage:.2f} | n/a |"
