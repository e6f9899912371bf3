"""Evaluation metrics of an NBV episode (host side, numpy; Open3D's KD-tree for nearest neighbours).

GenNBV's protocol (``docs/paper.md``): the coverage-ratio curve CR_1..CR_T over
the first T views (view 1 is the fixed first view), AUC = mean of CR_1..CR_T, FCR = CR_T, and accuracy
= Chamfer distance between the reconstructed points and the GT points. Two Chamfer variants, named for
what they are:

- ``chamfer_l1_m``: (mean_r min_g |r - g| + mean_g min_r |g - r|) / 2, in metres; the mean Euclidean
  distance, averaged over both directions.
- ``chamfer_squared_m2``: mean_r min_g |r - g|^2 + mean_g min_r |g - r|^2, in square metres: the sum of
  both directions of squared distances, which is what PyTorch3D's ``chamfer_distance`` returns with its
  defaults and what the paper's code reports.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np


def _padded_curve(curve: Sequence[float], num_views: int) -> np.ndarray:
    curve = np.asarray(curve, dtype=np.float64).ravel()
    if num_views < 1:
        raise ValueError(f"num_views must be at least 1, got {num_views}")
    if curve.size == 0:
        raise ValueError("the coverage curve is empty: it needs CR after the first view at least")
    if curve.size >= num_views:
        return curve[:num_views]
    # An episode that ended early (99 % reached) keeps its last coverage for the remaining views.
    return np.concatenate([curve, np.full(num_views - curve.size, curve[-1])])


def coverage_auc(curve: Sequence[float], num_views: int) -> float:
    """Mean of CR_1..CR_T (T = ``num_views``); a shorter curve is padded with its last value."""
    return float(_padded_curve(curve, num_views).mean())


def final_coverage(curve: Sequence[float], num_views: int) -> float:
    """CR_T, the coverage ratio after ``num_views`` views (the last value of a shorter curve)."""
    return float(_padded_curve(curve, num_views)[-1])


def nearest_distances(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(P,) float64 Euclidean distance (metres) from each source point to its nearest target point."""
    source = np.asarray(source, dtype=np.float64).reshape(-1, 3)
    target = np.asarray(target, dtype=np.float64).reshape(-1, 3)
    if source.shape[0] == 0:
        return np.empty(0, dtype=np.float64)
    if target.shape[0] == 0:
        raise ValueError("nearest_distances needs at least one target point")
    from scipy.spatial import cKDTree  # a k-d tree builds 100k points in about 30 ms

    distance, _ = cKDTree(target).query(source, k=1, workers=-1)
    return np.asarray(distance, dtype=np.float64)


@dataclass
class Chamfer:
    """Chamfer distances between a reconstruction R and the ground truth G."""

    accuracy_m: float
    """mean_r min_g |r - g|: how far reconstructed points lie from the GT surface, metres."""
    completeness_m: float
    """mean_g min_r |g - r|: how far GT points lie from the reconstruction, metres."""
    chamfer_l1_m: float
    """(accuracy_m + completeness_m) / 2, metres."""
    chamfer_squared_m2: float
    """mean_r min_g |r - g|^2 + mean_g min_r |g - r|^2, square metres (PyTorch3D / the paper's code)."""


CHAMFER_QUERY_POINTS = 20_000
"""Query points per direction of the Chamfer means (a seeded random subset when a set is larger)."""


def _query_subset(points: np.ndarray, limit: int | None, seed: int) -> np.ndarray:
    """At most ``limit`` points of ``points``, drawn without replacement with a fixed seed.

    Subsampling the *query* side of a nearest-neighbour mean leaves it unbiased (each query still finds its
    nearest point in the full target set); with 20,000 queries its standard error is about 1/140 of the
    spread of the distances. It makes accuracy about 5x cheaper, which the evaluation of 50 scenes x
    5 seeds x 6 policies needs.
    """
    if limit is None or points.shape[0] <= limit:
        return points
    return points[np.random.default_rng(seed).choice(points.shape[0], size=limit, replace=False)]


def chamfer(
    reconstructed: np.ndarray, gt_points: np.ndarray, max_query_points: int | None = CHAMFER_QUERY_POINTS, seed: int = 0
) -> Chamfer:
    """Chamfer distances between reconstructed points and GT points, both (P, 3) metres.

    Each directional mean is taken over at most ``max_query_points`` query points (seeded; None: all),
    against the full other set. An empty reconstruction gives NaN everywhere, with a warning, not an error.
    """
    reconstructed = np.asarray(reconstructed, dtype=np.float64).reshape(-1, 3)
    gt_points = np.asarray(gt_points, dtype=np.float64).reshape(-1, 3)
    if gt_points.shape[0] == 0:
        raise ValueError("chamfer needs at least one ground-truth point")
    if reconstructed.shape[0] == 0:
        warnings.warn("empty reconstruction: accuracy is NaN", RuntimeWarning, stacklevel=2)
        return Chamfer(math.nan, math.nan, math.nan, math.nan)
    forward = nearest_distances(_query_subset(reconstructed, max_query_points, seed), gt_points)
    backward = nearest_distances(_query_subset(gt_points, max_query_points, seed + 1), reconstructed)
    return Chamfer(
        accuracy_m=float(forward.mean()),
        completeness_m=float(backward.mean()),
        chamfer_l1_m=float((forward.mean() + backward.mean()) / 2.0),
        chamfer_squared_m2=float(np.mean(forward**2) + np.mean(backward**2)),
    )


def path_length(poses: np.ndarray) -> float:
    """Total distance flown in metres along straight segments between consecutive poses.

    ``poses``: (T, 5) or (T, 3) for one drone, or (T, A, 5) for A drones (their lengths are summed).
    """
    poses = np.asarray(poses, dtype=np.float64)
    if poses.ndim < 2 or poses.shape[-1] < 3:
        raise ValueError(f"poses must have shape (T, ..., 3 or 5), got {poses.shape}")
    if poses.shape[0] < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(poses[..., :3], axis=0), axis=-1).sum())


def collision_count(collided: Sequence[bool] | np.ndarray) -> int:
    """Number of steps (or drone steps) flagged as collisions."""
    return int(np.count_nonzero(np.asarray(collided, dtype=bool)))


@dataclass
class EpisodeMetrics:
    """The metrics of one evaluation episode (one scene, one seed)."""

    auc: float
    """Mean coverage ratio over the first T views, in [0, 1]."""
    final_coverage: float
    """Coverage ratio after T views, in [0, 1]."""
    chamfer_l1_m: float
    """Symmetric mean Euclidean Chamfer distance in metres (NaN for an empty reconstruction)."""
    chamfer_squared_m2: float
    """Sum of both directional mean squared distances in square metres (the paper's code)."""
    path_length_m: float
    """Distance flown in metres."""
    collisions: int
    """Number of collisions."""
    num_views: int
    """T, the views the AUC and FCR were taken over."""
    scene: str = ""
    """Scene name."""
    seed: int | None = None
    """Seed of the episode."""
    coverage_curve: list[float] = field(default_factory=list)
    """CR after each view of the episode (as recorded, not padded)."""
    poses_m_rad: list = field(default_factory=list)
    """The pose of every view of the episode, as recorded (one per value of ``coverage_curve``): nested lists
    shaped like the ``poses`` given to :func:`episode_metrics`, (views, drones, 5) in an evaluation, each pose
    (x, y, z in metres, pitch, yaw in radians) as in docs/design.md, float32 values written as their shortest
    decimals. Empty in reports older than it."""

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return asdict(self)


def episode_metrics(
    coverage_curve: Sequence[float],
    num_views: int,
    poses: np.ndarray,
    collided: Sequence[bool] | np.ndarray = (),
    reconstructed: np.ndarray | None = None,
    gt_points: np.ndarray | None = None,
    scene: str = "",
    seed: int | None = None,
    flown_m: float | None = None,
) -> EpisodeMetrics:
    """All metrics of one episode.

    Args:
        coverage_curve: CR after each view (view 1 first).
        num_views: T for AUC and FCR (30 for houses, 20 for objects).
        poses: the poses flown, (T, 5) or (T, A, 5) (metres, radians); kept as ``poses_m_rad``.
        collided: per-step collision flags.
        reconstructed: (K, 3) reconstructed points (e.g. ``CoverageTracker.reconstructed_points``);
            with ``gt_points``, gives the Chamfer distances (NaN when either is missing).
        gt_points: (P, 3) ground-truth points of the scene.
        flown_m: the distance flown (metres) where the moves were not straight segments (the orbit
            action flies arcs); default: the straight segments between the poses.
    """
    distances = Chamfer(math.nan, math.nan, math.nan, math.nan)
    if reconstructed is not None and gt_points is not None:
        distances = chamfer(reconstructed, gt_points)
    return EpisodeMetrics(
        auc=coverage_auc(coverage_curve, num_views),
        final_coverage=final_coverage(coverage_curve, num_views),
        chamfer_l1_m=distances.chamfer_l1_m,
        chamfer_squared_m2=distances.chamfer_squared_m2,
        path_length_m=path_length(poses) if flown_m is None else float(flown_m),
        collisions=collision_count(collided),
        num_views=int(num_views),
        scene=scene,
        seed=seed,
        coverage_curve=[float(c) for c in np.asarray(coverage_curve, dtype=np.float64).ravel()],
        # The env's poses are float32: each as the shortest decimal that reads back as the same float32
        # (10.1, not 10.100000381469727), so a replay renders the same views from half the digits.
        poses_m_rad=np.asarray(poses, dtype=np.float32).astype(str).astype(np.float64).tolist(),
    )


SUMMARY_FIELDS = ("auc", "final_coverage", "chamfer_l1_m", "chamfer_squared_m2", "path_length_m", "collisions")
"""The per-episode numbers that :func:`summarize` aggregates."""


def summarize(episodes: Sequence[EpisodeMetrics]) -> dict[str, dict[str, float]]:
    """Mean and standard deviation of each metric over episodes (all scenes and seeds).

    Returns ``{metric: {"mean", "std", "count", "seed_std"}}``: ``std`` is the population standard
    deviation over episodes; ``seed_std`` the standard deviation over seeds of the per-seed means (NaN
    with fewer than two seeds); NaN values (empty reconstructions) are left out and ``count`` says how
    many episodes each number rests on.
    """
    if len(episodes) == 0:
        raise ValueError("summarize needs at least one episode")
    seeds = np.array([-1 if e.seed is None else e.seed for e in episodes])
    summary: dict[str, dict[str, float]] = {}
    for name in SUMMARY_FIELDS:
        values = np.array([float(getattr(e, name)) for e in episodes])
        valid = ~np.isnan(values)
        entry = {"mean": math.nan, "std": math.nan, "count": float(valid.sum()), "seed_std": math.nan}
        if valid.any():
            entry["mean"] = float(values[valid].mean())
            entry["std"] = float(values[valid].std())
            per_seed = [values[valid & (seeds == s)].mean() for s in np.unique(seeds[valid])]
            if len(per_seed) >= 2:
                entry["seed_std"] = float(np.std(per_seed))
        summary[name] = entry
    return summary
