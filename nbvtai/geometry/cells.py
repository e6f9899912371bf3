"""Host-side voxel cells: the coverage voxelization of ground-truth points, and de-duplicated point sets.

The coverage cell of a point p is ``floor((p - origin) / voxel_size)``. Where the cell faces lie
matters: a procedural wall at x = 7.5 m whose GT points lie exactly on a face would put GT points and
depth points of that one wall into different cells by rounding alone, and coverage would flicker.
:data:`DEFAULT_COVERAGE_ORIGIN_M` therefore puts every face 2.5 mm away from every multiple of 5 mm
(integers, halves, quarters, tenths, centimetres, 12.5 cm...) for every voxel size that is itself a
multiple of 5 mm (0.05, 0.1, 0.2, 0.25 m...): faces lie at origin + k * voxel_size, which is congruent
to 2.5 mm modulo 5 mm. 2.5 mm is three orders of magnitude above float32 rounding at building scale.
"""

from __future__ import annotations

import numpy as np

DEFAULT_COVERAGE_ORIGIN_M = 0.0025
"""Offset in metres (each axis) of the default coverage lattice; see the module docstring."""
POINT_DEDUP_M = 0.01
"""Resolution of the de-duplication of reconstructed points (the metrics' 1 cm)."""
_KEY_BITS = 21
_KEY_OFFSET = 1 << (_KEY_BITS - 1)


def voxel_cells(points: np.ndarray, origin: np.ndarray, voxel_size: float) -> np.ndarray:
    """(P, 3) int64 cells ``floor((p - origin) / voxel_size)`` of (P, 3) points in metres (float64 math)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return np.floor((points - np.asarray(origin, dtype=np.float64)) / float(voxel_size)).astype(np.int64)


def pack_cells(cells: np.ndarray) -> np.ndarray:
    """One int64 key per (P, 3) int64 cell, order-preserving in (x, y, z); cells within +-2^20 on each axis."""
    shifted = np.asarray(cells, dtype=np.int64) + _KEY_OFFSET
    if shifted.size and (shifted.min() < 0 or shifted.max() >= (1 << _KEY_BITS)):
        raise ValueError(f"cells beyond +-{_KEY_OFFSET} per axis cannot be packed into a 64-bit key")
    return (shifted[:, 0] << (2 * _KEY_BITS)) | (shifted[:, 1] << _KEY_BITS) | shifted[:, 2]


class PointAccumulator:
    """A growing point set that keeps one point (the first seen) per ``resolution_m`` cell.

    Added points are de-duplicated within their batch at once and against the kept set lazily: batches
    wait in a list and are merged (one sort of keys) when they outnumber the kept points or when the set
    is read, so adding costs amortised O(M log M) instead of a copy of the whole set per batch. Memory is
    one int64 key and three float32 per point.
    """

    def __init__(self, resolution_m: float = POINT_DEDUP_M, origin_m: float = DEFAULT_COVERAGE_ORIGIN_M) -> None:
        if not resolution_m > 0.0:
            raise ValueError(f"resolution_m must be positive, got {resolution_m}")
        self.resolution_m = float(resolution_m)
        self.origin = np.full(3, origin_m, dtype=np.float64)
        self.clear()

    def clear(self) -> None:
        """Forget every point."""
        self._keys = np.empty(0, dtype=np.int64)
        self._points = np.empty((0, 3), dtype=np.float32)
        self._pending_keys: list[np.ndarray] = []
        self._pending_points: list[np.ndarray] = []
        self._pending = 0

    def __len__(self) -> int:
        self._merge()
        return int(self._keys.size)

    def add(self, points: np.ndarray) -> None:
        """Add (M, 3) points in metres."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if points.shape[0] == 0:
            return
        keys = pack_cells(voxel_cells(points, self.origin, self.resolution_m))
        keys, first = np.unique(keys, return_index=True)  # first occurrence of each cell in this batch
        self._pending_keys.append(keys)
        self._pending_points.append(points[first].astype(np.float32))
        self._pending += keys.size
        if self._pending > max(self._keys.size, 1 << 16):
            self._merge()

    def _merge(self) -> None:
        if not self._pending_keys:
            return
        # Kept points first, so np.unique's first occurrence keeps the earliest point of every cell.
        keys = np.concatenate([self._keys] + self._pending_keys)
        points = np.concatenate([self._points] + self._pending_points)
        self._keys, first = np.unique(keys, return_index=True)
        self._points = points[first]
        self._pending_keys, self._pending_points, self._pending = [], [], 0

    def points(self) -> np.ndarray:
        """(K, 3) float32 copy of the kept points, metres, in key order."""
        self._merge()
        return self._points.copy()
