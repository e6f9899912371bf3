"""Smoke tests of `nbv render`: real runs on a tiny mesh, files written, clear errors."""

import numpy as np
import open3d as o3d
import pytest
from typer.testing import CliRunner

from cli.main import app
from nbvtai.geometry.mesh import load_mesh

runner = CliRunner()


@pytest.fixture(scope="module")
def box_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("mesh") / "box.ply"
    o3d.io.write_triangle_mesh(str(path), o3d.geometry.TriangleMesh.create_box(2.0, 3.0, 4.0))
    return path


def test_render_writes_npz_and_png(box_file, tmp_path):
    out, png = tmp_path / "view.npz", tmp_path / "view.png"
    args = ["render", str(box_file), "--pose", "-12", "0", "4", "0", "0", "--width", "48", "--height", "32"]
    result = runner.invoke(app, args + ["--out", str(out), "--png", str(png), "--arch", "cpu"])
    assert result.exit_code == 0, result.output
    with np.load(out) as data:
        assert data["depth"].shape == (32, 48) and data["depth"].dtype == np.float32
        assert data["hit_kind"].dtype == np.uint8 and data["gray"].shape == (32, 48)
        # The normalised box (4 x 6 x 8 m, centred) is straight ahead: its face at x = -2 is 10 m away.
        assert data["hit_kind"][16, 24] == 2
        np.testing.assert_allclose(data["depth"][16, 24], 10.0, rtol=1e-4)
    assert png.stat().st_size > 1000 and png.read_bytes()[:4] == b"\x89PNG"
    assert not list(tmp_path.glob("*.tmp*"))


def test_render_accepts_a_scene_folder_without_rescaling(box_file, tmp_path):
    mesh = load_mesh(box_file, normalize=False)  # 2 x 3 x 4 m box at the origin corner
    scene = tmp_path / "scene"
    scene.mkdir()
    mesh.save(scene / "mesh.npz")
    out = tmp_path / "down.npz"
    args = ["render", str(scene), "--pose", "1", "1.5", "10", "90", "0", "--width", "16", "--height", "16"]
    result = runner.invoke(app, args + ["--out", str(out), "--arch", "cpu"])
    assert result.exit_code == 0, result.output
    with np.load(out) as data:
        np.testing.assert_allclose(data["depth"][8, 8], 6.0, rtol=1e-4)  # roof at z = 4, seen from z = 10


@pytest.mark.parametrize(
    "source, extra, message",
    [
        ("missing.obj", [], "missing.obj: no such file"),
        ("empty_dir", [], "mesh.npz"),
        ("box", ["--up-axis", "w"], "--up-axis"),
    ],
)
def test_render_errors_name_the_problem(box_file, tmp_path, source, extra, message):
    (tmp_path / "empty_dir").mkdir()
    path = box_file if source == "box" else tmp_path / source
    args = ["render", str(path), "--pose", "0", "0", "10", "90", "0", "--out", str(tmp_path / "o.npz")]
    result = runner.invoke(app, args + extra)
    assert result.exit_code != 0
    assert message in result.output.replace("\n", "")
    assert not (tmp_path / "o.npz").exists()
