"""Coverage of the ground-truth surface: which GT voxels some depth point has landed in, per environment.

Ground truth (GenNBV): the Poisson-disk points of each scene's mesh, voxelized at ``voxel_size``
(0.1 m by default). A GT voxel is observed once a building-hit depth point of any drone of the env falls
into it; a depth point in a voxel without GT points counts nothing. The coverage ratio is
CR = observed GT voxels / all GT voxels of the env's scene, and ``update`` returns this frame's gain.

Storage is compact and portable to every Taichi backend (32-bit integers only):

- per scene, the GT cells relative to the scene's minimum cell, numbered ``(lx * dy + ly) * dz + lz``;
  a bitmap over the scene's box of cells marks the GT ones, and a rank per 32-bit word (GT voxels in
  the words before it) turns a marked cell into its index among the scene's sorted GT voxels with one
  popcount (at 0.1 m a 15 x 15 x 8 m building's box has 1.8 M cells: 0.45 MB of bitmap and ranks;
  a sorted-key binary search needed the same memory and ~17 dependent random reads per point);
- per environment, one observed bit per GT voxel of its scene, in a flat buffer with a stride of the
  largest scene's voxel count. Marking uses an atomic OR that returns the old word
  (:func:`nbvtai.sim.voxel_funcs.set_bit_once`), so each voxel is counted exactly once however many
  pixels and threads hit it; the counts are integers, and the result does not depend on thread order.

The coverage cell of a point p is ``floor((p - origin) / voxel_size)``; the default origin keeps cell
faces off round coordinates (see :mod:`nbvtai.geometry.cells`).
"""

import copy
from collections.abc import Sequence
from typing import Any

import numpy as np
import taichi as ti

from nbvtai import backend
from nbvtai.config import CoverageConfig
from nbvtai.geometry.cells import DEFAULT_COVERAGE_ORIGIN_M, POINT_DEDUP_M, PointAccumulator, voxel_cells
from nbvtai.sim.camera import pixel_direction
from nbvtai.sim.fields import FieldGroup
from nbvtai.sim.frame import (
    HIT_BUILDING,
    camera_frames,
    check_env_idx,
    check_frame,
    check_frame_poses,
    env_mask_array,
    pixel_ray,
    view_camera,
)
from nbvtai.sim.voxel_funcs import bit_is_set, set_bit_once

_MAX_KEY = 2**31 - 1


@ti.data_oriented
class CoverageTracker:
    """Per-environment coverage of the ground-truth voxels of each env's scene.

    Args:
        gt_points: one (P_k, 3) array of ground-truth surface points (metres) per scene k.
        voxel_size: edge of a coverage voxel in metres.
        origin: (3,) corner of the coverage lattice in metres; default 2.5 mm on each axis, which keeps
            cell faces 2.5 mm away from every round coordinate (see :mod:`nbvtai.geometry.cells`).
        num_envs: N; by default taken from the first ``reset`` or ``update`` (and fixed from then on).
        keep_points: also keep every env's reconstructed points (building hits de-duplicated at
            ``point_resolution_m``) for the accuracy metric; costs a host back-projection per frame.
        point_resolution_m: de-duplication cell of the reconstructed points in metres (1 cm).
    """

    def __init__(
        self,
        gt_points: Sequence[Any],
        voxel_size: float = 0.1,
        origin: Any = None,
        num_envs: int | None = None,
        keep_points: bool = False,
        point_resolution_m: float = POINT_DEDUP_M,
    ) -> None:
        backend.ensure_initialized()
        if not voxel_size > 0.0:
            raise ValueError(f"voxel_size must be positive metres, got {voxel_size}")
        self.voxel_size = float(voxel_size)
        origin = np.full(3, DEFAULT_COVERAGE_ORIGIN_M) if origin is None else np.asarray(origin, dtype=np.float64)
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise ValueError(f"origin must be three finite metres, got {origin!r}")
        self.origin = origin
        if isinstance(gt_points, np.ndarray) and gt_points.ndim == 2:
            raise ValueError("gt_points must be a list with one (P, 3) array per scene, not a single array")
        if len(gt_points) == 0:
            raise ValueError("gt_points must hold at least one scene")
        keys, bases, dims = [], [], []
        for k, points in enumerate(gt_points):
            points = np.asarray(points, dtype=np.float64)
            if points.ndim != 2 or points.shape[1] != 3 or points.shape[0] == 0:
                raise ValueError(f"gt_points[{k}] must be a non-empty (P, 3) array, got shape {points.shape}")
            if not np.all(np.isfinite(points)):
                raise ValueError(f"gt_points[{k}] contains NaN or infinity")
            cells = voxel_cells(points, self.origin, self.voxel_size)
            base = cells.min(axis=0)
            extent = cells.max(axis=0) - base + 1
            if int(np.prod(extent)) > _MAX_KEY:
                raise ValueError(f"gt_points[{k}] spans {extent.tolist()} voxels; use a larger voxel_size")
            local = cells - base
            keys.append(np.unique((local[:, 0] * extent[1] + local[:, 1]) * extent[2] + local[:, 2]))
            bases.append(base)
            dims.append(extent)
        self.num_scenes = len(keys)
        self._gt_voxels = np.array([k.size for k in keys], dtype=np.int64)
        offsets = np.concatenate([[0], np.cumsum(self._gt_voxels)])
        if offsets[-1] > _MAX_KEY:
            raise ValueError("too many ground-truth voxels in all scenes together for 32-bit offsets")
        self._words_per_env = int(-(-self._gt_voxels.max() // 32))
        # Occupancy bitmap of each scene's box of cells with the rank (GT voxels before each word): a cell's
        # GT index is rank + popcount of the lower bits, one read instead of a binary search (random reads
        # through ~17 levels). At 0.1 m a 15 x 15 x 8 m building's box is 1.8 M cells: 450 kB with ranks.
        words, ranks, word_offsets = [], [], [0]
        for scene_keys, extent in zip(keys, dims):
            count = -(-int(np.prod(extent)) // 32)
            bitmap = np.zeros(count, dtype=np.uint32)
            np.bitwise_or.at(bitmap, scene_keys >> 5, (np.uint32(1) << (scene_keys & 31).astype(np.uint32)))
            per_word = np.unpackbits(bitmap.view(np.uint8)).reshape(-1, 32).sum(axis=1)
            words.append(bitmap.view(np.int32))
            ranks.append(np.concatenate([[0], np.cumsum(per_word)[:-1]]).astype(np.int32))
            word_offsets.append(word_offsets[-1] + count)
        if word_offsets[-1] > _MAX_KEY:
            raise ValueError("ground-truth bitmaps of all scenes together exceed 2^31 words; use a larger voxel_size")
        self.gt_nbytes = int(8 * word_offsets[-1])
        """Device bytes of the ground-truth lookup (bitmap and ranks) of all scenes."""

        fields = FieldGroup()
        self._bitmap = fields.scalar(ti.i32, word_offsets[-1])
        self._rank = fields.scalar(ti.i32, word_offsets[-1])
        self._word_offsets = fields.scalar(ti.i32, self.num_scenes + 1)
        self._base = fields.vector(3, ti.i32, self.num_scenes)
        self._dims = fields.vector(3, ti.i32, self.num_scenes)
        self._lattice_origin = fields.vector(3, ti.f32, ())
        fields.finalize()
        self._bitmap.from_numpy(np.concatenate(words))
        self._rank.from_numpy(np.concatenate(ranks))
        self._word_offsets.from_numpy(np.asarray(word_offsets, dtype=np.int32))
        self._base.from_numpy(np.stack(bases).astype(np.int32))
        self._dims.from_numpy(np.stack(dims).astype(np.int32))
        self._lattice_origin[None] = self.origin.astype(np.float32).tolist()

        self.keep_points = bool(keep_points)
        self.point_resolution_m = float(point_resolution_m)
        self.num_envs: int | None = None
        self._candidate_capacity = 0
        self._candidate_seen: Any = None
        if num_envs is not None:
            self._allocate(int(num_envs))

    @classmethod
    def from_config(cls, gt_points: Sequence[Any], config: CoverageConfig, **kwargs: Any) -> "CoverageTracker":
        """Build a tracker with the voxel size of a :class:`CoverageConfig` (other arguments as ``__init__``)."""
        return cls(gt_points, voxel_size=config.voxel_size_m, **kwargs)

    def _allocate(self, num_envs: int) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, got {num_envs}")
        self.num_envs = num_envs
        fields = FieldGroup()
        self._observed = fields.scalar(ti.i32, num_envs * self._words_per_env)
        self._observed_count = fields.scalar(ti.i32, num_envs)
        self._env_scene = fields.scalar(ti.i32, num_envs)
        fields.finalize()
        self._env_scene.fill(-1)
        self._scene_of_env = np.full(num_envs, -1, dtype=np.int64)
        self._counts = np.zeros(num_envs, dtype=np.int64)
        self._accumulators = [PointAccumulator(self.point_resolution_m) for _ in range(num_envs)]

    # ----------------------------------------------------------------------------------- host API

    @property
    def gt_voxel_counts(self) -> np.ndarray:
        """(K,) number of ground-truth voxels of each scene."""
        return self._gt_voxels.copy()

    @property
    def scene_ids(self) -> np.ndarray:
        """(N,) scene of each env (-1 where none was assigned yet)."""
        self._require_envs()
        return self._scene_of_env.copy()

    def reset(self, env_idx: Any, scene_ids: Any) -> None:
        """Clear the coverage of ``env_idx`` and assign them the scenes ``scene_ids`` (same length)."""
        env_idx = check_env_idx(env_idx, self.num_envs)
        scene_ids = np.atleast_1d(np.asarray(scene_ids))
        if scene_ids.shape != env_idx.shape:
            raise ValueError(f"scene_ids has shape {scene_ids.shape}; it needs one scene per env in env_idx")
        if self.num_envs is None:
            self._allocate(int(env_idx.max()) + 1 if env_idx.size else 1)
        if env_idx.size == 0:
            return
        self._check_scene_ids(scene_ids)
        self._scene_of_env[env_idx] = scene_ids
        self._counts[env_idx] = 0
        for e in env_idx:
            self._accumulators[e].clear()
        self._reset_kernel(env_idx, np.ascontiguousarray(scene_ids, dtype=np.int32))

    def state(self) -> dict[str, Any]:
        """Copies of every env's coverage (observed GT voxels, scenes, kept points), for :meth:`set_state`."""
        self._require_envs()
        return {
            "observed": self._observed.to_numpy(),
            "observed_count": self._observed_count.to_numpy(),
            "scene_of_env": self._scene_of_env.copy(),
            "accumulators": copy.deepcopy(self._accumulators),
        }

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore coverage saved by :meth:`state` of a tracker over the same scenes and number of envs."""
        observed = np.ascontiguousarray(state["observed"], dtype=np.int32)
        scenes = np.asarray(state["scene_of_env"], dtype=np.int64)
        if self.num_envs is None:
            self._allocate(scenes.size)
        if scenes.size != self.num_envs or observed.size != self.num_envs * self._words_per_env:
            raise ValueError("coverage state belongs to a tracker of another size (envs or scenes differ)")
        self._observed.from_numpy(observed)
        self._observed_count.from_numpy(np.ascontiguousarray(state["observed_count"], dtype=np.int32))
        self._env_scene.from_numpy(scenes.astype(np.int32))
        self._scene_of_env = scenes.copy()
        self._counts = np.asarray(state["observed_count"], dtype=np.int64).copy()
        self._accumulators = copy.deepcopy(state["accumulators"])

    def update(
        self,
        frame: dict,
        poses: Any,
        scene_ids: Any = None,
        env_mask: Any = None,
        occupancy: Any = None,
        occupancy_poses: Any = None,
    ) -> np.ndarray:
        """Mark the GT voxels that this frame's building hits land in; return the (N,) gain in coverage ratio.

        Args:
            frame: the renderer's dict; reads ``depth`` (N, A, H, W) metres, ``hit_kind`` and ``fov_deg``.
            poses: (N, A, 5) poses the frame was rendered from (metres, radians).
            scene_ids: (N,) scene of each env, or None for those given to :meth:`reset`. An env that
                was never reset is assigned its scene here; one that was reset to another scene is an error.
            env_mask: (N,) bool, count only these envs' views (default: all), e.g. after a partial reset.
            occupancy: an :class:`nbvtai.sim.occupancy.OccupancyGrid` of the same N envs to integrate the
                frame into in the same pass, which reads and back-projects each depth pixel once for both;
                the grid ends as ``occupancy.integrate(frame, poses, env_mask)`` would leave it.
            occupancy_poses: (N, A, 5) the same views' poses in the grid's frame, where it is not the scene's
                (a placed building: ``poses`` in the scene frame score the GT voxels, these fill the world-frame
                grid); default ``poses``.

        Returns:
            (N,) float64 coverage-ratio gain of this frame (observed GT voxels new in it / all GT voxels).
        """
        checked = check_frame(frame, poses, self.num_envs)
        if occupancy is not None and occupancy.num_envs != checked.depth.shape[0]:
            raise ValueError(f"occupancy holds {occupancy.num_envs} grids, the frame {checked.depth.shape[0]} envs")
        num_envs = checked.depth.shape[0]
        if self.num_envs is None:
            self._allocate(num_envs)
        if scene_ids is not None:
            scene_ids = np.asarray(scene_ids)
            if scene_ids.shape != (num_envs,):
                raise ValueError(f"scene_ids must have shape ({num_envs},), got {scene_ids.shape}")
            self._check_scene_ids(scene_ids)
            unassigned = self._scene_of_env < 0
            if np.any(unassigned):
                self.reset(np.flatnonzero(unassigned), scene_ids[unassigned])
            differ = self._scene_of_env != scene_ids
            if np.any(differ):
                raise ValueError(
                    f"scene_ids differ from those given to reset for envs {np.flatnonzero(differ).tolist()}; "
                    "reset those envs for their new scene first"
                )
        elif np.any(self._scene_of_env < 0):
            raise ValueError("scene_ids is required: some envs have no scene yet (reset them or pass scene_ids)")
        before = self._counts.copy()
        mask = env_mask_array(env_mask, num_envs)
        grid_cameras = checked.cameras
        if occupancy_poses is not None:  # the frame is checked already: only the second set of poses is new
            grid_cameras = camera_frames(check_frame_poses(occupancy_poses, checked.depth.shape))
        grid_args = (False, None, 0, 0, 0.0)
        if occupancy is not None:
            grid_args = (True, occupancy, int(occupancy.integrate_ground), int(occupancy.carve_misses))
            grid_args += (occupancy.miss_range_m,)
        counts = np.empty(num_envs, dtype=np.int32)
        self._update_kernel(
            mask, checked.depth, checked.hit_kind, checked.cameras, grid_cameras, checked.focal_px, counts, *grid_args
        )
        if occupancy is not None:
            occupancy.apply_counts()
        self._counts = counts.astype(np.int64)
        if self.keep_points:
            self._keep_points(checked, mask)
        return (self._counts - before) / self._gt_voxels[self._scene_of_env]

    def candidate_gain(self, frame: dict, poses: Any) -> np.ndarray:
        """(N, C) int64 GT voxels each candidate view would newly observe; the tracker's state is unchanged.

        A candidate's gain is the number of distinct GT voxels of its env's scene that its building-hit
        depth points land in and that the env has not observed yet (the same cells, lattice origin and
        voxel size as :meth:`update`). Each candidate is scored on its own, as if it were the only next view.

        Args:
            frame: the renderer's dict of the candidate views; ``depth`` (N, C, H, W) metres, ``hit_kind``
                and ``fov_deg`` (the C axis is the candidates, rendered like C drones).
            poses: (N, C, 5) candidate poses (metres, radians).
        """
        return self._score_candidates(frame, poses).astype(np.int64)

    def candidate_voxels(self, frame: dict, poses: Any) -> np.ndarray:
        """(N, C, W) uint32 bitsets of the GT voxels each candidate view would newly observe.

        The sets whose sizes :meth:`candidate_gain` returns: bit ``i % 32`` of word ``i // 32`` is the
        scene's ``i``-th GT voxel (by cell key, as in the env's observed bits), W words per env (the
        largest scene's voxel count over 32, rounded up). Since a GT voxel is observed once any view's depth point
        lands in it, the coverage of a set of views is the size of the union of their sets: a planner
        can score whole sequences of views on the host from one render of each candidate.
        """
        self._score_candidates(frame, poses)
        num_candidates = np.shape(frame["depth"])[1]
        seen = self._candidate_seen.to_numpy()[: self.num_envs * num_candidates * self._words_per_env]
        return seen.view(np.uint32).reshape(self.num_envs, num_candidates, self._words_per_env)

    def _score_candidates(self, frame: dict, poses: Any) -> np.ndarray:
        """Run the candidate kernel: (N, C) int32 gains, the new voxels' bitsets left in ``_candidate_seen``."""
        self._require_envs()
        checked = check_frame(frame, poses, self.num_envs)
        if np.any(self._scene_of_env < 0):
            raise ValueError("scoring candidate views needs every env to have a scene: reset them first")
        num_candidates = checked.depth.shape[1]
        # Scratch bitsets (one per env x candidate over the largest scene's GT voxels), allocated on the
        # first call and again only if a call brings more candidates.
        if self._candidate_capacity < num_candidates:
            self._candidate_capacity = num_candidates
            # An ndarray, not a field: a kernel argument, so a larger one needs no recompile.
            self._candidate_seen = ti.ndarray(ti.i32, shape=self.num_envs * num_candidates * self._words_per_env)
        counts = np.zeros((self.num_envs, num_candidates), dtype=np.int32)
        self._candidate_gain_kernel(
            checked.depth, checked.hit_kind, checked.cameras, checked.focal_px, self._candidate_seen, counts
        )
        return counts

    def ratio(self) -> np.ndarray:
        """(N,) float64 coverage ratio so far (0 for an env without a scene)."""
        self._require_envs()
        ratio = np.zeros(self.num_envs, dtype=np.float64)
        assigned = self._scene_of_env >= 0
        ratio[assigned] = self._counts[assigned] / self._gt_voxels[self._scene_of_env[assigned]]
        return ratio

    def observed_voxels(self) -> np.ndarray:
        """(N,) int64 number of observed GT voxels of each env."""
        self._require_envs()
        return self._counts.copy()

    def observed_points(self, env: int, points: Any) -> np.ndarray:
        """(P,) bool: whether the GT voxel holding each of ``points`` (P, 3) metres is observed in env ``env``.

        Given the scene's GT points, it tells the covered ground truth from the missed (``nbv show`` draws
        both). A point outside every GT voxel of the env's scene is False. The cells are taken in float64 on
        the host, as the GT voxels were when the tracker was built, so each GT point finds its own voxel;
        the lookup reads the device's bitmap, ranks and observed bits back once (a read-out, not a hot path).
        """
        self._require_envs()
        if not 0 <= int(env) < self.num_envs:
            raise ValueError(f"env must lie in [0, {self.num_envs}), got {env}")
        scene = int(self._scene_of_env[int(env)])
        if scene < 0:
            raise ValueError(f"env {env} has no scene yet: reset it first")
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        local = voxel_cells(points, self.origin, self.voxel_size) - self._base.to_numpy()[scene]
        dims = self._dims.to_numpy()[scene].astype(np.int64)
        inside = np.all((local >= 0) & (local < dims), axis=1)
        key = np.where(inside, (local[:, 0] * dims[1] + local[:, 1]) * dims[2] + local[:, 2], 0)
        # The host twin of _find_key: a cell's GT index is the rank of its word plus the set bits below it.
        first, last = self._word_offsets.to_numpy()[scene : scene + 2]
        bitmap = self._bitmap.to_numpy()[first:last].view(np.uint32)[key >> 5]
        bit = (key & 31).astype(np.uint32)
        is_gt = inside & ((bitmap >> bit) & 1 == 1)
        below = bitmap & ((np.uint32(1) << bit) - np.uint32(1))
        index = self._rank.to_numpy()[first:last][key >> 5].astype(np.int64) + np.bitwise_count(below)
        index = np.where(is_gt, index, 0)
        words = self._observed.to_numpy()[int(env) * self._words_per_env : (int(env) + 1) * self._words_per_env]
        observed = (words.view(np.uint32)[index >> 5] >> (index & 31).astype(np.uint32)) & 1 == 1
        return is_gt & observed

    def reconstructed_points(self, env: int) -> np.ndarray:
        """(K, 3) float32 building-hit points env ``env`` has seen since its reset, one per 1 cm cell.

        Requires ``keep_points=True``. This is the reconstruction the accuracy metric compares with GT.
        """
        if not self.keep_points:
            raise ValueError("reconstructed_points needs a tracker built with keep_points=True")
        self._require_envs()
        if not 0 <= int(env) < self.num_envs:
            raise ValueError(f"env must lie in [0, {self.num_envs}), got {env}")
        return self._accumulators[int(env)].points()

    # ----------------------------------------------------------------------------------- helpers

    def _require_envs(self) -> None:
        if self.num_envs is None:
            raise ValueError("no envs yet: call reset or update first (or pass num_envs)")

    def _check_scene_ids(self, scene_ids: np.ndarray) -> None:
        if scene_ids.size and (
            not np.issubdtype(scene_ids.dtype, np.integer) or scene_ids.min() < 0 or scene_ids.max() >= self.num_scenes
        ):
            raise ValueError(f"scene_ids must be ints in [0, {self.num_scenes}), got {scene_ids.tolist()}")

    def _keep_points(self, checked: Any, mask: np.ndarray) -> None:
        building = (checked.hit_kind == HIT_BUILDING) & (checked.depth > 0.0) & (mask[:, None, None, None] != 0)
        # Back-projected on the device for all pixels at once: per env on the host it dominated evaluation.
        points = np.empty(checked.depth.shape + (3,), np.float32)
        self._points_kernel(checked.depth, checked.cameras, checked.focal_px, points)
        for e in np.flatnonzero(building.reshape(building.shape[0], -1).any(axis=1)):
            self._accumulators[e].add(points[e][building[e]])

    # ----------------------------------------------------------------------------------- kernels

    @ti.kernel
    def _points_kernel(
        self,
        depth: ti.types.ndarray(dtype=ti.f32, ndim=4),
        cameras: ti.types.ndarray(dtype=ti.f32, ndim=4),
        fx: ti.f32,
        out: ti.types.ndarray(dtype=ti.f32, ndim=5),
    ):
        num_envs, num_drones, height, width = depth.shape[0], depth.shape[1], depth.shape[2], depth.shape[3]
        for e, a, i in ti.ndrange(num_envs, num_drones, height):
            for j in range(width):  # serial within the row, as in _update_kernel
                origin, direction = pixel_ray(cameras, e, a, i, j, width, height, fx)
                point = origin + depth[e, a, i, j] * direction
                for k in ti.static(range(3)):
                    out[e, a, i, j, k] = point[k]

    @ti.kernel
    def _reset_kernel(
        self, env_idx: ti.types.ndarray(dtype=ti.i32, ndim=1), scene_ids: ti.types.ndarray(dtype=ti.i32, ndim=1)
    ):
        for r, w in ti.ndrange(env_idx.shape[0], self._words_per_env):
            self._observed[env_idx[r] * self._words_per_env + w] = 0
        for r in range(env_idx.shape[0]):
            self._observed_count[env_idx[r]] = 0
            self._env_scene[env_idx[r]] = scene_ids[r]

    @ti.func
    def _find_key(self, scene: ti.i32, key: ti.i32) -> ti.i32:
        """Index in the scene's sorted GT voxels of local cell ``key``, or -1 when the cell holds no GT point."""
        w = self._word_offsets[scene] + (key >> 5)
        bit = key & 31
        word = self._bitmap[w]
        found = -1
        if (word >> bit) & 1 != 0:
            # Bits below this one (bit 31's mask wraps to 0x7fffffff, still the lower 31 bits).
            found = self._rank[w] + ti.math.popcnt(word & ((ti.i32(1) << bit) - 1))
        return found

    @ti.func
    def _gt_index(self, scene: ti.i32, point) -> ti.i32:
        """Index among the scene's GT voxels of the cell holding world ``point`` (metres), or -1."""
        cell = ti.cast(ti.floor((point - self._lattice_origin[None]) / self.voxel_size), ti.i32)
        local = cell - self._base[scene]
        dims = self._dims[scene]
        index = -1
        if (local >= 0).all() and (local < dims).all():
            index = self._find_key(scene, (local[0] * dims[1] + local[1]) * dims[2] + local[2])
        return index

    @ti.func
    def _building_hit_index(
        self, depth: ti.template(), hit_kind: ti.template(), cameras: ti.template(), fx: ti.f32, e, a, i, j
    ) -> ti.i32:
        """GT index (in env ``e``'s scene) of the voxel that pixel (i, j) of view (e, a) hit, or -1.

        -1 as well where the pixel hit no building or the env has no scene.
        """
        t = depth[e, a, i, j]
        scene = self._env_scene[e]
        index = -1
        if t > 0.0 and ti.i32(hit_kind[e, a, i, j]) == HIT_BUILDING and scene >= 0:
            origin, direction = pixel_ray(cameras, e, a, i, j, depth.shape[3], depth.shape[2], fx)
            index = self._gt_index(scene, origin + t * direction)
        return index

    @ti.func
    def _mark_point(self, e: ti.i32, scene: ti.i32, point):
        """Mark the GT voxel (of env ``e``'s ``scene``) holding world ``point`` (metres) observed, counting it once."""
        index = self._gt_index(scene, point)
        # Nested, not `and`: with short_circuit_operators off Taichi evaluates both sides, and -1 is no bit.
        if index >= 0:
            if set_bit_once(self._observed, e * self._words_per_env, index) != 0:
                ti.atomic_add(self._observed_count[e], 1)

    @ti.kernel
    def _update_kernel(
        self,
        env_mask: ti.types.ndarray(dtype=ti.u8, ndim=1),
        depth: ti.types.ndarray(dtype=ti.f32, ndim=4),
        hit_kind: ti.types.ndarray(dtype=ti.u8, ndim=4),
        cameras: ti.types.ndarray(dtype=ti.f32, ndim=4),
        grid_cameras: ti.types.ndarray(dtype=ti.f32, ndim=4),
        fx: ti.f32,
        counts: ti.types.ndarray(dtype=ti.i32, ndim=1),
        with_occupancy: ti.template(),
        occupancy: ti.template(),
        integrate_ground: ti.i32,
        carve_misses: ti.i32,
        miss_range_m: ti.f32,
    ):
        """Coverage of the frame; ``with_occupancy`` also counts its rays into ``occupancy`` (None otherwise),
        cast from ``grid_cameras`` (the grid's frame; the same array as ``cameras`` unless a building is placed).

        ``counts`` receives every env's observed GT voxels after the frame, in the same launch (a read of the
        field from the host would be a launch of its own).

        One launch; each thread takes an image row, whose pixels are read from memory once and walked
        by two serial loops, the grid's and then the coverage's. One loop sharing a single hit point
        would be cheaper by a little, but not bit for bit the same: the compiler rounds
        ``origin + t * direction`` differently where the value has one use and where it has two
        (fast math lets it contract and reassociate), and one pixel in about 10^5 then lands in
        another GT voxel than :meth:`update` alone puts it in.
        """
        num_envs, num_drones, height, width = depth.shape[0], depth.shape[1], depth.shape[2], depth.shape[3]
        # Parallel over envs x drones x image rows, each row's pixels in a serial inner loop: an iteration
        # of a parallel loop costs ~100 ns on the CPU backend, more than most pixels' work.
        for e, a, i in ti.ndrange(num_envs, num_drones, height):
            scene = self._env_scene[e]
            if env_mask[e] != 0:
                if ti.static(with_occupancy):
                    occupancy.count_row(
                        depth, hit_kind, grid_cameras, fx, e, a, i, integrate_ground, carve_misses, miss_range_m
                    )
                origin, forward, right, up = view_camera(cameras, e, a)
                for j in range(width):
                    t = depth[e, a, i, j]
                    if t > 0.0 and ti.i32(hit_kind[e, a, i, j]) == HIT_BUILDING and scene >= 0:
                        direction = pixel_direction(
                            forward, right, up, ti.f32(i), ti.f32(j), ti.f32(width), ti.f32(height), fx
                        )
                        self._mark_point(e, scene, origin + t * direction)
        # A second top-level loop: Taichi runs it after the first one has finished.
        for e in range(num_envs):
            counts[e] = self._observed_count[e]

    @ti.kernel
    def _candidate_gain_kernel(
        self,
        depth: ti.types.ndarray(dtype=ti.f32, ndim=4),
        hit_kind: ti.types.ndarray(dtype=ti.u8, ndim=4),
        cameras: ti.types.ndarray(dtype=ti.f32, ndim=4),
        fx: ti.f32,
        seen: ti.types.ndarray(dtype=ti.i32, ndim=1),
        counts: ti.types.ndarray(dtype=ti.i32, ndim=2),
    ):
        num_envs, num_candidates, height, width = depth.shape[0], depth.shape[1], depth.shape[2], depth.shape[3]
        for w in range(num_envs * num_candidates * self._words_per_env):
            seen[w] = 0
        for e, c, i in ti.ndrange(num_envs, num_candidates, height):
            for j in range(width):  # serial within the row, as in _update_kernel
                index = self._building_hit_index(depth, hit_kind, cameras, fx, e, c, i, j)
                # Already observed by the env: no gain. The env's bitset is only read here.
                if index >= 0:
                    if bit_is_set(self._observed, e * self._words_per_env, index) == 0:
                        if set_bit_once(seen, (e * num_candidates + c) * self._words_per_env, index) != 0:
                            ti.atomic_add(counts[e, c], 1)
