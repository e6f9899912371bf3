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

    Keys are kept sorted, so adding M points to a set of K costs O(M log M + K) (one merge), and the
    memory is one int64 key and three float32 per kept point.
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

    def __len__(self) -> int:
        return int(self._keys.size)

    def add(self, points: np.ndarray) -> int:
        """Add (M, 3) points in metres; return how many new cells they filled."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if points.shape[0] == 0:
            return 0
        keys = pack_cells(voxel_cells(points, self.origin, self.resolution_m))
        keys, first = np.unique(keys, return_index=True)  # first occurrence of each new cell
        position = np.searchsorted(self._keys, keys)
        known = position < self._keys.size
        known[known] = self._keys[position[known]] == keys[known]
        new = ~known
        if not new.any():
            return 0
        self._keys = np.insert(self._keys, position[new], keys[new])
        self._points = np.insert(self._points, position[new], points[first[new]].astype(np.float32), axis=0)
        return int(new.sum())

    def points(self) -> np.ndarray:
        """(K, 3) float32 copy of the kept points, metres, in key order."""
        return self._points.copy()
