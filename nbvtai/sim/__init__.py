"""Device-side simulation in Taichi: scene bank, ray casting, occupancy grids, coverage, collision.

Names are imported lazily so that ``import nbvtai.sim`` stays cheap and compiles nothing.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "SceneBank": "nbvtai.sim.scene_bank",
    "Renderer": "nbvtai.sim.raycast",
    "OccupancyGrid": "nbvtai.sim.occupancy",
    "CoverageTracker": "nbvtai.sim.coverage",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'nbvtai.sim' has no attribute {name!r}")
