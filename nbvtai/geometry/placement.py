"""A building's placement in the world: an offset in x and y and a yaw about the vertical axis.

A placement is an (..., 3) float64 array ``(x_m, y_m, yaw_rad)``: a scene point ``p`` lies at
``R(yaw) p + (x, y, 0)`` in the world, ``R`` the rotation about +z through the origin (counter-clockwise seen
from above, as a pose's yaw turns). The simulator keeps every scene in its own frame (meshes, BVHs, distance
fields and GT voxels are built once); the env moves the drones' poses into it instead, which renders, collides
and scores exactly what the placed building would give, since a rigid motion keeps depths, angles and
distances. The zero placement is the identity, to the bit.
"""

from __future__ import annotations

import math

import numpy as np

IDENTITY = np.zeros(3, np.float64)
"""The dataset's own placement: no offset, no yaw."""


def draw_placements(rng: np.random.Generator, count: int, offset_m: float, yaw_deg: float) -> np.ndarray:
    """(count, 3) placements, x and y uniform in [-offset_m, offset_m], yaw uniform in [-yaw_deg, yaw_deg].

    A bound of 0 draws nothing from ``rng`` for its part, so that an env without placement randomization
    reads the same random numbers (scenes, random starts) as before the option existed.
    """
    placements = np.zeros((count, 3), np.float64)
    if offset_m > 0.0:
        placements[:, :2] = rng.uniform(-offset_m, offset_m, size=(count, 2))
    if yaw_deg > 0.0:
        placements[:, 2] = rng.uniform(-math.radians(yaw_deg), math.radians(yaw_deg), size=count)
    return placements


def _rotation(placement: np.ndarray, inverse: bool) -> tuple[np.ndarray, np.ndarray]:
    yaw = -placement[..., 2] if inverse else placement[..., 2]
    return np.cos(yaw)[..., None], np.sin(yaw)[..., None]


def points_to_scene(points: np.ndarray, placement: np.ndarray) -> np.ndarray:
    """World points (..., 3) metres in the scene's frame: ``R(yaw)^T (p - offset)``; ``placement`` broadcasts
    against ``points[..., 0]`` (e.g. (N, 1, 3) for points (N, P, 3))."""
    placement = np.asarray(placement, np.float64)
    points = np.asarray(points, np.float64)
    c, s = _rotation(placement, inverse=True)
    x = points[..., 0:1] - placement[..., 0:1]
    y = points[..., 1:2] - placement[..., 1:2]
    return np.concatenate([c * x - s * y, s * x + c * y, points[..., 2:3]], axis=-1)


def points_to_world(points: np.ndarray, placement: np.ndarray) -> np.ndarray:
    """Scene points (..., 3) metres in the world: ``R(yaw) p + offset`` (the inverse of :func:`points_to_scene`)."""
    placement = np.asarray(placement, np.float64)
    points = np.asarray(points, np.float64)
    c, s = _rotation(placement, inverse=False)
    x, y = points[..., 0:1], points[..., 1:2]
    return np.concatenate(
        [c * x - s * y + placement[..., 0:1], s * x + c * y + placement[..., 1:2], points[..., 2:3]], axis=-1
    )


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angles in radians wrapped into [-pi, pi)."""
    return (np.asarray(angle, np.float64) + np.pi) % (2.0 * np.pi) - np.pi


def poses_to_scene(poses: np.ndarray, placement: np.ndarray) -> np.ndarray:
    """World poses (..., 5) (metres, radians) in the scene's frame, float32: the position moved as
    :func:`points_to_scene` moves a point, the yaw less the placement's (wrapped into [-pi, pi)), the pitch kept.

    Where the placement is the identity the poses come back unchanged, to the bit.
    """
    poses = np.asarray(poses)
    placement = np.asarray(placement, np.float64)
    if not placement.any():
        return np.ascontiguousarray(poses, dtype=np.float32)
    moved = np.array(poses, np.float64)
    moved[..., :3] = points_to_scene(moved[..., :3], placement)
    moved[..., 4] = wrap_angle(moved[..., 4] - placement[..., 2])
    return moved.astype(np.float32)


def bounds_to_world(bounds: np.ndarray, placement: np.ndarray) -> np.ndarray:
    """(..., 2, 3) world axis-aligned box of the placed scene box ``bounds`` (..., 2, 3) metres: the box of its
    four turned footprint corners, the heights kept. The identity placement returns the box itself."""
    bounds = np.asarray(bounds, np.float64)
    placement = np.asarray(placement, np.float64)
    lo, hi = bounds[..., 0, :], bounds[..., 1, :]
    corners = np.stack(
        [
            np.stack([lo[..., 0], lo[..., 1]], -1),
            np.stack([hi[..., 0], lo[..., 1]], -1),
            np.stack([lo[..., 0], hi[..., 1]], -1),
            np.stack([hi[..., 0], hi[..., 1]], -1),
        ],
        axis=-2,
    )  # (..., 4, 2)
    corners = np.concatenate([corners, np.zeros(corners.shape[:-1] + (1,))], axis=-1)
    world = points_to_world(corners, placement[..., None, :])
    out = bounds.copy()
    out[..., 0, :2] = world[..., :2].min(axis=-2)
    out[..., 1, :2] = world[..., :2].max(axis=-2)
    return out
