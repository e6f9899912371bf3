"""Mesh loading (Open3D formats), cleaning, normalisation and error messages."""

import json
import struct

import numpy as np
import open3d as o3d
import pytest

from nbvtai.geometry.mesh import Mesh, MeshError, clean, convert_up_axis, load_mesh, normalize


def _signed_volume(vertices: np.ndarray, triangles: np.ndarray) -> float:
    corners = vertices[triangles].astype(np.float64)
    return float(np.einsum("ij,ij->i", corners[:, 0], np.cross(corners[:, 1], corners[:, 2])).sum() / 6.0)


def _write_glb(path, vertices: np.ndarray, triangles: np.ndarray) -> None:
    """A minimal binary glTF 2.0 file (Open3D 0.20 writes GLB files that its own reader rejects)."""
    positions = vertices.astype(np.float32).tobytes()
    indices = triangles.astype(np.uint32).tobytes()
    document = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"byteLength": len(positions) + len(indices)}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": len(positions)},
            {"buffer": 0, "byteOffset": len(positions), "byteLength": len(indices)},
        ],
        "accessors": [
            {
                "bufferView": 0,
                "componentType": 5126,
                "count": len(vertices),
                "type": "VEC3",
                "min": vertices.min(axis=0).tolist(),
                "max": vertices.max(axis=0).tolist(),
            },
            {"bufferView": 1, "componentType": 5125, "count": triangles.size, "type": "SCALAR"},
        ],
    }
    text = json.dumps(document).encode()
    text += b" " * (-len(text) % 4)
    binary = positions + indices
    binary += b"\0" * (-len(binary) % 4)
    chunks = struct.pack("<I4s", len(text), b"JSON") + text + struct.pack("<I4s", len(binary), b"BIN\0") + binary
    path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks)


@pytest.mark.parametrize("suffix", [".obj", ".ply", ".stl", ".off", ".gltf", ".glb"])
def test_load_each_format(tmp_path, suffix):
    box = o3d.geometry.TriangleMesh.create_box(2.0, 3.0, 4.0)
    box.compute_vertex_normals()
    path = tmp_path / f"box{suffix}"
    if suffix == ".glb":
        _write_glb(path, np.asarray(box.vertices), np.asarray(box.triangles))
    else:
        assert o3d.io.write_triangle_mesh(str(path), box)
    mesh = load_mesh(path, normalize=False)
    assert mesh.num_triangles == 12 and mesh.name == "box"
    np.testing.assert_allclose(mesh.bounds(), [[0, 0, 0], [2, 3, 4]], atol=1e-6)
    assert mesh.albedo.shape == (12,) and np.all((mesh.albedo >= 0) & (mesh.albedo <= 1))


def test_normalize_touches_the_target_box_with_base_on_the_ground():
    box = o3d.geometry.TriangleMesh.create_box(2.0, 3.0, 4.0)
    raw = Mesh(np.asarray(box.vertices, np.float32) + 7, np.asarray(box.triangles, np.int32), np.full(12, 0.5))
    mesh = normalize(raw, size=(15, 15, 8))
    lo, hi = mesh.bounds()
    np.testing.assert_allclose(lo[2], 0.0, atol=1e-5)
    np.testing.assert_allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-5)
    extent = hi - lo
    assert np.all(extent <= np.array([15, 15, 8]) + 1e-4)
    assert np.any(np.isclose(extent, [15, 15, 8], atol=1e-4))  # it touches the box


def test_y_up_conversion_is_a_rotation_that_keeps_handedness():
    box = o3d.geometry.TriangleMesh.create_box(1.0, 2.0, 3.0)
    vertices, triangles = np.asarray(box.vertices), np.asarray(box.triangles)
    for axis in ("y", "x"):
        rotated = convert_up_axis(vertices, axis)
        assert np.isclose(_signed_volume(rotated, triangles), _signed_volume(vertices, triangles))
    np.testing.assert_allclose(np.ptp(convert_up_axis(vertices, "y"), axis=0), [1.0, 3.0, 2.0])  # y became z


def test_clean_drops_degenerate_duplicate_and_nonfinite_faces():
    vertices = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [2, 2, 2], [np.nan, 0, 0]], np.float32)
    triangles = np.array([[0, 1, 2], [2, 1, 0], [0, 0, 1], [0, 1, 4], [0, 1, 9], [0, 1, 3]], np.int32)
    mesh = clean(Mesh(vertices, triangles, np.full(6, 0.5, np.float32)))
    assert mesh.num_triangles == 2  # (0,1,2) once, (0,1,3); the repeat, the degenerate, NaN and bad index go
    assert mesh.info["dropped_duplicate"] == 1 and mesh.info["dropped_nonfinite"] == 1


def test_bad_input_messages_name_the_file(tmp_path):
    with pytest.raises(MeshError, match="missing.obj: no such file"):
        load_mesh(tmp_path / "missing.obj")
    text = tmp_path / "notes.txt"
    text.write_text("hello")
    with pytest.raises(MeshError, match="notes.txt: unknown mesh format"):
        load_mesh(text)
    broken = tmp_path / "broken.ply"
    broken.write_text("this is not a ply file")
    with pytest.raises(MeshError, match="broken.ply"):
        load_mesh(broken)
