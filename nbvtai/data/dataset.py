"""Reading a preprocessed dataset folder (layout in :mod:`nbvtai.data.pipeline`)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

import numpy as np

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
        manifest = read_json(self.path / "manifest.json")
        if not isinstance(manifest, dict):
            raise DatasetError(f"{self.path}: no readable manifest.json (is preprocessing finished? rerun it)")
        if manifest.get("format_version") != FORMAT_VERSION:
            raise DatasetError(
                f"{self.path}: dataset format {manifest.get('format_version')} is not {FORMAT_VERSION}; rerun it"
            )
        self.manifest: dict[str, Any] = manifest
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

    def meta(self, name: str) -> dict[str, Any]:
        """The scene's meta.json."""
        meta = read_json(self._scene_dir(name) / "meta.json")
        if not isinstance(meta, dict):
            raise DatasetError(f"{self.path / name}: missing or unreadable meta.json (rerun preprocess)")
        return meta

    def load_mesh(self, name: str) -> Mesh:
        """The cleaned, rescaled mesh (metres, base on z = 0)."""
        mesh = load_mesh(self._scene_dir(name) / "mesh.npz", normalize=False)
        mesh.name = name
        return mesh

    def gt_points(self, name: str) -> np.ndarray:
        """(N, 3) float32 ground-truth surface points in metres."""
        return np.load(self._scene_dir(name) / "gt_points.npy", allow_pickle=False)

    def gt_voxels(self, name: str) -> tuple[np.ndarray, np.ndarray, float]:
        """Ground-truth voxel keys (K, 3) int32, the lattice origin (3,) metres, and the voxel size in metres.

        The voxels of the GT points at the dataset's ``voxel_m`` on the coverage tracker's lattice, so
        that K is the tracker's coverage denominator for this scene at that voxel size.
        """
        voxel_m = float(self.parameters["voxel_m"])
        return voxelize(self.gt_points(name), voxel_m), np.full(3, DEFAULT_COVERAGE_ORIGIN_M), voxel_m

    def sdf(self, name: str) -> tuple[np.ndarray, np.ndarray, float]:
        """Distance field: values (X, Y, Z) float32 metres at cell centres, origin (3,) metres, cell size metres."""
        with np.load(self._scene_dir(name) / "sdf.npz", allow_pickle=False) as data:
            return data["distance"].astype(np.float32), data["origin"].astype(np.float32), float(data["cell_m"])

    def array_sha256(self, name: str) -> dict[str, str]:
        """Content hash of each of the scene's array files (see :func:`nbvtai.data.scene.array_file_sha256`)."""
        scene_dir = self._scene_dir(name)
        records = self.meta(name).get("arrays") or {}
        return {file: recorded_sha256(scene_dir / file, records.get(file)) for file in ARRAY_FILES}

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
