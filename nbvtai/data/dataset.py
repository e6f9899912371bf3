"""Reading a preprocessed dataset folder (layout in :mod:`nbvtai.data.pipeline`)."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from nbvtai.data.inputs import is_scene_name
from nbvtai.data.params import (
    ARRAY_FILES,
    FORMAT_VERSION,
    DatasetError,
    hashed_parameters,
    read_json,
    stored_parameters,
)
from nbvtai.data.scene import recorded_sha256
from nbvtai.geometry.cells import DEFAULT_COVERAGE_ORIGIN_M
from nbvtai.geometry.mesh import Mesh, load_mesh
from nbvtai.geometry.sampling import voxelize

_Read = TypeVar("_Read")
REBUILD_HINT = "rerun nbv preprocess to rebuild the scene"
"""What a message about a scene's missing or broken file tells the user to do (a rerun rebuilds such a scene)."""


class Dataset:
    """Read a preprocessed dataset folder.

    Example::

        data = Dataset("data/default")
        for name in data.scenes("train"):
            mesh = data.load_mesh(name)
            points = data.gt_points(name)              # (N, 3) float32 metres
            values, origin, cell_m = data.sdf(name)    # as CollisionChecker takes it
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.is_dir():
            raise DatasetError(f"{self.path}: no such dataset folder (build one with `nbv preprocess`)")
        manifest_path = self.path / "manifest.json"
        if not manifest_path.is_file():
            raise DatasetError(f"{manifest_path}: missing (is preprocessing finished? rerun nbv preprocess)")
        manifest = read_json(manifest_path)
        if not isinstance(manifest, dict):
            raise DatasetError(f"{manifest_path}: unreadable or not JSON (rerun nbv preprocess to rewrite it)")
        if manifest.get("format_version") != FORMAT_VERSION:
            raise DatasetError(
                f"{self.path}: dataset format {manifest.get('format_version')} is not {FORMAT_VERSION}; rerun it"
            )
        _check_scene_names(manifest_path, manifest)
        self.manifest: dict[str, Any] = manifest
        self._root = self.path.resolve()
        self._content_sha256: str | None = None

    @property
    def parameters(self) -> dict[str, Any]:
        """The preprocessing parameters (points, voxel_m, sdf_cell_m, sampler, gt, ...); a dataset built before a
        parameter existed has its earlier value (:func:`nbvtai.data.params.stored_parameters`)."""
        return stored_parameters(self.manifest["parameters"])

    @property
    def gt(self) -> str:
        """The ground truth the dataset was built with: 'all' (every sampled surface point) or 'visible'."""
        return str(self.parameters["gt"])

    @property
    def splits(self) -> list[str]:
        """Names of the dataset's splits, sorted."""
        return sorted(self.manifest["splits"])

    def scenes(self, split: str | None = None) -> list[str]:
        """Scene names of a split (sorted), or of all splits when ``split`` is None."""
        if split is None:
            return sorted(self.manifest["scenes"])
        names = self.manifest["splits"].get(split, [])
        if not names:
            raise DatasetError(f"{self.path}: split {split!r} is empty or missing (splits: {', '.join(self.splits)})")
        return list(names)

    def _scene_dir(self, name: str) -> Path:
        if name not in self.manifest["scenes"]:
            raise DatasetError(f"{self.path}: no scene {name!r} in the manifest")
        return self.path / name

    def _scene_file(self, name: str, file: str) -> Path:
        """The path of a scene's file, refused when it is missing or (through a symlink of the file or of the
        scene's folder) lies outside the dataset folder: a dataset from elsewhere must not read other files."""
        path = self._scene_dir(name) / file
        try:
            target = path.resolve()
        except (OSError, RuntimeError) as error:  # a symlink loop
            raise DatasetError(f"{path}: cannot be resolved ({error}); refused") from error
        if not target.is_relative_to(self._root):
            raise DatasetError(f"{path}: a symlink to {target}, outside the dataset {self._root}; refused")
        if not path.is_file():
            raise DatasetError(f"{path}: missing (scene {name!r}); {REBUILD_HINT}")
        return path

    def _read(self, name: str, file: str, read: Callable[[Path], _Read]) -> _Read:
        """``read(path)`` of a scene's file, any failure as one DatasetError naming the file and the scene."""
        path = self._scene_file(name, file)
        try:
            return read(path)
        except DatasetError:
            raise
        except Exception as error:  # numpy, zipfile and the mesh reader raise many kinds on a damaged file
            text = str(error).strip().splitlines()[0] if str(error).strip() else ""
            reason = f"{type(error).__name__}: {text}" if text else type(error).__name__
            raise DatasetError(f"{path}: unreadable (scene {name!r}, {reason}); {REBUILD_HINT}") from error

    def meta(self, name: str) -> dict[str, Any]:
        """The scene's meta.json."""
        path = self._scene_file(name, "meta.json")
        meta = read_json(path)
        if not isinstance(meta, dict):
            raise DatasetError(f"{path}: unreadable or not JSON (scene {name!r}); {REBUILD_HINT}")
        if "name" in meta and not is_scene_name(meta["name"]):
            raise DatasetError(f"{path}: scene name {meta['name']!r} is not a plain folder name; refused")
        return meta

    def load_mesh(self, name: str) -> Mesh:
        """The cleaned, rescaled mesh (metres, base on z = 0)."""
        mesh = self._read(name, "mesh.npz", lambda path: load_mesh(path, normalize=False))
        mesh.name = name
        return mesh

    def gt_points(self, name: str) -> np.ndarray:
        """(N, 3) float32 ground-truth surface points in metres."""
        return self._read(name, "gt_points.npy", lambda path: np.load(path, allow_pickle=False))

    def gt_voxels(self, name: str) -> tuple[np.ndarray, np.ndarray, float]:
        """Ground-truth voxel keys (K, 3) int32, the lattice origin (3,) metres, and the voxel size in metres.

        The voxels of the GT points at the dataset's ``voxel_m`` on the coverage tracker's lattice, so
        that K is the tracker's coverage denominator for this scene at that voxel size.
        """
        voxel_m = float(self.parameters["voxel_m"])
        return voxelize(self.gt_points(name), voxel_m), np.full(3, DEFAULT_COVERAGE_ORIGIN_M), voxel_m

    def sdf(self, name: str) -> tuple[np.ndarray, np.ndarray, float]:
        """Distance field: values (X, Y, Z) float32 metres at cell centres, origin (3,) metres, cell size metres."""

        def read(path: Path) -> tuple[np.ndarray, np.ndarray, float]:
            with np.load(path, allow_pickle=False) as data:
                return data["distance"].astype(np.float32), data["origin"].astype(np.float32), float(data["cell_m"])

        return self._read(name, "sdf.npz", read)

    def array_sha256(self, name: str) -> dict[str, str]:
        """Content hash of each of the scene's array files (see :func:`nbvtai.data.scene.array_file_sha256`)."""
        records = self.meta(name).get("arrays") or {}
        return {
            file: self._read(name, file, lambda path, file=file: recorded_sha256(path, records.get(file)))
            for file in ARRAY_FILES
        }

    def content_sha256(self) -> str:
        """SHA-256 of what the dataset holds: format, parameters, splits and every scene's array hashes.

        Unlike manifest.json's bytes it ignores when and how fast the dataset was built, so a rerun of
        ``nbv preprocess`` that skips every scene leaves it unchanged; a changed scene file changes it.
        """
        if self._content_sha256 is None:
            content = {
                "format_version": self.manifest["format_version"],
                "parameters": hashed_parameters(self.parameters),
                "splits": self.manifest["splits"],
                "scenes": {name: self.array_sha256(name) for name in self.scenes()},
            }
            self._content_sha256 = hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()
        return self._content_sha256

    def __len__(self) -> int:
        return len(self.manifest["scenes"])

    def __repr__(self) -> str:
        counts = ", ".join(f"{k}: {len(v)}" for k, v in self.manifest["splits"].items())
        return f"Dataset({str(self.path)!r}, {counts})"


def parse_source(text: str) -> tuple[str, str]:
    """``DATASET:SPLIT`` as (dataset folder, split); a one-line DatasetError for anything else."""
    dataset, sep, split = text.rpartition(":")
    if not sep or not dataset or not split:
        raise DatasetError(f"train_sources: {text!r} is not DATASET:SPLIT (e.g. data/default:train)")
    return dataset, split


class SceneSources:
    """The scenes of several datasets' splits read as one set, in order: what one training env draws from.

    Each ``DATASET:SPLIT`` source (:func:`parse_source`) keeps its scenes in its own folder, so that, for
    example, the random shapes of ``data/shapes`` train beside ``data/default``'s houses without a copy. It
    reads scenes as :class:`Dataset` does (``load_mesh``, ``gt_points``, ``sdf``, ``meta``), each from the
    dataset that holds it.

    Raises:
        DatasetError: no source, a source's dataset or split missing, a scene name in two sources (an env
            tells scenes apart by name), or sources built with different ground truths ('all' and 'visible'
            count coverage against different surfaces).
    """

    def __init__(self, sources: Sequence[str]):
        if not sources:
            raise DatasetError("train_sources: give at least one DATASET:SPLIT")
        self.sources = tuple(sources)
        self._names: list[str] = []
        self._holder: dict[str, tuple[Dataset, str]] = {}
        truths: dict[str, str] = {}
        for source in self.sources:
            folder, split = parse_source(source)
            data = Dataset(folder)
            truths[source] = data.gt
            for name in data.scenes(split):
                if name in self._holder:
                    raise DatasetError(f"train_sources: scene {name!r} is in both {self._holder[name][1]} and {source}")
                self._holder[name] = (data, source)
                self._names.append(name)
        if len(set(truths.values())) > 1:
            listed = ", ".join(f"{source} ({gt})" for source, gt in truths.items())
            raise DatasetError(f"train_sources mix ground truths: {listed}; build them with the same --gt")
        self.path = Path(parse_source(self.sources[0])[0])
        """The first source's folder (for messages)."""

    def scenes(self, split: str | None = None) -> list[str]:
        """Every source's scenes, in the order of the sources (each source names its own split: ``split`` is
        taken for :class:`Dataset`'s interface and not used)."""
        return list(self._names)

    def dataset_of(self, name: str) -> Dataset:
        """The dataset that holds scene ``name``."""
        if name not in self._holder:
            raise DatasetError(f"train_sources {', '.join(self.sources)}: no scene {name!r}")
        return self._holder[name][0]

    def meta(self, name: str) -> dict[str, Any]:
        """:meth:`Dataset.meta` of scene ``name``, from the dataset that holds it."""
        return self.dataset_of(name).meta(name)

    def load_mesh(self, name: str) -> Mesh:
        """:meth:`Dataset.load_mesh` of scene ``name``, from the dataset that holds it."""
        return self.dataset_of(name).load_mesh(name)

    def gt_points(self, name: str) -> np.ndarray:
        """:meth:`Dataset.gt_points` of scene ``name``, from the dataset that holds it."""
        return self.dataset_of(name).gt_points(name)

    def sdf(self, name: str) -> tuple[np.ndarray, np.ndarray, float]:
        """:meth:`Dataset.sdf` of scene ``name``, from the dataset that holds it."""
        return self.dataset_of(name).sdf(name)

    def __len__(self) -> int:
        return len(self._names)

    def __repr__(self) -> str:
        return f"SceneSources({list(self.sources)!r}, {len(self)} scenes)"


def _check_scene_names(manifest_path: Path, manifest: dict[str, Any]) -> None:
    """Refuse a manifest whose scenes or splits are not what :func:`nbvtai.data.preprocess` writes, or name a scene
    by anything but a plain folder name: scene names are joined to the dataset's path, so '..' or '/' would
    reach files outside it."""
    scenes, splits = manifest.get("scenes"), manifest.get("splits")
    if not isinstance(scenes, dict) or not isinstance(splits, dict):
        raise DatasetError(f"{manifest_path}: no 'scenes' and 'splits' tables (rerun nbv preprocess to rewrite it)")
    for split, names in splits.items():
        if not isinstance(names, list):
            raise DatasetError(f"{manifest_path}: split {split!r} is not a list of scene names")
    for name in [*scenes, *(name for names in splits.values() for name in names)]:
        if not is_scene_name(name):
            raise DatasetError(
                f"{manifest_path}: scene name {name!r} is not a plain folder name (letters, digits, '-', '_', '.'); "
                "refused"
            )
