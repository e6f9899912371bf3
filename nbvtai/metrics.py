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

Beside them, the quality scores of the reconstruction that the NBV planners after GenNBV report (VIN-NBV, the
Gaussian-splatting planners) and the budgets Hestia reports at:

- precision, recall and F-score at a distance threshold tau (Knapitsch et al. 2017, "Tanks and Temples",
  Sec. 4): precision is the share of reconstructed points closer than tau to a GT point, recall the share of GT
  points closer than tau to a reconstructed point, F = 2PR / (P + R); at 5 cm and 10 cm
  (:data:`FSCORE_THRESHOLDS_M`);
- ``completeness_m``: mean_g min_r |g - r|, in metres, the completeness of the DTU benchmark (Aanaes et al.
  2016, "Large-Scale Data for Multiple-View Stereopsis", Sec. 5); its ratio form, the share of GT points
  within a threshold of the reconstruction, is the recall above;
- coverage and Chamfer L1 after 5, 10 and 20 views (:data:`BUDGET_VIEWS`, Hestia's budgets), where T reaches.

All of them come from the same nearest-neighbour distances, on the same query subsets, as the Chamfer means.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np


def padded_curve(curve: Sequence[float], num_views: int) -> np.ndarray:
    """(T,) float64 CR_1..CR_T of a coverage curve (T = ``num_views``): a shorter curve, an episode that ended
    early, is padded with its last value, a longer one cut at T."""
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
    return float(padded_curve(curve, num_views).mean())


def final_coverage(curve: Sequence[float], num_views: int) -> float:
    """CR_T, the coverage ratio after ``num_views`` views (the last value of a shorter curve)."""
    return float(padded_curve(curve, num_views)[-1])


def nearest_distances(source: np.ndarray, target: np.ndarray, tree: Any = None) -> np.ndarray:
    """(P,) float64 Euclidean distance (metres) from each source point to its nearest target point.

    ``tree``: a k-d tree of ``target`` built before (:func:`point_tree`), for several queries of one target.
    """
    source = np.asarray(source, dtype=np.float64).reshape(-1, 3)
    target = np.asarray(target, dtype=np.float64).reshape(-1, 3)
    if source.shape[0] == 0:
        return np.empty(0, dtype=np.float64)
    if target.shape[0] == 0:
        raise ValueError("nearest_distances needs at least one target point")
    distance, _ = (point_tree(target) if tree is None else tree).query(source, k=1, workers=-1)
    return np.asarray(distance, dtype=np.float64)


def point_tree(points: np.ndarray) -> Any:
    """A k-d tree (scipy's cKDTree) of (P, 3) points in metres; it builds 100k points in about 30 ms."""
    from scipy.spatial import cKDTree

    return cKDTree(np.asarray(points, dtype=np.float64).reshape(-1, 3))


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


def directional_distances(
    reconstructed: np.ndarray,
    gt_points: np.ndarray,
    max_query_points: int | None = CHAMFER_QUERY_POINTS,
    seed: int = 0,
    gt_tree: Any = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The nearest-neighbour distances (metres) every score of a reconstruction is taken from.

    Returns ``(forward, backward)``: from each of at most ``max_query_points`` reconstructed points (a subset
    drawn with ``seed``; None: all) to its nearest GT point, and from each of at most as many GT points (drawn
    with ``seed + 1``) to its nearest reconstructed point; each against the full other set (both (P, 3) metres).
    An empty reconstruction gives an empty ``forward`` and an empty ``backward``. ``gt_tree``: the GT points'
    :func:`point_tree`, where one episode scores several reconstructions against them.
    """
    reconstructed = np.asarray(reconstructed, dtype=np.float64).reshape(-1, 3)
    gt_points = np.asarray(gt_points, dtype=np.float64).reshape(-1, 3)
    if gt_points.shape[0] == 0:
        raise ValueError("scoring a reconstruction needs at least one ground-truth point")
    if reconstructed.shape[0] == 0:
        return np.empty(0, dtype=np.float64), np.empty(0, dtype=np.float64)
    forward = nearest_distances(_query_subset(reconstructed, max_query_points, seed), gt_points, gt_tree)
    backward = nearest_distances(_query_subset(gt_points, max_query_points, seed + 1), reconstructed)
    return forward, backward


def _chamfer_of(forward: np.ndarray, backward: np.ndarray) -> Chamfer:
    """The Chamfer distances of :func:`directional_distances`' output (NaN, with a warning, for no points)."""
    if forward.size == 0:
        warnings.warn("empty reconstruction: accuracy is NaN", RuntimeWarning, stacklevel=3)
        return Chamfer(math.nan, math.nan, math.nan, math.nan)
    return Chamfer(
        accuracy_m=float(forward.mean()),
        completeness_m=float(backward.mean()),
        chamfer_l1_m=float((forward.mean() + backward.mean()) / 2.0),
        chamfer_squared_m2=float(np.mean(forward**2) + np.mean(backward**2)),
    )


def chamfer(
    reconstructed: np.ndarray,
    gt_points: np.ndarray,
    max_query_points: int | None = CHAMFER_QUERY_POINTS,
    seed: int = 0,
    gt_tree: Any = None,
) -> Chamfer:
    """Chamfer distances between reconstructed points and GT points, both (P, 3) metres.

    Each directional mean is taken over at most ``max_query_points`` query points (seeded; None: all),
    against the full other set (:func:`directional_distances`). An empty reconstruction gives NaN everywhere,
    with a warning, not an error.
    """
    return _chamfer_of(*directional_distances(reconstructed, gt_points, max_query_points, seed, gt_tree))


FSCORE_THRESHOLDS_M = (0.05, 0.10)
"""The distance thresholds tau (metres) of precision, recall and F-score: 5 cm and 10 cm."""
BUDGET_VIEWS = (5, 10, 20)
"""The view budgets coverage and Chamfer are also given at (Hestia's); a budget beyond T is absent."""


@dataclass
class PrecisionRecall:
    """Precision, recall and F-score of a reconstruction at one distance threshold (Tanks and Temples)."""

    threshold_m: float
    """tau, metres."""
    precision: float
    """Share of reconstructed points closer than tau to a GT point, in [0, 1]; NaN for an empty reconstruction."""
    recall: float
    """Share of GT points closer than tau to a reconstructed point, in [0, 1] (0 for an empty reconstruction)."""
    fscore: float
    """2 * precision * recall / (precision + recall), in [0, 1]; 0 when both are 0 or the reconstruction is empty
    (the limit of the harmonic mean as recall goes to 0)."""


def _precision_recall_of(forward: np.ndarray, backward: np.ndarray, threshold_m: float) -> PrecisionRecall:
    """:class:`PrecisionRecall` at ``threshold_m`` from :func:`directional_distances`' output."""
    if not threshold_m > 0.0:
        raise ValueError(f"the distance threshold must be positive metres, got {threshold_m}")
    if forward.size == 0:
        return PrecisionRecall(float(threshold_m), math.nan, 0.0, 0.0)
    precision = float(np.mean(forward < threshold_m))
    recall = float(np.mean(backward < threshold_m))
    total = precision + recall
    return PrecisionRecall(float(threshold_m), precision, recall, 2.0 * precision * recall / total if total else 0.0)


def precision_recall(
    reconstructed: np.ndarray,
    gt_points: np.ndarray,
    threshold_m: float,
    max_query_points: int | None = CHAMFER_QUERY_POINTS,
    seed: int = 0,
) -> PrecisionRecall:
    """Precision, recall and F-score at ``threshold_m`` metres between reconstructed and GT points, (P, 3) metres.

    Taken over the query subsets of :func:`directional_distances` (those of :func:`chamfer` for the same
    ``max_query_points`` and ``seed``); a distance of exactly ``threshold_m`` does not count (strictly closer).
    """
    return _precision_recall_of(*directional_distances(reconstructed, gt_points, max_query_points, seed), threshold_m)


def threshold_field(score: str, threshold_m: float) -> str:
    """The name of a score at a threshold: ``fscore_5cm`` for ``("fscore", 0.05)``."""
    return f"{score}_{round(threshold_m * 100)}cm"


def budget_field(metric: str, views: int) -> str:
    """The name of a metric after a budget of views: ``chamfer_l1_m_at_10_views`` for ``("chamfer_l1_m", 10)``."""
    return f"{metric}_at_{views}_views"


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
    # The reconstruction's quality (:data:`QUALITY_FIELDS`) and the budgets (:data:`BUDGET_FIELDS`): None where
    # not measured (no reconstruction given, a budget beyond T, a report older than them), NaN where undefined.
    precision_5cm: float | None = None
    """Share of reconstructed points within 5 cm of the GT points."""
    recall_5cm: float | None = None
    """Share of GT points within 5 cm of the reconstruction."""
    fscore_5cm: float | None = None
    """F-score at 5 cm, the harmonic mean of precision and recall."""
    precision_10cm: float | None = None
    """Share of reconstructed points within 10 cm of the GT points."""
    recall_10cm: float | None = None
    """Share of GT points within 10 cm of the reconstruction."""
    fscore_10cm: float | None = None
    """F-score at 10 cm."""
    completeness_m: float | None = None
    """Mean distance from the GT points to the reconstruction in metres (DTU's completeness)."""
    coverage_at_5_views: float | None = None
    """CR after 5 views (the curve padded with its last value, as for FCR)."""
    coverage_at_10_views: float | None = None
    """CR after 10 views."""
    coverage_at_20_views: float | None = None
    """CR after 20 views."""
    chamfer_l1_m_at_5_views: float | None = None
    """Chamfer L1 of the reconstruction after 5 views, metres."""
    chamfer_l1_m_at_10_views: float | None = None
    """Chamfer L1 after 10 views, metres."""
    chamfer_l1_m_at_20_views: float | None = None
    """Chamfer L1 after 20 views, metres."""
    placement: list[float] | None = None
    """Where the episode placed the building, (x_m, y_m, yaw_rad) (``env.scene``, docs/design.md); None for the
    dataset's own placement. The poses are in the world frame, so a replay needs it."""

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
    reconstructed_at_views: Mapping[int, np.ndarray] | None = None,
    placement: Sequence[float] | None = None,
) -> EpisodeMetrics:
    """All metrics of one episode.

    Args:
        coverage_curve: CR after each view (view 1 first).
        num_views: T for AUC and FCR (30 for houses, 20 for objects).
        poses: the poses flown, (T, 5) or (T, A, 5) (metres, radians); kept as ``poses_m_rad``.
        collided: per-step collision flags.
        reconstructed: (K, 3) reconstructed points (e.g. ``CoverageTracker.reconstructed_points``);
            with ``gt_points``, gives the Chamfer distances (NaN when either is missing) and the quality
            scores (None when either is missing).
        gt_points: (P, 3) ground-truth points of the scene.
        flown_m: the distance flown (metres) where the moves were not straight segments (the orbit
            action flies arcs); default: the straight segments between the poses.
        reconstructed_at_views: the reconstruction after each budget of :data:`BUDGET_VIEWS` up to T, by its
            number of views, for the Chamfer L1 at that budget (with ``gt_points``; a budget left out is None).
        placement: (x_m, y_m, yaw_rad) where the episode placed the building; kept where it is not the identity.
    """
    distances = Chamfer(math.nan, math.nan, math.nan, math.nan)
    quality: dict[str, float | None] = dict.fromkeys(QUALITY_FIELDS)
    # One k-d tree of the GT points serves the final reconstruction and every budget's.
    scored = reconstructed is not None or bool(reconstructed_at_views)
    gt_tree = point_tree(gt_points) if scored and gt_points is not None and len(gt_points) else None
    if reconstructed is not None and gt_points is not None:
        forward, backward = directional_distances(reconstructed, gt_points, gt_tree=gt_tree)
        distances = _chamfer_of(forward, backward)
        for threshold_m in FSCORE_THRESHOLDS_M:
            scores = _precision_recall_of(forward, backward, threshold_m)
            for score in ("precision", "recall", "fscore"):
                quality[threshold_field(score, threshold_m)] = getattr(scores, score)
        quality["completeness_m"] = distances.completeness_m
    budgets: dict[str, float | None] = dict.fromkeys(BUDGET_FIELDS)
    for views in BUDGET_VIEWS:
        if views > num_views:
            continue  # Hestia's budgets beyond T: absent
        budgets[budget_field("coverage", views)] = final_coverage(coverage_curve, views)
        if gt_points is not None and views in (reconstructed_at_views or {}):
            distance = chamfer(reconstructed_at_views[views], gt_points, gt_tree=gt_tree)
            budgets[budget_field("chamfer_l1_m", views)] = distance.chamfer_l1_m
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
        **quality,
        **budgets,
        placement=[float(v) for v in placement] if placement is not None and any(placement) else None,
    )


SUMMARY_FIELDS = ("auc", "final_coverage", "chamfer_l1_m", "chamfer_squared_m2", "path_length_m", "collisions")
"""The per-episode numbers that :func:`summarize` aggregates, and every report's summary holds."""
QUALITY_FIELDS = (
    *(threshold_field(score, t) for t in FSCORE_THRESHOLDS_M for score in ("precision", "recall", "fscore")),
    "completeness_m",
)
"""The quality scores of an episode's reconstruction (:class:`EpisodeMetrics`), at :data:`FSCORE_THRESHOLDS_M`."""
BUDGET_FIELDS = tuple(budget_field(metric, v) for metric in ("coverage", "chamfer_l1_m") for v in BUDGET_VIEWS)
"""Coverage and Chamfer L1 after each of :data:`BUDGET_VIEWS` views (:class:`EpisodeMetrics`)."""
OPTIONAL_FIELDS = (*QUALITY_FIELDS, *BUDGET_FIELDS)
"""The per-episode numbers a report may lack (reports made before they were measured, budgets beyond T):
:func:`summarize` aggregates each that some episode has."""


def summarize(episodes: Sequence[EpisodeMetrics]) -> dict[str, dict[str, float]]:
    """Mean and standard deviation of each metric over episodes (all scenes and seeds).

    Returns ``{metric: {"mean", "std", "count", "seed_std"}}``: ``std`` is the population standard
    deviation over episodes; ``seed_std`` the standard deviation over seeds of the per-seed means (NaN
    with fewer than two seeds); NaN values (empty reconstructions) and None (not measured) are left out and
    ``count`` says how many episodes each number rests on. Every metric of :data:`SUMMARY_FIELDS` has an
    entry, each of :data:`OPTIONAL_FIELDS` one where some episode has it.
    """
    if len(episodes) == 0:
        raise ValueError("summarize needs at least one episode")
    seeds = np.array([-1 if e.seed is None else e.seed for e in episodes])
    summary: dict[str, dict[str, float]] = {}
    measured = [name for name in OPTIONAL_FIELDS if any(getattr(e, name) is not None for e in episodes)]
    for name in (*SUMMARY_FIELDS, *measured):
        values = np.array([math.nan if getattr(e, name) is None else float(getattr(e, name)) for e in episodes])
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
