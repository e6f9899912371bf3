"""One scene of a dataset: load or generate the mesh, sample the ground truth, write the scene's folder.

Every file is written to a temporary name and renamed when complete; ``meta.json`` comes last, so a
scene is complete exactly when its ``meta.json`` exists and records the current parameters.
"""

from __future__ import annotations

import errno
import hashlib
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from nbvtai.data.inputs import SceneJob
from nbvtai.data.params import (
    ARRAY_FILES,
    FORMAT_VERSION,
    SCENE_FILES,
    PreprocessError,
    PreprocessParams,
    read_json,
    stored_parameters,
)
from nbvtai.files import write_atomically, write_json_atomically, write_npz_atomically
from nbvtai.geometry import procedural
from nbvtai.geometry.cells import DEFAULT_COVERAGE_ORIGIN_M
from nbvtai.geometry.mesh import BUILDING_SIZE_M, Mesh, MeshError, clean, load_mesh, normalize
from nbvtai.geometry.sampling import distance_field, sample_points, visible_surface, voxelize
from nbvtai.geometry.visibility import seen_from_poses

DISK_FULL_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})
"""The errors of a write that the disk refuses (no space left, quota exceeded, file larger than allowed): they stop
the run, since every scene after would fail alike."""
STALE_FILES = ("gt_voxels.npz",)
"""Files that earlier versions wrote into a scene and that a rebuilt scene no longer has (nothing reads them)."""


class DiskFullError(PreprocessError):
    """A file of the dataset could not be written for want of space (:data:`DISK_FULL_ERRNOS`)."""


def disk_full_error(path: Path, error: BaseException) -> DiskFullError | None:
    """The one-line error of a write of ``path`` that the disk refused, or None for any other error."""
    if not isinstance(error, OSError) or error.errno not in DISK_FULL_ERRNOS:
        return None
    return DiskFullError(
        f"{path}: no space to write it ({error.strerror}: disk full or file too large); the scenes written before "
        "are kept, and nbv preprocess run again once there is space goes on from there"
    )


@dataclass
class SceneResult:
    """Outcome of one scene."""

    name: str
    split: str
    source: str
    status: str
    """'done', 'skipped' or 'failed'."""
    reason: str = ""
    seconds: float = 0.0
    warnings: tuple[str, ...] = ()
    """What loading the input left out, one line each naming the file (``Mesh.info["warnings"]``): triangles with
    a NaN or infinite vertex, a missing material library or texture."""


def array_file_sha256(path: str | Path) -> str:
    """SHA-256 of the arrays in a ``.npy`` or ``.npz`` file: each array's name, dtype, shape and bytes.

    The arrays are hashed rather than the file's bytes because an ``.npz`` is a zip archive whose
    members carry the time they were written: two identical scenes written a second apart differ as files.
    """
    digest = hashlib.sha256()
    loaded = np.load(path, allow_pickle=False)
    if isinstance(loaded, np.ndarray):
        arrays = {"": loaded}
    else:
        with loaded:
            arrays = {k: loaded[k] for k in sorted(loaded.files)}
    for key, array in arrays.items():
        digest.update(f"{key}|{array.dtype.str}|{array.shape}|".encode())
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


def array_file_record(path: Path) -> dict[str, Any]:
    """What meta.json records of an array file: its :func:`array_file_sha256`, size in bytes and mtime."""
    stat = path.stat()
    return {"sha256": array_file_sha256(path), "bytes": stat.st_size, "mtime_ns": stat.st_mtime_ns}


def recorded_sha256(path: Path, record: dict[str, Any] | None) -> str:
    """The array file's hash: the recorded one while size and mtime still match the record, else (no record,
    or a file changed or copied since) computed from the file, in a few milliseconds."""
    stat = path.stat()
    if record and record.get("bytes") == stat.st_size and record.get("mtime_ns") == stat.st_mtime_ns:
        return str(record["sha256"])
    return array_file_sha256(path)


def meta_matches(meta: Any, params: PreprocessParams) -> bool:
    """True when a scene's parsed meta.json records these parameters (a meta.json that predates a parameter
    records its :data:`~nbvtai.data.params.EARLIER_PARAMETERS` value)."""
    stored = meta.get("parameters") if isinstance(meta, dict) else None
    return isinstance(stored, dict) and stored_parameters(stored) == params.to_dict()


def arrays_match(scene_dir: Path, records: Any) -> bool:
    """True when every array file of the scene is there, a plain file inside ``scene_dir`` (no symlink), and holds
    the arrays whose hashes ``records`` (meta.json's ``arrays``) gives; a file that cannot be read (truncated)
    does not match. Each file is hashed (a few milliseconds), so a scene damaged since it was written is found."""
    if not isinstance(records, dict):
        return False
    for name in ARRAY_FILES:
        path, record = scene_dir / name, records.get(name)
        if not isinstance(record, dict) or path.is_symlink() or not path.is_file():
            return False
        try:
            if array_file_sha256(path) != record.get("sha256"):
                return False
        except Exception:  # numpy and zipfile raise many kinds on a damaged file: it is rebuilt
            return False
    return True


def scene_is_complete(scene_dir: Path, params: PreprocessParams, input_hash: str) -> bool:
    """True when ``meta.json`` exists, matches the parameters and the input, records its GT voxel lattice, and
    every array file is there with the content its hash in meta.json records (:func:`arrays_match`). A scene
    that fails any of these is rebuilt."""
    meta = read_json(scene_dir / "meta.json")
    if not isinstance(meta, dict):
        return False
    return (
        meta.get("format_version") == FORMAT_VERSION
        and meta_matches(meta, params)
        and meta.get("input_hash") == input_hash
        and "gt_voxel_origin_m" in meta
        and arrays_match(scene_dir, meta.get("arrays"))
    )


def _gt_voxel_count(points: np.ndarray, params: PreprocessParams) -> int:
    """The coverage denominator: the GT voxels as the coverage tracker counts them, at ``params.voxel_m``."""
    return int(len(voxelize(points, params.voxel_m)))


def _load_job_mesh(job: SceneJob, params: PreprocessParams) -> Mesh:
    if job.path is not None:
        mesh = load_mesh(job.path, up_axis=params.up_axis, normalize=True, size=params.size_m)
        mesh.name = job.name
        return mesh
    mesh = clean(procedural.generate(job.spec))  # type: ignore[arg-type]
    if mesh.num_triangles == 0:
        raise MeshError(f"{job.source}: the generator produced no triangles")
    size = params.size_m
    if isinstance(job.spec, (procedural.ObjectSpec, procedural.ShapeSpec)):
        # An object's size belongs to its category (a 3 m crate, a 14 m bridge), a random shape's to its seed: the
        # building box is mapped onto the target box, so they keep their sizes relative to it, not each touching it.
        lo, hi = mesh.bounds()
        ratio = min(target / box for target, box in zip(params.size_m, BUILDING_SIZE_M))
        size = tuple(float(v) * ratio for v in hi - lo)
    return normalize(mesh, up_axis="z", size=size)


def remove_leftovers(scene_dir: Path) -> None:
    """Remove what would let a half-rebuilt folder look complete or stale: meta.json first, then old files."""
    (scene_dir / "meta.json").unlink(missing_ok=True)
    for stale in [*scene_dir.glob(".*.tmp*"), *scene_dir.glob("*.tmp.npz")]:  # left by a killed run
        stale.unlink(missing_ok=True)
    for name in STALE_FILES:
        (scene_dir / name).unlink(missing_ok=True)


def remove_failed_scene(scene_dir: Path) -> None:
    """Remove what a failed build left in ``scene_dir`` (its files, temporaries, and the folder when nothing else
    is in it): a failed scene leaves no folder that looks like a scene."""
    if not scene_dir.is_dir():
        return
    remove_leftovers(scene_dir)
    for name in SCENE_FILES:
        (scene_dir / name).unlink(missing_ok=True)
    if not any(scene_dir.iterdir()):
        scene_dir.rmdir()


def skip_or_hash(job: SceneJob, out_dir: str | Path, params: PreprocessParams) -> tuple[SceneResult | None, str]:
    """What a job needs before any work: ``(result, "")`` when none is left (a 'skipped' result for a complete
    scene, a 'failed' one for an unreadable input), else ``(None, input hash)``. The input file is read once,
    here."""
    start = time.perf_counter()
    scene_dir = Path(out_dir) / job.name
    try:
        input_hash = job.input_hash()
    except OSError as error:
        return SceneResult(job.name, job.split, job.source, "failed", f"{job.source}: unreadable ({error})"), ""
    if scene_is_complete(scene_dir, params, input_hash):
        return SceneResult(job.name, job.split, job.source, "skipped", seconds=time.perf_counter() - start), ""
    return None, input_hash


def process_scene(job: SceneJob, out_dir: str | Path, params: PreprocessParams) -> SceneResult:
    """Preprocess one scene into ``out_dir/<name>/`` unless it is already complete; never raises for bad input."""
    start = time.perf_counter()
    scene_dir = Path(out_dir) / job.name
    finished, input_hash = skip_or_hash(job, out_dir, params)
    if finished is not None:
        return finished
    writing = scene_dir  # the file being written, named by a disk-full error
    try:
        scene_dir.mkdir(parents=True, exist_ok=True)
        remove_leftovers(scene_dir)
        timings: dict[str, float] = {}
        t = time.perf_counter()
        mesh = _load_job_mesh(job, params)
        timings["load_s"] = time.perf_counter() - t
        t = time.perf_counter()
        visible, left_out = visible_surface(mesh)
        if visible.num_triangles == 0:
            raise MeshError(f"{job.source}: no surface above the ground to sample")
        points = sample_points(visible, params.points, params.sampler, seed=params.seed)
        timings["sample_s"] = time.perf_counter() - t
        hidden = None
        if params.gt == "visible":
            t = time.perf_counter()
            seen = seen_from_poses(mesh, points, params.visibility_rays, seed=params.seed)
            hidden, points = int((~seen).sum()), points[seen]
            timings["visibility_s"] = time.perf_counter() - t
            if len(points) == 0:
                raise MeshError(f"{job.source}: no ground-truth point is visible from the workspace")
        t = time.perf_counter()
        gt_voxels = _gt_voxel_count(points, params)
        timings["voxelize_s"] = time.perf_counter() - t
        t = time.perf_counter()
        field_ = distance_field(mesh, params.sdf_cell_m, params.sdf_margin_m)
        timings["sdf_s"] = time.perf_counter() - t
        t = time.perf_counter()
        writing = scene_dir / "mesh.npz"
        mesh.save(writing)
        writing = scene_dir / "gt_points.npy"
        write_atomically(writing, lambda tmp: np.save(tmp, points.astype(np.float32)))
        distance = field_.values.astype(np.float16)
        writing = scene_dir / "sdf.npz"
        write_npz_atomically(
            writing, {"distance": distance, "origin": field_.origin, "cell_m": np.float32(field_.cell_m)}
        )
        timings["write_s"] = time.perf_counter() - t
        bounds = mesh.bounds()
        meta = {
            "format_version": FORMAT_VERSION,
            "name": job.name,
            "split": job.split,
            "source": job.source,
            "input_hash": input_hash,
            "content_hash": mesh.content_hash(),
            "arrays": {name: array_file_record(scene_dir / name) for name in ARRAY_FILES},
            "scale": float(mesh.info.get("scale", 1.0)),
            "offset_m": mesh.info.get("offset_m"),
            "bounds_m": bounds.tolist(),
            "counts": {
                "vertices": int(len(mesh.vertices)),
                "triangles": int(mesh.num_triangles),
                "gt_points": int(len(points)),
                **({} if hidden is None else {"gt_hidden_points": hidden}),
                "gt_voxels": gt_voxels,
                "sdf_shape": list(field_.values.shape),
            },
            "gt_voxel_origin_m": [DEFAULT_COVERAGE_ORIGIN_M] * 3,
            "left_out_area_fraction": left_out,
            "clean": {k: mesh.info[k] for k in ("dropped_nonfinite", "dropped_degenerate", "dropped_duplicate")},
            "generator": {k: v for k, v in mesh.info.items() if k in procedural.GENERATOR_INFO_KEYS}
            if job.spec is not None
            else None,
            "parameters": params.to_dict(),
            "timings_s": {k: round(v, 4) for k, v in timings.items()},
        }
        writing = scene_dir / "meta.json"
        write_json_atomically(writing, meta)
    except Exception as error:  # one bad scene must not stop the others; the reason goes to the manifest
        full = disk_full_error(writing, error)
        if full is not None:  # nor would a full disk let the others be written: the run stops here
            remove_failed_scene(scene_dir)
            raise full from error
        if isinstance(error, MeshError):
            reason = str(error)
        else:
            text = str(error).strip()
            reason = f"{job.source}: {type(error).__name__}: {text.splitlines()[0] if text else ''}"
        remove_failed_scene(scene_dir)
        return SceneResult(job.name, job.split, job.source, "failed", reason, time.perf_counter() - start)
    warnings = tuple(mesh.info.get("warnings", ()))
    return SceneResult(job.name, job.split, job.source, "done", seconds=time.perf_counter() - start, warnings=warnings)
