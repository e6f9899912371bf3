"""The visible ground truth (nbv preprocess --gt visible): which points it keeps, where the kind is recorded,
and the tables and plots that refuse to put different ground truths side by side unless asked."""

import json
from pathlib import Path

import numpy as np
import open3d as o3d
import pytest
from typer.testing import CliRunner

from cli.main import app
from nbvtai.data import Dataset, PreprocessParams, preprocess, scene_is_complete
from nbvtai.data.params import stored_parameters
from nbvtai.geometry.mesh import Mesh, clean, normalize
from nbvtai.geometry.procedural import generate_building, house_specs
from nbvtai.geometry.sampling import sample_points, visible_surface
from nbvtai.geometry.visibility import CLEARANCE_M, POSE_LO_M, fibonacci_directions, seen_from_poses
from nbvtai.reporting.reports import REPORT_VERSION, write_report
from nbvtai.reporting.tables import results_table

runner = CliRunner()
FAST = dict(points=600, sampler="blue-noise", sdf_cell=1.0, progress=False)
OUTER_HALF_M, OUTER_TOP_M = 5.0, 6.0
"""The outer box of the test meshes: x, y in [-5, 5] m, z in [0, 6] m."""


def _box(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """Open3D's box between two corners (outward-facing triangles), as vertices and triangles."""
    box = o3d.geometry.TriangleMesh.create_box(*(np.subtract(hi, lo)))
    box.translate(np.asarray(lo, dtype=np.float64))
    return np.asarray(box.vertices, np.float32), np.asarray(box.triangles, np.int32)


def _boxes(*corners) -> Mesh:
    """One mesh of several closed boxes, each given by its (lo, hi) corners in metres."""
    vertices, triangles = [], []
    for lo, hi in corners:
        v, t = _box(lo, hi)
        triangles.append(t + sum(len(x) for x in vertices))
        vertices.append(v)
    triangles = np.concatenate(triangles)
    return Mesh(np.concatenate(vertices), triangles, np.full(len(triangles), 0.5, np.float32), name="boxes")


def _on_outer_box(points: np.ndarray, scale: float = 1.0, tolerance_m: float = 1e-4) -> np.ndarray:
    """(N,) bool: points on a face of the outer box (its walls and its top; the base lies on the ground)."""
    half, top = OUTER_HALF_M * scale, OUTER_TOP_M * scale
    on_wall = (np.abs(np.abs(points[:, 0]) - half) < tolerance_m) | (np.abs(np.abs(points[:, 1]) - half) < tolerance_m)
    return on_wall | (np.abs(points[:, 2] - top) < tolerance_m)


OUTER = ((-OUTER_HALF_M, -OUTER_HALF_M, 0.0), (OUTER_HALF_M, OUTER_HALF_M, OUTER_TOP_M))
INNER = {
    "a box inside": ((-2.0, -2.0, 1.0), (2.0, 2.0, 3.0)),
    # The outer box's inner skin, 5 cm behind its walls: the points on the far side of a wall.
    "a wall's far side": ((-4.95, -4.95, 0.05), (4.95, 4.95, 5.95)),
}


@pytest.mark.parametrize("inner", INNER.values(), ids=INNER.keys())
def test_visible_gt_of_a_closed_box_drops_exactly_the_hidden_box(inner):
    mesh = _boxes(OUTER, inner)
    surface, _ = visible_surface(mesh)  # the outer box's base lies on the ground, facing down: left out
    points = sample_points(surface, 3000, "blue-noise", seed=0)
    outer = _on_outer_box(points)
    assert 0 < outer.sum() < len(points)  # both boxes carry points
    np.testing.assert_array_equal(seen_from_poses(mesh, points), outer)


def test_a_point_a_camera_sees_is_kept():
    # Independent reference: the points that Open3D sees unblocked from poses on a ring around the house.
    mesh = normalize(clean(generate_building(house_specs(1, seed=3, families=["modern"])[0])))
    surface, _ = visible_surface(mesh)
    points = sample_points(surface, 3000, "blue-noise", seed=0)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices), o3d.core.Tensor(mesh.triangles.astype(np.uint32)))
    seen_by_ring = np.zeros(len(points), bool)
    for azimuth in np.radians(np.arange(0, 360, 30)):
        for height in (1.0, 5.0, 11.0):
            camera = np.array([11.0 * np.cos(azimuth), 11.0 * np.sin(azimuth), height], np.float32)
            towards = points - camera
            rays = np.concatenate([np.broadcast_to(camera, points.shape), towards], axis=1).astype(np.float32)
            # tfar just short of the point: its own face must not hide it.
            seen_by_ring |= ~scene.test_occlusions(o3d.core.Tensor(rays), tnear=0.0, tfar=0.999).numpy()
    kept = seen_from_poses(mesh, points)
    assert seen_by_ring.mean() > 0.9
    assert not np.any(seen_by_ring & ~kept)


@pytest.mark.parametrize("family", ["cottage", "modern"])
def test_a_procedural_house_keeps_nearly_all_its_points(family):
    # Its surface is the union's (no interior faces): only points in narrow gaps between parts may go.
    mesh = normalize(clean(generate_building(house_specs(1, seed=3, families=[family])[0])))
    surface, _ = visible_surface(mesh)
    points = sample_points(surface, 3000, "blue-noise", seed=0)
    assert seen_from_poses(mesh, points).mean() >= 0.99


def test_a_point_seen_only_from_below_the_drones_clearance_is_hidden():
    # A roof 1 cm above the ground: its underside faces the ground, where no drone flies (z >= clearance).
    mesh = _boxes(((-3.0, -3.0, 0.01), (3.0, 3.0, 0.2)))
    underside = np.array([[0.0, 0.0, 0.01], [2.0, -1.0, 0.01]], np.float32)
    top = np.array([[0.0, 0.0, 0.2], [2.9, 2.9, 0.2]], np.float32)
    assert POSE_LO_M[2] >= CLEARANCE_M
    np.testing.assert_array_equal(seen_from_poses(mesh, np.concatenate([underside, top])), [False, False, True, True])


def test_fibonacci_directions_are_unit_vectors_covering_the_sphere():
    directions = fibonacci_directions(1024)
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0, atol=1e-12)
    probes = np.random.default_rng(0).normal(size=(20000, 3))
    probes /= np.linalg.norm(probes, axis=1, keepdims=True)
    farthest = np.degrees(np.arccos(np.clip((probes @ directions.T).max(axis=1), -1, 1))).max()
    assert farthest < 4.9  # the covering radius the module's docstring states


def _write_boxes_obj(path: Path) -> None:
    mesh = _boxes(OUTER, INNER["a box inside"])
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in mesh.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.triangles]
    path.write_text("\n".join(lines) + "\n")


def test_nbv_preprocess_gt_visible_keeps_the_outer_box_and_records_the_kind(tmp_path):
    source = tmp_path / "boxes.obj"
    _write_boxes_obj(source)
    out = tmp_path / "data"
    args = ["preprocess", str(source), "--out", str(out), "--gt", "visible", "--points", "800"]
    result = runner.invoke(app, args + ["--sampler", "blue-noise", "--sdf-cell", "1.0", "--no-progress"])
    assert result.exit_code == 0, result.output
    data = Dataset(out)
    assert data.gt == "visible" and data.manifest["parameters"]["gt"] == "visible"
    (name,) = data.scenes()
    meta = data.meta(name)
    assert meta["parameters"]["gt"] == "visible" and meta["parameters"]["visibility_rays"] == 1024
    points = data.gt_points(name)
    # The pipeline rescaled the 10 x 10 x 6 m boxes to touch the 15 x 15 x 8 m building box: by 8 / 6.
    scale = meta["scale"]
    assert scale == pytest.approx(8.0 / 6.0)
    assert _on_outer_box(points, scale, tolerance_m=1e-3).all()
    assert meta["counts"]["gt_points"] == len(points) and meta["counts"]["gt_hidden_points"] > 0
    assert len(points) + meta["counts"]["gt_hidden_points"] == 800
    result = runner.invoke(app, ["preprocess", str(source), "--out", str(out), "--gt", "hidden", "--no-progress"])
    assert result.exit_code == 2 and "gt must be one of all, visible" in result.output


def test_a_dataset_built_before_the_gt_key_reads_as_all_and_is_not_stale(tmp_path):
    out = tmp_path / "data"
    report = preprocess([], out, procedural_count=1, **FAST)
    assert report.count("done") == 1
    hash_with_key = Dataset(out).content_sha256()
    # Make it a dataset of the earlier format: no "gt" in the manifest or in the scene's meta.json.
    for path in [out / "manifest.json", *out.glob("*/meta.json")]:
        record = json.loads(path.read_text())
        assert record["parameters"].pop("gt") == "all" and "visibility_rays" not in record["parameters"]
        path.write_text(json.dumps(record))
    earlier = Dataset(out)
    assert earlier.gt == "all" and earlier.content_sha256() == hash_with_key
    rerun = preprocess([], out, procedural_count=1, **FAST)
    assert rerun.count("skipped") == 1 and rerun.count("done") == 0
    assert Dataset(out).content_sha256() == hash_with_key
    # Asking for the other ground truth makes the scene stale, and then records it.
    (name,) = Dataset(out).scenes()
    params = PreprocessParams(points=600, sampler="blue-noise", sdf_cell_m=1.0)
    input_hash = json.loads((out / name / "meta.json").read_text())["input_hash"]
    assert scene_is_complete(out / name, params, input_hash)
    assert not scene_is_complete(out / name, PreprocessParams(**{**params.__dict__, "gt": "visible"}), input_hash)
    assert stored_parameters({"gt": "visible"})["gt"] == "visible"
    rebuilt = preprocess([], out, procedural_count=1, gt="visible", **FAST)
    assert rebuilt.count("done") == 1 and Dataset(out).gt == "visible"
    assert Dataset(out).content_sha256() != hash_with_key


def test_the_evaluation_report_records_the_datasets_gt(tmp_path):
    from nbvtai.config import EnvConfig
    from nbvtai.metrics import EpisodeMetrics
    from nbvtai.workflows.evaluate import EvalSpec, EvaluationPlan, evaluation_report

    preprocess([], tmp_path / "visible", procedural_count=1, gt="visible", **FAST)
    for kind in ("visible", "all"):
        if kind == "all":
            preprocess([], tmp_path / "all", procedural_count=1, **FAST)
        data = Dataset(tmp_path / kind)
        plan = EvaluationPlan(
            EvalSpec(data.path, split="train", views=2, num_envs=1), None, "uniform-hemisphere", (0,), EnvConfig(),
            data, data.scenes(),
        )  # fmt: skip
        episode = EpisodeMetrics(0.5, 0.6, 0.1, 0.01, 10.0, 0, 2, data.scenes()[0], 0, [0.4, 0.6])
        assert evaluation_report(plan, [episode], {}, 0.0)["gt"] == kind


def _report(policy: str, auc: float, **extra) -> dict:
    """A report as nbv eval writes it, reduced to what the table and the plot read (scored against every
    sampled point, 'all', unless ``extra`` says otherwise)."""
    means = {"auc": auc, "final_coverage": auc + 0.1, "chamfer_l1_m": 0.03, "chamfer_squared_m2": 0.0,
             "path_length_m": 300.0, "collisions": 0}  # fmt: skip
    episodes = [
        {"scene": "house_0", "seed": 0, "coverage_curve": [auc - 0.1, auc, auc + 0.1], "poses_m_rad": []} | means,
        {"scene": "house_1", "seed": 0, "coverage_curve": [auc - 0.2, auc, auc + 0.1], "poses_m_rad": []} | means,
    ]
    summary = {k: {"mean": v, "std": 0.0, "count": 2.0, "seed_std": None} for k, v in means.items()}
    return {
        "report_version": REPORT_VERSION, "policy": policy, "seeds": [0], "split": "test", "views": 3,
        "num_scenes": 2, "depth_resolution": [200, 200], "coverage_voxel_m": 0.2, "gt": "all",
        "config": {"collision": {"check": "path"}}, "dataset": "data/x", "episodes": episodes, "summary": summary,
    } | extra  # fmt: skip


def test_results_table_refuses_mixed_gt_unless_asked_and_then_adds_a_gt_column():
    old, visible = _report("uniform-hemisphere", 0.8), _report("greedy-ig", 0.9, gt="visible")
    with pytest.raises(ValueError, match=r"^b\.json: ground truth 'visible' but a\.json has 'all'.*--mixed-gt"):
        results_table([old, visible], sources=["a.json", "b.json"])
    lines = results_table([old, visible], mixed_gt=True).splitlines()
    assert lines[0] == "| policy | GT | AUC % | FCR % | Chamfer L1 (m) | path (m) |"
    assert lines[2].startswith("| uniform-hemisphere | all | 80.00 |")
    assert lines[3].startswith("| greedy-ig | visible | 90.00 |")
    # One ground truth: no column, with or without the option.
    same = results_table([old, _report("greedy-ig", 0.9, gt="all")], mixed_gt=True).splitlines()
    assert same[0] == "| policy | AUC % | FCR % | Chamfer L1 (m) | path (m) |"


def test_nbv_table_and_plot_coverage_refuse_mixed_gt_unless_asked(tmp_path, monkeypatch):
    import nbvtai.reporting.plotting as plotting

    paths = []
    for name, report in (("old", _report("uniform-hemisphere", 0.8)), ("new", _report("greedy-ig", 0.9, gt="visible"))):
        paths.append(str(write_report(report, tmp_path / f"{name}.json")[0]))
    result = runner.invoke(app, ["table", *paths])
    assert result.exit_code == 2 and "--mixed-gt" in result.output
    result = runner.invoke(app, ["table", *paths, "--mixed-gt"])
    assert result.exit_code == 0, result.output
    assert "| greedy-ig | visible |" in result.output and "| uniform-hemisphere | all |" in result.output

    figures = []
    monkeypatch.setattr(plotting, "save_figure", lambda figure, out, dpi=110: figures.append(figure) or Path(out))
    result = runner.invoke(app, ["plot-coverage", *paths, "--out", str(tmp_path / "c.png")])
    assert result.exit_code == 2 and "ground truth" in result.output and not figures
    result = runner.invoke(app, ["plot-coverage", *paths, "--out", str(tmp_path / "c.png"), "--mixed-gt"])
    assert result.exit_code == 0, result.output
    (figure,) = figures
    labels = [t.get_text() for t in figure.axes[0].get_legend().get_texts()]
    assert "(GT all)" in labels[0] and "(GT visible)" in labels[1]
    assert "ground truths differ" in figure.axes[0].get_title()
    # One ground truth other than the paper's: no labels, the title names it.
    plotting.plot_coverage([_report("a", 0.8, gt="visible"), _report("b", 0.7, gt="visible")], tmp_path / "v.png")
    labels = [t.get_text() for t in figures[1].axes[0].get_legend().get_texts()]
    assert not any("GT" in label for label in labels) and "GT visible" in figures[1].axes[0].get_title()
