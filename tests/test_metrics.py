"""Episode metrics against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nbvtai.metrics import (
    EpisodeMetrics,
    chamfer,
    collision_count,
    coverage_auc,
    episode_metrics,
    final_coverage,
    path_length,
    summarize,
)


def test_auc_and_final_coverage_by_hand():
    curve = [0.2, 0.5, 0.7, 0.9]
    assert coverage_auc(curve, 4) == pytest.approx((0.2 + 0.5 + 0.7 + 0.9) / 4)
    assert coverage_auc(curve, 2) == pytest.approx(0.35)
    assert final_coverage(curve, 3) == pytest.approx(0.7)


def test_short_curve_is_padded_with_its_last_value():
    curve = [0.5, 0.995]  # ended early at 99 %
    assert coverage_auc(curve, 5) == pytest.approx((0.5 + 4 * 0.995) / 5)
    assert final_coverage(curve, 5) == pytest.approx(0.995)
    with pytest.raises(ValueError, match="empty"):
        coverage_auc([], 3)


def test_chamfer_on_tiny_point_sets():
    reconstructed = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    gt = np.array([[0.0, 0, 0], [1.0, 0, 0], [1.0, 3.0, 0]])
    result = chamfer(reconstructed, gt)
    # R -> G: 0, 0. G -> R: 0, 0, 3.
    assert result.accuracy_m == pytest.approx(0.0)
    assert result.completeness_m == pytest.approx(1.0)
    assert result.chamfer_l1_m == pytest.approx(0.5)
    assert result.chamfer_squared_m2 == pytest.approx(0.0 + 9.0 / 3)
    shifted = chamfer(gt + [0, 0, 0.1], gt)
    assert shifted.chamfer_l1_m == pytest.approx(0.1)
    assert shifted.chamfer_squared_m2 == pytest.approx(0.02)


def test_empty_reconstruction_is_nan_with_a_warning():
    with pytest.warns(RuntimeWarning, match="empty reconstruction"):
        result = chamfer(np.zeros((0, 3)), np.ones((4, 3)))
    assert math.isnan(result.chamfer_l1_m) and math.isnan(result.chamfer_squared_m2)


def test_path_length_and_collisions():
    poses = np.array([[0, 0, 0, 0.3, 1.0], [3, 4, 0, 0, 0], [3, 4, 2, 1, 2]], dtype=np.float32)
    assert path_length(poses) == pytest.approx(7.0)
    assert path_length(np.stack([poses, poses], axis=1)) == pytest.approx(14.0)
    assert path_length(poses[:1]) == 0.0
    assert collision_count([False, True, True]) == 2


def test_episode_metrics_and_summary():
    gt = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    poses = np.array([[0, 0, 0, 0, 0], [0, 0, 1, 0, 0]], dtype=np.float32)
    first = episode_metrics([0.4, 0.8], 2, poses, [False, True], gt, gt, scene="a", seed=0)
    assert (first.auc, first.final_coverage, first.path_length_m, first.collisions) == (
        pytest.approx(0.6), pytest.approx(0.8), pytest.approx(1.0), 1,
    )  # fmt: skip
    assert first.chamfer_l1_m == pytest.approx(0.0)
    assert first.poses_m_rad == [[0.0, 0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0, 0.0]]  # plain lists, for JSON
    tilted = np.array([[0.1, 0.2, 10.1, math.pi / 2, -math.pi]], dtype=np.float32)
    recorded = episode_metrics([0.5], 1, tilted).poses_m_rad
    assert recorded[0][:3] == [0.1, 0.2, 10.1]  # short decimals, which read back as the same float32 poses
    assert np.array_equal(np.asarray(recorded, np.float32), tilted)
    rng = np.random.default_rng(0)
    many = rng.uniform(-12, 12, (1000, 5)).astype(np.float32)
    assert np.array_equal(np.asarray(episode_metrics([0.5], 1, many).poses_m_rad, np.float32), many)
    second = episode_metrics([0.2], 2, poses, scene="b", seed=1)  # no reconstruction: NaN accuracy
    assert isinstance(second, EpisodeMetrics) and math.isnan(second.chamfer_l1_m)
    summary = summarize([first, second])
    assert summary["auc"]["mean"] == pytest.approx(0.4)
    assert summary["auc"]["std"] == pytest.approx(0.2)
    assert summary["auc"]["seed_std"] == pytest.approx(0.2)
    assert summary["chamfer_l1_m"]["count"] == 1 and summary["chamfer_l1_m"]["mean"] == pytest.approx(0.0)
    assert summary["collisions"]["mean"] == pytest.approx(0.5)
    assert first.to_dict()["scene"] == "a"


def test_precision_recall_and_fscore_on_hand_built_point_sets():
    from nbvtai.metrics import precision_recall

    gt = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0], [3.0, 0, 0]])
    # Four reconstructed points, 2 cm, 7 cm, 58 cm (|(0.5, 0.3)|) and 12 cm from their nearest GT point; the GT
    # points lie 2 cm, 7 cm, 58 cm and 12 cm from theirs.
    reconstructed = np.array([[0.0, 0.02, 0], [1.0, 0, 0.07], [1.5, 0.3, 0], [3.12, 0, 0]])
    at_5cm = precision_recall(reconstructed, gt, 0.05)
    assert (at_5cm.precision, at_5cm.recall) == (1 / 4, 1 / 4)  # only the 2 cm pair
    assert at_5cm.fscore == pytest.approx(2 * 0.25 * 0.25 / 0.5)
    at_10cm = precision_recall(reconstructed, gt, 0.10)
    assert (at_10cm.precision, at_10cm.recall) == (pytest.approx(2 / 4), pytest.approx(2 / 4))
    at_20cm = precision_recall(reconstructed, gt, 0.20)
    precision, recall = 3 / 4, 3 / 4  # the 58 cm point and the GT point (2, 0, 0) stay out
    assert (at_20cm.precision, at_20cm.recall) == (pytest.approx(precision), pytest.approx(recall))
    assert at_20cm.fscore == pytest.approx(2 * precision * recall / (precision + recall))
    # Unequal precision and recall: one reconstructed point on the first of four GT points.
    single = precision_recall(gt[:1], gt, 0.05)
    assert (single.precision, single.recall, single.fscore) == (1.0, 0.25, pytest.approx(2 * 0.25 / 1.25))


def test_precision_recall_of_an_empty_or_distant_reconstruction():
    from nbvtai.metrics import precision_recall

    gt = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    empty = precision_recall(np.zeros((0, 3)), gt, 0.05)
    assert math.isnan(empty.precision) and empty.recall == 0.0 and empty.fscore == 0.0
    far = precision_recall(gt + [0, 0, 5.0], gt, 0.05)
    assert (far.precision, far.recall, far.fscore) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="positive metres"):
        precision_recall(gt, gt, 0.0)
    with pytest.raises(ValueError, match="at least one ground-truth point"):
        precision_recall(gt, np.zeros((0, 3)), 0.05)


def test_scores_use_the_chamfer_query_subsets():
    from nbvtai.metrics import directional_distances, precision_recall

    rng = np.random.default_rng(3)
    gt = rng.uniform(0, 1, (400, 3))
    reconstructed = gt[:300] + rng.normal(0, 0.03, (300, 3))
    # With 50 query points of 300 and 400, the scores are those of the seeded subsets, the Chamfer's.
    forward, backward = directional_distances(reconstructed, gt, max_query_points=50, seed=7)
    assert forward.shape == backward.shape == (50,)
    assert chamfer(reconstructed, gt, 50, 7).chamfer_l1_m == pytest.approx((forward.mean() + backward.mean()) / 2)
    scores = precision_recall(reconstructed, gt, 0.05, max_query_points=50, seed=7)
    assert scores.precision == np.mean(forward < 0.05) and scores.recall == np.mean(backward < 0.05)
    # An independent reference for the full sets: the brute-force distance matrix.
    full = np.linalg.norm(reconstructed[:, None] - gt[None], axis=-1)
    everything = precision_recall(reconstructed, gt, 0.05, max_query_points=None)
    assert everything.precision == pytest.approx(np.mean(full.min(axis=1) < 0.05))
    assert everything.recall == pytest.approx(np.mean(full.min(axis=0) < 0.05))


def test_episode_quality_and_budgets_by_hand():
    from nbvtai.metrics import BUDGET_FIELDS, OPTIONAL_FIELDS, QUALITY_FIELDS

    gt = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0], [3.0, 0, 0]])
    reconstructed = np.array([[0.0, 0, 0.03], [1.0, 0, 0.08]])  # 3 cm and 8 cm above the first two GT points
    curve = [0.1 * v for v in range(1, 9)]  # CR after views 1..8, an episode that ended after 8 of 12 views
    poses = np.zeros((8, 1, 5), np.float32)
    episode = episode_metrics(
        curve, 12, poses, reconstructed=reconstructed, gt_points=gt, reconstructed_at_views={5: reconstructed[:1]}
    )
    assert (episode.precision_5cm, episode.recall_5cm) == (0.5, 0.25)
    assert episode.fscore_5cm == pytest.approx(2 * 0.5 * 0.25 / 0.75)
    assert (episode.precision_10cm, episode.recall_10cm, episode.fscore_10cm) == (1.0, 0.5, pytest.approx(2 / 3))
    # DTU's completeness: the mean GT -> R distance, 0.03, 0.08, then 1 m and 2 m from (1, 0, 0.08).
    assert episode.completeness_m == pytest.approx((0.03 + 0.08 + math.hypot(1, 0.08) + math.hypot(2, 0.08)) / 4)
    assert episode.coverage_at_5_views == pytest.approx(0.5)
    assert episode.coverage_at_10_views == pytest.approx(0.8)  # past its end: its last value, as for FCR
    assert episode.coverage_at_20_views is None  # beyond T = 12
    # After 5 views the reconstruction held only its first point: (0.03 + (0.03 + 1.0x + 2.0x + 3.0x) / 4) / 2.
    after_five = (0.03 + (0.03 + math.hypot(1, 0.03) + math.hypot(2, 0.03) + math.hypot(3, 0.03)) / 4) / 2
    assert episode.chamfer_l1_m_at_5_views == pytest.approx(after_five)
    assert episode.chamfer_l1_m_at_10_views is None  # no snapshot given
    # No reconstruction: nothing measured.
    bare = episode_metrics(curve, 4, poses[:4])
    assert all(getattr(bare, name) is None for name in OPTIONAL_FIELDS)
    # The dataclass's fields after the poses are exactly the named optional fields, in their order, and the
    # placement (None for the dataset's own).
    names = list(EpisodeMetrics.__dataclass_fields__)
    assert names[names.index("poses_m_rad") + 1 :] == [*QUALITY_FIELDS, *BUDGET_FIELDS, "placement"]
    assert bare.placement is None and episode_metrics(curve, 4, poses[:4], placement=np.zeros(3)).placement is None
    assert QUALITY_FIELDS[:3] == ("precision_5cm", "recall_5cm", "fscore_5cm")
    assert BUDGET_FIELDS[-1] == "chamfer_l1_m_at_20_views"


def test_summary_has_the_optional_metrics_that_some_episode_has():
    gt = np.array([[0.0, 0, 0], [1.0, 0, 0]])
    poses = np.zeros((6, 1, 5), np.float32)
    measured = episode_metrics([0.5] * 6, 6, poses, reconstructed=gt[:1], gt_points=gt, seed=0)
    bare = episode_metrics([0.3] * 6, 6, poses, seed=1)
    summary = summarize([measured, bare])
    assert summary["recall_5cm"] == {"mean": 0.5, "std": 0.0, "count": 1.0, "seed_std": pytest.approx(math.nan,
                                     nan_ok=True)}  # fmt: skip
    assert summary["coverage_at_5_views"]["mean"] == pytest.approx(0.4) and summary["coverage_at_5_views"]["count"] == 2
    assert "coverage_at_10_views" not in summary and "chamfer_l1_m_at_5_views" not in summary  # T = 6; no snapshot
    assert "fscore_5cm" not in summarize([bare])


def test_budget_table_by_hand():
    from nbvtai.reporting.tables import budget_table

    def report(policy: str, curves: list[list[float]], chamfer_at_5: float | None, views: int = 12) -> dict:
        gt = np.array([[0.0, 0, 0]])
        episodes = [
            episode_metrics(curve, views, np.zeros((len(curve), 1, 5), np.float32), gt_points=gt, seed=0,
                            reconstructed_at_views=None if chamfer_at_5 is None else {5: gt + [0, 0, chamfer_at_5]})
            for curve in curves
        ]  # fmt: skip
        return {"policy": policy, "seeds": [0], "split": "test", "views": views, "num_scenes": len(curves),
                "depth_resolution": [48, 48], "coverage_voxel_m": 0.4, "gt": "all",
                "config": {"collision": {"check": "path"}}, "summary": summarize(episodes),
                "episodes": [e.to_dict() for e in episodes]}  # fmt: skip

    strong = report("strong", [[0.5, 0.6, 0.7, 0.8, 0.9, 0.95], [0.1] * 12], chamfer_at_5=0.2)
    weak = report("weak", [[0.1] * 12, [0.1, 0.3]], chamfer_at_5=None)
    lines = budget_table([strong, weak], [5, 10, 20]).splitlines()
    assert lines[0] == (
        "| policy | CR@5 % | CR@10 % | CR@20 % | Chamfer L1@5 (m) | Chamfer L1@10 (m) | Chamfer L1@20 (m) |"
    )
    # The weak report first (lower AUC); a report without Chamfer snapshots, and budgets beyond T = 12, read n/a.
    assert lines[2] == "| weak | 20.00 | 20.00 | n/a | n/a | n/a | n/a |"
    # CR@5: (0.9 + 0.1) / 2; CR@10: (0.95 padded + 0.1) / 2; Chamfer L1 after 5 views: (0.2 + 0.2) / 2 = 0.2.
    assert lines[3] == "| strong | 50.00 | 52.50 | n/a | 0.200 | n/a | n/a |"
    with pytest.raises(ValueError, match="at least 1"):
        budget_table([strong], [0])
