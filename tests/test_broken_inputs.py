"""A corpus of broken inputs: meshes, datasets, reports and policy files, each built here in a temporary folder.

Every case ends in one line that names the file and the problem, and costs nothing else: the other inputs of
the same run are processed, and a refused scene leaves no folder and no temporary file. A mesh that loads
with something left out (triangles with a NaN vertex, a missing material library or texture) is built and
says what was left out in one warning line. A mesh with a face index out of range is refused whole, naming
the face (for an OBJ, its line): its other faces are not to be trusted either.

A mesh of more triangles than ``MAX_TRIANGLES`` is refused naming the bound (before it is read, where its header
gives the count); one of 5 M triangles preprocesses within the stated memory (a slow test). Not here: a missing
``sdf.npz`` rebuilt by a rerun (tests/test_preprocess.py); a crafted SB3 zip and a policy file of another
format (tests/test_checkpoint_trust.py).
"""

from __future__ import annotations

import gzip
import json
import os
import shutil
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app
from nbvtai.config import ConfigError
from nbvtai.data import Dataset, DatasetError, PreprocessParams, array_file_sha256, procedural_jobs, run_jobs
from nbvtai.geometry.mesh import MAX_TRIANGLES, PEAK_BYTES_PER_TRIANGLE, MeshError, load_mesh
from nbvtai.policies.learned import load_policy, read_policy_file

runner = CliRunner()
FAST_OPTIONS = ["--points", "500", "--sdf-cell", "1.0", "--sampler", "blue-noise", "--no-progress"]
SMALL = PreprocessParams(points=500, sampler="blue-noise", sdf_cell_m=1.0)
FIXTURES = Path(__file__).parent / "fixtures"
PRETRAINED = Path(__file__).parents[1] / "nbvtai" / "policies" / "pretrained"

# A unit cube: 8 vertices, 12 outward triangles.
CUBE_VERTICES = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=np.float64)
CUBE_TRIANGLES = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1],
                           [2, 3, 7], [2, 7, 6], [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])  # fmt: skip
UV_LINES = ["vt 0 0", "vt 1 0", "vt 1 1"]


def write_obj(path: Path, vertices=CUBE_VERTICES, triangles=CUBE_TRIANGLES, header: str = "", uv: bool = False):
    lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in np.asarray(vertices, dtype=np.float64).tolist()]
    if uv:
        lines += UV_LINES + [f"f {a + 1}/1 {b + 1}/2 {c + 1}/3" for a, b, c in triangles]
    else:
        lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in triangles]
    path.write_text(header + "\n".join(lines) + "\n")
    return path


def write_ply(path: Path, vertices=CUBE_VERTICES, triangles=CUBE_TRIANGLES) -> Path:
    header = (
        f"ply\nformat binary_little_endian 1.0\nelement vertex {len(vertices)}\nproperty float x\nproperty float y\n"
        f"property float z\nelement face {len(triangles)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    faces = b"".join(struct.pack("<B3i", 3, *map(int, face)) for face in triangles)
    path.write_bytes(header.encode() + np.asarray(vertices, "<f4").tobytes() + faces)
    return path


def write_stl(path: Path) -> Path:
    """A binary STL: an 80-byte header, the triangle count, 50 bytes per triangle."""
    body = b"".join(
        struct.pack("<12fH", 0, 0, 0, *CUBE_VERTICES[face].reshape(-1), 0) for face in CUBE_TRIANGLES
    )
    path.write_bytes(b"binary cube".ljust(80, b" ") + struct.pack("<I", len(CUBE_TRIANGLES)) + body)
    return path


def write_glb(path: Path) -> Path:
    """A glTF 2.0 binary: a 12-byte header (magic, version, total length), a JSON chunk and a BIN chunk."""
    positions, indices = CUBE_VERTICES.astype("<f4").tobytes(), CUBE_TRIANGLES.astype("<u4").tobytes()
    gltf = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}], "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"byteLength": len(positions) + len(indices)}],
        "bufferViews": [{"buffer": 0, "byteOffset": 0, "byteLength": len(positions)},
                        {"buffer": 0, "byteOffset": len(positions), "byteLength": len(indices)}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": len(CUBE_VERTICES), "type": "VEC3",
                       "min": CUBE_VERTICES.min(axis=0).tolist(), "max": CUBE_VERTICES.max(axis=0).tolist()},
                      {"bufferView": 1, "componentType": 5125, "count": CUBE_TRIANGLES.size, "type": "SCALAR"}],
    }  # fmt: skip
    text = json.dumps(gltf).encode()
    text += b" " * (-len(text) % 4)
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text
    chunks += struct.pack("<II", len(positions) + len(indices), 0x004E4942) + positions + indices
    path.write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks)
    return path


def truncated(path: Path, keep: int | None = None, cut: int = 30) -> Path:
    """``path`` cut to its first ``keep`` bytes (default: all but the last ``cut``)."""
    data = path.read_bytes()
    path.write_bytes(data[: len(data) - cut if keep is None else keep])
    return path


def nan_vertex(value: float) -> np.ndarray:
    vertices = CUBE_VERTICES.copy()
    vertices[7, 0] = value  # vertex 7 is a corner of 6 of the 12 triangles
    return vertices


# --------------------------------------------------------------------------------------------------------------
# Meshes: one preprocessing run over all of them, good and broken
# --------------------------------------------------------------------------------------------------------------

REFUSED = {
    # name: (write the file into the folder, the reason's expected text after "<path>: ")
    "face_out_of_range.obj": (
        lambda p: write_obj(p, triangles=np.vstack([CUBE_TRIANGLES, [[0, 1, 19]]])),
        "line 21: face index 20 out of range (8 vertices defined before it)",
    ),
    "face_index_zero.obj": (
        lambda p: p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 0 1 2\n"),
        "line 4: face index 0 out of range (3 vertices defined before it)",
    ),
    "face_out_of_range_ply.ply": (
        lambda p: write_ply(p, triangles=np.vstack([CUBE_TRIANGLES, [[0, 1, 20]]])),
        "1 faces use vertices it does not have (face 13 uses vertex 21, the file has 8)",
    ),
    "only_degenerate.obj": (
        lambda p: write_obj(p, triangles=[[0, 0, 1], [1, 1, 2], [0, 1, 0]]),
        "no triangles left after cleaning (all were degenerate or non-finite)",
    ),
    "every_vertex_nan.obj": (
        lambda p: write_obj(p, vertices=np.full((8, 3), np.nan)),
        "no triangles left after cleaning (all were degenerate or non-finite)",
    ),
    "far_from_origin.obj": (  # a metre cube at 1e9 m: float32 has a spacing of 64 m there
        lambda p: write_obj(p, vertices=CUBE_VERTICES + 1e9),
        "no triangles left after cleaning (all were degenerate: coordinates reach 1e+09, where float32 steps by 64; "
        "move the model near the origin)",
    ),
    "truncated_ply.ply": (
        lambda p: truncated(write_ply(p)),
        "truncated PLY (its header gives 8 vertices and 12 faces; 8 and 9 could be read)",
    ),
    "truncated_stl.stl": (
        lambda p: truncated(write_stl(p)),
        "truncated binary STL (its header gives 12 triangles, 684 bytes; the file has 654)",
    ),
    "header_only.stl": (
        lambda p: truncated(write_stl(p), keep=40),
        "truncated binary STL (40 bytes, shorter than its 84-byte header)",
    ),
    "truncated_glb.glb": (
        lambda p: truncated(write_glb(p)),
        "truncated GLB (its header gives",
    ),
    "material_is_a_folder.obj": (
        lambda p: ((p.parent / "folder.mtl").mkdir(), write_obj(p, header="mtllib folder.mtl\nusemtl wall\n")),
        "its material library 'folder.mtl' is a directory, not a file",
    ),
    "empty.ply": (lambda p: p.write_bytes(b""), "empty file"),
    "broken_caf\udce9.obj": (  # a name that is not UTF-8 (the byte 0xE9), in a failure message
        lambda p: p.write_text("v 0 0 0\nf 1 1 1\n"),
        "no triangles left after cleaning (all were degenerate or non-finite)",
    ),
}
"""Inputs refused whole, one line each in the manifest's failed list."""

LOADED = {
    # name: (write the file, the warning's expected text after "<path>: ", or None for none)
    "cube_obj.obj": (write_obj, None),
    "cube_ply.ply": (write_ply, None),
    "cube_stl.stl": (write_stl, None),
    "cube_glb.glb": (write_glb, None),
    "nan_vertex.obj": (
        lambda p: write_obj(p, vertices=nan_vertex(np.nan)),
        "dropped 6 of 12 triangles that use a NaN or infinite vertex",
    ),
    "inf_vertex.ply": (
        lambda p: write_ply(p, vertices=nan_vertex(np.inf)),
        "dropped 6 of 12 triangles that use a NaN or infinite vertex",
    ),
    "huge_coordinates.obj": (lambda p: write_obj(p, vertices=CUBE_VERTICES * 1e9), None),
    "missing_material.obj": (
        lambda p: write_obj(p, header="mtllib nowhere.mtl\nusemtl wall\n"),
        "material library 'nowhere.mtl' not found; loaded without its colours",
    ),
    "missing_texture.obj": (
        lambda p: (
            (p.parent / "missing_texture.mtl").write_text("newmtl wall\nKd 1 1 1\nmap_Kd -s 1 1 1 nowhere.png\n"),
            write_obj(p, header="mtllib missing_texture.mtl\nusemtl wall\n", uv=True),
        ),
        "texture 'nowhere.png' of 'missing_texture.mtl' not found; loaded without it",
    ),
    "texture_is_a_folder.obj": (
        lambda p: (
            (p.parent / "folder.png").mkdir(),
            (p.parent / "texture_is_a_folder.mtl").write_text("newmtl wall\nKd 1 1 1\nmap_Kd folder.png\n"),
            write_obj(p, header="mtllib texture_is_a_folder.mtl\nusemtl wall\n", uv=True),
        ),
        "texture 'folder.png' of 'texture_is_a_folder.mtl' is a directory, not an image; loaded without it",
    ),
    "caf\udce9.obj": (write_obj, None),  # not UTF-8: the scene is 'caf_'
    "n" * 251 + ".obj": (write_obj, None),  # a 255-byte file name, the longest most file systems take
}
"""Inputs built into scenes, with the warning each prints (None: none)."""


def scene_of(file_name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in Path(file_name).stem)


@pytest.fixture(scope="module")
def mesh_run(tmp_path_factory):
    """``nbv preprocess`` of one folder holding every mesh above, a folder symlink back to itself and two file
    symlinks pointing at each other (a loop); returns the folder, the dataset, the CLI result and the manifest."""
    folder = tmp_path_factory.mktemp("broken_meshes")
    for name, (write, _) in {**REFUSED, **LOADED}.items():
        write(folder / name)
    os.symlink(folder, folder / "back_to_the_folder")
    os.symlink(folder / "loop_b.obj", folder / "loop_a.obj")
    os.symlink(folder / "loop_a.obj", folder / "loop_b.obj")
    out = tmp_path_factory.mktemp("broken_meshes_out")
    result = runner.invoke(app, ["preprocess", str(folder), "--out", str(out), "--split", "train=1.0", *FAST_OPTIONS])
    assert result.exit_code == 0, result.output
    return folder, out, result, json.loads((out / "manifest.json").read_text())


@pytest.mark.parametrize("name", sorted(REFUSED))
def test_a_broken_mesh_is_one_line_naming_file_and_problem_and_leaves_no_scene(mesh_run, name):
    folder, out, _, manifest = mesh_run
    failed = {entry["name"]: entry["reason"] for entry in manifest["failed"]}
    reason = failed[scene_of(name)]
    assert reason.startswith(f"{folder / name}: ") and REFUSED[name][1] in reason, reason
    assert "\n" not in reason
    assert not (out / scene_of(name)).exists()  # nothing of the refused scene is left


@pytest.mark.parametrize("name", sorted(LOADED))
def test_a_mesh_with_something_left_out_is_built_and_says_so_in_one_line(mesh_run, name):
    folder, out, result, manifest = mesh_run
    assert scene_of(name) in manifest["scenes"]
    warnings = [line for line in result.output.splitlines() if line.startswith("warning: ")]
    mine = [line for line in warnings if line.startswith(f"warning: {folder / name}: ")]
    expected = LOADED[name][1]
    assert mine == ([] if expected is None else [f"warning: {folder / name}: {expected}"])


def test_the_mesh_run_builds_every_good_input_once_and_leaves_no_temporary_file(mesh_run):
    folder, out, result, manifest = mesh_run
    # The folder symlink back to the folder and the looping file symlinks add no input and stop nothing.
    assert sorted(manifest["scenes"]) == sorted(scene_of(name) for name in LOADED)
    assert len(manifest["failed"]) == len(REFUSED)
    assert sorted(p.name for p in out.iterdir()) == sorted([*manifest["scenes"], "manifest.json"])
    assert not [p for p in out.rglob("*") if ".tmp" in p.name]
    # The dropped faces are counted in meta.json as well; the other half of the cube is kept.
    data = Dataset(out)
    for name in ("nan_vertex", "inf_vertex"):
        assert data.meta(name)["clean"]["dropped_nonfinite"] == 6 and data.meta(name)["counts"]["triangles"] == 6
    # Coordinates of 1e9 m are rescaled to the building box like any other model.
    lo, hi = data.load_mesh("huge_coordinates").bounds()
    np.testing.assert_allclose(hi - lo, [8.0, 8.0, 8.0], atol=1e-4)


def test_a_rerun_of_the_mesh_run_skips_the_built_scenes_and_refuses_the_broken_ones_again(mesh_run):
    folder, out, _, _ = mesh_run
    result = runner.invoke(app, ["preprocess", str(folder), "--out", str(out), "--split", "train=1.0", *FAST_OPTIONS])
    assert result.exit_code == 0, result.output
    manifest = json.loads((out / "manifest.json").read_text())
    assert len(manifest["failed"]) == len(REFUSED) and len(manifest["scenes"]) == len(LOADED)
    assert not [line for line in result.output.splitlines() if line.startswith("warning: ")]  # nothing was loaded


def test_load_mesh_gives_the_same_line_and_its_warnings(tmp_path):
    path = write_obj(tmp_path / "bad.obj", triangles=np.vstack([CUBE_TRIANGLES, [[0, 1, 19]]]))
    with pytest.raises(MeshError) as error:
        load_mesh(path)
    assert str(error.value) == f"{path}: {REFUSED['face_out_of_range.obj'][1]}"
    mesh = load_mesh(write_obj(tmp_path / "nan.obj", vertices=nan_vertex(np.nan)))
    assert mesh.num_triangles == 6
    assert mesh.info["warnings"] == [f"{tmp_path / 'nan.obj'}: {LOADED['nan_vertex.obj'][1]}"]


@pytest.mark.parametrize("write", [write_obj, write_ply, write_stl], ids=["obj", "ply", "stl"])
def test_a_mesh_of_more_triangles_than_the_bound_is_refused_naming_it(tmp_path, write):
    path = write(tmp_path / f"cube.{write.__name__.removeprefix('write_')}")
    assert load_mesh(path, max_triangles=12).num_triangles == 12
    with pytest.raises(MeshError) as error:
        load_mesh(path, max_triangles=11)
    declared = "" if path.suffix == ".obj" else " (its header)"  # an OBJ is counted once read
    assert str(error.value) == (
        f"{path}: 12 triangles{declared}, more than the 11 a mesh may have (MAX_TRIANGLES, about 0.0 GB of memory "
        "to preprocess); simplify it first"
    )


def test_a_ply_whose_header_declares_too_many_faces_is_refused_before_it_is_read(tmp_path):
    """The header's count decides: the file is not read (it would be refused as truncated after reading)."""
    path = write_ply(tmp_path / "huge.ply")
    path.write_bytes(path.read_bytes().replace(b"element face 12", f"element face {MAX_TRIANGLES + 1}".encode()))
    with pytest.raises(MeshError, match=rf"{MAX_TRIANGLES + 1:,} triangles \(its header\), more than the "
                       rf"{MAX_TRIANGLES:,} a mesh may have \(MAX_TRIANGLES, about 6\.0 GB"):  # fmt: skip
        load_mesh(path)


FIVE_MILLION_CHILD = """
import resource, sys
from nbvtai.data import PreprocessParams, file_jobs, process_scene
job = file_jobs([sys.argv[1]], split="train=1.0")[0]
result = process_scene(job, sys.argv[2], PreprocessParams())
print(result.status, result.reason, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024)
"""


@pytest.mark.slow  # minutes: a 5 M-triangle mesh cleaned, sampled and given a distance field
def test_a_mesh_of_five_million_triangles_preprocesses_within_the_stated_memory(tmp_path):
    cells = 1581  # a height field of 1581 x 1581 cells, two triangles each: 4,999,122 triangles
    axis = np.linspace(0.0, 10.0, cells + 1)
    x, y = np.meshgrid(axis, axis, indexing="ij")
    vertices = np.stack([x, y, 2.0 + 0.5 * np.sin(x) * np.cos(y)], axis=-1).reshape(-1, 3)
    corner = (np.arange(cells)[:, None] * (cells + 1) + np.arange(cells)[None, :]).reshape(-1)
    triangles = np.concatenate([np.stack([corner, corner + cells + 1, corner + cells + 2], axis=1),
                                np.stack([corner, corner + cells + 2, corner + 1], axis=1)])  # fmt: skip
    faces = np.zeros(len(triangles), dtype=[("count", "u1"), ("corners", "<i4", (3,))])
    faces["count"], faces["corners"] = 3, triangles
    path = tmp_path / "five_million.ply"
    header = (
        f"ply\nformat binary_little_endian 1.0\nelement vertex {len(vertices)}\nproperty float x\nproperty float y\n"
        f"property float z\nelement face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    path.write_bytes(header.encode() + vertices.astype("<f4").tobytes() + faces.tobytes())
    assert len(faces) == 4_999_122
    result = subprocess.run([sys.executable, "-c", FIVE_MILLION_CHILD, str(path), str(tmp_path / "dataset")],
                            capture_output=True, text=True, timeout=3600)  # fmt: skip
    assert result.returncode == 0, result.stderr[-4000:]
    status, *_, peak_bytes = result.stdout.split()
    assert status == "done", result.stdout
    assert int(peak_bytes) < len(faces) * PEAK_BYTES_PER_TRIANGLE
    mesh = load_mesh(tmp_path / "dataset" / "five_million" / "mesh.npz", normalize=False)
    assert mesh.num_triangles == len(faces)  # none degenerate, none repeated: cleaning keeps them all


# --------------------------------------------------------------------------------------------------------------
# Datasets
# --------------------------------------------------------------------------------------------------------------

JOBS = procedural_jobs(2, 1, seed=3)


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dataset")
    report = run_jobs(JOBS, out, SMALL, progress=False)
    assert report.count("done") == 3
    return out


@pytest.fixture
def dataset(built, tmp_path) -> Path:
    """A copy of the small dataset (mtimes kept, so that its recorded hashes stay valid) to break."""
    copy = tmp_path / "dataset"
    shutil.copytree(built, copy, symlinks=True)
    return copy


def first_scene(path: Path) -> str:
    return Dataset(path).scenes("train")[0]


def test_a_scene_missing_its_distance_field_names_the_scene_and_the_file(dataset):
    name = first_scene(dataset)
    (dataset / name / "sdf.npz").unlink()
    expected = f"{dataset / name / 'sdf.npz'}: missing (scene {name!r}); rerun nbv preprocess to rebuild the scene"
    with pytest.raises(DatasetError) as error:
        Dataset(dataset).sdf(name)
    assert str(error.value) == expected
    with pytest.raises(DatasetError, match="sdf.npz: missing"):
        Dataset(dataset).content_sha256()


def test_nbv_eval_on_a_broken_dataset_names_the_scene_and_the_file(dataset, tmp_path):
    name = first_scene(dataset)
    (dataset / name / "sdf.npz").unlink()
    report = tmp_path / "r.json"
    args = ["eval", "--policy", "uniform-hemisphere", "--dataset", str(dataset), "--split", "train", "--views", "2"]
    result = runner.invoke(app, [*args, "--out", str(report)])
    assert result.exit_code == 2
    line = f"error: {dataset / name / 'sdf.npz'}: missing (scene {name!r}); rerun nbv preprocess to rebuild the scene"
    assert line in result.output.splitlines(), result.output
    assert not report.exists() and not list(tmp_path.glob("r.*"))


@pytest.mark.parametrize("file", ["mesh.npz", "gt_points.npy", "sdf.npz"])
def test_a_truncated_array_file_is_named_and_rebuilt_by_a_rerun(dataset, file):
    name = first_scene(dataset)
    before = Dataset(dataset).content_sha256()
    path = truncated(dataset / name / file, cut=100)
    read = {"mesh.npz": Dataset.load_mesh, "gt_points.npy": Dataset.gt_points, "sdf.npz": Dataset.sdf}[file]
    with pytest.raises(DatasetError) as error:
        read(Dataset(dataset), name)
    message = str(error.value)
    assert message.startswith(f"{path}: unreadable (scene {name!r}, ") and "\n" not in message
    assert message.endswith("rerun nbv preprocess to rebuild the scene")
    # The rerun finds the damage (the file no longer holds what meta.json records) and rebuilds that scene only.
    report = run_jobs(JOBS, dataset, SMALL, progress=False)
    assert {r.name: r.status for r in report.results} == {j.name: "done" if j.name == name else "skipped" for j in JOBS}
    assert Dataset(dataset).content_sha256() == before


def test_a_meta_json_whose_hash_no_longer_matches_its_file_is_rebuilt_by_a_rerun(dataset):
    name = first_scene(dataset)
    before = Dataset(dataset).content_sha256()
    meta_path = dataset / name / "meta.json"
    meta = json.loads(meta_path.read_text())
    meta["arrays"]["gt_points.npy"]["sha256"] = "0" * 64  # the recorded hash of a file that did not change
    meta_path.write_text(json.dumps(meta))
    # A changed file of another scene, of the same size: its recorded hash no longer matches either.
    other = Dataset(dataset).scenes("train")[1]
    points = np.load(dataset / other / "gt_points.npy")
    np.save(dataset / other / "gt_points.npy", points[::-1])
    report = run_jobs(JOBS, dataset, SMALL, progress=False)
    assert sorted(r.name for r in report.results if r.status == "done") == sorted([name, other])
    data = Dataset(dataset)
    for scene in (name, other):
        assert data.meta(scene)["arrays"]["gt_points.npy"]["sha256"] == array_file_sha256(
            dataset / scene / "gt_points.npy"
        )
    assert data.content_sha256() == before


def test_a_missing_or_truncated_manifest_is_named(dataset, tmp_path):
    manifest = dataset / "manifest.json"
    truncated(manifest, cut=40)
    with pytest.raises(DatasetError, match=f"^{manifest}: unreadable or not JSON"):
        Dataset(dataset)
    manifest.unlink()
    with pytest.raises(DatasetError) as error:
        Dataset(dataset)
    assert str(error.value) == f"{manifest}: missing (is preprocessing finished? rerun nbv preprocess)"
    args = ["eval", "--policy", "uniform-hemisphere", "--dataset", str(dataset), "--out", str(tmp_path / "r.json")]
    result = runner.invoke(app, args)
    assert result.exit_code == 2 and f"error: {error.value}" in result.output.splitlines()


@pytest.mark.parametrize("bad", ["..", "../elsewhere", "a/b", "/etc", "."])
@pytest.mark.parametrize("where", ["scenes", "splits"])
def test_a_manifest_scene_name_that_is_a_path_is_refused(dataset, bad, where):
    path = dataset / "manifest.json"
    manifest = json.loads(path.read_text())
    if where == "scenes":
        manifest["scenes"][bad] = next(iter(manifest["scenes"].values()))
    else:
        manifest["splits"]["train"].append(bad)
    path.write_text(json.dumps(manifest))
    with pytest.raises(DatasetError) as error:
        Dataset(dataset)
    assert str(error.value) == (
        f"{path}: scene name {bad!r} is not a plain folder name (letters, digits, '-', '_', '.'); refused"
    )


def test_a_meta_json_scene_name_that_is_a_path_is_refused(dataset):
    name = first_scene(dataset)
    path = dataset / name / "meta.json"
    meta = json.loads(path.read_text())
    meta["name"] = "../" + name
    path.write_text(json.dumps(meta))
    with pytest.raises(DatasetError) as error:
        Dataset(dataset).meta(name)
    assert str(error.value) == f"{path}: scene name {'../' + name!r} is not a plain folder name; refused"


def test_a_symlink_out_of_the_dataset_is_refused(dataset, tmp_path):
    name, other = Dataset(dataset).scenes("train")[:2]
    outside = tmp_path / "outside"
    outside.mkdir()
    shutil.copy(dataset / name / "gt_points.npy", outside / "gt_points.npy")
    link = dataset / name / "gt_points.npy"
    link.unlink()
    link.symlink_to(outside / "gt_points.npy")
    with pytest.raises(DatasetError) as error:
        Dataset(dataset).gt_points(name)
    assert str(error.value) == f"{link}: a symlink to {outside / 'gt_points.npy'}, outside the dataset " \
        f"{dataset.resolve()}; refused"  # fmt: skip
    # The whole scene folder as a symlink to a copy elsewhere: refused as well.
    shutil.move(dataset / other, outside / other)
    (dataset / other).symlink_to(outside / other)
    with pytest.raises(DatasetError, match=f"^{dataset / other / 'sdf.npz'}: a symlink to .*outside the dataset"):
        Dataset(dataset).sdf(other)
    # A symlink inside the dataset is its own business.
    third = Dataset(dataset).scenes("test")[0]
    (dataset / third / "sdf.npz").rename(dataset / "kept_sdf.npz")
    (dataset / third / "sdf.npz").symlink_to(dataset / "kept_sdf.npz")
    assert Dataset(dataset).sdf(third)[2] == 1.0


# --------------------------------------------------------------------------------------------------------------
# Reports and policies
# --------------------------------------------------------------------------------------------------------------


@pytest.fixture
def report_copy(tmp_path) -> Path:
    """A copy of a fixture report and its episodes."""
    for name in ("uniform-hemisphere.json", "uniform-hemisphere.csv.gz"):
        shutil.copy(FIXTURES / "reports" / name, tmp_path / name)
    return tmp_path / "uniform-hemisphere.json"


@pytest.mark.parametrize("command", ["table", "plot-coverage"])
def test_a_truncated_report_is_one_line_and_writes_nothing(report_copy, command):
    picture = report_copy.parent / "coverage.png"
    extra = ["--out", str(picture)] if command == "plot-coverage" else []
    assert runner.invoke(app, [command, str(report_copy), *extra]).exit_code == 0  # the intact copy is read
    picture.unlink(missing_ok=True)
    truncated(report_copy, keep=report_copy.stat().st_size // 2)
    result = runner.invoke(app, [command, str(report_copy), *extra])
    assert result.exit_code == 2
    (line,) = [line for line in result.output.splitlines() if line.strip()]
    assert line.startswith(f"error: {report_copy}: not a JSON report (")
    assert not picture.exists()


@pytest.mark.parametrize("command", ["table", "plot-coverage"])
def test_a_truncated_episode_table_is_one_line(report_copy, command):
    episodes = report_copy.with_name("uniform-hemisphere.csv.gz")
    truncated(episodes, cut=20)
    extra = ["--out", str(report_copy.parent / "coverage.png")] if command == "plot-coverage" else []
    result = runner.invoke(app, [command, str(report_copy), *extra])
    assert result.exit_code == 2
    (line,) = [line for line in result.output.splitlines() if line.strip()]
    assert line.startswith(f"error: {episodes}: not a complete gzip file (")
    with pytest.raises(EOFError):  # the reference: the file really is cut short
        gzip.decompress(episodes.read_bytes())


def safetensors_file(path: Path, header: dict, length: int | None = None, data: bytes = b"") -> Path:
    """A file in the safetensors layout: the header length (``length``, default the header's own), header, data."""
    text = json.dumps(header).encode()
    path.write_bytes(struct.pack("<Q", len(text) if length is None else length) + text + data)
    return path


ABSURD_HEADERS = {
    "header_length": (lambda p: safetensors_file(p, {}, length=1 << 62),
                      "its header claims 4611686018427387904 bytes, the file has 2 after the length"),
    "tensor_size": (lambda p: safetensors_file(p, {"policy/w": {"dtype": "F32", "shape": [1 << 40, 1 << 40],
                                                                 "data_offsets": [0, 1 << 82]}}, data=b"\0" * 16),
                    "tensor 'policy/w' claims 4835703278458516698824704 bytes at offsets 0..4835703278458516698824704; "
                    "the file holds 16 bytes of tensors"),
    "offsets_past_the_end": (lambda p: safetensors_file(p, {"policy/w": {"dtype": "F32", "shape": [8],
                                                                          "data_offsets": [0, 32]}}, data=b"\0" * 16),
                             "tensor 'policy/w' claims 32 bytes at offsets 0..32; the file holds 16 bytes of tensors"),
    "no_length": (lambda p: p.write_bytes(b"\x01\x02"), "2 bytes, shorter than the 8-byte header length"),
}  # fmt: skip


@pytest.mark.parametrize("case", sorted(ABSURD_HEADERS))
def test_a_safetensors_header_claiming_absurd_sizes_is_refused_before_reading_tensors(tmp_path, monkeypatch, case):
    import safetensors

    def never(*args, **kwargs):
        raise AssertionError("the tensors were opened")

    monkeypatch.setattr(safetensors, "safe_open", never)  # refused by the header check alone
    write, expected = ABSURD_HEADERS[case]
    path = tmp_path / "absurd.safetensors"
    write(path)
    with pytest.raises(ValueError) as error:
        read_policy_file(path)
    assert str(error.value) == f"{path}: not a safetensors policy file ({expected})"
    with pytest.raises(ValueError, match=f"^{path}: not a safetensors policy file"):
        load_policy(path)


def test_a_policy_yaml_with_an_unknown_key_names_the_key_and_the_file(tmp_path):
    policy = tmp_path / "mine.safetensors"
    shutil.copy(PRETRAINED / "scan_rl_cpu.safetensors", policy)
    config = tmp_path / "mine.yaml"
    config.write_text((PRETRAINED / "scan_rl_cpu.yaml").read_text() + "\nlearning_rat: 0.1\n")
    with pytest.raises(ConfigError) as error:
        load_policy(policy)
    assert "unknown key 'learning_rat'" in str(error.value) and str(config) in str(error.value)
    assert "\n" not in str(error.value)
