import numpy as np
import open3d as o3d
import pytest

from nbvtai.geometry.bvh import MAX_LEAF_SIZE, build_bvh, check_bvh


def _sphere_corners(resolution: int = 30) -> np.ndarray:
    sphere = o3d.geometry.TriangleMesh.create_sphere(2.0, resolution=resolution)
    return np.asarray(sphere.vertices, dtype=np.float32)[np.asarray(sphere.triangles)]


def _triangle_soup(count: int, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-10.0, 10.0, size=(count, 1, 3))
    return (centres + rng.normal(scale=0.2, size=(count, 3, 3))).astype(np.float32)


@pytest.mark.parametrize("corners", [_sphere_corners(), _triangle_soup(5000)], ids=["sphere", "soup"])
def test_bvh_invariants_hold(corners):
    bvh = build_bvh(corners)
    check_bvh(bvh, corners)  # every triangle in one leaf, children inside parents, leaves contiguous
    assert bvh.count.max() <= MAX_LEAF_SIZE
    assert bvh.depth < 40


def test_bvh_root_box_is_the_mesh_bounds():
    corners = _triangle_soup(1000, seed=3)
    bvh = build_bvh(corners)
    np.testing.assert_array_equal(bvh.bounds_min[0], corners.reshape(-1, 3).min(axis=0))
    np.testing.assert_array_equal(bvh.bounds_max[0], corners.reshape(-1, 3).max(axis=0))


def test_bvh_of_one_triangle_is_one_leaf():
    corners = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], dtype=np.float32)
    bvh = build_bvh(corners)
    assert bvh.num_nodes == 1 and bvh.count[0] == 1 and bvh.depth == 0
    check_bvh(bvh, corners)


def test_bvh_with_coincident_centroids_splits_at_the_median():
    # 100 copies of one triangle: no SAH split separates them, the median split must still bound leaves.
    corners = np.repeat(np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], dtype=np.float32), 100, axis=0)
    bvh = build_bvh(corners)
    check_bvh(bvh, corners)
    assert bvh.depth <= 8


def test_bvh_sah_leaves_option_keeps_invariants():
    corners = _sphere_corners(20)
    bvh = build_bvh(corners, sah_leaves=True)
    check_bvh(bvh, corners)


def test_bvh_rejects_bad_input():
    with pytest.raises(ValueError, match="shape"):
        build_bvh(np.zeros((0, 3, 3), dtype=np.float32))
    corners = _triangle_soup(10)
    corners[3, 1, 2] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        build_bvh(corners)
