"""Coverage tracker: crafted hand counts, walls at round coordinates, shared drones, a numpy reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nbvtai.geometry.camera import camera_basis, focal_length_px, look_at_pose, pixel_directions
from nbvtai.geometry.cells import PointAccumulator, voxel_cells
from nbvtai.sim import CoverageTracker

F32 = np.float32


def wall_gt(x=7.5):
    """100 GT points at the centres of the 10 x 10 cells y, z in [0, 1) m of the wall plane x = ``x``."""
    y, z = np.meshgrid(np.arange(10) * 0.1 + 0.05, np.arange(10) * 0.1 + 0.05, indexing="ij")
    return np.stack([np.full(100, x), y.ravel(), z.ravel()], axis=1)


def crafted_frame(positions, depth=7.5):
    """4 x 4 views along +x whose pixels, at z-depth 7.5 m, land 0.1 m apart on the wall x = 7.5.

    With fx = 75 px the pixel pitch at 7.5 m is 0.1 m, so a camera at (0, y, z) puts its pixels at
    y + 0.15, y + 0.05, y - 0.05, y - 0.15 (columns; r = -y) and likewise in z (rows; row 0 on top).
    """
    fov_deg = math.degrees(2 * math.atan(2 / 75))
    n = len(positions)
    poses = np.array([[[*p, 0.0, 0.0] for p in positions]], F32)
    frame = {
        "depth": np.full((1, n, 4, 4), depth, F32),
        "hit_kind": np.full((1, n, 4, 4), 2, np.uint8),
        "fov_deg": fov_deg,
    }
    return frame, poses


def test_coverage_ratio_of_a_crafted_frame_is_the_hand_count():
    cov = CoverageTracker([wall_gt()], voxel_size=0.1)
    frame, poses = crafted_frame([(0.0, 0.5, 0.5)])
    frame["hit_kind"][0, 0, 0, :] = 1  # top row hits "ground": ignored
    frame["depth"][0, 0, 3, 0] = 5.0  # a building point at x = 5, in no GT voxel: counts nothing
    gain = cov.update(frame, poses, scene_ids=[0])
    # Hits at y in {0.65, 0.55, 0.45, 0.35}, z in {0.55, 0.45, 0.35} (rows 1..3): 12 cells, minus one
    # pixel sent to x = 5: 11 GT voxels of 100.
    assert cov.gt_voxel_counts.tolist() == [100]
    np.testing.assert_allclose(gain, [0.11])
    np.testing.assert_allclose(cov.ratio(), [0.11])
    assert cov.observed_voxels().tolist() == [11]
    np.testing.assert_allclose(cov.update(frame, poses, scene_ids=[0]), [0.0])  # seen already: no gain


def test_drones_of_one_env_share_coverage():
    cov = CoverageTracker([wall_gt()], voxel_size=0.1)
    frame, poses = crafted_frame([(0.0, 0.5, 0.5), (0.0, 0.8, 0.5)])
    gain = cov.update(frame, poses, scene_ids=[0])
    # Drone 0 covers y cells 3..6, drone 1 cells 6..9 (z cells 3..6 both): union 7 x 4 = 28.
    np.testing.assert_allclose(gain, [0.28])


def test_reset_clears_and_switches_scene():
    other = wall_gt(x=7.5)[:50]
    cov = CoverageTracker([wall_gt(), other], voxel_size=0.1, num_envs=2)
    cov.reset([0, 1], [0, 0])
    frame, poses = crafted_frame([(0.0, 0.5, 0.5)])
    frame2 = {k: (np.concatenate([v, v]) if isinstance(v, np.ndarray) else v) for k, v in frame.items()}
    poses2 = np.concatenate([poses, poses])
    np.testing.assert_allclose(cov.update(frame2, poses2), [0.16, 0.16])
    cov.reset([1], [1])
    np.testing.assert_allclose(cov.ratio(), [0.16, 0.0])
    with pytest.raises(ValueError, match="scene_ids"):
        cov.update(frame2, poses2, scene_ids=[0, 0])
    # Scene 1 is the y cells 0..4: the view sees y cells 3, 4 of it (z cells 3..6): 8 of 50.
    np.testing.assert_allclose(cov.update(frame2, poses2, scene_ids=[0, 1]), [0.0, 8 / 50])
    assert cov.scene_ids.tolist() == [0, 1]


@pytest.mark.parametrize(("axis", "coordinate"), [(0, 7.5), (1, 0.25), (1, -3.0), (2, 2.0), (0, -0.1)])
def test_wall_at_a_round_coordinate_is_covered_without_flicker(axis, coordinate):
    rng = np.random.default_rng(axis * 100 + int(abs(coordinate) * 10))
    centre = np.array([0.3, -0.2, 1.5])
    centre[axis] = coordinate
    lateral = [k for k in range(3) if k != axis]
    gt = np.repeat(centre[None], 30000, axis=0)
    gt[:, lateral] += rng.uniform(-1.45, 1.45, (30000, 2))  # patch edges mid-cell, away from faces
    cov = CoverageTracker([gt], voxel_size=0.1, num_envs=1)
    for view in range(3):
        position = centre.copy()
        position[axis] += 5.0 + view
        position[lateral] += rng.uniform(-0.7, 0.7, 2)
        pose = look_at_pose(position, centre + rng.uniform(-0.2, 0.2, 3))[None, None]
        directions = pixel_directions(pose, 400, 400, 90.0)[0, 0]
        t = (coordinate - position[axis]) / directions[..., axis]
        points = position + t[..., None] * directions
        inside = np.all(np.abs(points[..., lateral] - centre[lateral]) <= 1.45, axis=-1) & (t > 0)
        frame = {
            "depth": np.where(inside, t, 0.0).astype(F32)[None, None],
            "hit_kind": np.where(inside, 2, 0).astype(np.uint8)[None, None],
            "fov_deg": 90.0,
        }
        cov.reset([0], [0])
        cov.update(frame, pose, scene_ids=[0])
        assert cov.ratio()[0] >= 0.995, (view, cov.ratio())


def reference_observed(gt_points, voxel_size, origin, frame, poses, scene_ids):
    """Per env, the number of GT cells hit by building points (float32 back-projection like the kernel)."""
    seen = reference_seen_cells(gt_points, voxel_size, origin, frame, poses, scene_ids)
    return np.array([len(cells) for cells in seen])


def reference_seen_cells(gt_points, voxel_size, origin, frame, poses, scene_ids):
    """Per env, the set of GT cells (x, y, z ints) hit by building points (float32 back-projection like the kernel)."""
    gt_cells = [set(map(tuple, voxel_cells(p, origin, voxel_size))) for p in gt_points]
    depth, kind = frame["depth"], frame["hit_kind"]
    n, a, h, w = depth.shape
    fx = F32(focal_length_px(w, frame["fov_deg"]))
    forward, right, up = (x.astype(F32) for x in camera_basis(poses))
    jj = (np.arange(w, dtype=F32) + F32(0.5) - F32(w) * F32(0.5)) / fx
    ii = (np.arange(h, dtype=F32) + F32(0.5) - F32(h) * F32(0.5)) / fx
    counts = []
    for e in range(n):
        seen = set()
        for k in range(a):
            d = forward[e, k] + jj[None, :, None] * right[e, k] - ii[:, None, None] * up[e, k]
            p = poses[e, k, :3].astype(F32) + depth[e, k][..., None] * d
            mask = (kind[e, k] == 2) & (depth[e, k] > 0)
            cells = np.floor((p[mask] - origin.astype(F32)) / F32(voxel_size)).astype(np.int64)
            seen |= set(map(tuple, cells)) & gt_cells[scene_ids[e]]
        counts.append(seen)
    return counts


def views_around_origin(rng, n, a, height, width):
    """n x a views from 3 m off the origin looking near it, random z-depth 1.5 to 4.5 m and hit kinds (fov 70)."""
    positions = rng.normal(size=(n, a, 3))
    positions = 3.0 * positions / np.linalg.norm(positions, axis=-1, keepdims=True)
    poses = look_at_pose(positions, rng.uniform(-0.3, 0.3, (n, a, 3))).astype(F32)
    depth = rng.uniform(1.5, 4.5, (n, a, height, width)).astype(F32)
    kind = rng.choice(np.array([0, 1, 2, 2, 2], np.uint8), (n, a, height, width))
    depth[kind == 0] = 0
    return {"depth": depth, "hit_kind": kind, "fov_deg": 70.0}, poses


def random_scenes_and_views(seed):
    """Two scenes of random GT points, 3 envs (scenes 0, 1, 0) of 2 drones viewing them, and a 0.1 m tracker."""
    rng = np.random.default_rng(seed)
    gt_points = [rng.uniform(-1, 1, (3000, 3)), rng.uniform(-1, 1, (1500, 3)) * [1, 1, 0.5]]
    frame, poses = views_around_origin(rng, 3, 2, 32, 32)
    return gt_points, frame, poses, np.array([0, 1, 0]), CoverageTracker(gt_points, voxel_size=0.1)


def test_update_matches_numpy_reference():
    gt_points, frame, poses, scene_ids, cov = random_scenes_and_views(11)
    gain = cov.update(frame, poses, scene_ids)
    expected = reference_observed(gt_points, 0.1, cov.origin, frame, poses, scene_ids)
    np.testing.assert_array_equal(cov.observed_voxels(), expected)
    assert expected.min() > 20
    gt_counts = np.array([len(np.unique(voxel_cells(p, cov.origin, 0.1), axis=0)) for p in gt_points])
    np.testing.assert_array_equal(cov.gt_voxel_counts, gt_counts)
    np.testing.assert_allclose(gain, expected / gt_counts[scene_ids])


def test_observed_points_are_the_gt_points_in_observed_voxels():
    gt_points, frame, poses, scene_ids, cov = random_scenes_and_views(5)
    cov.update(frame, poses, scene_ids)
    seen = reference_seen_cells(gt_points, 0.1, cov.origin, frame, poses, scene_ids)
    far = np.array([[5.0, 5.0, 5.0], [-9.0, 0.0, 0.0]])  # in no GT voxel: never observed
    for e, scene in enumerate(scene_ids):
        points = np.concatenate([gt_points[scene], far])
        expected = [tuple(cell) in seen[e] for cell in voxel_cells(points, cov.origin, 0.1)]
        covered = cov.observed_points(e, points)
        np.testing.assert_array_equal(covered, expected)
        assert 0 < covered.sum() < len(gt_points[scene])
        # The covered points fill exactly the observed voxels.
        assert len(np.unique(voxel_cells(points[covered], cov.origin, 0.1), axis=0)) == cov.observed_voxels()[e]
    cov.reset([1], [1])
    assert not cov.observed_points(1, gt_points[1]).any()


@pytest.mark.parametrize("ground_and_misses", [False, True])
def test_update_with_occupancy_matches_update_then_integrate(ground_and_misses):
    """The env's one pass over the pixels leaves coverage and grids bit for bit as the two separate calls do."""
    from nbvtai.sim import OccupancyGrid

    rng = np.random.default_rng(13)
    gt_points = [rng.uniform(-1, 1, (3000, 3)), rng.uniform(-1, 1, (2000, 3)) * [1, 1, 0.5]]
    n = 3
    scene_ids = np.array([0, 1, 0])
    mask = np.array([True, False, True])  # env 1 takes no view
    bounds = np.array([[-2.0, -2.0, -2.0], [2.0, 2.0, 2.0]])
    extras = {"integrate_ground": ground_and_misses, "carve_misses": ground_and_misses, "miss_range_m": 5.0}
    grids = [OccupancyGrid(n, (10, 10, 10), bounds=bounds, **extras) for _ in range(2)]
    trackers = [CoverageTracker(gt_points, voxel_size=0.1) for _ in range(2)]
    for _ in range(2):  # the second frame lands on the first one's state
        frame, poses = views_around_origin(rng, n, 2, 48, 40)
        fused_gain = trackers[0].update(frame, poses, scene_ids, env_mask=mask, occupancy=grids[0])
        gain = trackers[1].update(frame, poses, scene_ids, env_mask=mask)
        grids[1].integrate(frame, poses, env_mask=mask)
        np.testing.assert_array_equal(fused_gain, gain)
        np.testing.assert_array_equal(trackers[0].state()["observed"], trackers[1].state()["observed"])
        assert grids[0].log_odds().tobytes() == grids[1].log_odds().tobytes()
    assert trackers[0].observed_voxels()[[0, 2]].min() > 20 and trackers[0].observed_voxels()[1] == 0
    assert np.count_nonzero(grids[0].log_odds()[[0, 2]]) > 200 and not grids[0].log_odds()[1].any()


def test_reconstructed_points_are_building_hits_deduplicated():
    cov = CoverageTracker([wall_gt()], voxel_size=0.1, keep_points=True)
    frame, poses = crafted_frame([(0.0, 0.5, 0.5), (0.0, 0.5, 0.5)])  # two drones see the same 16 points
    frame["hit_kind"][0, :, 0, 0] = 1
    cov.update(frame, poses, scene_ids=[0])
    points = cov.reconstructed_points(0)
    assert points.shape == (15, 3)
    np.testing.assert_allclose(points[:, 0], 7.5, atol=1e-5)
    cov.reset([0], [0])
    assert cov.reconstructed_points(0).shape == (0, 3)
    with pytest.raises(ValueError, match="keep_points"):
        CoverageTracker([wall_gt()]).reconstructed_points(0)


def test_point_accumulator_keeps_the_first_point_per_centimetre():
    acc = PointAccumulator(0.01)
    # Cells are 1 cm from the 2.5 mm lattice origin: 0.003 and 0.009 share the cell [0.0025, 0.0125).
    acc.add([[0.003, 0.005, 0.005], [0.009, 0.005, 0.005], [0.5, 0.5, 0.5]])
    assert len(acc) == 2
    acc.add([[0.01, 0.006, 0.006], [1.0, 1.0, 1.0]])
    assert len(acc) == 3
    points = acc.points()
    assert len(acc) == 3
    expected = [[0.003, 0.005, 0.005], [0.5, 0.5, 0.5], [1, 1, 1]]
    np.testing.assert_allclose(points[np.argsort(points[:, 0])], expected, rtol=1e-6)


def test_bad_input():
    with pytest.raises(ValueError, match=r"gt_points\[1\]"):
        CoverageTracker([wall_gt(), np.zeros((0, 3))])
    cov = CoverageTracker([wall_gt()])
    frame, poses = crafted_frame([(0.0, 0.5, 0.5)])
    frame["depth"][0, 0, 1, 1] = np.nan
    with pytest.raises(ValueError, match="depth"):
        cov.update(frame, poses, scene_ids=[0])
    frame, poses = crafted_frame([(0.0, 0.5, 0.5)])
    with pytest.raises(ValueError, match="scene_ids"):
        cov.update(frame, poses, scene_ids=[3])
    with pytest.raises(ValueError, match="poses"):
        cov.update(frame, poses[:, :, :4], scene_ids=[0])
    with pytest.raises(ValueError, match=r"env_idx must lie in \[0, 1\)"):
        cov.reset([1], [0])
    with pytest.raises(ValueError, match="env_idx must be >= 0"):
        CoverageTracker([wall_gt()]).reset([-1], [0])  # no envs yet: any index >= 0 would do


def test_set_bit_once_marks_each_bit_once_whatever_the_races():
    import taichi as ti

    from nbvtai.sim.fields import FieldGroup
    from nbvtai.sim.voxel_funcs import bit_is_set, set_bit_once

    rng = np.random.default_rng(11)
    indices = rng.integers(0, 200, 5000).astype(np.int32)  # 25 threads per bit on average race for it
    first_word, words = 3, 7  # the bitset's 224 bits start at word 3; words 0..2 belong to someone else
    fields = FieldGroup()
    bits = fields.scalar(ti.i32, first_word + words)
    index = fields.scalar(ti.i32, indices.size)
    newly_set = fields.scalar(ti.i32, indices.size)
    is_set = fields.scalar(ti.i32, 32 * words)
    fields.finalize()
    index.from_numpy(indices)

    @ti.kernel
    def mark():
        for r in index:
            newly_set[r] = set_bit_once(bits, first_word, index[r])
        for b in is_set:
            is_set[b] = bit_is_set(bits, first_word, b)

    mark()
    flags = newly_set.to_numpy()
    assert set(np.unique(flags)) == {0, 1}
    np.testing.assert_array_equal(np.sort(indices[flags == 1]), np.unique(indices))  # one winner per bit
    np.testing.assert_array_equal(np.flatnonzero(is_set.to_numpy()), np.unique(indices))
    expected = np.zeros(first_word + words, np.uint32)
    np.bitwise_or.at(expected, first_word + (indices >> 5), np.uint32(1) << (indices & 31).astype(np.uint32))
    np.testing.assert_array_equal(bits.to_numpy().view(np.uint32), expected)


def test_renderer_frame_feeds_occupancy_and_coverage():
    import open3d as o3d

    from nbvtai.geometry import Mesh
    from nbvtai.sim import OccupancyGrid, Renderer, SceneBank

    box = o3d.geometry.TriangleMesh.create_box(4.0, 4.0, 3.0).translate((-2.0, -2.0, 0.0))
    triangles = np.asarray(box.triangles, np.int32)
    mesh = Mesh(np.asarray(box.vertices, F32), triangles, np.full(len(triangles), 0.5, F32), name="box")
    renderer = Renderer(SceneBank([mesh]), width=96, height=96, fov_deg=90.0, gray_size=0)
    angles = np.linspace(0, 2 * np.pi, 4, endpoint=False)
    positions = np.stack([7 * np.cos(angles), 7 * np.sin(angles), np.full(4, 2.5)], axis=-1)
    poses = look_at_pose(positions, np.array([0.0, 0.0, 1.5]))[None].astype(F32)  # 1 env, 4 drones
    frame = renderer.render(poses, np.array([0]))
    rng = np.random.default_rng(12)
    gt = np.concatenate([rng.uniform([-2, -2, 0], [2, 2, 3], (5000, 3)) for _ in range(4)])
    gt[:5000, 0], gt[5000:10000, 0], gt[10000:15000, 1], gt[15000:, 1] = -2, 2, -2, 2  # the walls; the roof is
    # out of sight from z = 2.5
    cov = CoverageTracker([gt], voxel_size=0.2, keep_points=True)
    gain = cov.update(frame, poses, scene_ids=[0])
    assert gain[0] > 0.8
    assert np.abs(np.abs(cov.reconstructed_points(0)[:, :2]).max(axis=1) - 2.0).max() < 1e-3  # on the walls
    grid = OccupancyGrid(1, (10, 10, 8), bounds=np.array([[-2.5, -2.5, 0.0], [2.5, 2.5, 4.0]]))
    grid.integrate(frame, poses)
    states = grid.states()[0]
    centres = grid.observation()[0, ..., :3]
    occupied = centres[states == 1]
    assert len(occupied) > 40 and (states == -1).sum() > 40
    assert np.abs(np.abs(occupied[:, :2]).max(axis=1) - 2.0).max() <= 0.75  # on the walls' voxels
    assert states[4:6, 4:6].max() <= 0  # the box's inside is never reached
    assert (grid.log_odds()[0, 4:6, 4:6] == 0).all()
