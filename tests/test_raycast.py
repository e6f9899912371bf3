"""The Taichi BVH ray caster against Open3D's RaycastingScene (Embree) on the same rays, and docs/design.md."""

import math

import numpy as np
import open3d as o3d
import pytest

from nbvtai.geometry.camera import look_at_pose, pixel_directions
from nbvtai.geometry.mesh import Mesh
from nbvtai.sim import Renderer, SceneBank

SIZE = 64
FAR_M = 50.0

# ---------------------------------------------------------------------------- meshes


def _box(lo, hi) -> tuple[np.ndarray, np.ndarray]:
    """Closed axis-aligned box: 8 vertices, 12 triangles wound outwards."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = np.array(
        [
            [x0, y0, z0],
            [x1, y0, z0],
            [x1, y1, z0],
            [x0, y1, z0],
            [x0, y0, z1],
            [x1, y0, z1],
            [x1, y1, z1],
            [x0, y1, z1],
        ],
        dtype=np.float32,
    )
    t = np.array(
        [[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6]]
        + [[3, 0, 4], [3, 4, 7]],
        dtype=np.int32,
    )
    return v, t


def _merge(parts: list[tuple[np.ndarray, np.ndarray]], name: str, albedo: float = 0.7) -> Mesh:
    vertices, triangles, offset = [], [], 0
    for v, t in parts:
        vertices.append(v)
        triangles.append(t + offset)
        offset += len(v)
    t = np.concatenate(triangles)
    return Mesh(np.concatenate(vertices), t, np.full(len(t), albedo, np.float32), name=name)


def _building() -> Mesh:
    """A house of boxes: main block, a gable roof (a closed prism), a porch."""
    parts = [_box((-5, -4, 0), (5, 4, 5)), _box((5, -1.5, 0), (7, 1.5, 2.5))]
    roof_v = np.array([[-5, -4, 5], [5, -4, 5], [5, 4, 5], [-5, 4, 5], [-5, 0, 8], [5, 0, 8]], dtype=np.float32)
    roof_t = np.array([[0, 1, 5], [0, 5, 4], [3, 4, 5], [3, 5, 2], [0, 4, 3], [1, 2, 5], [0, 3, 2], [0, 2, 1]])
    parts.append((roof_v, roof_t.astype(np.int32)))
    return _merge(parts, "building")


def _sphere(resolution: int, radius: float = 3.0, centre=(0.0, 0.0, 4.0)) -> o3d.geometry.TriangleMesh:
    sphere = o3d.geometry.TriangleMesh.create_sphere(radius, resolution=resolution)
    sphere.translate(centre)
    return sphere


def _from_open3d(mesh: o3d.geometry.TriangleMesh, name: str) -> Mesh:
    t = np.asarray(mesh.triangles, dtype=np.int32)
    return Mesh(np.asarray(mesh.vertices, np.float32), t, np.full(len(t), 0.5, np.float32), name=name)


def _open_bowl() -> Mesh:
    """A sphere with its top cap removed: an open mesh whose inside is visible from above."""
    sphere = _from_open3d(_sphere(30), "bowl")
    centroid_z = sphere.vertices[sphere.triangles].mean(axis=1)[:, 2]
    keep = centroid_z < 5.5
    return Mesh(sphere.vertices, sphere.triangles[keep], sphere.albedo[keep], name="bowl")


def _thin_walls() -> Mesh:
    """Parallel walls 1 cm thick and a single-sided quad: thin features that a loose tracer leaks through."""
    quad_v = np.array([[-3, 4, 0], [3, 4, 0], [3, 4, 6], [-3, 4, 6]], dtype=np.float32)
    quad_t = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int32)
    return _merge([_box((-3, -1, 0), (3, -0.99, 6)), _box((-3, 1, 0), (3, 1.01, 6)), (quad_v, quad_t)], "walls")


def _subdivided_sphere() -> Mesh:
    return _from_open3d(_sphere(60), "fine_sphere")  # 14k small triangles


MESHES = {"building": _building, "bowl": _open_bowl, "walls": _thin_walls, "fine_sphere": _subdivided_sphere}


def _poses() -> np.ndarray:
    """Far, close-up, inside the bounding box, straight down, grazing, and from below the roofline."""
    centre = np.array([0.0, 0.0, 3.0])
    poses = [
        look_at_pose(np.array([30.0, 10.0, 12.0]), centre),  # far
        look_at_pose(np.array([7.5, -6.0, 2.0]), np.array([4.0, -3.5, 2.0])),  # close-up
        np.array([0.5, 0.2, 2.0, 0.1, 0.7], np.float32),  # inside the bounding box
        np.array([0.3, -0.2, 14.0, math.pi / 2, 0.0], np.float32),  # straight down
        np.array([-12.0, -4.0, 0.6, 0.02, 0.0], np.float32),  # grazing: along the wall plane y = -4
        np.array([-3.0, 12.0, 1.0, -0.3, -1.4], np.float32),  # looking up
    ]
    return np.stack(poses).astype(np.float32)


# ---------------------------------------------------------------------------- reference


def _open3d_expected(mesh: Mesh, poses: np.ndarray, size: int, fov_deg: float = 90.0):
    """Depth and hit kind from Embree plus the analytic ground plane, on the host's float32 rays."""
    directions = pixel_directions(poses, size, size, fov_deg).astype(np.float32).reshape(-1, 3)
    origins = np.broadcast_to(poses[:, None, None, :3], (len(poses), size, size, 3)).reshape(-1, 3)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices), o3d.core.Tensor(mesh.triangles.astype(np.uint32)))
    answer = scene.cast_rays(o3d.core.Tensor(np.concatenate([origins, directions], axis=1).astype(np.float32)))
    t_mesh = answer["t_hit"].numpy().astype(np.float64)
    triangle = answer["primitive_ids"].numpy().astype(np.int64)
    dz = directions[:, 2].astype(np.float64)
    going_down = (dz < 0) & (origins[:, 2] > 0)
    t_ground = np.where(going_down, -origins[:, 2] / np.where(going_down, dz, -1.0), np.inf)
    t = np.minimum(t_mesh, t_ground)
    # A face lying on the ground (a floor seen from inside) wins the tie with the plane.
    building = t_mesh <= t_ground * (1 + 1e-6)
    t = np.where(building, t_mesh, t)
    kind = np.where(building, 2, np.where(np.isfinite(t_ground), 1, 0))
    outside = ~(t <= FAR_M)
    kind[outside] = 0
    t[outside] = 0.0
    shape = (len(poses), size, size)
    return t.reshape(shape), kind.reshape(shape), np.where(kind == 2, triangle.reshape(-1), -1).reshape(shape)


def _plane_keys(mesh: Mesh) -> np.ndarray:
    """An integer per triangle, equal for triangles in the same plane (up to 1e-4)."""
    corners = mesh.vertices[mesh.triangles].astype(np.float64)
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    first = np.argmax(np.abs(normal) > 1e-6, axis=1)
    normal *= np.sign(normal[np.arange(len(normal)), first])[:, None]  # n and -n are the same plane
    offset = np.einsum("nc,nc->n", normal, corners[:, 0])
    keys = np.round(np.concatenate([normal, offset[:, None]], axis=1) * 1e4).astype(np.int64)
    return np.unique(keys, axis=0, return_inverse=True)[1].reshape(-1)


def _holds_point(mesh: Mesh, triangles: np.ndarray, points: np.ndarray, slack_m: float = 1e-3) -> np.ndarray:
    """(K,) bool: each point lies within ``slack_m`` of its triangle (barycentric test in the triangle's plane)."""
    a, b, c = (mesh.vertices[mesh.triangles[triangles, k]].astype(np.float64) for k in range(3))
    normal = np.cross(b - a, c - a)
    area2 = np.linalg.norm(normal, axis=1)
    normal /= area2[:, None]
    off_plane = np.abs(np.einsum("kc,kc->k", points - a, normal))
    # Signed sub-areas (in metres, divided by the edge length) of the point against each edge.
    inside = np.ones(len(points), bool)
    for p, q in ((a, b), (b, c), (c, a)):
        edge = q - p
        side = np.einsum("kc,kc->k", np.cross(edge, points - p), normal) / np.linalg.norm(edge, axis=1)
        inside &= side >= -slack_m
    return inside & (off_plane <= slack_m)


@pytest.fixture(scope="module")
def bank() -> SceneBank:
    return SceneBank([make() for make in MESHES.values()])


@pytest.fixture(scope="module")
def renderer(bank) -> Renderer:
    return Renderer(bank, width=SIZE, height=SIZE, fov_deg=90.0, gray_size=32, near=0.001, far=FAR_M)


# ---------------------------------------------------------------------------- against Open3D


@pytest.mark.parametrize("scene", range(len(MESHES)), ids=list(MESHES))
def test_render_matches_open3d(bank, renderer, scene):
    mesh = list(MESHES.values())[scene]()
    poses = _poses()
    frame = renderer.render(poses[None], [scene])
    depth, kind, triangle = frame["depth"][0], frame["hit_kind"][0], frame["triangle_id"][0]
    want_depth, want_kind, want_triangle = _open3d_expected(mesh, poses, SIZE)
    assert (kind == want_kind).mean() >= 0.999
    both = (kind > 0) & (want_kind > 0)
    relative = np.abs(depth[both] - want_depth[both]) / want_depth[both]
    assert (relative <= 1e-4).mean() >= 0.999
    building = (kind == 2) & (want_kind == 2)
    assert building.sum() > 100  # the poses do see the mesh
    # Coincident faces (the roof's base on the block's top, the porch against the wall) may be picked
    # either way, and which one Embree picks changes between Open3D releases; a different id must then
    # name a triangle in the same plane that also holds the hit point.
    same = triangle[building] == want_triangle[building]
    plane = _plane_keys(mesh)
    assert np.all(same | (plane[triangle[building]] == plane[want_triangle[building]]))
    directions = pixel_directions(poses, SIZE, SIZE, 90.0).astype(np.float64)
    points = poses[:, None, None, :3].astype(np.float64) + want_depth[..., None] * directions  # z-depth: unit forward
    differ = building.copy()
    differ[building] = ~same
    assert np.all(_holds_point(mesh, triangle[differ], points[differ]))
    assert np.all(depth[kind == 0] == 0.0) and np.all(triangle[kind != 2] == -1)


def test_depth_first_and_breadth_first_cuts_find_the_same_hits(bank, renderer, monkeypatch):
    """Each scene's cut walk is picked by its size; forcing the other walk on every scene changes no pixel."""
    from nbvtai.sim import raycast

    sizes = {name: make().num_triangles for name, make in MESHES.items()}
    assert sizes["fine_sphere"] > raycast._BREADTH_FIRST_TRIANGLES > sizes["building"]  # both walks are tested
    poses = np.broadcast_to(_poses()[None], (len(MESHES),) + _poses().shape)
    scenes = np.arange(len(MESHES))
    default = renderer.render(poses, scenes)
    for threshold in (0, 2**31 - 1):  # every scene breadth first, then every scene depth first
        monkeypatch.setattr(raycast, "_BREADTH_FIRST_TRIANGLES", threshold)
        forced = Renderer(bank, width=SIZE, height=SIZE, fov_deg=90.0, gray_size=32, near=0.001, far=FAR_M)
        frame = forced.render(poses, scenes)  # a new renderer compiles its kernel with the patched threshold
        for key in ("depth", "hit_kind", "triangle_id", "gray"):
            assert np.array_equal(frame[key], default[key]), (threshold, key)


def test_render_rays_matches_open3d_on_identical_rays(bank, renderer):
    mesh = _subdivided_sphere()
    rng = np.random.default_rng(0)
    origins = rng.uniform(-10, 10, size=(20000, 3)).astype(np.float32)
    targets = rng.normal(scale=2.0, size=(20000, 3)).astype(np.float32) + np.float32([0, 0, 4])
    directions = (targets - origins).astype(np.float32)
    out = renderer.render_rays(origins, directions, scene_ids=3, ground=False)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices), o3d.core.Tensor(mesh.triangles.astype(np.uint32)))
    answer = scene.cast_rays(o3d.core.Tensor(np.concatenate([origins, directions], axis=1)))
    t_want = answer["t_hit"].numpy()
    hit_want = t_want <= FAR_M
    assert ((out["hit_kind"] == 2) == hit_want).mean() >= 0.999
    both = (out["hit_kind"] == 2) & hit_want
    assert (np.abs(out["t"][both] - t_want[both]) <= 1e-4 * t_want[both]).mean() >= 0.999
    assert (out["triangle_id"][both] == answer["primitive_ids"].numpy()[both]).mean() >= 0.99


def test_triangle_id_indexes_the_original_mesh(bank, renderer):
    mesh = _building()
    poses = _poses()
    frame = renderer.render(poses[None], [0])
    points = poses[:, None, None, :3] + frame["depth"][0][..., None] * pixel_directions(poses, SIZE, SIZE, 90.0)
    building = frame["hit_kind"][0] == 2
    corners = mesh.vertices[mesh.triangles[frame["triangle_id"][0][building]]].astype(np.float64)
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    distance = np.abs(np.einsum("nc,nc->n", points[building] - corners[:, 0], normal))
    assert np.quantile(distance, 0.999) < 1e-3  # the hit point lies on the plane of the named triangle


# ---------------------------------------------------------------------------- docs/design.md conventions


@pytest.fixture(scope="module")
def probe_renderer() -> Renderer:
    """Small boxes on +x, +y, right of +x (y < 0) and above +x: one scene each."""
    meshes = [
        _merge([_box((4, -0.5, 0.5), (5, 0.5, 1.5))], "plus_x"),
        _merge([_box((-0.5, 4, 0.5), (0.5, 5, 1.5))], "plus_y"),
        _merge([_box((4, -2.5, 0.5), (5, -1.5, 1.5))], "right_of_plus_x"),
        _merge([_box((4, -0.5, 2.5), (5, 0.5, 3.5))], "above_plus_x"),
    ]
    return Renderer(SceneBank(meshes), width=SIZE, height=SIZE, gray_size=16)


def test_yaw_zero_pitch_zero_looks_along_plus_x(probe_renderer):
    poses = np.array([[[0, 0, 1, 0, 0]], [[0, 0, 1, 0, math.pi / 2]]], np.float32)
    frame = probe_renderer.render(poses, [0, 1])
    centre = SIZE // 2
    for env in range(2):
        kind = frame["hit_kind"][env, 0]
        assert kind[centre, centre] == 2 and kind[centre - 1, centre - 1] == 2
        np.testing.assert_allclose(frame["depth"][env, 0, centre, centre], 4.0, rtol=1e-5)


def test_right_is_high_columns_and_up_is_low_rows(probe_renderer):
    poses = np.array([[[0, 0, 1, 0, 0]], [[0, 0, 1, 0, 0]]], np.float32)
    frame = probe_renderer.render(poses, [2, 3])
    rows, columns = np.nonzero(frame["hit_kind"][0, 0] == 2)
    assert columns.size and columns.min() > SIZE // 2  # a box at y < 0 is right of the camera
    rows, columns = np.nonzero(frame["hit_kind"][1, 0] == 2)
    assert rows.size and rows.max() < SIZE // 2  # a box above the camera is in the upper rows


def test_straight_down_sees_the_ground_at_its_height(probe_renderer):
    poses = np.array([[[-10, -10, 5, math.pi / 2, 0.3]]], np.float32)
    frame = probe_renderer.render(poses, [0])
    assert np.all(frame["hit_kind"] == 1)
    np.testing.assert_allclose(frame["depth"], 5.0, rtol=1e-5)  # z-depth, not range along the ray
    assert np.all(frame["gray"] == 128) and np.all(frame["triangle_id"] == -1)


def test_sky_and_gray_shading(probe_renderer):
    # Looking up and away: sky everywhere. Looking at the +x box head on: albedo x (ambient + diffuse).
    frame = probe_renderer.render(np.array([[[0, 0, 1, -1.2, math.pi]], [[0, 0, 1, 0, 0]]], np.float32), [0, 0])
    assert np.all(frame["hit_kind"][0] == 0) and np.all(frame["depth"][0] == 0) and np.all(frame["gray"][0] == 0)
    gray = frame["gray"][1, 0]
    g = gray.shape[0] // 2
    assert abs(int(gray[g, g]) - round(0.7 * 255)) <= 1
    assert frame["gray"].dtype == np.uint8 and frame["gray"].shape == (2, 1, 16, 16)


# ---------------------------------------------------------------------------- API behaviour


def test_scene_ids_choose_the_scene(probe_renderer):
    poses = np.repeat(np.array([[[0, 0, 1, 0, 0]]], np.float32), 2, axis=0)
    frame = probe_renderer.render(poses, [0, 1])
    assert frame["hit_kind"][0, 0, SIZE // 2, SIZE // 2] == 2
    assert frame["hit_kind"][1, 0, SIZE // 2, SIZE // 2] != 2


def test_render_returns_shapes_dtypes_fov_and_poses(renderer):
    poses = np.repeat(_poses()[None, :2], 3, axis=0)
    frame = renderer.render(poses, np.array([0, 1, 2]))
    assert frame["depth"].shape == (3, 2, SIZE, SIZE) and frame["depth"].dtype == np.float32
    assert frame["hit_kind"].dtype == np.uint8 and frame["triangle_id"].dtype == np.int32
    assert frame["gray"].shape == (3, 2, 32, 32)
    assert frame["fov_deg"] == 90.0
    np.testing.assert_array_equal(frame["poses"], poses)


def test_repeated_renders_reuse_buffers(renderer):
    poses = _poses()[None]
    renderer.render(poses, [0])
    buffers = renderer.device_buffers()
    first = renderer.render(poses, [0])
    again = renderer.device_buffers()
    assert all(buffers[name] is again[name] for name in buffers)
    second = renderer.render(poses, [0])
    np.testing.assert_array_equal(first["depth"], second["depth"])
    assert first["depth"] is not second["depth"]  # results are the caller's to keep


def test_non_square_depth_image(bank):
    renderer = Renderer(bank, width=48, height=24, gray_size=0)
    frame = renderer.render(_poses()[None, :1], [0])
    assert frame["depth"].shape == (1, 1, 24, 48) and frame["gray"].shape == (1, 1, 0, 0)
    want_depth, want_kind, _ = _open3d_expected(_building(), _poses()[:1], 48)
    # The 48 x 24 image is the middle band of rows of the 48 x 48 one (same fx, same column rays).
    np.testing.assert_array_equal(frame["hit_kind"][0, 0], want_kind[0, 12:36])


@pytest.mark.parametrize(
    "poses, ids, message",
    [
        (np.full((1, 1, 5), np.nan, np.float32), [0], "poses"),
        (np.zeros((1, 1, 4), np.float32), [0], "poses"),
        (np.zeros((1, 1, 1, 5), np.float32), [0], "poses"),
        (np.zeros((2, 1, 5), np.float32), [0], "scene_ids"),
        (np.zeros((1, 1, 5), np.float32), [7], "scene_ids"),
        (np.zeros((1, 1, 5), np.float32), [0.5], "scene_ids"),
    ],
)
def test_render_rejects_bad_input(renderer, poses, ids, message):
    with pytest.raises(ValueError, match=message):
        renderer.render(poses, ids)


def test_scene_bank_reports_bounds_and_memory(bank):
    assert bank.bounds.shape == (len(MESHES), 2, 3)
    np.testing.assert_allclose(bank.bounds[0], [[-5, -4, 0], [7, 4, 8]])
    assert len(bank) == len(MESHES) and bank.names[0] == "building"
    # 256 scenes of 5k triangles must fit in well under 500 MB.
    assert bank.bytes_per_triangle * 256 * 5000 < 250e6


def test_scene_bank_rejects_empty_input():
    with pytest.raises(ValueError, match="meshes"):
        SceneBank([])
    empty = Mesh(np.zeros((3, 3), np.float32), np.zeros((0, 3), np.int32), np.zeros(0, np.float32), name="e")
    with pytest.raises(ValueError, match="no triangles"):
        SceneBank([empty])
