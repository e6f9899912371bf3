"""A learned view scorer: greedy next-best view on a network's prediction of each candidate's coverage gain.

VIN-NBV (Frahm et al., 2025) plans greedily on a network that predicts how much each candidate view would
improve the reconstruction, trained by imitation. This is that policy on nbvtai's simulator. Each step:

1. The scorer integrates the newest views into a map of its own (an occupancy grid over the env grid's
   bounds, finer than the 20^3 grid the PPO policies observe; :class:`nbvtai.config.ScorerConfig`).
2. Every candidate view gets features computed from that map and the poses flown so far, nothing else:
   the distinct unknown voxels its fan of rays would see and the frontier voxels (the first unknown voxel
   along each ray; :class:`nbvtai.sim.information_gain.InformationGain`), both relative to the best
   candidate's and as log counts; where it is (height, distance from the centre, from its look-at point,
   from the drone); how far it is from every view taken (position and viewing direction); the episode's
   progress and the share of the map still unknown. The mean of each feature over the candidates is the
   state's context, appended to every candidate's features.
3. A small network scores every candidate from its features and the context; the drone flies to the
   best-scoring candidate whose straight move is clear and that the episode has not visited
   (:class:`nbvtai.policies.baselines.GreedyCandidatePlanner`'s loop, with its path-cost term).

Candidates are the greedy baselines' 100 hemisphere views plus, by default, 160 views beyond the hemisphere
(:func:`scorer_candidates`): nearer the building, lower, looking at points off the centre.

The network is trained (``nbvtai.workflows.train_scorer``) to rank the candidates by their true gain, the GT
voxels each would newly observe. The ground truth is read by the training's labels only: the policy is
neither privileged nor given it, and acts on the env's :class:`nbvtai.policies.base.PolicyEnv`.

A scorer travels as a weights-only file (``.safetensors``, header format ``nbvtai-scorer/1``) with its
:class:`ScorerConfig` in the header and its env config beside it (``<name>.yaml``), like the PPO policies.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from nbvtai.config import ScorerConfig, from_dict, to_dict
from nbvtai.files import write_atomically
from nbvtai.geometry.camera import look_at_pose
from nbvtai.geometry.spherical import spherical_to_position
from nbvtai.policies.base import GroundTruth, Planner, PolicyEnv
from nbvtai.policies.baselines import GreedyCandidatePlanner, _clear, env_centres, hemisphere_pose
from nbvtai.sim.information_gain import InformationGain
from nbvtai.sim.occupancy import OccupancyGrid

SCORER_FORMAT = "nbvtai-scorer/1"
"""The ``format`` entry of a scorer file's header (``nbvtai.policies.learned.load_policy`` reads it)."""

FEATURES: tuple[str, ...] = (
    "unknown_share",  # distinct unknown voxels in view / the best candidate's
    "frontier_share",  # frontier voxels in view / the best candidate's
    "log_unknown",  # log(1 + unknown voxels in view) / log(1 + map voxels)
    "log_frontier",  # log(1 + frontier voxels in view) / log(1 + map voxels)
    "height",  # z / hemisphere radius
    "distance",  # distance from the centre / hemisphere radius
    "target_offset",  # distance of the look-at point from the centre / hemisphere radius
    "move",  # length of the move from the drone / hemisphere radius
    "nearest_view",  # distance to the nearest view taken / hemisphere radius
    "direction_cosine",  # largest cosine between its optical axis and a taken view's
    "progress",  # views taken / views of the episode
    "map_unknown",  # share of the map's voxels still unknown
)
"""Per-candidate features, in the order of the network's input (the context repeats them, averaged)."""
SURFACE_FEATURES: tuple[str, ...] = (
    "surface_share",  # unknown voxels next to an occupied one in view / the best candidate's
    "log_surface",  # log(1 + those voxels) / log(1 + map voxels)
)
"""Features added after :data:`FEATURES` with ``ScorerConfig.surface_features``."""


def feature_names(settings: ScorerConfig) -> tuple[str, ...]:
    """The features of a scorer of ``settings``, in the order of its network's input."""
    return FEATURES + (SURFACE_FEATURES if settings.surface_features else ())


OFF_CENTRE_DISTANCES = (0.6, 0.8)
"""Distances of the off-centre candidates from their look-at point, as fractions of the hemisphere radius."""
OFF_CENTRE_ELEVATIONS_DEG = (15.0, 40.0)
"""Elevations of the off-centre candidates above their look-at point."""
OFF_CENTRE_TARGET_SHARE = 0.5
"""The side look-at points lie this share of the building's half-width from the centre, at 0.4 of its height."""


def scorer_candidates(radius_m: float, building: np.ndarray, settings: ScorerConfig, low: np.ndarray,
                      high: np.ndarray, centre: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """(C, 5) candidate poses of one scene (metres, radians).

    The hemisphere views of the greedy baselines (``candidate_angles``) and, with ``settings.off_centre``,
    views of five look-at points: the middle of the building's height above the centre and four points
    half-way to each side of its footprint at 0.4 of its height, each seen from
    ``off_centre_azimuths`` x 2 distances x 2 elevations. Positions are kept inside the pose bounds
    ``low``, ``high`` (5,) and 1 m above the ground; every candidate looks at its point.

    Args:
        radius_m: the scene's hemisphere radius.
        building: (2, 3) the building's world bounding box (min, max corner), metres.
        centre: (3,) the footprint centre the hemisphere views circle (``PolicyEnv.orbit_centres``); None: the
            origin, where the dataset put the building.
    """
    from nbvtai.policies.baselines import candidate_angles

    elevation, azimuth = candidate_angles(settings.elevations, settings.azimuths, top_azimuths=settings.top_azimuths)
    poses = [hemisphere_pose(radius_m, elevation, azimuth, centre, (low, high))]
    if settings.off_centre:
        lo, hi = np.asarray(building, np.float64)
        height = max(float(hi[2]), 1.0)
        share = OFF_CENTRE_TARGET_SHARE
        # Points share of the way from the footprint's centre (cx, cy) to each side: the origin (exactly) for a
        # building where the dataset put it, the moved box's centre for one an episode placed elsewhere.
        cx, cy = (lo[:2] + hi[:2]) / 2.0
        targets = np.array([
            [cx, cy, 0.5 * height],
            [cx + share * (lo[0] - cx), cy, 0.4 * height],
            [cx + share * (hi[0] - cx), cy, 0.4 * height],
            [cx, cy + share * (lo[1] - cy), 0.4 * height],
            [cx, cy + share * (hi[1] - cy), 0.4 * height],
        ])  # fmt: skip
        azimuths = 2.0 * math.pi * np.arange(settings.off_centre_azimuths) / settings.off_centre_azimuths
        for target in targets:
            for distance in OFF_CENTRE_DISTANCES:
                for elevation_deg in OFF_CENTRE_ELEVATIONS_DEG:
                    spherical = np.broadcast_arrays(distance * radius_m, math.radians(elevation_deg), azimuths)
                    offsets = spherical_to_position(*spherical)
                    position = target + offsets
                    position = np.clip(position, np.asarray(low[:3]), np.asarray(high[:3]))
                    position[:, 2] = np.maximum(position[:, 2], 1.0)
                    poses.append(look_at_pose(position, np.broadcast_to(target, position.shape)))
    return np.concatenate(poses).astype(np.float32)


class ViewScorer(nn.Module):
    """Score of every candidate of a state from its features and the state's context (their mean).

    Input (B, C, F) features, output (B, C) scores; two hidden layers of ``hidden`` ReLUs shared by all
    candidates, so the scorer takes any number of candidates.
    """

    def __init__(self, num_features: int = len(FEATURES), hidden: int = 64):
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(2 * num_features, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(), nn.Linear(hidden, 1)
        )

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        context = features.mean(dim=1, keepdim=True).expand_as(features)
        return self.net(torch.cat([features, context], dim=-1)).squeeze(-1)


class ScorerPolicy(GreedyCandidatePlanner):
    """The learned view scorer as a planner (neither stochastic nor privileged); see the module docstring.

    Args:
        settings: candidates, map, fan and network width.
        network: the trained :class:`ViewScorer` (a fresh one when None: untrained scores).
        name: the policy's name in reports.
    """

    name = "view-scorer"

    def __init__(self, settings: ScorerConfig | None = None, network: ViewScorer | None = None,
                 name: str = "view-scorer"):  # fmt: skip
        self.settings = settings or ScorerConfig()
        super().__init__(self.settings.elevations, self.settings.azimuths, top_azimuths=self.settings.top_azimuths,
                         move_cost_per_m=self.settings.move_cost_per_m)  # fmt: skip
        self.features_used = feature_names(self.settings)
        """The names of :meth:`features`' columns (:func:`feature_names`)."""
        if network is None:
            network = ViewScorer(len(self.features_used), hidden=self.settings.hidden)
        self.network = network
        self.network.eval()
        self.name = name
        self._map: OccupancyGrid | None = None
        self._unknown: InformationGain | None = None
        self._frontier: InformationGain | None = None
        self._surface: InformationGain | None = None

    # ------------------------------------------------------------------ episode bookkeeping

    def reset(self, env: PolicyEnv, seed: int = 0, ground_truth: GroundTruth | None = None) -> None:
        # The planner's own reset, not GreedyCandidatePlanner's: that one builds the hemisphere candidates alone,
        # which scorer_candidates builds here with the off-centre ones.
        Planner.reset(self, env, seed, ground_truth)
        self.last_gains = None
        low, high = env.pose_space.low, env.pose_space.high
        radii = self.radii(env)
        self.radius = radii
        self.candidates = np.stack([
            scorer_candidates(r, bounds, self.settings, low, high, centre)
            for r, bounds, centre in zip(radii, env.building_bounds, env_centres(env))
        ])  # fmt: skip
        self.visited = np.zeros(self.candidates.shape[:2], bool)
        self._ensure_map(env)
        self._map.reset(np.arange(env.num_envs), env.occupancy.bounds)
        self.taken: list[np.ndarray] = []
        self._observed_steps: np.ndarray | None = None
        self.observe(env)

    def _ensure_map(self, env: PolicyEnv) -> None:
        c = self.candidates.shape[1]
        if self._map is None or self._map.num_envs != env.num_envs or self._unknown.max_candidates < c:
            # The env's log-odds rule on the scorer's own, finer lattice.
            grid = OccupancyGrid.from_config(
                env.num_envs, env.config.occupancy, env.occupancy.bounds, env.config.camera.far_m,
                shape=self.settings.map_shape,
            )  # fmt: skip
            fov, size = env.config.camera.fov_deg, self.settings.fan_size
            self._map = grid
            self._unknown = InformationGain(grid, c, size, size, fov, unknown_depth=0)
            self._frontier = InformationGain(grid, c, size, size, fov, unknown_depth=1)
            self._surface = None
            if self.settings.surface_features:
                self._surface = InformationGain(grid, c, size, size, fov, unknown_depth=0, next_to_occupied=True)

    def observe(self, env: PolicyEnv) -> None:
        """Integrate the env's newest views into the scorer's map, once per step (a second call is a no-op)."""
        steps = np.asarray(env.step_count).copy()
        fresh = np.ones(len(steps), bool) if self._observed_steps is None else steps != self._observed_steps
        if not fresh.any():
            return
        if env.last_frame is not None:
            self._map.integrate(env.last_frame, env.poses, env_mask=fresh)
        self.taken.append(env.poses.astype(np.float64).copy())
        self._observed_steps = steps

    # ------------------------------------------------------------------ features and scores

    def features(self, env: PolicyEnv) -> np.ndarray:
        """(N, C, F) float32 features of every candidate (:attr:`features_used`), from the map and the poses flown."""
        self.observe(env)
        cand = self.candidates.astype(np.float64)
        n, c = cand.shape[:2]
        radius = self.radius[:, None]
        unknown = self._unknown.gains(self.candidates).astype(np.float64)
        frontier = self._frontier.gains(self.candidates).astype(np.float64)
        log_scale = math.log1p(float(np.prod(self.settings.map_shape)))

        def relative(counts: np.ndarray) -> np.ndarray:  # a share of the state's best candidate's count
            return counts / np.maximum(counts.max(axis=1, keepdims=True), 1.0)

        position = cand[..., :3]
        # The optical axis of each pose (x forward, pitch down positive: docs/design.md's pose convention).
        axis = _optical_axes(cand)
        taken = np.stack(self.taken, axis=1)  # (N, S, A, 5)
        taken = taken.reshape(n, -1, 5)
        gap = np.linalg.norm(position[:, :, None] - taken[:, None, :, :3], axis=-1).min(axis=2)
        cosine = np.einsum("ncd,nsd->ncs", axis, _optical_axes(taken)).max(axis=2)
        drone = env.poses[:, :1, :3].astype(np.float64)
        targets = _look_at_offsets(cand)
        states = self._map.states()
        unknown_share = (states == 0).reshape(n, -1).mean(axis=1)
        progress = np.asarray(env.step_count, np.float64) / float(env.max_steps)
        columns = [
            relative(unknown),
            relative(frontier),
            np.log1p(unknown) / log_scale,
            np.log1p(frontier) / log_scale,
            position[..., 2] / radius,
            np.linalg.norm(position, axis=-1) / radius,
            targets / radius,
            np.linalg.norm(position - drone, axis=-1) / radius,
            gap / radius,
            cosine,
            np.broadcast_to(progress[:, None], (n, c)),
            np.broadcast_to(unknown_share[:, None], (n, c)),
        ]
        if self._surface is not None:
            surface = self._surface.gains(self.candidates).astype(np.float64)
            columns += [relative(surface), np.log1p(surface) / log_scale]
        return np.stack(columns, axis=-1).astype(np.float32)

    def allowed(self, env: PolicyEnv, drone: int = 0) -> np.ndarray:
        """(N, C) bool: the candidates not visited this episode whose straight move from drone ``drone`` is clear."""
        start = np.broadcast_to(env.poses[:, drone : drone + 1], self.candidates.shape)
        return ~self.visited & _clear(env, start, self.candidates)

    def scores(self, features: np.ndarray) -> np.ndarray:
        """(N, C) float64 scores of (N, C, F) features (larger is better)."""
        with torch.no_grad():
            return self.network(torch.from_numpy(np.ascontiguousarray(features))).double().numpy()

    def gains(self, env: PolicyEnv) -> np.ndarray:
        scores = self.scores(self.features(env))
        # The path term is in units of the state's spread of scores, so one setting fits every scene.
        spread = np.maximum(scores.std(axis=1, keepdims=True), 1e-6)
        return scores / spread

    def describe(self, env: PolicyEnv) -> dict[str, Any]:
        facts = super().describe(env)
        facts["candidates"] = [int(self.candidates.shape[1])] * env.num_envs
        return facts


def _optical_axes(poses: np.ndarray) -> np.ndarray:
    """(..., 3) unit optical axes of poses (..., 5): yaw about +z from +x, pitch positive looking down."""
    pitch, yaw = poses[..., 3], poses[..., 4]
    return np.stack([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), -np.sin(pitch)], axis=-1)


def _look_at_offsets(poses: np.ndarray) -> np.ndarray:
    """(...,) horizontal distance from the centre of the point where each pose's optical axis comes closest to
    the vertical through the centre, metres (0 for the hemisphere's views, which look at the centre)."""
    axis = _optical_axes(poses)
    position = poses[..., :3]
    horizontal = np.maximum(np.hypot(axis[..., 0], axis[..., 1]), 1e-9)
    # Along the axis to the closest approach of the z axis, in the horizontal plane.
    t = -(position[..., 0] * axis[..., 0] + position[..., 1] * axis[..., 1]) / horizontal**2
    point = position[..., :2] + t[..., None] * axis[..., :2]
    return np.hypot(point[..., 0], point[..., 1])


# ---------------------------------------------------------------------------------------------- files


def save_scorer(path: str | Path, network: ViewScorer, settings: ScorerConfig, facts: dict[str, Any] | None = None
                ) -> Path:  # fmt: skip
    """Write a scorer as a weights-only policy file (float32 tensors, the settings and ``facts`` in the header)."""
    from safetensors.torch import save

    tensors = {f"scorer/{name}": t.detach().cpu().contiguous() for name, t in network.state_dict().items()}
    header = {
        "format": SCORER_FORMAT,
        "scorer": json.dumps(to_dict(settings)),
        "features": json.dumps(list(feature_names(settings))),
        "facts": json.dumps(facts or {}),
    }
    path = Path(path)
    return write_atomically(path, lambda tmp: tmp.write_bytes(save(tensors, metadata=header)))


def load_scorer(path: str | Path, header: dict[str, str], tensors: dict[str, torch.Tensor]) -> ScorerPolicy:
    """The :class:`ScorerPolicy` of a scorer file's ``header`` and ``tensors`` (read by
    ``nbvtai.policies.learned.load_policy``); a one-line ValueError names a header that does not fit."""
    try:
        settings = from_dict(ScorerConfig, json.loads(header["scorer"]), source=f"{path}: header 'scorer'")
        features = json.loads(header["features"])
    except KeyError as error:
        raise ValueError(f"{path}: the header has no {error.args[0]!r} entry") from None
    names = feature_names(settings)
    if tuple(features) != names:
        raise ValueError(f"{path}: the scorer was trained on features {features}, this version computes {names}")
    network = ViewScorer(len(names), hidden=settings.hidden)
    stored = {name.removeprefix("scorer/"): t.float() for name, t in tensors.items() if name.startswith("scorer/")}
    expected = network.state_dict()
    if set(stored) != set(expected) or any(stored[k].shape != expected[k].shape for k in expected):
        raise ValueError(f"{path}: its tensors do not fit a scorer of hidden width {settings.hidden}")
    network.load_state_dict(stored)
    name = Path(path).stem
    return ScorerPolicy(settings, network, name="view-scorer" if name in ("best", "last") else name)
