"""Atomic writes: a write that fails part-way leaves no temporary file and keeps the earlier file intact."""

import json
from pathlib import Path

import numpy as np
import pytest

from nbvtai.files import write_atomically, write_json_atomically, write_text_atomically


class WriteFailed(RuntimeError):
    pass


def _half_then_fail(tmp: Path) -> None:
    tmp.write_bytes(b"half of a new fi")
    raise WriteFailed("disk full")


def _assert_only(folder: Path, names: set[str]) -> None:
    assert {p.name for p in folder.iterdir()} == names


def test_write_atomically_replaces_the_file_and_keeps_its_suffix(tmp_path):
    target = tmp_path / "new" / "points.npy"
    seen: list[Path] = []

    def write(tmp: Path) -> None:
        seen.append(tmp)
        np.save(tmp, np.arange(4))  # np.save would append .npy to a temporary without that suffix

    assert write_atomically(target, write) == target
    np.testing.assert_array_equal(np.load(target), np.arange(4))
    assert seen[0].suffix == ".npy" and seen[0].parent == target.parent and seen[0] != target
    _assert_only(target.parent, {"points.npy"})


def test_write_atomically_failing_part_way_keeps_the_earlier_file(tmp_path):
    target = tmp_path / "meta.json"
    target.write_text('{"old": true}')
    with pytest.raises(WriteFailed):
        write_atomically(target, _half_then_fail)
    assert json.loads(target.read_text()) == {"old": True}
    _assert_only(tmp_path, {"meta.json"})


def test_write_atomically_failing_without_an_earlier_file_leaves_nothing(tmp_path):
    with pytest.raises(WriteFailed):
        write_atomically(tmp_path / "sdf.npz", _half_then_fail)
    _assert_only(tmp_path, set())


def test_text_and_json_writers(tmp_path):
    write_text_atomically(tmp_path / "a.txt", "grüße\n")
    assert (tmp_path / "a.txt").read_text(encoding="utf-8") == "grüße\n"
    write_json_atomically(tmp_path / "b.json", {"views": [1, 2]})
    assert json.loads((tmp_path / "b.json").read_text()) == {"views": [1, 2]}
    with pytest.raises(TypeError):
        write_json_atomically(tmp_path / "b.json", {"bad": object()})
    assert json.loads((tmp_path / "b.json").read_text()) == {"views": [1, 2]}
    _assert_only(tmp_path, {"a.txt", "b.json"})


def _fail_part_way(monkeypatch, module, name: str) -> None:
    """Make ``module.name`` (a writer taking a path or handle first) write a few bytes, then fail."""

    def writer(target, *args, **kwargs):
        if hasattr(target, "write"):
            target.write(b"PK\x03\x04 half")
        else:
            Path(target).write_bytes(b"half")
        raise WriteFailed("disk full")

    monkeypatch.setattr(module, name, writer)


def test_mesh_save_failing_part_way_keeps_the_earlier_mesh(tmp_path, monkeypatch):
    from nbvtai.geometry.mesh import Mesh, load_mesh

    mesh = Mesh(
        vertices=np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], dtype=np.float32),
        triangles=np.array([[0, 1, 2]], dtype=np.int32),
        albedo=np.array([0.5], dtype=np.float32),
        name="tri",
    )
    mesh.save(tmp_path / "mesh.npz")
    _fail_part_way(monkeypatch, np, "savez_compressed")
    with pytest.raises(WriteFailed):
        Mesh(mesh.vertices * 2, mesh.triangles, mesh.albedo).save(tmp_path / "mesh.npz")
    monkeypatch.undo()
    np.testing.assert_array_equal(load_mesh(tmp_path / "mesh.npz", normalize=False).vertices, mesh.vertices)
    _assert_only(tmp_path, {"mesh.npz"})


def test_save_figure_failing_part_way_keeps_the_earlier_picture(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from nbvtai.reporting.plotting import save_figure

    save_figure(plt.figure(figsize=(1, 1)), tmp_path / "coverage.png")
    before = (tmp_path / "coverage.png").read_bytes()
    assert before.startswith(b"\x89PNG")
    figure = plt.figure(figsize=(2, 2))
    _fail_part_way(monkeypatch, figure, "savefig")
    with pytest.raises(WriteFailed):
        save_figure(figure, tmp_path / "coverage.png")
    assert (tmp_path / "coverage.png").read_bytes() == before
    assert not plt.fignum_exists(figure.number)  # closed even when saving failed
    _assert_only(tmp_path, {"coverage.png"})
    save_figure(plt.figure(figsize=(1, 1)), tmp_path / "no_suffix")
    assert (tmp_path / "no_suffix").read_bytes().startswith(b"\x89PNG")


def test_render_npz_writer_failing_part_way_keeps_the_earlier_file(tmp_path, monkeypatch):
    from cli.render import _write_npz

    _write_npz(tmp_path / "view", {"depth": np.ones((2, 2), dtype=np.float32)})  # no suffix: kept as named
    _assert_only(tmp_path, {"view"})
    _fail_part_way(monkeypatch, np, "savez_compressed")
    with pytest.raises(WriteFailed):
        _write_npz(tmp_path / "view", {"depth": np.zeros((2, 2), dtype=np.float32)})
    monkeypatch.undo()
    with np.load(tmp_path / "view") as data:
        np.testing.assert_array_equal(data["depth"], np.ones((2, 2)))
    _assert_only(tmp_path, {"view"})


def test_npz_writer_keeps_the_name_without_an_npz_suffix(tmp_path):
    from nbvtai.files import write_npz_atomically

    write_npz_atomically(tmp_path / "arrays.bin", {"a": np.arange(3), "b": np.eye(2, dtype=np.float32)})
    _assert_only(tmp_path, {"arrays.bin"})
    with np.load(tmp_path / "arrays.bin") as data:
        np.testing.assert_array_equal(data["a"], [0, 1, 2])
        assert data["b"].dtype == np.float32 and data["b"][1, 1] == 1.0
