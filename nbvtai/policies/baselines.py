"""Baseline next-best-view planners (the supplement's list, a classical information-gain planner, and a
privileged oracle that bounds what greedy view selection can reach).

A planner acts on the env's view (:class:`nbvtai.policies.base.PolicyEnv`): ``reset(env, seed)`` at the
start of the episodes of all envs, then ``act(env, observations)`` returns the (N, A, 5) actions of the
next step. Planners think in poses (radians) and convert them with ``env.to_action``. The oracles are
privileged: they read the ground truth, which they are given at reset (:class:`nbvtai.policies.base.GroundTruth`).
The planners are listed by name in :mod:`nbvtai.policies.registry`.

Hemisphere: centred on the building's footprint centre at ground level, radius
max(9 m, footprint half-diagonal + 1 m, bounding-box top corner + 0.5 m) (the supplement's 9 m clears
the tallest test building; the other terms keep wide and tall buildings inside it; the rule and its
constants are in :mod:`nbvtai.geometry.spherical`), capped so that every pose lies inside the action
bounds. Every hemisphere pose looks at the centre.

Several drones per env (``nbv eval --drones K``) share the work: the uniform schedule is split into contiguous
arcs, one per drone; the random and greedy planners pick per drone in turn. Every planner keeps the env's
separation rule (:class:`nbvtai.envs.actions.SeparationRule`) as it keeps the collision rule: a drone does not
choose a pose that the rule would block. The beam oracle plans one drone.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from nbvtai.config import ActionConfig, CameraConfig
from nbvtai.envs.actions import SeparationRule
from nbvtai.geometry.camera import look_at_pose
from nbvtai.geometry.spherical import HEMISPHERE_MIN_RADIUS_M, spherical_to_position
from nbvtai.policies.base import GroundTruth, Planner, PolicyEnv
from nbvtai.sim.information_gain import InformationGain
from nbvtai.sim.raycast import Renderer

if TYPE_CHECKING:
    from nbvtai.sim.scene_bank import SceneBank

# The hemisphere's rings span the orbit action's default elevation range: a policy and the baselines fly alike.
MIN_ELEVATION_DEG = ActionConfig.orbit_elevation_deg[0]
"""Lowest ring of the hemisphere (10 degrees): keeps the drone well above the ground (z >= 1.5 m at 9 m)."""
MAX_ELEVATION_DEG = ActionConfig.orbit_elevation_deg[1]
"""Highest ring (75 degrees); the straight-down view of the pole is the episode's fixed first view."""


def hemisphere_radius(env: PolicyEnv, scene: int, minimum_m: float = HEMISPHERE_MIN_RADIUS_M) -> float:
    """The scene's hemisphere radius (see ``BatchedNBVEnv.hemisphere_radius``), capped by the action bounds."""
    radius = env.hemisphere_radius(scene, minimum_m)
    low, high = env.pose_space.low, env.pose_space.high
    cap = min(high[0], -low[0], high[1], -low[1], high[2])
    return float(min(radius, cap))


def hemisphere_pose(
    radius_m: float,
    elevation: np.ndarray,
    azimuth: np.ndarray,
    centre: np.ndarray | None = None,
    bounds: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """Poses (..., 5) on the hemisphere of ``radius_m`` around ``centre`` (3,) metres, looking at it (radians);
    None: the origin, the footprint centre of a building where the dataset put it, whose hemisphere
    :func:`hemisphere_radius` keeps inside the pose bounds. About a moved building's centre the hemisphere may
    reach past them (they stay where they are): with ``bounds`` (the pose bounds' low and high ends, metres
    first), such a view is moved into them, as the env would clip it, and still looks at the centre, so that
    the move a planner checks is the one flown."""
    elevation, azimuth = np.broadcast_arrays(np.asarray(elevation, np.float64), np.asarray(azimuth, np.float64))
    position = spherical_to_position(np.asarray(radius_m, np.float64), elevation, azimuth)
    if centre is None:
        return look_at_pose(position, np.zeros_like(position))
    centre = np.asarray(centre, np.float64)
    position = position + centre
    if bounds is not None:
        position = np.clip(position, np.asarray(bounds[0])[:3], np.asarray(bounds[1])[:3])
    return look_at_pose(position, np.broadcast_to(centre, position.shape))


def env_centres(env: PolicyEnv) -> list[np.ndarray | None]:
    """Each env's footprint centre (3,) metres, or None for every env where no building is moved
    (``PolicyEnv.orbit_centres``)."""
    centres = env.orbit_centres()
    return [None] * env.num_envs if centres is None else list(centres[:, 0])


def uniform_hemisphere_schedule(heights: int, azimuths: int, descending: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """Elevations and azimuths (radians) of the uniform baseline, ring by ring (lowest first by default).

    Rings are evenly spaced in elevation between the two limits; each ring is flown counter-clockwise and
    starts half an azimuth step beyond where the previous ring ended (so rings alternate by half a step),
    which keeps the move between rings a short chord. Lowest first sees the walls (most of the surface)
    early, which is what AUC rewards; ``descending=True`` flies the highest ring first.
    """
    elevations = np.radians(np.linspace(MAX_ELEVATION_DEG, MIN_ELEVATION_DEG, heights))
    if not descending:
        elevations = elevations[::-1]
    step = 2.0 * math.pi / azimuths
    rows, cols = [], []
    for ring in range(heights):
        rows.extend([elevations[ring]] * azimuths)
        cols.extend(np.mod(step * np.arange(azimuths) - 0.5 * step * ring + math.pi, 2.0 * math.pi) - math.pi)
    return np.array(rows), np.array(cols)


def _clear(env: PolicyEnv, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Whether each move from ``start`` to ``end`` poses is legal by the env's own rule (``collision.check``)."""
    collided, _ = env.move_collides(start[..., :3], end[..., :3])
    return ~collided


def _clear_and_apart(env: PolicyEnv, end: np.ndarray) -> np.ndarray:
    """(N, A) whether each drone's move to ``end`` (N, A, 5) is clear of the building and kept by the separation
    rule, the drones taken in index order as the env takes them (a drone after a refused one sees it hold)."""
    ok = _clear(env, env.poses, end)
    if env.num_drones > 1:
        rule = SeparationRule(env.config, env.pose_space)
        ok &= ~rule.blocked(env.poses[..., :3], end[..., :3], ok, env.orbit_centres())
    return ok


def _apart(env: PolicyEnv, drone: int, candidates: np.ndarray, chosen: np.ndarray) -> np.ndarray:
    """(N, C) whether drone ``drone``'s moves to each of the ``candidates`` (N, C, 5) keep the separation rule,
    given the poses ``chosen`` (N, A, 5) for the drones before it in this step (the later ones still hold
    their current poses, as the env compares them)."""
    n, c = candidates.shape[:2]
    if env.num_drones == 1:
        return np.ones((n, c), bool)
    rule = SeparationRule(env.config, env.pose_space)
    start = np.broadcast_to(env.poses[:, drone : drone + 1, :3], (n, c, 3))
    centres = env.orbit_centres()
    paths = rule.paths(start, candidates[..., :3], centres)
    earlier = rule.paths(env.poses[:, :drone, :3], chosen[:, :drone, :3], centres)
    later = rule.holding(env.poses[:, drone + 1 :, :3], paths.shape[-2])
    return ~rule.too_close(paths, np.concatenate([earlier, later], axis=1))


class RandomPlanner(Planner):
    """A uniformly random pose in the action bounds, resampled until the move does not collide."""

    name = "random"
    stochastic = True

    def __init__(self, max_tries: int = 100):
        self.max_tries = max_tries

    def next_poses(self, env: PolicyEnv) -> np.ndarray:
        low, high = env.pose_space.low, env.pose_space.high
        shape = (env.num_envs, env.num_drones, 5)
        poses = self.rng.uniform(low, high, size=shape)
        for _ in range(self.max_tries):
            ok = _clear_and_apart(env, poses.astype(np.float32))
            if ok.all():
                break
            poses = np.where(ok[..., None], poses, self.rng.uniform(low, high, size=shape))
        return poses.astype(np.float32)


class HemispherePlanner(Planner):
    """Shared set-up of the hemisphere baselines: per-env radius from the env's scene."""

    def radii(self, env: PolicyEnv) -> np.ndarray:
        return np.array([hemisphere_radius(env, int(s)) for s in env.scene_ids])

    def describe(self, env: PolicyEnv) -> dict[str, Any]:
        return {"hemisphere_radius_m": self.radii(env).tolist()}


class RandomHemispherePlanner(HemispherePlanner):
    """A random point on the hemisphere (uniform in area between the ring limits), looking at the centre."""

    name = "random-hemisphere"
    stochastic = True

    def __init__(self, max_tries: int = 100):
        self.max_tries = max_tries

    def _sample(self, env: PolicyEnv) -> np.ndarray:
        n, a = env.num_envs, env.num_drones
        lo, hi = math.sin(math.radians(MIN_ELEVATION_DEG)), math.sin(math.radians(MAX_ELEVATION_DEG))
        elevation = np.arcsin(self.rng.uniform(lo, hi, size=(n, a)))  # uniform in area on the sphere
        azimuth = self.rng.uniform(-math.pi, math.pi, size=(n, a))
        radii, centres = self.radii(env), env_centres(env)
        return np.stack([
            hemisphere_pose(radii[i], elevation[i], azimuth[i], centres[i], env.pose_space.bounds) for i in range(n)
        ])  # fmt: skip

    def next_poses(self, env: PolicyEnv) -> np.ndarray:
        poses = self._sample(env)
        for _ in range(self.max_tries):
            ok = _clear_and_apart(env, poses)
            if ok.all():
                break
            poses = np.where(ok[..., None], poses, self._sample(env))
        return poses.astype(np.float32)


class UniformHemispherePlanner(HemispherePlanner):
    """Fixed hemisphere positions, flown ring by ring: 5 heights x 6 azimuths by default, the supplement's
    schedule for the Houses3K test set; its schedule for OmniObject3D's objects, 4 heights x 5 azimuths, is
    ``heights=4, azimuths=5`` (``nbv eval --policy-option``). The objects of ``test_objects`` are evaluated
    with the default, whose first 19 views after the fixed one are its three lowest rings and one view of
    the fourth.

    Each step flies to the next unvisited pose of the schedule whose straight move is clear; a pose that
    cannot be reached from here (the chord would clip a corner of a wide building) is skipped for now and
    taken as soon as a clear move reaches it. When no unvisited pose is reachable the drone holds its pose.

    Several drones split the schedule into contiguous arcs: drone ``a`` of A starts ``a / A`` of the schedule
    further on and flies on from there, so each move is one step of the schedule, as for one drone (giving
    drone a every A-th pose instead would make every move A steps long). The drones choose in index order, a
    pose visited by any drone of the env is not taken again, and a pose the separation rule would refuse (too
    close to another drone) is skipped like an unreachable one.
    """

    name = "uniform-hemisphere"

    def __init__(self, heights: int = 5, azimuths: int = 6, descending: bool = False):
        self.heights, self.azimuths = heights, azimuths
        self.elevation, self.azimuth = uniform_hemisphere_schedule(heights, azimuths, descending)

    def reset(self, env: PolicyEnv, seed: int = 0, ground_truth: GroundTruth | None = None) -> None:
        super().reset(env, seed, ground_truth)
        count = len(self.elevation)
        self.visited = np.zeros((env.num_envs, count), bool)
        """(N, V) the poses of the schedule that a drone of the env has flown to."""
        # (N, V, 5)
        self.schedules = np.stack([
            self.schedule(env, int(s), centre) for s, centre in zip(env.scene_ids, env_centres(env))
        ])  # fmt: skip

    def schedule(self, env: PolicyEnv, scene: int, centre: np.ndarray | None = None) -> np.ndarray:
        """All (heights x azimuths, 5) poses of the schedule for a scene about ``centre`` (None: the origin), in
        flying order."""
        radius = hemisphere_radius(env, scene)
        return hemisphere_pose(radius, self.elevation, self.azimuth, centre, env.pose_space.bounds)

    def next_poses(self, env: PolicyEnv) -> np.ndarray:
        count = len(self.elevation)
        n, a = env.num_envs, env.num_drones
        rows = np.arange(n)
        poses = env.poses.copy()
        for drone in range(a):
            chosen = np.full(n, -1)
            # Try the drone's arc in schedule order, one batched collision check (all envs) per rank.
            for rank in range(count):
                index = (rank + drone * count // a) % count
                candidate = self.schedules[:, index : index + 1]  # (N, 1, 5)
                open_slot = (chosen < 0) & ~self.visited[:, index]
                if not open_slot.any():
                    continue
                start = env.poses[:, drone : drone + 1]
                ok = _clear(env, start, candidate.astype(np.float32))[:, 0]
                ok &= _apart(env, drone, candidate, poses)[:, 0]
                take = open_slot & ok
                chosen = np.where(take, index, chosen)
                poses[take, drone] = candidate[take, 0]
                if (chosen >= 0).all():
                    break
            # Marked at once: a later drone of this step does not take the same pose.
            self.visited[rows[chosen >= 0], chosen[chosen >= 0]] = True
        return poses.astype(np.float32)


def candidate_angles(
    elevations: int = 6, azimuths: int = 16, top_elevation_deg: float = 85.0, top_azimuths: int = 4
) -> tuple[np.ndarray, np.ndarray]:
    """Elevations and azimuths (radians) of the greedy planners' candidate views on the hemisphere.

    ``elevations`` rings evenly spaced between MIN_ELEVATION_DEG and MAX_ELEVATION_DEG with ``azimuths``
    views each (odd rings turned by half a step, so that views of neighbouring rings interleave), plus
    ``top_azimuths`` views at ``top_elevation_deg`` (0 for none): 6 x 16 + 4 = 100 by default.
    """
    rows, cols = [], []
    step = 2.0 * math.pi / azimuths
    for ring, elevation in enumerate(np.radians(np.linspace(MIN_ELEVATION_DEG, MAX_ELEVATION_DEG, elevations))):
        rows.extend([elevation] * azimuths)
        cols.extend(np.mod(step * (np.arange(azimuths) + 0.5 * (ring % 2)) + math.pi, 2.0 * math.pi) - math.pi)
    if top_azimuths > 0:
        top_step = 2.0 * math.pi / top_azimuths
        rows.extend([math.radians(top_elevation_deg)] * top_azimuths)
        cols.extend(np.mod(top_step * np.arange(top_azimuths) + math.pi, 2.0 * math.pi) - math.pi)
    return np.array(rows), np.array(cols)


class GreedyCandidatePlanner(HemispherePlanner):
    """Shared loop of the greedy planners: score every candidate view, fly to the best reachable one.

    Candidates are fixed hemisphere views (see :func:`candidate_angles`) looking at the centre. Each step,
    per env and drone, the planner takes the candidate with the largest score among those whose straight
    move from the drone's pose is clear and that this env's episode has not visited yet (ties: the lowest
    index). The score is the subclass's gain minus ``move_cost_per_m`` times the move's length in metres.
    Drones pick in turn (drone 0 first), and a later drone does not take a candidate taken before it, nor
    one the separation rule would refuse (too close to the poses taken before it or to the later drones).
    A drone with no candidate left holds its pose.

    Args:
        elevations, azimuths, top_elevation_deg, top_azimuths: the candidate set (:func:`candidate_angles`).
        move_cost_per_m: score subtracted per metre of the move (0: gain only).
    """

    def __init__(
        self,
        elevations: int = 6,
        azimuths: int = 16,
        top_elevation_deg: float = 85.0,
        top_azimuths: int = 4,
        move_cost_per_m: float = 0.0,
    ):
        self.elevation, self.azimuth = candidate_angles(elevations, azimuths, top_elevation_deg, top_azimuths)
        self.move_cost_per_m = float(move_cost_per_m)

    @property
    def num_candidates(self) -> int:
        """C, candidate views per env."""
        return len(self.elevation)

    def reset(self, env: PolicyEnv, seed: int = 0, ground_truth: GroundTruth | None = None) -> None:
        super().reset(env, seed, ground_truth)
        # (N, C, 5)
        self.candidates = np.stack([
            hemisphere_pose(r, self.elevation, self.azimuth, c, env.pose_space.bounds)
            for r, c in zip(self.radii(env), env_centres(env))
        ])  # fmt: skip
        self.visited = np.zeros((env.num_envs, self.num_candidates), bool)
        self.last_gains: np.ndarray | None = None

    def gains(self, env: PolicyEnv) -> np.ndarray:
        """(N, C) gain of every candidate view of every env (larger is better)."""
        raise NotImplementedError

    def next_poses(self, env: PolicyEnv) -> np.ndarray:
        n = env.num_envs
        gains = self.gains(env)
        self.last_gains = gains
        poses = env.poses.copy()
        rows = np.arange(n)
        for drone in range(env.num_drones):
            start = np.broadcast_to(env.poses[:, drone : drone + 1], self.candidates.shape)
            score = gains - self.move_cost_per_m * np.linalg.norm(self.candidates[..., :3] - start[..., :3], axis=-1)
            allowed = ~self.visited & _clear(env, start, self.candidates) & _apart(env, drone, self.candidates, poses)
            # argmax returns the first maximum: ties go to the lowest candidate index.
            best = np.argmax(np.where(allowed, score, -np.inf), axis=1)
            found = allowed[rows, best]
            poses[found, drone] = self.candidates[rows[found], best[found]]
            self.visited[rows[found], best[found]] = True
        return poses.astype(np.float32)


class GreedyInformationGainPlanner(GreedyCandidatePlanner):
    """Classical information-gain next-best view (Isler et al. 2016): the candidate that sees most unknown voxels.

    Each step casts a ``fan_size`` x ``fan_size`` fan of rays over the camera's field of view from every
    candidate through the env's occupancy grid and counts the distinct unknown voxels the view would see
    (:class:`nbvtai.sim.information_gain.InformationGain`; all envs x candidates x rays in one launch).

    The default fan of 64 x 64 gives a 20^3 grid seen from 9 m about 3 rays per voxel face, so that each
    unknown voxel in view is counted; ``unknown_depth`` 0 counts every unknown voxel up to the first occupied
    one (a frontier count, 1, is the other classical choice); the move cost is off by default.

    Args:
        fan_size: rays across (and down) the field of view per candidate.
        unknown_depth: unknown voxels a ray counts before it stops (0: all up to the first occupied voxel).
        **kwargs: the candidate set and ``move_cost_per_m`` (see :class:`GreedyCandidatePlanner`).
    """

    name = "greedy-ig"

    def __init__(self, fan_size: int = 64, unknown_depth: int = 0, **kwargs: Any):
        super().__init__(**kwargs)
        self.fan_size = int(fan_size)
        self.unknown_depth = int(unknown_depth)
        self._information_gain: Any = None

    def reset(self, env: PolicyEnv, seed: int = 0, ground_truth: GroundTruth | None = None) -> None:
        super().reset(env, seed, ground_truth)
        ig = self._information_gain
        if ig is None or ig.grid is not env.occupancy:
            self._information_gain = InformationGain(
                env.occupancy,
                self.num_candidates,
                fan_width=self.fan_size,
                fan_height=self.fan_size,
                fov_deg=env.config.camera.fov_deg,
                unknown_depth=self.unknown_depth,
            )

    def gains(self, env: PolicyEnv) -> np.ndarray:
        return self._information_gain.gains(self.candidates).astype(np.float64)


class OracleGreedyPlanner(GreedyCandidatePlanner):
    """Privileged reference: the candidate with the largest TRUE coverage gain, from renders of the real mesh.

    It reads the ground truth (the meshes and the GT voxels, :class:`nbvtai.policies.base.GroundTruth`).

    Each step renders every candidate against the scene's mesh at ``image_size`` x ``image_size`` (a second
    renderer on the env's scene bank) and counts the GT voxels each view would newly observe
    (:meth:`nbvtai.sim.coverage.CoverageTracker.candidate_gain`, with the tracker's voxel size and origin).
    It bounds what greedy selection from the same candidates can reach; it is not a rival.

    The render needs a pixel footprint near the coverage voxel (docs/design.md) or it undercounts the gain of
    far views and ranks them wrongly: the default 96 x 96 gives 0.19 m per pixel at 9 m, about the 0.2 m
    voxel of configs/eval_cpu.yaml.

    Args:
        image_size: side in pixels of the candidate renders (the env's camera is usually finer; a
            coarser render is cheaper, and still ranks candidates right while a pixel covers about a voxel).
        **kwargs: the candidate set and ``move_cost_per_m`` (see :class:`GreedyCandidatePlanner`).
    """

    name = "oracle-greedy"
    privileged = True

    def __init__(self, image_size: int = 96, **kwargs: Any):
        super().__init__(**kwargs)
        self.image_size = int(image_size)
        self._renderer: Any = None

    def reset(self, env: PolicyEnv, seed: int = 0, ground_truth: GroundTruth | None = None) -> None:
        super().reset(env, seed, ground_truth)
        bank = self.ground_truth.scene_bank
        self._renderer = candidate_renderer(self._renderer, bank, env.config.camera, self.image_size, self.image_size)

    def gains(self, env: PolicyEnv) -> np.ndarray:
        frame = self._renderer.render(self.ground_truth.scene_poses(self.candidates), env.scene_ids)
        return self.ground_truth.candidate_gain(frame, self.candidates).astype(np.float64)


class OracleBeamPlanner(GreedyCandidatePlanner):
    """Privileged reference without myopia: the order of candidate views with the largest AUC that a beam
    search over the true coverage finds, planned once per episode from renders of the real mesh. It reads the
    ground truth (the meshes and the GT voxels, :class:`nbvtai.policies.base.GroundTruth`).

    At reset every candidate is rendered with the env's own camera (so the plan's coverage is the one the env
    then measures) and the GT voxels each would newly observe after the fixed first view are taken as bitsets
    (:meth:`nbvtai.sim.coverage.CoverageTracker.candidate_voxels`). The coverage of a set of views is the size
    of the union of their sets, so a partial order of views is scored exactly on the host:
    :func:`beam_search_views` keeps the ``beam_width`` orders of t views with the largest sum of observed
    voxels over the views so far (AUC's numerator) and extends each by every unvisited candidate that a clear
    move reaches (the env's own rule). ``beam_width`` 1 is greedy on the true gain at the env's resolution;
    a wider beam can take a view of smaller gain now for a larger one later. It is a reference for what
    ordering alone is worth, not a rival, and no bound over every policy: a policy may fly off the candidates.

    Args:
        beam_width: orders kept per view (B).
        **kwargs: the candidate set (see :class:`GreedyCandidatePlanner`; ``move_cost_per_m`` is not read).
    """

    name = "oracle-beam"
    privileged = True

    def __init__(self, beam_width: int = 16, **kwargs: Any):
        super().__init__(**kwargs)
        if beam_width < 1:
            raise ValueError(f"beam_width must be at least 1, got {beam_width}")
        self.beam_width = int(beam_width)
        self._renderer: Any = None

    def reset(self, env: PolicyEnv, seed: int = 0, ground_truth: GroundTruth | None = None) -> None:
        super().reset(env, seed, ground_truth)
        if env.num_drones != 1:
            raise ValueError(f"{self.name} plans the views of one drone per env, the env has {env.num_drones}")
        camera = env.config.camera
        bank = self.ground_truth.scene_bank
        self._renderer = candidate_renderer(self._renderer, bank, camera, camera.depth_width, camera.depth_height)
        n, c = self.candidates.shape[:2]
        # Render the candidates a few at a time: (N, C, H, W) depth at the env's camera is large.
        per_view_bytes = 5 * n * camera.depth_width * camera.depth_height
        chunk = int(np.clip(CANDIDATE_RENDER_BYTES // per_view_bytes, 1, c))
        sets = []
        for first in range(0, c, chunk):
            poses = np.ascontiguousarray(self.candidates[:, first : first + chunk], dtype=np.float32)
            frame = self._renderer.render(self.ground_truth.scene_poses(poses), env.scene_ids)
            sets.append(self.ground_truth.candidate_voxels(frame, poses))
        start = env.poses[:, 0].astype(np.float64)
        views_to_plan = env.max_steps - int(env.step_count.max())

        def clear(last: np.ndarray, nxt: np.ndarray) -> np.ndarray:
            rows = np.arange(n)[:, None]
            begin = np.where((last >= 0)[..., None], self.candidates[rows, np.maximum(last, 0)], start[:, None])
            return _clear(env, begin.astype(np.float32), self.candidates[rows, nxt].astype(np.float32))

        self.plan, self.planned_voxels = beam_search_views(
            np.concatenate(sets, axis=1), self.ground_truth.observed_voxels(), views_to_plan, self.beam_width, clear
        )
        self._view = 0

    def next_poses(self, env: PolicyEnv) -> np.ndarray:
        poses = env.poses.copy()
        if self._view < self.plan.shape[1]:
            chosen = self.plan[:, self._view]
            rows = np.nonzero(chosen >= 0)[0]
            poses[rows, 0] = self.candidates[rows, chosen[rows]]
        self._view += 1
        return poses.astype(np.float32)


CANDIDATE_RENDER_BYTES = 256 * 2**20
"""Host memory of one batch of the beam oracle's candidate renders (depth and hit kind), in bytes."""


def beam_search_views(
    sets: np.ndarray,
    observed: np.ndarray,
    views: int,
    beam_width: int,
    clear: Callable[[np.ndarray, np.ndarray], np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """Beam search, per env, for the order of ``views`` candidate views with the largest sum of coverage.

    Args:
        sets: (N, C, W) uint32 bitsets of the voxels each candidate newly observes.
        observed: (N,) voxels observed before the first planned view (counted at every view).
        views: number of views to plan.
        beam_width: partial orders kept per env after each view.
        clear: ``clear(last, next)`` with (N, K) candidate indices (``last`` -1: the start pose) gives
            (N, K) whether that move is allowed; it is asked only about the best-scoring extensions.

    Returns:
        (N, views) int candidate order (-1: the drone holds its pose, no allowed candidate left) and (N, views)
        int64 voxels observed after each planned view, of the order with the largest sum.

    Extensions of one view are ranked by the sum of observed voxels over the views so far (ties: the lower
    beam, then the lower candidate); two orders that have visited the same candidates and end at the same
    one have the same future, and only the better is kept.
    """
    n, c, words = sets.shape
    b = int(beam_width)
    # Per env and beam: covered voxels, visited candidates, last candidate, observed count, sum of counts,
    # the order and its curve of counts (beams padded to the widest env's count with copies of the worst).
    covered = np.zeros((n, 1, words), np.uint32)
    visited = np.zeros((n, 1, c), bool)
    last = np.full((n, 1), -1, np.int64)
    counts = np.asarray(observed, np.int64).reshape(n, 1)
    score = np.zeros((n, 1), np.int64)
    orders = np.zeros((n, 1, 0), np.int64)
    curves = np.zeros((n, 1, 0), np.int64)
    for _ in range(views):
        width = covered.shape[1]
        gain = np.stack(
            [np.bitwise_count(sets[e][None] & ~covered[e][:, None]).sum(-1, dtype=np.int64) for e in range(n)]
        )
        total = np.where(visited, -1, (score + counts)[..., None] + gain).reshape(n, width * c)
        ranked = np.argsort(-total, axis=1, kind="stable")
        keep: list[list[tuple[int, int]]] = [[] for _ in range(n)]
        seen: list[set[tuple[int, bytes]]] = [set() for _ in range(n)]
        for first in range(0, width * c, 4 * b):
            pending = [e for e in range(n) if len(keep[e]) < b and total[e, ranked[e, first]] >= 0]
            if not pending:
                break
            flat = ranked[:, first : first + 4 * b]
            beam, cand = np.divmod(flat, c)
            allowed = clear(np.take_along_axis(last, beam, axis=1), cand)
            for e in pending:
                for k in range(flat.shape[1]):
                    if len(keep[e]) == b or total[e, flat[e, k]] < 0:
                        break
                    key = (int(cand[e, k]), visited[e, beam[e, k]].tobytes())
                    if allowed[e, k] and key not in seen[e]:
                        seen[e].add(key)
                        keep[e].append((int(beam[e, k]), int(cand[e, k])))
        # An env without an allowed extension holds its best order's pose for this view (candidate -1).
        keep = [k or [(int(np.argmax(score[e])), -1)] for e, k in enumerate(keep)]
        width = max(len(k) for k in keep)
        picks = [k + [k[-1]] * (width - len(k)) for k in keep]
        beam = np.array([[p[0] for p in row] for row in picks])
        cand = np.array([[p[1] for p in row] for row in picks])
        rows = np.arange(n)[:, None]
        moved = cand >= 0
        new_gain = np.where(moved, gain[rows, beam, np.maximum(cand, 0)], 0)
        covered = covered[rows, beam] | np.where(moved[..., None], sets[rows, np.maximum(cand, 0)], np.uint32(0))
        visited = visited[rows, beam].copy()
        visited[rows, np.arange(width)[None], np.maximum(cand, 0)] |= moved
        last = np.where(moved, cand, last[rows, beam])
        counts = counts[rows, beam] + new_gain
        score = score[rows, beam] + counts
        orders = np.concatenate([orders[rows, beam], cand[..., None]], axis=-1)
        curves = np.concatenate([curves[rows, beam], counts[..., None]], axis=-1)
    best = np.argmax(score, axis=1)
    return orders[np.arange(n), best], curves[np.arange(n), best]


def candidate_renderer(
    renderer: Renderer | None, bank: SceneBank, camera: CameraConfig, width: int, height: int
) -> Renderer:
    """A depth-only renderer of the scene bank ``bank`` with the field of view and range of the env's
    ``camera`` at ``width`` x ``height`` pixels, for the oracles' candidate views: ``renderer`` itself if it
    already is one."""
    if (
        renderer is not None
        and renderer.bank is bank
        and renderer.fov_deg == float(camera.fov_deg)
        and (renderer.width, renderer.height) == (int(width), int(height))
    ):
        return renderer
    return Renderer(
        bank,
        width=width,
        height=height,
        fov_deg=camera.fov_deg,
        gray_size=0,
        near=camera.near_m,
        far=camera.far_m,
    )
