"""Information gain of candidate views on the occupancy grid: how many unknown voxels each view would see.

The classical volumetric next-best-view score (Isler, Sabzevari, Delmerico & Scaramuzza, "An
information gain formulation for active volumetric 3D reconstruction", ICRA 2016): cast a fan of rays
from every candidate view through the current occupancy map and count the unknown voxels the view would
observe. A ray walks the grid with the Amanatides & Woo DDA of :mod:`nbvtai.sim.voxel_funcs` that the
integration uses (the same start and end voxels, the same tie rules), passes free voxels, counts and
passes unknown voxels, and stops at the first occupied voxel (it would be hidden behind it) or where it
leaves the grid. States follow :class:`nbvtai.sim.occupancy.OccupancyGrid`: occupied
L > occupied_threshold, free L < free_threshold, unknown otherwise.

A voxel counts once per candidate however many rays reach it ("distinct unknown voxels"): each
(env, candidate) owns a bit per grid voxel, set with an atomic OR that returns the old word
(:func:`nbvtai.sim.voxel_funcs.set_bit_once`), and only the thread that flips a bit adds 1 to the
candidate's integer count. The counts therefore do not depend on thread order. ``unknown_depth``
limits how many unknown voxels a ray counts before it stops (0: all of them; 1: only the frontier
voxel, the first unknown one along the ray). With ``next_to_occupied`` a ray counts only the unknown voxels
that have an occupied voxel among their six face neighbours: where a known surface runs into the unknown
(the edge of a wall seen so far, the far side of a roof), which is where most of the surface still to see lies.

All envs x candidates x rays run in one kernel launch (its first loop clears the bitsets).
"""

from typing import Any

import numpy as np
import taichi as ti

from nbvtai import backend
from nbvtai.geometry.camera import focal_length_px
from nbvtai.sim.fields import FieldGroup
from nbvtai.sim.frame import camera_frames, pixel_ray
from nbvtai.sim.occupancy import OccupancyGrid
from nbvtai.sim.voxel_funcs import VOXEL_OCCUPIED, VOXEL_UNKNOWN, dda_step, set_bit_once, voxel_state, walk_steps


def ray_range_m(poses: np.ndarray, bounds: np.ndarray) -> float:
    """Ray parameter (z-depth, metres) at which every fan ray of ``poses`` (N, C, 5) has left its env's grid.

    The farthest grid corner (``bounds`` (N, 2, 3) metres) from any camera, plus 1 m: a fan direction has
    unit component along the optical axis, so its norm is at least 1 and the segment reaches at least that far.
    """
    corners = np.stack(np.meshgrid([0, 1], [0, 1], [0, 1], indexing="ij"), -1).reshape(-1, 3)
    corner_points = np.where(corners[None] == 0, bounds[:, None, 0], bounds[:, None, 1])  # (N, 8, 3)
    reach = np.linalg.norm(np.asarray(poses, np.float64)[:, :, None, :3] - corner_points[:, None], axis=-1).max()
    return float(reach) + 1.0


@ti.data_oriented
class InformationGain:
    """Distinct unknown voxels seen by candidate views of every env, on that env's occupancy grid.

    Args:
        grid: the occupancy grids to score against (one per env; read only).
        max_candidates: C, the most candidate views per env of one call (sizes the bitsets once).
        fan_width, fan_height: rays per candidate across and down the field of view (a pinhole "image"
            of this resolution, with the conventions of docs/design.md).
        fov_deg: horizontal field of view of the fan in degrees.
        unknown_depth: unknown voxels a ray passes before it stops (0: every unknown voxel up to the
            first occupied one or the grid's boundary; 1: only the first unknown voxel).
        next_to_occupied: count only the unknown voxels with an occupied face neighbour (the ray still passes
            the others).
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        max_candidates: int,
        fan_width: int = 24,
        fan_height: int = 24,
        fov_deg: float = 90.0,
        unknown_depth: int = 0,
        next_to_occupied: bool = False,
    ) -> None:
        backend.ensure_initialized()
        if int(max_candidates) < 1:
            raise ValueError(f"max_candidates must be at least 1, got {max_candidates}")
        if int(fan_width) < 1 or int(fan_height) < 1:
            raise ValueError(f"fan_width, fan_height must be at least 1 ray, got {fan_width} x {fan_height}")
        if int(unknown_depth) < 0:
            raise ValueError(f"unknown_depth must be >= 0 (0: no limit), got {unknown_depth}")
        self.grid = grid
        self.num_envs = grid.num_envs
        self.max_candidates = int(max_candidates)
        self.fan_width, self.fan_height = int(fan_width), int(fan_height)
        self.fov_deg = float(fov_deg)
        self.focal_px = focal_length_px(self.fan_width, self.fov_deg)
        self.unknown_depth = int(unknown_depth)
        self.next_to_occupied = bool(next_to_occupied)
        self.grid_shape = tuple(grid.shape)
        voxels = self.grid_shape[0] * self.grid_shape[1] * self.grid_shape[2]
        self._words = -(-voxels // 32)
        fields = FieldGroup()
        self._seen = fields.scalar(ti.i32, self.num_envs * self.max_candidates * self._words)
        fields.finalize()

    def gains(self, poses: Any) -> np.ndarray:
        """(N, C) int64 distinct unknown voxels (with ``next_to_occupied``, those next to an occupied voxel) each
        candidate pose would see in its env's grid.

        Args:
            poses: (N, C, 5) candidate poses (x, y, z in metres, pitch and yaw in radians), C <= max_candidates.
        """
        poses = np.ascontiguousarray(poses, dtype=np.float32)
        if poses.ndim != 3 or poses.shape[0] != self.num_envs or poses.shape[2] != 5:
            raise ValueError(f"poses must have shape ({self.num_envs}, C, 5), got {poses.shape}")
        if not 1 <= poses.shape[1] <= self.max_candidates:
            raise ValueError(f"poses holds {poses.shape[1]} candidates; this object takes 1 to {self.max_candidates}")
        if not np.all(np.isfinite(poses)):
            raise ValueError("poses contain NaN or infinity")
        counts = np.zeros(poses.shape[:2], dtype=np.int32)
        self._gain_kernel(
            camera_frames(poses),
            self.focal_px,
            ray_range_m(poses, self.grid.bounds),
            self.unknown_depth,
            self.grid.occupied_threshold,
            self.grid.free_threshold,
            counts,
            self.next_to_occupied,
        )
        return counts.astype(np.int64)

    @ti.kernel
    def _gain_kernel(
        self,
        cameras: ti.types.ndarray(dtype=ti.f32, ndim=4),
        fx: ti.f32,
        range_m: ti.f32,
        unknown_depth: ti.i32,
        occupied: ti.f32,
        free: ti.f32,
        counts: ti.types.ndarray(dtype=ti.i32, ndim=2),
        next_to_occupied: ti.template(),
    ):
        num_envs, num_candidates = cameras.shape[0], cameras.shape[1]
        for w in range(num_envs * num_candidates * self._words):
            self._seen[w] = 0
        height, width = self.fan_height, self.fan_width
        nx, ny, nz = ti.static(self.grid_shape[0], self.grid_shape[1], self.grid_shape[2])
        log_odds = ti.static(self.grid.log_odds_field)
        # One launch over all envs x candidates x rays: the outermost loop is the parallel one.
        for e, c, i, j in ti.ndrange(num_envs, num_candidates, height, width):
            origin, direction = pixel_ray(cameras, e, c, i, j, width, height, fx)
            valid, start, end, _, tmax, tdelta = self.grid.setup_walk(e, origin, origin + range_m * direction, 0)
            if valid:
                base = (e * num_candidates + c) * self._words
                v = start
                steps = walk_steps(start, end)
                unknown_seen = 0
                for k in range(steps + 1):
                    state = voxel_state(log_odds[e, v[0], v[1], v[2]], occupied, free)
                    if state == VOXEL_OCCUPIED:
                        break
                    if state == VOXEL_UNKNOWN:
                        counted = True
                        if ti.static(next_to_occupied):
                            counted = False
                            for axis, sign in ti.static([(0, -1), (0, 1), (1, -1), (1, 1), (2, -1), (2, 1)]):
                                w = v
                                w[axis] += sign
                                if w[axis] >= 0 and w[axis] < ti.static((nx, ny, nz)[axis]):
                                    if voxel_state(log_odds[e, w[0], w[1], w[2]], occupied, free) == VOXEL_OCCUPIED:
                                        counted = True
                        if counted:
                            if set_bit_once(self._seen, base, (v[0] * ny + v[1]) * nz + v[2]) != 0:
                                ti.atomic_add(counts[e, c], 1)
                        unknown_seen += 1
                        if unknown_depth > 0 and unknown_seen >= unknown_depth:
                            break
                    if k < steps:
                        v, tmax = dda_step(v, end, tmax, tdelta)
