import numpy as np
import pytest

from nbvtai.sim.collision import CollisionChecker


def _box_distance_field(lo, hi, origin, cell, shape):
    """Exact unsigned distance to a solid axis-aligned box at the cell centres (numpy reference)."""
    idx = np.stack(np.meshgrid(*[np.arange(s) for s in shape], indexing="ij"), axis=-1)
    centres = origin + (idx + 0.5) * cell
    outside = np.maximum(np.maximum(lo - centres, centres - hi), 0.0)
    return np.linalg.norm(outside, axis=-1).astype(np.float32)


@pytest.fixture(scope="module")
def wall_checker():
    # A wall 1 m thick at x in [2, 3], y in [-5, 5], z in [0, 6]; field over [-6, 6]^2 x [0, 8].
    origin, cell = np.array([-6.0, -6.0, 0.0]), 0.25
    shape = (48, 48, 32)
    field = _box_distance_field(np.array([2.0, -5.0, 0.0]), np.array([3.0, 5.0, 6.0]), origin, cell, shape)
    return CollisionChecker([(field, origin, cell)], radius_m=0.3)


def test_collision_segment_through_wall(wall_checker):
    start = np.array([[[0.0, 0.0, 3.0], [0.0, 0.0, 3.0], [0.0, 0.0, 3.0]]])
    end = np.array([[[5.0, 0.0, 3.0], [1.5, 0.0, 3.0], [0.0, 4.0, 3.0]]])
    collided, clearance = wall_checker.check(start, end, np.array([0]))
    assert collided.tolist() == [[True, False, False]]
    assert clearance[0, 1] == pytest.approx(0.5, abs=0.05)


def test_collision_close_approach_within_radius(wall_checker):
    # Ends 0.2 m from the wall face at x = 2: closer than the 0.3 m radius.
    collided, _ = wall_checker.check(np.array([[[0.0, 0.0, 3.0]]]), np.array([[[1.8, 0.0, 3.0]]]), np.array([0]))
    assert collided[0, 0]


def test_collision_with_ground(wall_checker):
    start = np.array([[[-3.0, 0.0, 3.0], [-3.0, 0.0, 3.0]]])
    end = np.array([[[-3.0, 0.0, 0.2], [-3.0, 0.0, 0.5]]])
    collided, clearance = wall_checker.check(start, end, np.array([0]))
    assert collided.tolist() == [[True, False]]
    assert clearance[0, 1] == pytest.approx(0.5, abs=1e-5)


def test_collision_outside_field_is_free(wall_checker):
    collided, _ = wall_checker.check(np.array([[[30.0, 0.0, 3.0]]]), np.array([[[40.0, 0.0, 3.0]]]), np.array([0]))
    assert not collided[0, 0]


def test_collision_bad_input(wall_checker):
    with pytest.raises(ValueError, match="NaN"):
        wall_checker.check(np.full((1, 1, 3), np.nan), np.zeros((1, 1, 3)), np.array([0]))
    with pytest.raises(ValueError, match="scene_ids"):
        wall_checker.check(np.zeros((1, 1, 3)), np.zeros((1, 1, 3)), np.array([3]))


def test_collision_band_crop_keeps_every_answer():
    origin, cell, shape = np.array([-6.0, -6.0, 0.0]), 0.25, (48, 48, 32)
    field = _box_distance_field(np.array([2.0, -5.0, 0.0]), np.array([3.0, 5.0, 6.0]), origin, cell, shape)
    cropped = CollisionChecker([(field, origin, cell)], radius_m=0.3)
    full = CollisionChecker([(field, origin, cell)], radius_m=0.3, band_m=1e9)
    assert cropped.nbytes < full.nbytes / 3
    rng = np.random.default_rng(0)
    start = rng.uniform([-6, -6, 0], [6, 6, 8], (1, 500, 3))
    end = rng.uniform([-6, -6, 0], [6, 6, 8], (1, 500, 3))
    a, _ = cropped.check(start, end, np.array([0]))
    b, _ = full.check(start, end, np.array([0]))
    np.testing.assert_array_equal(a, b)
    assert 50 < a.sum() < 450
