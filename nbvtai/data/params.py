"""What every part of the data package shares: the folder format, the errors, and the preprocessing parameters.

:class:`PreprocessParams` is the one source of the preprocessing defaults: the library function
:func:`nbvtai.data.preprocess`, the options of ``nbv preprocess`` and the recipes take theirs from it.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from nbvtai.geometry.mesh import BUILDING_SIZE_M
from nbvtai.geometry.visibility import VISIBILITY_RAYS

FORMAT_VERSION = 1
"""Version of the dataset folder format; a change makes every scene stale."""
GENERATOR_VERSION = 1
"""Version of the procedural generator; part of a procedural scene's input hash."""
ARRAY_FILES = ("mesh.npz", "gt_points.npy", "sdf.npz")
"""The array files of a scene, in the order they are written; their content hashes are recorded in meta.json."""
SCENE_FILES = (*ARRAY_FILES, "meta.json")
"""Every file a complete scene has (``meta.json`` is written last)."""
GT_KINDS = ("all", "visible")
"""Ground truths: every sampled surface point (the paper's), or only those a pose sees (nbvtai.geometry.visibility)."""
EARLIER_PARAMETERS = {"gt": "all"}
"""Parameters added after datasets were first built, with the value those datasets were built with: a meta.json
or manifest without the key has it, so that such a dataset stays complete and keeps its content hash."""


class DatasetError(ValueError):
    """A dataset folder that cannot be read or written as asked; the message names the path and the reason."""


class PreprocessError(RuntimeError):
    """Preprocessing stopped: every input failed, or one failed under ``strict``."""


@dataclass(frozen=True)
class PreprocessParams:
    """Everything that determines a scene's outputs (besides its input); stored in every meta.json."""

    up_axis: str = "z"
    """Up axis of the input files ('x', 'y' or 'z'); converted to +z."""
    size_m: tuple[float, float, float] = BUILDING_SIZE_M
    """Target box (x, y, z extent) in metres; the mesh is scaled uniformly to fit it and touch it."""
    points: int = 100_000
    """Number of ground-truth points per scene."""
    voxel_m: float = 0.1
    """Edge of a ground-truth voxel in metres (the coverage voxel whose count meta.json records)."""
    sdf_cell_m: float = 0.25
    """Cell edge of the distance field in metres."""
    sdf_margin_m: float = 1.0
    """Margin of the distance field around the workspace in metres."""
    sampler: str = "poisson"
    """Ground-truth sampler: 'poisson' (Open3D, the paper's) or 'blue-noise' (fast; see benchmarks/sampler.py)."""
    seed: int = 0
    """Seed of the point sampler (and of the hash split)."""
    gt: str = "all"
    """Ground truth: 'all' (the paper's: every sampled surface point) or 'visible' (only the points that a pose
    of the workspace sees; see :mod:`nbvtai.geometry.visibility`)."""
    visibility_rays: int = VISIBILITY_RAYS
    """Directions tried from each point by the visibility test of ``gt: visible`` (not used by 'all')."""

    def to_dict(self) -> dict[str, Any]:
        """The parameters as JSON-ready values (``size_m`` as a list of floats), as meta.json stores them.

        ``visibility_rays`` is left out under ``gt: all``, which does not use it (so it makes no scene stale).
        """
        d = asdict(self)
        d["size_m"] = [float(v) for v in self.size_m]
        if self.gt == "all":
            del d["visibility_rays"]
        return d


def stored_parameters(stored: dict[str, Any]) -> dict[str, Any]:
    """The parameters a meta.json or manifest stores, completed with :data:`EARLIER_PARAMETERS` where it predates
    them: what :meth:`PreprocessParams.to_dict` gave for the parameters the files were built with."""
    return {**EARLIER_PARAMETERS, **stored}


def hashed_parameters(parameters: dict[str, Any]) -> dict[str, Any]:
    """The parameters without the keys at their :data:`EARLIER_PARAMETERS` value: what a dataset's content hash
    covers, so that the hash of a dataset built before a key existed does not change when the key is written."""
    return {k: v for k, v in parameters.items() if k not in EARLIER_PARAMETERS or EARLIER_PARAMETERS[k] != v}


def read_json(path: Path) -> Any:
    """The parsed JSON file at ``path``, or None when it is missing or not valid JSON."""
    try:
        with open(path) as handle:
            return json.load(handle)
    except (OSError, ValueError):
        return None
