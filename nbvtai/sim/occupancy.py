"""Probabilistic occupancy grids in log-odds, one per environment, updated along every camera ray.

Model (Thrun, Burgard & Fox, *Probabilistic Robotics*, ch. 9; GenNBV supplement, Sec. 1.1): each voxel
holds the log-odds L of being occupied, starting at 0 (p = 0.5, unknown). Every integrated ray is an
inverse sensor model applied along its path: **each voxel the ray passes before its end voxel gets
``l_free`` once for that ray, and the end voxel (the one holding the hit point) gets ``l_occ``**. So a
voxel passed by k rays of one frame gets k * l_free from that frame, one term per ray, as the
supplement's "adding a constant one time when a single camera ray passes through this voxel" says.

Traversal is Amanatides & Woo's 3D DDA ("A fast voxel traversal algorithm for ray tracing", 1987):
a 6-connected walk through every voxel the segment from the camera to the hit point touches, in order
(its Taichi functions are in :mod:`nbvtai.sim.voxel_funcs`, shared with the information gain of
candidate views). Two details make it robust and exactly reproducible by a numpy reference
(``tests/test_occupancy.py``):

- The walk is counted, not open-ended: the start voxel ``s`` (where the segment enters the grid) and
  the end voxel ``e`` are computed first and exactly ``|e - s|_1`` steps are taken, each along the axis
  whose next voxel face comes first (ties go to x, then y, then z) among the axes that have not yet
  reached ``e``. The walk therefore always ends in ``e`` and can never run away on rounding.
- Rays that start outside the grid enter where they cross its boundary (slab clipping). Hit points
  outside the grid are dropped: no voxel gets ``l_occ`` for them, but the voxels the ray crossed
  inside the grid still get ``l_free``, because the measurement does say that space is empty (this is
  also what OctoMap's ray insertion does with end points beyond its bounds). A hit within 1e-4 voxel of
  the grid's boundary counts as inside, because the ground plane z = 0 lies exactly on the bottom face.
- Misses (``carve_misses``) are walked to ``miss_range_m`` along the ray and give ``l_free`` only.

Determinism: floating-point atomic adds depend on thread order, so the ray kernel only counts, with
integer atomics, how many rays passed each voxel and how many ended in it; a second per-voxel kernel
then applies ``L <- clamp(L + n_free * l_free + n_occ * l_occ, l_min, l_max)``. The same frame gives
the same grid bit for bit whatever the thread schedule. Clamping happens once per integrated frame,
after all of its rays (clamping per ray would make the result depend on the order of the rays).

Several drones of one environment (the A axis of a frame) share that environment's grid.

Voxel v of a grid with bounds [lo, hi] and shape S covers lo + v * (hi - lo) / S up to
lo + (v + 1) * (hi - lo) / S (metres).
"""

from collections.abc import Sequence
from typing import Any

import numpy as np
import taichi as ti

from nbvtai import backend
from nbvtai.config import OccupancyConfig
from nbvtai.sim.camera import pixel_direction
from nbvtai.sim.fields import FieldGroup
from nbvtai.sim.frame import HIT_BUILDING, HIT_GROUND, check_env_idx, check_frame, env_mask_array, view_camera
from nbvtai.sim.voxel_funcs import dda_step, segment_setup, voxel_state, walk_steps

DIRTY_BLOCK = 8
"""Edge in voxels of the blocks whose 'touched this frame' flag lets the update skip untouched space."""
OBSERVATION_CHANNELS = {"state": 4, "probability": 4, "both": 5}
"""Channels of the grid observation for each choice of ``OccupancyConfig.observation`` (voxel centre x, y, z
first); :meth:`OccupancyGrid.observation`'s kernel numbers the choices in this order."""
FLAGGED_GRID_VOXELS = 32**3
"""Grids of more voxels than this flag the blocks their rays touch; smaller ones (the paper's 20^3) are
swept whole by the per-voxel update, which costs less than flagging a block at every step of every ray."""


@ti.data_oriented
class OccupancyGrid:
    """Log-odds occupancy grids for ``num_envs`` environments, updated from batched depth frames.

    Args:
        num_envs: N, the number of environments (one grid each; all drones of an env share it).
        shape: voxels along x, y, z (default the paper's 20 x 20 x 20; tested up to 128^3).
        bounds: (N, 2, 3) min and max corner of each env's grid in metres (or (2, 3) for all envs).
        l_free: log-odds added once per ray to each voxel it passes before its end voxel.
        l_occ: log-odds added once per ray to the voxel holding its hit point (C' x 0.01 = 0.2).
        l_min, l_max: clamp of the log-odds, applied after each integrated frame.
        occupied_threshold: a voxel with L above this is occupied (state 1).
        free_threshold: a voxel with L below this is free (state -1); otherwise unknown (state 0).
        integrate_ground: also integrate rays that hit the ground (the paper integrates building hits only).
        carve_misses: also carve free space along rays that hit nothing, up to ``miss_range_m``.
        miss_range_m: Euclidean length in metres of a carved miss (the camera's far distance).
        observation: what :meth:`observation` gives after the voxel centre: 'state' (-1 free, 0 unknown,
            1 occupied), 'probability' (1 / (1 + exp(-L))) or 'both' (the state, then the probability).
    """

    def __init__(
        self,
        num_envs: int,
        shape: Sequence[int] = (20, 20, 20),
        bounds: Any = None,
        l_free: float = -0.01,
        l_occ: float = 0.2,
        l_min: float = -2.0,
        l_max: float = 3.5,
        occupied_threshold: float = 0.5,
        free_threshold: float = 0.0,
        integrate_ground: bool = False,
        carve_misses: bool = False,
        miss_range_m: float = 50.0,
        observation: str = "state",
    ) -> None:
        backend.ensure_initialized()
        if int(num_envs) < 1:
            raise ValueError(f"num_envs must be at least 1, got {num_envs}")
        shape = tuple(int(s) for s in shape)
        if len(shape) != 3 or min(shape) < 1:
            raise ValueError(f"shape must be three positive voxel counts, got {shape}")
        if not l_min <= 0.0 <= l_max:
            raise ValueError(f"l_min <= 0 <= l_max is required (the prior is 0), got [{l_min}, {l_max}]")
        if free_threshold > occupied_threshold:
            raise ValueError(f"free_threshold {free_threshold} exceeds occupied_threshold {occupied_threshold}")
        if not miss_range_m > 0.0:
            raise ValueError(f"miss_range_m must be positive, got {miss_range_m}")
        if observation not in OBSERVATION_CHANNELS:
            raise ValueError(f"observation must be one of {', '.join(OBSERVATION_CHANNELS)}, got {observation!r}")
        if bounds is None:
            raise ValueError("bounds is required: (N, 2, 3) min and max corner of each grid in metres")
        self.num_envs = int(num_envs)
        self.shape: tuple[int, int, int] = shape  # type: ignore[assignment]
        self.l_free = float(l_free)
        self.l_occ = float(l_occ)
        self.l_min = float(l_min)
        self.l_max = float(l_max)
        self.occupied_threshold = float(occupied_threshold)
        self.free_threshold = float(free_threshold)
        self.integrate_ground = bool(integrate_ground)
        self.carve_misses = bool(carve_misses)
        self.miss_range_m = float(miss_range_m)
        self.observation_values = observation

        grid_shape = (self.num_envs, *shape)
        fields = FieldGroup()
        self._log_odds = fields.scalar(ti.f32, grid_shape)
        # Integer ray counts of the frame being integrated (zero between frames): see the module docstring.
        self._free_count = fields.scalar(ti.i32, grid_shape)
        self._occupied_count = fields.scalar(ti.i32, grid_shape)
        # Blocks a ray touched this frame: the per-voxel update visits only those (a 128^3 grid is mostly
        # untouched by one frame, and a full sweep would cost as much as the rays themselves).
        self._flag_blocks = shape[0] * shape[1] * shape[2] > FLAGGED_GRID_VOXELS
        blocks = tuple(-(-s // DIRTY_BLOCK) for s in shape)
        self._dirty = fields.scalar(ti.i32, (self.num_envs, *blocks))
        self._lower = fields.vector(3, ti.f32, self.num_envs)
        self._voxels_per_m = fields.vector(3, ti.f32, self.num_envs)
        self._voxel_size = fields.vector(3, ti.f32, self.num_envs)
        fields.finalize()
        self._bounds = np.zeros((self.num_envs, 2, 3), dtype=np.float64)
        self._set_bounds(np.arange(self.num_envs), self._check_bounds(bounds, self.num_envs, "bounds"))

    @classmethod
    def from_config(
        cls,
        num_envs: int,
        config: OccupancyConfig,
        bounds: Any,
        miss_range_m: float = 50.0,
        shape: Sequence[int] | None = None,
    ) -> "OccupancyGrid":
        """Build a grid from an :class:`OccupancyConfig` (bounds are computed by the caller, see its ``bounds``).

        The hit voxel's log-odds is the config's ``hit_log_odds`` (C' x |l_free| when ``occupancy_ratio``
        is set). ``shape`` replaces the config's voxel counts (a map of the same rule on another lattice).
        """
        return cls(
            num_envs,
            shape=config.shape if shape is None else shape,
            bounds=bounds,
            l_free=config.l_free,
            l_occ=config.hit_log_odds,
            l_min=config.l_min,
            l_max=config.l_max,
            occupied_threshold=config.occupied_threshold,
            free_threshold=config.free_threshold,
            integrate_ground=config.integrate_ground,
            carve_misses=config.carve_misses,
            miss_range_m=miss_range_m,
            observation=config.observation,
        )

    # ----------------------------------------------------------------------------------- host API

    @property
    def bounds(self) -> np.ndarray:
        """(N, 2, 3) float64 copy of each grid's min and max corner in metres."""
        return self._bounds.copy()

    @property
    def voxel_size(self) -> np.ndarray:
        """(N, 3) float64 edge lengths of the voxels of each env in metres."""
        return (self._bounds[:, 1] - self._bounds[:, 0]) / np.asarray(self.shape, dtype=np.float64)

    @property
    def log_odds_field(self) -> ti.ScalarField:
        """The (N, X, Y, Z) float32 Taichi field of the log-odds, for kernels that read the grids (never write it)."""
        return self._log_odds

    def reset(self, env_idx: Any, bounds: Any = None) -> None:
        """Clear the grids of ``env_idx`` to unknown (L = 0); optionally give them new bounds.

        Args:
            env_idx: indices of the envs to reset (ints in [0, N)).
            bounds: None to keep the bounds, or (len(env_idx), 2, 3) (or (2, 3)) new corners in metres.
        """
        env_idx = check_env_idx(env_idx, self.num_envs)
        if env_idx.size == 0:
            return
        if bounds is not None:
            self._set_bounds(env_idx, self._check_bounds(bounds, env_idx.size, "bounds"))
        self._clear_kernel(env_idx)

    def state(self) -> dict[str, np.ndarray]:
        """Copies of what the grids hold between updates (log-odds and bounds), for :meth:`set_state`."""
        return {"log_odds": self._log_odds.to_numpy(), "bounds": self._bounds.copy()}

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        """Restore grids saved by :meth:`state` (same number of envs and grid shape)."""
        log_odds = np.ascontiguousarray(state["log_odds"], dtype=np.float32)
        expected = (self.num_envs, *self.shape)
        if log_odds.shape != expected:
            raise ValueError(f"occupancy state holds grids {log_odds.shape}, this grid is {expected}")
        self._set_bounds(np.arange(self.num_envs), np.asarray(state["bounds"], np.float64))
        self._log_odds.from_numpy(log_odds)

    def integrate(self, frame: dict, poses: Any, env_mask: Any = None) -> None:
        """Integrate one rendered frame of every env and drone into the grids (one ray launch, one voxel launch).

        Args:
            frame: the renderer's dict; reads ``depth`` (N, A, H, W) metres, ``hit_kind`` and ``fov_deg``.
            poses: (N, A, 5) poses the frame was rendered from (metres, radians).
            env_mask: (N,) bool, integrate only these envs' views (default: all), e.g. after a partial reset.

        Raises:
            ValueError: NaN or negative depth, NaN poses, or shapes that do not match this grid's N.
        """
        checked = check_frame(frame, poses, self.num_envs)
        self._count_rays_kernel(
            env_mask_array(env_mask, checked.depth.shape[0]),
            checked.depth,
            checked.hit_kind,
            checked.cameras,
            checked.focal_px,
            int(self.integrate_ground),
            int(self.carve_misses),
            self.miss_range_m,
        )
        self.apply_counts()

    def apply_counts(self) -> None:
        """Add the ray counts of the frame just counted to the log-odds and clamp (the second, per-voxel pass).

        :meth:`integrate` calls it; so does a kernel of another owner that counts a frame's rays into
        this grid with :meth:`count_row` (``CoverageTracker.update(..., occupancy=grid)``).
        """
        self._apply_counts_kernel(self.l_free, self.l_occ, self.l_min, self.l_max)

    def log_odds(self) -> np.ndarray:
        """(N, X, Y, Z) float32 copy of the log-odds."""
        return self._log_odds.to_numpy()

    def states(self) -> np.ndarray:
        """(N, X, Y, Z) int8: 1 occupied (L > occupied_threshold), -1 free (L < free_threshold), 0 unknown."""
        out = np.empty((self.num_envs, *self.shape), dtype=np.int8)
        self._states_kernel(out, self.occupied_threshold, self.free_threshold)
        return out

    @property
    def observation_channels(self) -> int:
        """Channels of :meth:`observation`: the voxel centre x, y, z, then the state and / or the probability."""
        return OBSERVATION_CHANNELS[self.observation_values]

    def observation(self, probability: bool = False, out: np.ndarray | None = None, env_mask: Any = None) -> np.ndarray:
        """The paper's (N, X, Y, Z, C) float32 tensor: voxel centre x, y, z in metres, then the grid's
        ``observation_values``: the state (-1 free, 0 unknown, 1 occupied; C = 4), the occupancy probability
        1 / (1 + exp(-L)) (C = 4), or both, state first (C = 5).

        Args:
            probability: give the probability in channel 3 instead of the state, whatever the grid's
                ``observation_values`` (C = 4).
            out: optional preallocated C-contiguous (N, X, Y, Z, C) float32 array to fill and return.
            env_mask: (N,) bool, fill only these envs' entries of ``out`` (default: all); the others keep
                what ``out`` held, so a caller that keeps ``out`` refreshes only the grids that changed.
        """
        values = "probability" if probability else self.observation_values
        expected = (self.num_envs, *self.shape, OBSERVATION_CHANNELS[values])
        if out is None:
            if env_mask is not None:
                raise ValueError("env_mask needs the out array whose other envs it keeps")
            out = np.empty(expected, dtype=np.float32)
        elif out.shape != expected or out.dtype != np.float32 or not out.flags.c_contiguous:
            raise ValueError(f"out must be a C-contiguous float32 array of shape {expected}")
        mask = env_mask_array(env_mask, self.num_envs)
        mode = list(OBSERVATION_CHANNELS).index(values)
        self._observation_kernel(out, mask, mode, self.occupied_threshold, self.free_threshold)
        return out

    def trace(self, env: int, origins: Any, ends: Any, end_is_hit: bool = True) -> list[tuple[np.ndarray, bool]]:
        """The voxel walk of each segment ``origins[r] -> ends[r]`` (metres) in grid ``env``, without updating it.

        Runs the same traversal as :meth:`integrate`. Returns, per segment, the (K, 3) int32 voxel
        indices in walk order (empty if the segment misses the grid) and whether the last one would
        get ``l_occ`` (an in-grid hit) rather than ``l_free``. Meant for tests and debugging.
        """
        origins = np.ascontiguousarray(origins, dtype=np.float32).reshape(-1, 3)
        ends = np.ascontiguousarray(ends, dtype=np.float32).reshape(-1, 3)
        if origins.shape != ends.shape:
            raise ValueError(f"origins {origins.shape} and ends {ends.shape} must have the same shape")
        if not 0 <= int(env) < self.num_envs:
            raise ValueError(f"env must lie in [0, {self.num_envs}), got {env}")
        max_len = sum(self.shape)
        voxels = np.zeros((origins.shape[0], max_len, 3), dtype=np.int32)
        info = np.zeros((origins.shape[0], 2), dtype=np.int32)
        if origins.shape[0]:
            self._trace_kernel(int(env), origins, ends, int(end_is_hit), voxels, info)
        return [(voxels[r, : info[r, 0]].copy(), bool(info[r, 1])) for r in range(origins.shape[0])]

    # ----------------------------------------------------------------------------------- checks

    @staticmethod
    def _check_bounds(bounds: Any, count: int, name: str) -> np.ndarray:
        bounds = np.asarray(bounds, dtype=np.float64)
        if bounds.shape == (2, 3):
            bounds = np.broadcast_to(bounds, (count, 2, 3))
        if bounds.shape != (count, 2, 3):
            raise ValueError(f"{name} must have shape ({count}, 2, 3) (min and max corner), got {bounds.shape}")
        if not np.all(np.isfinite(bounds)):
            raise ValueError(f"{name} contains NaN or infinity")
        if not np.all(bounds[:, 1] > bounds[:, 0]):
            raise ValueError(f"{name}: every max corner must exceed its min corner on every axis")
        return bounds

    def _set_bounds(self, env_idx: np.ndarray, bounds: np.ndarray) -> None:
        # Every env's device constants are derived from the host copy of all bounds, so nothing is read back
        # from the device (each read is a kernel launch, and an episode reset would pay three).
        self._bounds[env_idx] = bounds
        extent = self._bounds[:, 1] - self._bounds[:, 0]
        lower = self._bounds[:, 0]
        per_m = np.asarray(self.shape, dtype=np.float64) / extent
        size = extent / np.asarray(self.shape, dtype=np.float64)
        self._lower.from_numpy(lower.astype(np.float32))
        self._voxels_per_m.from_numpy(per_m.astype(np.float32))
        self._voxel_size.from_numpy(size.astype(np.float32))

    # ----------------------------------------------------------------------------------- kernels

    @ti.func
    def setup_walk(self, e: ti.i32, po, pe, end_is_hit: ti.i32):
        """DDA set-up of the segment ``po -> pe`` (world points in metres) in grid ``e``.

        Returns the tuple of :func:`nbvtai.sim.voxel_funcs.segment_setup` (grid units, voxel v spans
        [v, v + 1)); every kernel that walks this grid starts here, so all of them visit the same voxels.
        """
        size = ti.math.vec3(self.shape[0], self.shape[1], self.shape[2])
        lower, per_m = self._lower[e], self._voxels_per_m[e]
        return segment_setup((po - lower) * per_m, (pe - lower) * per_m, size, end_is_hit)

    @ti.func
    def _mark_dirty(self, e: ti.i32, v):
        b = v // DIRTY_BLOCK
        # Read first: the flag is usually set already, and a plain read keeps the cache line shared.
        if self._dirty[e, b[0], b[1], b[2]] == 0:
            self._dirty[e, b[0], b[1], b[2]] = 1

    @ti.func
    def _count(self, e: ti.i32, v, counts: ti.template()):
        """One more ray in voxel ``v`` of env ``e`` in ``counts`` (free or occupied) this frame."""
        if ti.static(self._flag_blocks):
            self._mark_dirty(e, v)
        ti.atomic_add(counts[e, v[0], v[1], v[2]], 1)

    @ti.func
    def _walk(self, e: ti.i32, po, pe, end_is_hit: ti.i32, record: ti.template(), r: ti.i32, voxels: ti.template()):
        """Walk ``po -> pe`` (metres) in env ``e``: count it into the grid, or (``record``) write its voxels."""
        valid, start, end, occupied_end, tmax, tdelta = self.setup_walk(e, po, pe, end_is_hit)
        length = 0
        if valid:
            v = start
            for _ in range(walk_steps(start, end)):
                if ti.static(record):
                    voxels[r, length, 0], voxels[r, length, 1], voxels[r, length, 2] = v[0], v[1], v[2]
                else:
                    self._count(e, v, self._free_count)
                length += 1
                v, tmax = dda_step(v, end, tmax, tdelta)
            if ti.static(record):
                voxels[r, length, 0], voxels[r, length, 1], voxels[r, length, 2] = v[0], v[1], v[2]
            elif occupied_end:
                self._count(e, v, self._occupied_count)
            else:
                self._count(e, v, self._free_count)
            length += 1
        return length, occupied_end

    @ti.func
    def count_row(
        self,
        depth: ti.template(),
        hit_kind: ti.template(),
        cameras: ti.template(),
        fx: ti.f32,
        e: ti.i32,
        a: ti.i32,
        i: ti.i32,
        integrate_ground: ti.i32,
        carve_misses: ti.i32,
        miss_range_m: ti.f32,
    ):
        """Count the rays of image row ``i`` of view (e, a) into this frame's counts, pixel after pixel.

        ``depth``, ``hit_kind`` and ``cameras`` are a checked frame's arrays (:func:`nbvtai.sim.frame.check_frame`).
        Hits of an integrated kind are walked to their hit point, misses (depth 0) to ``miss_range_m``
        metres when ``carve_misses``; :meth:`apply_counts` applies the counts once the frame is counted.
        """
        width, height = depth.shape[3], depth.shape[2]
        origin, forward, right, up = view_camera(cameras, e, a)
        for j in range(width):
            t = depth[e, a, i, j]
            kind = ti.i32(hit_kind[e, a, i, j])
            hit = t > 0.0 and (kind == HIT_BUILDING or (kind == HIT_GROUND and integrate_ground != 0))
            miss = t == 0.0 and carve_misses != 0
            if hit or miss:
                direction = pixel_direction(forward, right, up, ti.f32(i), ti.f32(j), ti.f32(width), ti.f32(height), fx)
                end = origin + t * direction
                if miss:
                    end = origin + (miss_range_m / direction.norm()) * direction
                self._walk(e, origin, end, ti.i32(hit), False, 0, self._free_count)

    @ti.kernel
    def _count_rays_kernel(
        self,
        env_mask: ti.types.ndarray(dtype=ti.u8, ndim=1),
        depth: ti.types.ndarray(dtype=ti.f32, ndim=4),
        hit_kind: ti.types.ndarray(dtype=ti.u8, ndim=4),
        cameras: ti.types.ndarray(dtype=ti.f32, ndim=4),
        fx: ti.f32,
        integrate_ground: ti.i32,
        carve_misses: ti.i32,
        miss_range_m: ti.f32,
    ):
        # One launch over all envs x drones x image rows, each row's pixels in a serial inner loop: an
        # iteration of a parallel loop costs ~100 ns on the CPU backend, more than most pixels' work.
        for e, a, i in ti.ndrange(depth.shape[0], depth.shape[1], depth.shape[2]):
            if env_mask[e] != 0:
                self.count_row(depth, hit_kind, cameras, fx, e, a, i, integrate_ground, carve_misses, miss_range_m)

    @ti.kernel
    def _trace_kernel(
        self,
        e: ti.i32,
        origins: ti.types.ndarray(dtype=ti.f32, ndim=2),
        ends: ti.types.ndarray(dtype=ti.f32, ndim=2),
        end_is_hit: ti.i32,
        voxels: ti.types.ndarray(dtype=ti.i32, ndim=3),
        info: ti.types.ndarray(dtype=ti.i32, ndim=2),
    ):
        for r in range(origins.shape[0]):
            po = ti.math.vec3(origins[r, 0], origins[r, 1], origins[r, 2])
            pe = ti.math.vec3(ends[r, 0], ends[r, 1], ends[r, 2])
            length, occupied_end = self._walk(e, po, pe, end_is_hit, True, r, voxels)
            info[r, 0] = length
            info[r, 1] = occupied_end

    @ti.kernel
    def _apply_counts_kernel(self, l_free: ti.f32, l_occ: ti.f32, l_min: ti.f32, l_max: ti.f32):
        # Parallel over (env, block); each touched block's voxels are updated serially by one thread.
        for e, bx, by, bz in self._dirty:
            touched = 1  # every block of a grid that flags none (see FLAGGED_GRID_VOXELS)
            if ti.static(self._flag_blocks):
                touched = self._dirty[e, bx, by, bz]
                self._dirty[e, bx, by, bz] = 0
            if touched != 0:
                x0, y0, z0 = bx * DIRTY_BLOCK, by * DIRTY_BLOCK, bz * DIRTY_BLOCK
                x1 = ti.min(x0 + DIRTY_BLOCK, self.shape[0])
                y1 = ti.min(y0 + DIRTY_BLOCK, self.shape[1])
                z1 = ti.min(z0 + DIRTY_BLOCK, self.shape[2])
                for x in range(x0, x1):
                    for y in range(y0, y1):
                        for z in range(z0, z1):
                            n_free = self._free_count[e, x, y, z]
                            n_occupied = self._occupied_count[e, x, y, z]
                            if n_free != 0 or n_occupied != 0:
                                delta = ti.f32(n_free) * l_free + ti.f32(n_occupied) * l_occ
                                value = self._log_odds[e, x, y, z] + delta
                                self._log_odds[e, x, y, z] = ti.math.clamp(value, l_min, l_max)
                                self._free_count[e, x, y, z] = 0
                                self._occupied_count[e, x, y, z] = 0

    @ti.kernel
    def _clear_kernel(self, env_idx: ti.types.ndarray(dtype=ti.i32, ndim=1)):
        for r, x in ti.ndrange(env_idx.shape[0], self.shape[0]):
            for y, z in ti.ndrange(self.shape[1], self.shape[2]):
                self._log_odds[env_idx[r], x, y, z] = 0.0

    @ti.kernel
    def _states_kernel(self, out: ti.types.ndarray(dtype=ti.i8, ndim=4), occupied: ti.f32, free: ti.f32):
        # Parallel over (env, x), serial over y and z: a parallel iteration costs more than a voxel's work.
        for e, x in ti.ndrange(self.num_envs, self.shape[0]):
            for y, z in ti.ndrange(self.shape[1], self.shape[2]):
                out[e, x, y, z] = ti.i8(voxel_state(self._log_odds[e, x, y, z], occupied, free))

    @ti.kernel
    def _observation_kernel(
        self,
        out: ti.types.ndarray(dtype=ti.f32, ndim=5),
        env_mask: ti.types.ndarray(dtype=ti.u8, ndim=1),
        mode: ti.template(),
        occupied: ti.f32,
        free: ti.f32,
    ):
        # mode: 0 the state, 1 the probability, 2 both (the order of OBSERVATION_CHANNELS); a compile-time
        # constant, so that the inner loop carries no branch on it. Parallel over envs x X x Y with each Z
        # column serial. Both together halved the kernel's time at 16 envs of 20^3 on a 2-core CPU against
        # a runtime mode and a parallel loop over envs x X only.
        for e, x, y in ti.ndrange(self.num_envs, self.shape[0], self.shape[1]):
            if env_mask[e] != 0:
                for z in range(self.shape[2]):
                    centre = self._lower[e] + (ti.math.vec3(x, y, z) + 0.5) * self._voxel_size[e]
                    value = self._log_odds[e, x, y, z]
                    out[e, x, y, z, 0] = centre[0]
                    out[e, x, y, z, 1] = centre[1]
                    out[e, x, y, z, 2] = centre[2]
                    if ti.static(mode != 1):
                        out[e, x, y, z, 3] = ti.f32(voxel_state(value, occupied, free))
                    if ti.static(mode != 0):
                        out[e, x, y, z, 3 + mode // 2] = 1.0 / (1.0 + ti.exp(-value))
