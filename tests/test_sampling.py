import numpy as np
import pytest

from nbvtai.geometry.mesh import Mesh, clean, normalize
from nbvtai.geometry.procedural import generate_building, house_specs
from nbvtai.geometry.sampling import (
    distance_field,
    ground_face_mask,
    point_triangle_distance,
    sample_points,
    surface_distance,
    visible_surface,
    voxelize,
)


@pytest.fixture(scope="module")
def building() -> Mesh:
    return normalize(clean(generate_building(house_specs(1, seed=0, families=["cottage"])[0])))


def _unit_box() -> Mesh:
    from nbvtai.geometry.procedural import box_part, union_surface

    triangles, albedo = union_surface([box_part((0, 0, 0), (1, 1, 1), 0.5)])
    vertices, inverse = np.unique(triangles.reshape(-1, 3), axis=0, return_inverse=True)
    return Mesh(vertices.astype(np.float32), inverse.reshape(-1, 3).astype(np.int32), albedo)


def test_sampling_ground_faces_are_left_out():
    box = _unit_box()
    mask = ground_face_mask(box)
    assert mask.sum() == 2  # the two triangles of the bottom face
    visible, left_out = visible_surface(box)
    assert visible.num_triangles == 10
    assert left_out == pytest.approx(1.0 / 6.0)
    points = sample_points(visible, 500, "blue-noise", seed=0)
    assert points[:, 2].min() >= 0.0 and not np.any(np.isclose(points[:, 2], 0.0) & (points[:, 0] > 0.01))


@pytest.mark.parametrize("sampler", ["poisson", "blue-noise"])
def test_sampling_gt_points_lie_on_the_surface(building, sampler):
    visible, _ = visible_surface(building)
    points = sample_points(visible, 2000, sampler, seed=1)
    assert points.shape == (2000, 3) and points.dtype == np.float32
    assert surface_distance(building, points).max() < 1e-3
    again = sample_points(visible, 2000, sampler, seed=1)
    np.testing.assert_array_equal(points, again)


def test_sampling_blue_noise_is_evenly_spread(building):
    """Nearest-neighbour spacing of blue noise is more regular than of uniform samples."""
    import open3d as o3d

    from nbvtai.geometry.sampling import sample_uniform

    visible, _ = visible_surface(building)
    spacing = {}
    for name, points in (
        ("blue", sample_points(visible, 4000, "blue-noise", seed=0)),
        ("uniform", sample_uniform(visible, 4000, np.random.default_rng(0))),
    ):
        cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.astype(np.float64)))
        spacing[name] = np.asarray(cloud.compute_nearest_neighbor_distance())
    assert np.quantile(spacing["blue"], 0.05) > 1.5 * np.quantile(spacing["uniform"], 0.05)


def test_sampling_voxelize_equals_a_numpy_reference():
    rng = np.random.default_rng(0)
    points = rng.uniform(-3, 3, size=(5000, 3)).astype(np.float32)
    origin = np.array([0.05, -0.05, 0.0])
    keys = voxelize(points, 0.1, origin)
    reference = set()
    for p in points.astype(np.float64):
        reference.add(tuple(int(np.floor(v)) for v in (p - origin) / 0.1))
    assert keys.dtype == np.int32
    assert set(map(tuple, keys.tolist())) == reference and len(keys) == len(reference)
    assert np.all(np.diff(keys[:, 0]) >= 0)


def test_sampling_point_triangle_distance_regions():
    a, b, c = np.array([[0.0, 0, 0]]), np.array([[1.0, 0, 0]]), np.array([[0.0, 1, 0]])
    queries = np.array([[0.2, 0.2, 0.5], [-1, -1, 0], [2, 0, 0], [0.5, -1, 0], [1, 1, 0]])
    expected = [0.5, np.sqrt(2), 1.0, 1.0, np.sqrt(0.5)]
    got = [point_triangle_distance(q[None], a, b, c)[0] for q in queries]
    np.testing.assert_allclose(got, expected, atol=1e-12)


def test_sampling_distance_field_covers_the_workspace(building):
    field = distance_field(building, cell_m=0.5)
    shape = np.array(field.values.shape)
    assert np.all(field.origin <= np.array([-12.0, -12.0, 0.0]))
    assert np.all(field.origin + shape * field.cell_m >= np.array([12.0, 12.0, 12.0]))
    # Spot check a cell centre against the exact distance.
    index = np.array([10, 20, 5])
    centre = field.origin + (index + 0.5) * field.cell_m
    exact = surface_distance(building, centre[None], recheck_above_m=0.0)[0]
    assert field.values[tuple(index)] == pytest.approx(exact, abs=2e-3)
