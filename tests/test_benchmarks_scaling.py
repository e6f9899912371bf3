"""benchmarks/scaling.py: one point measured in this process, the triangle axis's sphere datasets, the figure."""

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def scaling():
    spec = importlib.util.spec_from_file_location("scaling", ROOT / "benchmarks" / "scaling.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_point_sets_its_grid_and_voxel_and_is_timed_beside_embree(scaling, nbv_dataset):
    point = {"dataset": str(nbv_dataset), "num_envs": 2, "depth": 24, "grid": 12, "coverage_voxel_m": 0.5}
    row = scaling.measure_point(point, steps=2, min_seconds=0.0)
    assert row["env_grid_shape"] == [12, 12, 12] and row["env_coverage_voxel_m"] == 0.5
    assert row["num_envs"] == 2 and row["steps"] == 2 and "dataset" not in row
    assert row["env_steps_per_s"] > 0 and row["ms_per_step"] > 0
    # 2 envs x 24^2 rays a step at Embree's rate: its ms per step and the env-steps/s it allows are one figure.
    assert row["embree_env_steps_per_s"] == pytest.approx(2 * 1e3 / row["embree_ms_per_step"], rel=1e-9)
    assert 0.0 < row["render_share"] <= 1.0 and row["render_ms_per_step"] <= row["ms_per_step"]
    assert row["peak_rss_mb"] > 0 and row["mean_triangles"] > 0


def test_the_triangle_axis_builds_a_sphere_scene_once(scaling, tmp_path):
    folder, count = scaling.sphere_dataset(600, tmp_path)
    manifest = json.loads((folder / "manifest.json").read_text())
    assert list(manifest["splits"]) == ["train"] and len(manifest["splits"]["train"]) == 1
    assert 0.8 * 600 <= count <= 1.2 * 600  # a UV sphere of resolution r has 4 r^2 - 4 r triangles
    stamp = (folder / "manifest.json").stat().st_mtime_ns
    assert scaling.sphere_dataset(600, tmp_path) == (folder, count)
    assert (folder / "manifest.json").stat().st_mtime_ns == stamp  # found, not rebuilt


def test_the_figure_is_drawn_from_a_record_without_measuring(scaling, tmp_path, monkeypatch):
    rows = [
        {"axis": axis, "value": value, "env_steps_per_s": 100.0 / value, "embree_env_steps_per_s": 1e4 / value,
         "peak_rss_mb": 500.0 + value}
        for axis, values in (("envs", (1, 4, 16)), ("depth", (64, 128))) for value in values
    ]  # fmt: skip
    record = tmp_path / "scaling.json"
    facts = {"host": "a test host", "arch": "cpu", "min_steps": 2, "min_seconds": 1}
    record.write_text(json.dumps({**facts, "rows": rows}))
    picture = tmp_path / "scaling.png"
    monkeypatch.setattr(sys, "argv", ["scaling.py", "--axes", "", "--out", str(record), "--plot", str(picture)])
    scaling.main()
    assert picture.read_bytes()[:4] == b"\x89PNG" and not picture.with_suffix(".partial.png").exists()
    monkeypatch.setattr(sys, "argv", ["scaling.py", "--axes", "", "--plot", str(picture)])
    with pytest.raises(SystemExit, match="--plot draws --out's record"):
        scaling.main()
