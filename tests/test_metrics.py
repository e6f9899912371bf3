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
