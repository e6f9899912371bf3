"""The batched next-best-view environment: N scenes x A drones stepped together.

:class:`BatchedNBVEnv` owns the simulator (scene bank, renderer, occupancy grids, coverage tracker,
collision checker) and runs every stage as one kernel launch over all environments. It speaks
PettingZoo's vocabulary with one batch dimension added: ``step`` takes an (N, A, D) array or a dict
``{agent: (N, D)}`` (D = 5, or 3 for the hemisphere action) and returns the five dicts of a ParallelEnv,
keyed by agent, every value batched over the N scenes. The adapters in ``pettingzoo.py``, ``sb3.py`` and
``gymnasium.py`` are thin faces over it.

Episode (GenNBV): the first view is fixed at ``episode.start_pose`` (default (0, 0, 10.1) looking
straight down) and is taken at reset, so view 1 exists before the first action. Each step moves every
drone to its new absolute pose (a straight segment, checked for collisions) and takes one view. An
episode terminates at the completion coverage ratio (99 %) or on a collision, and is truncated after
``episode.max_steps`` views. Several drones of one scene share its occupancy grid and coverage; they start
on a ring around the start pose and keep ``drones.min_separation_m`` apart (``actions.SeparationRule``: a move
that would bring one too close to another is blocked as a colliding move is).

Placement (``scene.offset_m``, ``scene.yaw_deg``): each reset may move and turn the building
(``nbvtai.geometry.placement``). Poses, actions, the occupancy grid and the observations are in the world
frame; the renderer, the coverage tracker and the collision checks keep each scene in its own frame and are
given the drones' poses moved into it (:meth:`BatchedNBVEnv.scene_poses`).

The action spaces live in ``actions.py``, the keyword overrides of the config in
:func:`nbvtai.config.resolve_config`; reward and termination are task hooks of :class:`BatchedNBVEnv`.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from nbvtai.config import EnvConfig, resolve_config
from nbvtai.data import Dataset, SceneSources
from nbvtai.envs.actions import PoseSpace, SeparationRule
from nbvtai.geometry.placement import bounds_to_world, draw_placements, points_to_scene, poses_to_scene
from nbvtai.geometry.spherical import HEMISPHERE_CLEARANCE_M, HEMISPHERE_MIN_RADIUS_M, hemisphere_radius_m
from nbvtai.sim.collision import CollisionChecker
from nbvtai.sim.coverage import CoverageTracker
from nbvtai.sim.interior import BuildingInterior
from nbvtai.sim.occupancy import OccupancyGrid
from nbvtai.sim.raycast import Renderer
from nbvtai.sim.scene_bank import SceneBank

GRID_LIMIT_M = 100.0
"""Bound of the grid observation's coordinates in the observation space (metres; far beyond any workspace)."""
START_SPACING = 1.5
"""Several drones start on a horizontal ring around ``episode.start_pose``, neighbours this many times
``drones.min_separation_m`` apart: clear of the bound, so that rounding of the start positions never blocks
their first moves."""


class SceneArrays(Sequence):
    """The arrays of scenes ``names``, each read by ``read(name)`` when it is asked for and not kept.

    The trackers that take one array per scene (GT points, distance fields) reduce each to what they keep
    as they go, so with this sequence only one scene's raw arrays are in memory at a time.
    """

    def __init__(self, read: Callable[[str], Any], names: Sequence[str]):
        self.read = read
        self.names = list(names)

    def __len__(self) -> int:
        return len(self.names)

    def __getitem__(self, index: Any) -> Any:
        if isinstance(index, slice):
            return [self.read(name) for name in self.names[index]]
        return self.read(self.names[index])


class BatchedNBVEnv:
    """N scenes x A drones of next-best-view reconstruction, stepped in one kernel launch per stage.

    Args:
        dataset: a dataset folder written by ``nbv preprocess`` (or a :class:`nbvtai.data.Dataset`), or the scenes of
            several datasets' splits (a :class:`nbvtai.data.SceneSources`, whose sources name their splits).
        split: which split's scenes the environments draw from (``"train"``, ``"test"``...).
        num_envs: N, scenes simulated at once.
        num_drones: A, drones per scene; they share the scene's occupancy grid and coverage.
        config: a YAML path, an :class:`EnvConfig`, or None for the paper's defaults.
        seed: seed of the scene draws and random starts; ``reset(seed=...)`` re-seeds.
        scenes: restrict the split to these scene names (in this order).
        keep_points: keep the reconstructed (building-hit) points of every env, for the accuracy metric.
        **overrides: keyword overrides such as ``depth_size=128``, ``max_steps=30`` (see ``resolve_config``).

    Task hooks (as ManiSkill3's base env): :meth:`reset` and :meth:`step` keep the bookkeeping and call
    three small methods that a task variant overrides in a subclass, so that a new reward or ending is a
    subclass, not an edit of ``step``:

    - ``_initialize_episode(env_idx)``: what a reset does for the envs ``env_idx`` (grid bounds, coverage,
      start poses, the first view).
    - ``evaluate()``: after the step's views, a dict of (N,) bool arrays: the facts ``completed``,
      ``collided``, ``max_steps_reached`` and the flags ``terminated``, ``truncated`` that ``step`` returns.
    - ``compute_reward(coverage_gain, steps_taken, completed, collided)``: the (N,) reward of the step from
      (N,) arrays; ``step`` zeroes it for envs whose episode was already over.
    """

    metadata = {"render_modes": ["rgb_array"], "name": "nbvtai_batched_v0"}
    render_mode = None

    def __init__(
        self,
        dataset: str | Path | Dataset | SceneSources,
        split: str = "train",
        num_envs: int = 16,
        num_drones: int = 1,
        config: str | Path | EnvConfig | None = None,
        seed: int | None = 0,
        scenes: list[str] | None = None,
        keep_points: bool = False,
        **overrides: Any,
    ):
        self.config = resolve_config(config, **overrides)
        if self.config.episode.rgb_history and not self.config.camera.rgb:
            raise ValueError("env config: episode.rgb_history needs camera.rgb: true (the views' colour is rendered)")
        if num_envs < 1 or num_drones < 1:
            raise ValueError(f"num_envs and num_drones must be at least 1, got {num_envs} and {num_drones}")
        from nbvtai import backend

        backend.init(self.config.arch)
        self.dataset = dataset if isinstance(dataset, Dataset | SceneSources) else Dataset(dataset)
        names = list(scenes) if scenes is not None else list(self.dataset.scenes(split))
        if not names:
            raise ValueError(f"{self.dataset.path}: split {split!r} has no scenes")
        self.split = split
        self.scene_names = names
        self.num_envs = int(num_envs)
        self.num_drones = int(num_drones)
        self.possible_agents = [f"drone_{a}" for a in range(self.num_drones)]
        self.agents = list(self.possible_agents)
        cfg = self.config

        meshes = [self.dataset.load_mesh(name) for name in names]
        self.scene_bank = SceneBank(meshes)
        self.scene_bounds = np.stack([m.bounds() for m in meshes]).astype(np.float64)  # (K, 2, 3)
        self.renderer = Renderer.from_config(self.scene_bank, cfg.camera)
        self.pose_space = PoseSpace(cfg)
        self.separation = SeparationRule(cfg, self.pose_space)
        self._scene_radius = np.array([self.hemisphere_radius(k) for k in range(len(names))], np.float64)
        self.placements = np.zeros((self.num_envs, 3), np.float64)
        """(N, 3) where each env's episode placed its building: offset x, y in metres and yaw in radians
        (``nbvtai.geometry.placement``; zero unless ``scene.offset_m`` or ``scene.yaw_deg`` is set)."""
        # Every env starts with the first scene's bounds; a reset gives each env its own scene's.
        self.occupancy = OccupancyGrid.from_config(
            self.num_envs,
            cfg.occupancy,
            self._occupancy_bounds(np.zeros(self.num_envs, np.int64), self.placements),
            miss_range_m=cfg.camera.far_m,
        )
        # The GT points are voxelised by the tracker and not kept, and read one scene at a time: 100k points
        # are 1.2 MB a scene, 5 GB for 4,480 scenes.
        self.coverage = CoverageTracker.from_config(
            SceneArrays(self.dataset.gt_points, names),
            cfg.coverage,
            num_envs=self.num_envs,
            keep_points=keep_points,
        )
        self.collision = CollisionChecker.from_config(SceneArrays(self.dataset.sdf, names), cfg.collision)
        # The distance field is unsigned: tests of a pose alone (teleports, random starts) also ask this.
        self.interior = BuildingInterior(self.renderer, meshes)

        n, a, m, g, t = (
            self.num_envs,
            self.num_drones,
            cfg.episode.gray_history,
            cfg.camera.gray_size,
            cfg.episode.max_steps,
        )
        self.max_steps = t
        self.scene_ids = np.zeros(n, np.int32)
        self.poses = np.zeros((n, a, 5), np.float32)
        self.pose_history = np.zeros((n, a, t, 5), np.float32)
        self.step_count = np.zeros(n, np.int64)  # views taken in the current episode (1 after reset)
        self.gray_stack = np.zeros((n, a, m, g, g), np.uint8)
        self.rgb_stack = np.zeros((n, a, cfg.episode.rgb_history, 3, g, g), np.uint8)
        """The last ``episode.rgb_history`` RGB views of each drone, oldest first, channels first."""
        self.depth_obs = np.zeros((n, a, cfg.episode.depth_obs_size, cfg.episode.depth_obs_size), np.float32)
        self.clipped_count = np.zeros((n, a), np.int64)
        self.collision_count = np.zeros((n, a), np.int64)
        self.flown_m = np.zeros((n, a), np.float64)
        """Distance each drone has flown in this episode, metres, along the paths of its moves."""
        self.collided = np.zeros((n, a), bool)
        """Whether each drone's latest move collided (False after a reset), as :meth:`evaluate` reads it; a
        move blocked by the separation rule counts as one."""
        self.too_close = np.zeros((n, a), bool)
        """Whether each drone's latest move was blocked by the separation rule (:attr:`separation`)."""
        self.view_coverage = np.zeros((n, a), np.float64)
        """Coverage ratio of each env after each drone's view of the latest step, the drones' views counted in
        index order (the last column is the ratio after the step): an evaluation's curve of one value per view."""
        self.episode_over = np.zeros(n, bool)
        self._terminated = np.zeros(n, bool)
        self._truncated = np.zeros(n, bool)
        self._rng = np.random.default_rng(seed)
        # The grid observation of every env, refreshed for the envs whose grid a view or a reset changed.
        self._grid_obs = self.occupancy.observation()
        self.stage_seconds: dict[str, float] = {}
        """Wall seconds spent per simulator stage since construction (render, coverage+occupancy, observation...)."""
        self._last_frame: dict[str, Any] | None = None
        self._last_scene_ids = self.scene_ids.copy()
        """The scene of each env when ``_last_frame`` was rendered."""
        self._last_placements = self.placements.copy()
        """The placement of each env when ``_last_frame`` was rendered."""

    # ---------------------------------------------------------------- spaces
    def observation_space(self, agent: str | None = None) -> spaces.Dict:
        """The observation space of one drone (unbatched)."""
        cfg = self.config
        x, y, z = cfg.occupancy.shape
        m, g = cfg.episode.gray_history, cfg.camera.gray_size
        entries: dict[str, spaces.Space] = {
            # Voxel centres in metres (within the workspace), then the state in [-1, 1] and / or the
            # probability in [0, 1] (occupancy.observation).
            "grid": spaces.Box(
                -GRID_LIMIT_M, GRID_LIMIT_M, shape=(x, y, z, self.occupancy.observation_channels), dtype=np.float32
            ),
            "gray": spaces.Box(0, 255, shape=(m, g, g), dtype=np.uint8),
            "poses": spaces.Box(-1.0, 1.0, shape=(self.max_steps, 5), dtype=np.float32),
            # 1 for the history slots that hold a pose of this episode, 0 for the empty ones.
            "pose_mask": spaces.Box(0.0, 1.0, shape=(self.max_steps,), dtype=np.float32),
            "step": spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32),
        }
        if cfg.episode.rgb_history:
            # The views stacked oldest first, each as its R, G, B planes: an image space SB3 scales to [0, 1].
            entries["rgb"] = spaces.Box(0, 255, shape=(3 * cfg.episode.rgb_history, g, g), dtype=np.uint8)
        if cfg.episode.include_depth:
            d = cfg.episode.depth_obs_size
            entries["depth"] = spaces.Box(0.0, cfg.camera.far_m, shape=(d, d), dtype=np.float32)
        return spaces.Dict(entries)

    def action_space(self, agent: str | None = None) -> spaces.Space:
        """The action space of one drone: Box [-1, 1]^5 (default) or the released code's MultiDiscrete grid."""
        return self.pose_space.action_space()

    # ---------------------------------------------------------------- helpers
    def _occupancy_bounds(self, scenes: np.ndarray, placements: np.ndarray) -> np.ndarray:
        """(K, 2, 3) world bounds of the occupancy grids of envs showing ``scenes`` (K,) placed at ``placements``
        (K, 3): the workspace, or the placed building's box (:attr:`building_bounds`) with the margin around
        it and below it down to the ground."""
        cfg = self.config.occupancy
        if cfg.bounds == "workspace":
            box = np.stack([self.pose_space.low[:3], self.pose_space.high[:3]])
            return np.repeat(box[None], len(scenes), axis=0)
        box = bounds_to_world(self.scene_bounds[scenes], placements)
        box[:, 0, :2] -= cfg.margin_m
        box[:, 1, :2] += cfg.margin_m
        box[:, 0, 2] = 0.0
        box[:, 1, 2] += cfg.margin_m
        return box

    @property
    def building_bounds(self) -> np.ndarray:
        """(N, 2, 3) world axis-aligned box of each env's building as its episode placed it, metres."""
        return bounds_to_world(self.scene_bounds[self.scene_ids], self.placements)

    @property
    def footprint_centres(self) -> np.ndarray:
        """(N, 3) world point about which each env's orbit and hemisphere views fly and look, metres: the placed
        building's footprint centre at ground level (the dataset's meshes are centred on the origin,
        ``nbvtai.geometry.mesh.normalize``), the origin where no placement is drawn. The centre of
        :attr:`building_bounds` at z = 0: nothing a policy is not given already."""
        centres = np.zeros((self.num_envs, 3), np.float64)
        centres[:, :2] = self.placements[:, :2]
        return centres

    def orbit_centres(self) -> np.ndarray | None:
        """(N, 1, 3) :attr:`footprint_centres` to broadcast over drones or candidates, or None where no env's
        building is moved: what ``PoseSpace``'s orbit and hemisphere maps take as ``centre``, so that at the
        dataset's placement their arithmetic stays exactly that of no centre."""
        return self.footprint_centres[:, None] if self.placements[:, :2].any() else None

    def scene_poses(self, poses: np.ndarray) -> np.ndarray:
        """World poses (N, C, 5) of the N envs (metres, radians) in each env's scene frame, float32: what the
        renderer and the coverage tracker are given (the poses themselves where no placement is drawn)."""
        return poses_to_scene(poses, self.placements[:, None])

    def _start_poses(self, env_idx: np.ndarray) -> np.ndarray:
        """The (K, A, 5) start poses of the envs ``env_idx``: ``episode.start_pose`` read from the footprint centre
        of a moved building (as given, like the unmoved one's), on a ring for several drones, or drawn
        (``random_start``)."""
        ep = self.config.episode
        start = np.array(ep.start_pose, np.float64)
        start[3:] = np.radians(start[3:])
        poses = np.repeat(np.repeat(start[None, None], len(env_idx), 0), self.num_drones, 1)
        if self.num_drones > 1:
            poses[..., :3] += self._start_ring()
        if self.placements[env_idx, :2].any():
            poses[..., :3] += self.footprint_centres[env_idx, None]
        if ep.random_start:
            poses = self._random_free_poses(env_idx)
        return poses.astype(np.float32)

    def _start_ring(self) -> np.ndarray:
        """(A, 3) offsets in metres of the drones' start positions from ``episode.start_pose``: a horizontal ring
        whose neighbours lie :data:`START_SPACING` x ``drones.min_separation_m`` apart (chord 2 r sin(pi / A)),
        drone 0 on +x, counter-clockwise."""
        a = self.num_drones
        radius = START_SPACING * self.separation.min_separation_m / (2.0 * np.sin(np.pi / a))
        angle = 2.0 * np.pi * np.arange(a) / a
        return np.stack([radius * np.cos(angle), radius * np.sin(angle), np.zeros(a)], axis=-1)

    def _random_free_poses(self, env_idx: np.ndarray, tries: int = 64) -> np.ndarray:
        """Uniform poses in the bounds whose position is clear of the building and the ground, not inside
        the building and (several drones) apart from the drones before it (resampled until free)."""
        count = len(env_idx)
        poses = np.zeros((count, self.num_drones, 5), np.float64)
        pending = np.ones((count, self.num_drones), bool)
        for _ in range(tries):
            sample = self._rng.uniform(self.pose_space.low, self.pose_space.high, size=(count, self.num_drones, 5))
            poses = np.where(pending[..., None], sample, poses)
            positions = poses[..., :3].astype(np.float32)
            pending = self._pose_collides(positions, env_idx)
            if self.num_drones > 1:
                distance = np.linalg.norm(positions[:, :, None] - positions[:, None], axis=-1)
                earlier = np.tri(self.num_drones, k=-1, dtype=bool)  # [a, b]: b < a
                pending |= ((distance < self.separation.min_separation_m) & earlier).any(axis=-1)
            if not pending.any():
                break
        return poses

    def _pose_collides(self, positions: np.ndarray, env_idx: np.ndarray | None = None) -> np.ndarray:
        """(K, A) whether the drone's sphere at world ``positions`` (K, A, 3) metres touches the building or
        the ground, or lies inside the building, in the envs ``env_idx`` (K,; all N by default)."""
        env_idx = np.arange(self.num_envs) if env_idx is None else env_idx
        local = self._points_to_scene(positions, env_idx)
        scene_ids = self.scene_ids[env_idx]
        touches, _ = self.collision.check(local, local, scene_ids)
        return touches | self.interior.contains(local, scene_ids)

    def _points_to_scene(self, points: np.ndarray, env_idx: np.ndarray | None = None) -> np.ndarray:
        """World points (K, P, 3) of the envs ``env_idx`` (all by default) in their scene frames, float32."""
        placements = self.placements if env_idx is None else self.placements[env_idx]
        if not placements.any():
            return np.ascontiguousarray(points, dtype=np.float32)
        return points_to_scene(points, placements[:, None]).astype(np.float32)

    def move_collides(self, start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, A) whether each drone's move from ``start`` to ``end`` (N, A, 3) collides, and (N, A) the length
        of the move's path in metres.

        ``collision.check`` 'path': box actions fly the straight segment, orbit and hemisphere actions an arc
        around the building (``PoseSpace.orbit_path``, about :attr:`footprint_centres`), and a move collides
        where its path touches the building or the ground. 'pose': the drone is teleported, and only the new
        pose is tested (:meth:`_pose_collides`);
        the length is still that of the path, the distance between the poses the reports compare.
        """
        n, a = start.shape[:2]
        path = self.pose_space.move_path(start, end, self.orbit_centres())
        length = np.linalg.norm(np.diff(path, axis=-2), axis=-1).sum(axis=-1)
        if self.config.collision.check == "pose":
            return self._pose_collides(end), length
        legs = path.shape[-2] - 1
        collided, _ = self.collision.check(
            self._points_to_scene(path[:, :, :-1].reshape(n, a * legs, 3)),
            self._points_to_scene(path[:, :, 1:].reshape(n, a * legs, 3)),
            self.scene_ids,
        )
        return collided.reshape(n, a, legs).any(axis=-1), length

    def _take_views(self, env_mask: np.ndarray) -> np.ndarray:
        """Take the views of the ``env_mask`` envs (render, coverage, grids, image stacks); return the (N,) gain."""
        clock = time.perf_counter()
        local = self.scene_poses(self.poses)  # what the renderer and the coverage tracker are given
        frame = self._render(env_mask, local)
        clock = self._tick("render", clock)
        view_voxels = self._view_voxels(frame, local) if self.num_drones > 1 else None
        # One pass over the depth pixels for both coverage and the occupancy grids.
        gain = self.coverage.update(
            frame,
            local,
            self.scene_ids,
            env_mask=env_mask,
            occupancy=self.occupancy,
            occupancy_poses=self.poses,
        )
        if view_voxels is None:
            self.view_coverage[env_mask, 0] = self.coverage.ratio()[env_mask]
        else:
            gt_voxels = self.coverage.gt_voxel_counts[self.scene_ids]
            self.view_coverage[env_mask] = view_voxels[env_mask] / gt_voxels[env_mask, None]
        clock = self._tick("coverage+occupancy", clock)
        _push_view(self.gray_stack, env_mask, frame["gray"])
        if self.rgb_stack.shape[2]:
            _push_view(self.rgb_stack, env_mask, np.moveaxis(frame["rgb"], -1, -3))
        if self.config.episode.include_depth:
            self.depth_obs[env_mask] = _resize_depth(frame["depth"][env_mask], self.depth_obs.shape[-1])
        self.occupancy.observation(out=self._grid_obs, env_mask=env_mask)
        self._tick("observation", clock)
        return gain

    def _view_voxels(self, frame: dict[str, Any], local: np.ndarray) -> np.ndarray:
        """(N, A) GT voxels each env will have observed after each drone's view of ``frame``, the views counted
        in drone order: the observed voxels before plus the union of the sets drones 0..a newly see
        (``CoverageTracker.candidate_voxels``, the tracker's own cells), taken before the views are counted;
        ``local`` are the frame's poses in the scene frames (:meth:`scene_poses`)."""
        unassigned = np.flatnonzero(self.coverage.scene_ids < 0)
        if unassigned.size:  # as coverage.update would assign them, before the candidate kernel needs it
            self.coverage.reset(unassigned, self.scene_ids[unassigned])
        sets = self.coverage.candidate_voxels(frame, local)  # (N, A, W) new voxels of each view alone
        union = np.bitwise_count(np.bitwise_or.accumulate(sets, axis=1)).sum(axis=-1, dtype=np.int64)
        return self.coverage.observed_voxels()[:, None] + union

    def _render(self, env_mask: np.ndarray, local: np.ndarray) -> dict[str, Any]:
        """The frame of every env's current poses, rendering only the ``env_mask`` envs where that suffices.

        The frame is kept as ``_last_frame``, with the scenes it shows; its ``poses`` are the world poses (the
        renderer is given ``local``, the same poses in the scene frames, :meth:`scene_poses`). A partial reset
        takes views in a few envs only; the others' latest frame was rendered from their current poses, scenes
        and placements (checked here), so it is reused instead of rendered again.
        """
        last = self._last_frame
        idx = np.flatnonzero(env_mask)
        others = ~env_mask
        if (
            last is None
            or idx.size in (0, self.num_envs)
            or not np.array_equal(last["poses"][others], self.poses[others])
            or not np.array_equal(self._last_scene_ids[others], self.scene_ids[others])
            or not np.array_equal(self._last_placements[others], self.placements[others])
        ):
            frame = self.renderer.render(local, self.scene_ids)
        else:
            part = self.renderer.render(local[idx], self.scene_ids[idx])
            frame = dict(part)
            for key, value in part.items():
                if isinstance(value, np.ndarray):
                    frame[key] = last[key].copy()
                    frame[key][idx] = value
        frame["poses"] = self.poses.copy()
        self._last_frame, self._last_scene_ids = frame, self.scene_ids.copy()
        self._last_placements = self.placements.copy()
        return frame

    def _tick(self, stage: str, since: float) -> float:
        now = time.perf_counter()
        self.stage_seconds[stage] = self.stage_seconds.get(stage, 0.0) + (now - since)
        return now

    def _record_poses(self, env_mask: np.ndarray) -> None:
        views = self.step_count[env_mask]
        idx = np.nonzero(env_mask)[0]
        slot = np.minimum(views - 1, self.max_steps - 1)
        self.pose_history[idx, :, slot] = self.poses[idx]

    # ---------------------------------------------------------------- API
    def reset(
        self,
        env_idx: np.ndarray | list[int] | None = None,
        seed: int | None = None,
        scene_ids: np.ndarray | list[int] | None = None,
        placements: np.ndarray | list[list[float]] | None = None,
    ) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, dict[str, np.ndarray]]]:
        """Start new episodes in the envs ``env_idx`` (all by default) and take their first view.

        Draws the scenes, clears the episodes' bookkeeping and calls :meth:`_initialize_episode`.

        Args:
            env_idx: indices of the envs to reset; the others keep their episodes.
            seed: re-seeds the generator of scene draws and random starts first.
            scene_ids: the scene (index into ``scene_names``) for each reset env; drawn at random otherwise.
            placements: (len(env_idx), 3) where each reset env's building goes, offset x, y in metres and yaw
                in radians (``nbvtai.geometry.placement``); drawn within ``scene.offset_m`` and ``scene.yaw_deg``
                otherwise.

        Returns:
            observations and infos, dicts keyed by agent with (N, ...) values for all envs.
        """
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        idx = np.arange(self.num_envs) if env_idx is None else np.asarray(env_idx, dtype=np.int64).reshape(-1)
        if idx.size and (idx.min() < 0 or idx.max() >= self.num_envs):
            raise ValueError(f"env_idx must lie in [0, {self.num_envs}), got {idx.tolist()}")
        if scene_ids is None:
            chosen = self._rng.integers(0, len(self.scene_names), size=idx.size)
        else:
            chosen = np.asarray(scene_ids, dtype=np.int64).reshape(-1)
            if chosen.shape != idx.shape or chosen.min() < 0 or chosen.max() >= len(self.scene_names):
                raise ValueError(f"scene_ids must be {idx.size} indices in [0, {len(self.scene_names)})")
        if placements is None:
            bound = self.config.scene
            placed = draw_placements(self._rng, idx.size, bound.offset_m, bound.yaw_deg)
        else:
            placed = np.asarray(placements, dtype=np.float64)
            if placed.shape != (idx.size, 3) or not np.isfinite(placed).all():
                raise ValueError(f"placements must be {idx.size} finite rows (x_m, y_m, yaw_rad), got {placed.shape}")
        self.scene_ids[idx] = chosen
        self.placements[idx] = placed
        self.pose_history[idx] = 0.0
        self.gray_stack[idx] = 0
        self.rgb_stack[idx] = 0
        self.depth_obs[idx] = 0.0
        self.clipped_count[idx] = 0
        self.collision_count[idx] = 0
        self.flown_m[idx] = 0.0
        self.collided[idx] = False
        self.too_close[idx] = False
        self.episode_over[idx] = False
        self._terminated[idx] = False
        self._truncated[idx] = False
        self.step_count[idx] = 1
        self._initialize_episode(idx)
        self.agents = list(self.possible_agents)
        no_event = np.zeros((self.num_envs, self.num_drones), bool)
        return self.observations(), self._infos(np.zeros(self.num_envs), no_event, no_event)

    def step(self, actions: np.ndarray | dict[str, np.ndarray]) -> tuple[dict[str, Any], ...]:
        """Move every drone to its new absolute pose and take one view each.

        Args:
            actions: (N, A, D) array, or a dict ``{agent: (N, D)}``, D = ``pose_space.action_dims`` (5, or 3
                for the hemisphere action); continuous actions in [-1, 1] (values outside are clipped and
                counted), multidiscrete actions as grid indices.

        Returns:
            ``observations, rewards, terminations, truncations, infos``: dicts keyed by agent, every value
                batched over the N envs. Envs whose episode has ended are frozen (zero reward, the same flags)
                until they are reset.
        """
        acts = self._parse_actions(actions)
        centres = self.orbit_centres()
        new_poses, clipped = self.pose_space.to_pose(acts, self.poses, self._orbit_radius(), centres)
        active = ~self.episode_over
        new_poses = np.where(active[:, None, None], new_poses, self.poses)
        clipped &= active[:, None]
        clock = time.perf_counter()
        collided, move_m = self.move_collides(self.poses[..., :3], new_poses[..., :3])
        self._tick("collision", clock)
        collided &= active[:, None]
        if self.num_drones > 1:
            # Drones apart from one another: a move too close to another drone is blocked like a colliding one.
            moving = active[:, None] & ~collided
            self.too_close = self.separation.blocked(self.poses[..., :3], new_poses[..., :3], moving, centres)
            collided |= self.too_close
        # A refused move is not flown (the drone never left); inactive envs did not move.
        self.flown_m += np.where(collided | ~active[:, None], 0.0, move_m)
        # A colliding drone does not reach its new pose: it takes no new view (and in 'refuse' mode stays).
        new_poses = np.where(collided[..., None], self.poses, new_poses)
        self.poses = new_poses.astype(np.float32)
        self.collided = collided
        self.clipped_count += clipped
        self.collision_count += collided
        self.step_count[active] += 1
        self._record_poses(active)
        before = self.coverage.ratio().copy()
        gain = self._take_views(active)

        outcome = self.evaluate()
        # The bonus goes to the step that reaches completion, not to later steps that stay there.
        completed = outcome["completed"] & (before < self.config.coverage.completion_ratio)
        steps_taken = self.step_count - 1  # actions in this episode, the first view is not one
        reward = self.compute_reward(gain, steps_taken, completed, outcome["collided"])
        reward = np.where(active, reward, 0.0)
        # Frozen envs (episode over, not reset yet) repeat the flags they ended with.
        terminated = np.where(active, outcome["terminated"], self._terminated)
        truncated = np.where(active, outcome["truncated"], self._truncated)
        self._terminated, self._truncated = terminated.copy(), truncated.copy()
        self.episode_over |= terminated | truncated

        obs = self.observations()
        rewards = {agent: reward.astype(np.float32) for agent in self.possible_agents}
        terminations = {agent: terminated.copy() for agent in self.possible_agents}
        truncations = {agent: truncated.copy() for agent in self.possible_agents}
        infos = self._infos(gain, collided, clipped)
        return obs, rewards, terminations, truncations, infos

    # ---------------------------------------------------------------- task hooks
    def _initialize_episode(self, env_idx: np.ndarray) -> None:
        """Start the episodes of the envs ``env_idx`` (1-D int array) on the scenes already in ``scene_ids``.

        Gives their occupancy grids the placed scene's bounds (cleared to unknown), clears their coverage, places
        the drones at their start poses (``episode.start_pose``, or random free poses) and takes the first
        view. :meth:`reset` has drawn the scenes and cleared the episode's bookkeeping (counters, pose
        history, image stacks) before; ``step_count`` is 1, so the first view fills history slot 0.
        """
        bounds = self._occupancy_bounds(self.scene_ids[env_idx], self.placements[env_idx])
        self.occupancy.reset(env_idx, bounds=bounds)
        self.coverage.reset(env_idx, self.scene_ids[env_idx])
        self.poses[env_idx] = self._start_poses(env_idx)
        mask = np.zeros(self.num_envs, bool)
        mask[env_idx] = True
        self._record_poses(mask)
        self._take_views(mask)

    def compute_reward(
        self, coverage_gain: np.ndarray, steps_taken: np.ndarray, completed: np.ndarray, collided: np.ndarray
    ) -> np.ndarray:
        """(N,) reward of this step for every env, shared by the env's drones (``config.reward``).

        GenNBV's released reward: ``coverage_gain_scale`` x coverage gain, a step penalty after
        ``step_penalty_after`` actions, the completion bonus (unless the step collided) and the collision
        penalty. :meth:`step` sets the reward of frozen envs (episode over) to 0 afterwards.

        Args:
            coverage_gain: (N,) coverage ratio gained by this step's views (the ratio is in [0, 1]).
            steps_taken: (N,) actions taken in the episode, this one included (the first view is not one).
            completed: (N,) bool, the coverage ratio reached the completion ratio with this step.
            collided: (N,) bool, a drone of the env collided in this step.
        """
        rew = self.config.reward
        reward = rew.coverage_gain_scale * coverage_gain
        penalised = steps_taken > rew.step_penalty_after
        first = steps_taken == rew.step_penalty_after + 1
        reward = reward + np.where(penalised, np.where(first, rew.first_step_penalty, rew.step_penalty), 0.0)
        reward = reward + np.where(completed & ~collided, rew.completion_bonus, 0.0)
        return reward + np.where(collided, rew.collision_penalty, 0.0)

    def evaluate(self) -> dict[str, np.ndarray]:
        """What ends the episodes after this step's views: a dict of (N,) bool arrays.

        Facts: ``completed`` (coverage ratio at least ``coverage.completion_ratio``), ``collided`` (a drone's
        latest move collided), ``max_steps_reached`` (``episode.max_steps`` views taken). The rule GenNBV
        uses: ``terminated`` where completed, or collided when ``collision.on_collision`` is 'terminate';
        ``truncated`` where max_steps_reached and not terminated. :meth:`step` reads ``terminated`` and
        ``truncated`` for the envs whose episode is running, and passes ``completed`` (the step that first
        reaches it) and ``collided`` to :meth:`compute_reward`.
        """
        cfg = self.config
        completed = self.coverage.ratio() >= cfg.coverage.completion_ratio
        collided = self.collided.any(axis=1)
        max_steps_reached = self.step_count >= self.max_steps
        terminated = completed | collided if cfg.collision.on_collision == "terminate" else completed
        return {
            "completed": completed,
            "collided": collided,
            "max_steps_reached": max_steps_reached,
            "terminated": terminated,
            "truncated": max_steps_reached & ~terminated,
        }

    _STATE_ARRAYS = (
        "scene_ids",
        "placements",
        "poses",
        "pose_history",
        "step_count",
        "gray_stack",
        "depth_obs",
        "clipped_count",
        "collision_count",
        "flown_m",
        "episode_over",
        "_terminated",
        "_truncated",
    )

    @property
    def _state_arrays(self) -> tuple[str, ...]:
        """The arrays of :meth:`get_state`: the RGB views only where the observation keeps them, so that the
        states of envs without them read as before."""
        return self._STATE_ARRAYS + (("rgb_stack",) if self.rgb_stack.shape[2] else ())

    def get_state(self) -> dict[str, Any]:
        """Everything an episode in progress depends on (grids, coverage, poses, views, the generator's
        state), as picklable copies: :meth:`set_state` on an env of the same dataset, split and config
        continues every episode exactly where it was (training checkpoints use it to resume)."""
        state: dict[str, Any] = {name: getattr(self, name).copy() for name in self._state_arrays}
        state["rng"] = self._rng.bit_generator.state
        state["occupancy"] = self.occupancy.state()
        state["coverage"] = self.coverage.state()
        state["scene_names"] = list(self.scene_names)
        return state

    def set_state(self, state: dict[str, Any]) -> None:
        """Restore a state saved by :meth:`get_state`."""
        if list(state["scene_names"]) != self.scene_names:
            raise ValueError("env state belongs to an env over other scenes (dataset or split differ)")
        for name in self._state_arrays:
            current = getattr(self, name)
            if name == "placements" and name not in state:
                value = np.zeros_like(current)  # saved before placements existed: the dataset's own placement
            else:
                value = np.asarray(state[name])
            if value.shape != current.shape:
                raise ValueError(f"env state: {name} has shape {value.shape}, this env's is {current.shape}")
            setattr(self, name, value.astype(current.dtype, copy=True))
        self._rng.bit_generator.state = state["rng"]
        self.occupancy.set_state(state["occupancy"])
        self.coverage.set_state(state["coverage"])
        self.occupancy.observation(out=self._grid_obs)

    def observations(self) -> dict[str, dict[str, np.ndarray]]:
        """Current observations keyed by agent: dicts of fresh (N, ...) arrays (the grid is the scene's)."""
        clock = time.perf_counter()
        out = self._observations()
        self._tick("observation", clock)
        return out

    def _observations(self) -> dict[str, dict[str, np.ndarray]]:
        grid = self._grid_obs
        centres = self.orbit_centres()
        if centres is not None:
            # A moved building's grid and poses read as if the drones flew about the unmoved one: the voxel
            # centres and the positions relative to the footprint centre (the workspace's edges still clip).
            grid = grid.copy()
            grid[..., :3] -= centres[:, :, None, None].astype(np.float32)
        history = self.pose_space.normalize(self.pose_history, None if centres is None else centres[:, :, None])
        slots = np.arange(self.max_steps)[None, :] < np.minimum(self.step_count, self.max_steps)[:, None]
        history = np.where(slots[:, None, :, None], history, 0.0).astype(np.float32)
        pose_mask = slots.astype(np.float32)
        step = (np.minimum(self.step_count, self.max_steps) / self.max_steps).astype(np.float32)[:, None]
        out = {}
        for a, agent in enumerate(self.possible_agents):
            # Callers keep what they are given: every call returns new arrays.
            entry = {
                "grid": grid.copy(),
                "gray": self.gray_stack[:, a].copy(),
                "poses": history[:, a].copy(),
                "pose_mask": pose_mask.copy(),
                "step": step.copy(),
            }
            if self.rgb_stack.shape[2]:
                entry["rgb"] = self.rgb_stack[:, a].reshape(self.num_envs, -1, *self.rgb_stack.shape[-2:]).copy()
            if self.config.episode.include_depth:
                entry["depth"] = self.depth_obs[:, a].copy()
            out[agent] = entry
        return out

    def _infos(self, gain: np.ndarray, collided: np.ndarray, clipped: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
        ratio = self.coverage.ratio().astype(np.float32)
        return {
            agent: {
                "coverage_ratio": ratio,
                "coverage_gain": np.asarray(gain, np.float32),
                "step": self.step_count.copy(),
                "collision": collided[:, a].copy(),
                "action_clipped": clipped[:, a].copy(),
                "clipped_actions": self.clipped_count[:, a].copy(),
                "pose": self.poses[:, a].copy(),
                "scene_id": self.scene_ids.copy(),
            }
            for a, agent in enumerate(self.possible_agents)
        }

    def _parse_actions(self, actions: np.ndarray | dict[str, np.ndarray]) -> np.ndarray:
        n, a, d = self.num_envs, self.num_drones, self.pose_space.action_dims
        if isinstance(actions, dict):
            missing = [agent for agent in self.possible_agents if agent not in actions]
            if missing:
                raise ValueError(f"actions: no action for {', '.join(missing)}")
            acts = np.stack([np.asarray(actions[agent], np.float64).reshape(n, d) for agent in self.possible_agents], 1)
        else:
            acts = np.asarray(actions, np.float64)
            if acts.shape != (n, a, d):
                raise ValueError(f"actions must have shape ({n}, {a}, {d}), got {acts.shape}")
        bad = ~np.isfinite(acts).all(axis=-1)
        if bad.any():
            env, drone = map(int, np.argwhere(bad)[0])
            raise ValueError(
                f"actions: NaN or infinite action for env {env}, drone {drone} ({self.possible_agents[drone]})"
            )
        return acts

    def to_action(self, poses: np.ndarray) -> np.ndarray:
        """The (N, A, D) actions that move the drones from their current poses to ``poses`` (N, A, 5) radians."""
        return self.pose_space.to_action(poses, self.poses, self._orbit_radius(), self.orbit_centres())

    def _orbit_radius(self) -> np.ndarray:
        """(N, 1) hemisphere radius of each env's scene in metres (the orbit action's unit of distance)."""
        return self._scene_radius[self.scene_ids][:, None]

    def gt_points(self, scene: int) -> np.ndarray:
        """(P, 3) float32 ground-truth surface points of scene ``scene`` (index into ``scene_names``), metres, in
        the scene's own frame (an episode's placement moves them by ``placements[env]``)."""
        return self.dataset.gt_points(self.scene_names[scene])

    @property
    def last_frame(self) -> dict[str, Any] | None:
        """The renderer's output of the latest views (depth, hit kind, gray...), for inspection."""
        return self._last_frame

    def hemisphere_radius(
        self, scene: int, minimum_m: float = HEMISPHERE_MIN_RADIUS_M, clearance_m: float = HEMISPHERE_CLEARANCE_M
    ) -> float:
        """The hemisphere baselines' radius for scene ``scene`` (index into ``scene_names``), metres.

        The supplement's 9 m was chosen to clear the tallest test building; the footprint term
        (half-diagonal + 1 m) keeps wide buildings inside it, and the corner term (distance from the
        hemisphere's centre to the top corners of the bounding box + ``clearance_m``) keeps the upper rings
        off tall roofs (:func:`nbvtai.geometry.spherical.hemisphere_radius_m`). The baselines cap it by the
        action bounds; the orbit action measures distance in it.
        """
        return hemisphere_radius_m(self.scene_bounds[scene], minimum_m, clearance_m)

    def close(self) -> None:
        """Nothing to release explicitly: Taichi fields live as long as the process."""


def _push_view(stack: np.ndarray, env_mask: np.ndarray, view: np.ndarray) -> None:
    """Shift the ``env_mask`` envs' view history ``stack`` (N, A, M, ...) one slot older and put ``view``
    (N, A, ...) in its newest slot."""
    stack[env_mask] = np.roll(stack[env_mask], -1, axis=2)
    stack[env_mask, :, -1] = view[env_mask]


def _resize_depth(depth: np.ndarray, size: int) -> np.ndarray:
    """Nearest-neighbour resize of (..., H, W) depth images to (..., size, size)."""
    h, w = depth.shape[-2:]
    rows = (np.arange(size) * h // size).astype(np.int64)
    cols = (np.arange(size) * w // size).astype(np.int64)
    return depth[..., rows[:, None], cols[None, :]]
