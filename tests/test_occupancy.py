"""Occupancy grid: the DDA walk and the log-odds grid against a small numpy reference."""

from __future__ import annotations

import numpy as np
import pytest

from nbvtai.config import OccupancyConfig
from nbvtai.geometry.camera import camera_basis, focal_length_px
from nbvtai.sim import OccupancyGrid

F32 = np.float32
TOL = F32(1e-4)  # BOUNDARY_TOLERANCE_VOXELS
EXACT = dict(l_free=-0.0625, l_occ=0.25, l_min=-2.0, l_max=3.5)  # dyadic: every sum is exact in float32


# ------------------------------------------------------------------------------------ numpy reference


def reference_walk(lower, per_m, shape, po, pe, end_is_hit=True):
    """Amanatides & Woo (1987) voxel walk, written plainly in float32 like the kernel.

    Returns (voxels in order, whether the last voxel gets l_occ).
    """
    size = np.asarray(shape, dtype=F32)
    go = (np.asarray(po, F32) - lower) * per_m
    ge = (np.asarray(pe, F32) - lower) * per_m
    d = ge - go
    inv = np.zeros(3, F32)
    t0, t1 = F32(0), F32(1)
    for k in range(3):
        if d[k] != 0:
            inv[k] = F32(1) / d[k]
            ta = (F32(0) - go[k]) * inv[k]
            tb = (size[k] - go[k]) * inv[k]
            t0 = max(t0, min(ta, tb))
            t1 = min(t1, max(ta, tb))
        elif go[k] < 0 or go[k] > size[k]:
            t1 = F32(-1)
    end_inside = bool(np.all(ge >= -TOL) and np.all(ge <= size + TOL))
    if not (end_inside or t0 <= t1):
        return [], False
    upper = np.asarray(shape) - 1
    p0 = ge if t0 > t1 else (go + t0 * d if t0 > 0 else go)
    p1 = ge if end_inside else go + t1 * d
    start = np.clip(np.floor(p0).astype(int), 0, upper)
    end = np.clip(np.floor(p1).astype(int), 0, upper)
    tmax = np.full(3, np.inf)
    tdelta = np.abs(inv)
    for k in range(3):
        if end[k] != start[k]:
            tmax[k] = (F32(start[k] + (end[k] > start[k])) - go[k]) * inv[k]
    v = start.copy()
    voxels = []
    for _ in range(int(np.abs(end - start).sum())):
        voxels.append(tuple(v))
        active = [k for k in range(3) if v[k] != end[k]]
        k = min(active, key=lambda k: (tmax[k], k))  # earliest face crossing, ties x, y, z
        v[k] += 1 if end[k] > v[k] else -1
        tmax[k] = F32(tmax[k] + tdelta[k])
    voxels.append(tuple(v))
    return voxels, bool(end_is_hit and end_inside)


def reference_rays(frame, poses, ground=False):
    """(env, origin, end point, end_is_hit) of every integrated pixel, computed in float32 like the kernel."""
    depth, kind = frame["depth"], frame["hit_kind"]
    n, a, h, w = depth.shape
    fx = F32(focal_length_px(w, frame["fov_deg"]))
    forward, right, up = (x.astype(F32) for x in camera_basis(poses))
    rays = []
    for e, k, i, j in np.ndindex(n, a, h, w):
        t = depth[e, k, i, j]
        if t > 0 and (kind[e, k, i, j] == 2 or (ground and kind[e, k, i, j] == 1)):
            da = (F32(j) + F32(0.5) - F32(w) * F32(0.5)) / fx
            db = (F32(i) + F32(0.5) - F32(h) * F32(0.5)) / fx
            direction = forward[e, k] + da * right[e, k] - db * up[e, k]
            origin = poses[e, k, :3].astype(F32)
            rays.append((e, origin, origin + t * direction, True))
    return rays


def reference_grid(grid_bounds, shape, rays, l_free, l_occ, l_min, l_max, log_odds=None):
    """Log-odds after integrating ``rays``: counts per voxel first, then one clamped update per frame."""
    n = grid_bounds.shape[0]
    free = np.zeros((n, *shape), np.int64)
    occupied = np.zeros((n, *shape), np.int64)
    for e, po, pe, is_hit in rays:
        lower = grid_bounds[e, 0].astype(F32)
        per_m = (np.asarray(shape) / (grid_bounds[e, 1] - grid_bounds[e, 0])).astype(F32)
        voxels, occupied_end = reference_walk(lower, per_m, shape, po, pe, is_hit)
        for v in voxels[:-1]:
            free[(e, *v)] += 1
        if voxels:
            (occupied if occupied_end else free)[(e, *voxels[-1])] += 1
    if log_odds is None:
        log_odds = np.zeros((n, *shape), F32)
    delta = free.astype(F32) * F32(l_free) + occupied.astype(F32) * F32(l_occ)
    updated = np.clip(log_odds + delta, F32(l_min), F32(l_max)).astype(F32)
    return np.where((free + occupied) > 0, updated, log_odds)


def random_frame(rng, n, a, h, w, max_depth=12.0, fov_deg=90.0):
    poses = np.concatenate(
        [rng.uniform(-6, 6, (n, a, 2)), rng.uniform(0.5, 7, (n, a, 1)), rng.uniform(-1.2, 1.2, (n, a, 1)),
         rng.uniform(-np.pi, np.pi, (n, a, 1))], axis=-1,
    ).astype(F32)  # fmt: skip
    depth = rng.uniform(0.05, max_depth, (n, a, h, w)).astype(F32)
    kind = rng.choice(np.array([0, 1, 2, 2], np.uint8), (n, a, h, w))
    depth[kind == 0] = 0.0
    return {"depth": depth, "hit_kind": kind, "fov_deg": fov_deg}, poses


def unit_grid(shape=(4, 4, 4), **kwargs) -> OccupancyGrid:
    """A grid with 1 m voxels whose min corner is the origin, so voxel v spans [v, v + 1) metres."""
    return OccupancyGrid(1, shape, bounds=np.array([[0.0, 0.0, 0.0], list(map(float, shape))]), **kwargs)


def one_pixel_frame(position, target_depth, kind=2):
    """A 1 x 1 frame looking along +x from ``position`` with depth ``target_depth`` metres."""
    frame = {
        "depth": np.full((1, 1, 1, 1), target_depth, F32),
        "hit_kind": np.full((1, 1, 1, 1), kind, np.uint8),
        "fov_deg": 90.0,
    }
    poses = np.array([[[*position, 0.0, 0.0]]], F32)
    return frame, poses


# ------------------------------------------------------------------------------------ the walk


def test_walk_along_each_axis_both_ways():
    grid = unit_grid((5, 5, 5))
    for axis in range(3):
        for sign in (1, -1):
            po, pe = np.full(3, 2.5), np.full(3, 2.5)
            po[axis], pe[axis] = 2.5 - 2.0 * sign, 2.5 + 2.0 * sign
            (voxels, occupied), = grid.trace(0, [po], [pe])  # fmt: skip
            expected = np.full((5, 3), 2)
            expected[:, axis] = np.arange(5)[::sign]
            np.testing.assert_array_equal(voxels, expected)
            assert occupied


def test_walk_through_voxel_corners_breaks_ties_x_then_y_then_z():
    (voxels, _), = unit_grid().trace(0, [[0.5, 0.5, 0.5]], [[3.5, 3.5, 3.5]])  # fmt: skip
    expected = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (1, 1, 1), (2, 1, 1), (2, 2, 1), (2, 2, 2), (3, 2, 2), (3, 3, 2),
                (3, 3, 3)]  # fmt: skip
    assert [tuple(v) for v in voxels] == expected
    # Through an edge in the xy plane, going down in y.
    (voxels, _), = unit_grid().trace(0, [[0.5, 2.5, 0.5]], [[2.5, 0.5, 0.5]])  # fmt: skip
    assert [tuple(v) for v in voxels] == [(0, 2, 0), (1, 2, 0), (1, 1, 0), (2, 1, 0), (2, 0, 0)]


def test_walk_from_outside_enters_at_the_boundary():
    grid = unit_grid()
    (voxels, occupied), = grid.trace(0, [[-3.0, 0.5, 1.5]], [[2.5, 0.5, 1.5]])  # fmt: skip
    assert [tuple(v) for v in voxels] == [(0, 0, 1), (1, 0, 1), (2, 0, 1)] and occupied
    (voxels, _), = grid.trace(0, [[1.5, 1.5, 9.0]], [[1.5, 1.5, 0.5]])  # from above, down to z = 0.5  # fmt: skip
    assert [tuple(v) for v in voxels] == [(1, 1, 3), (1, 1, 2), (1, 1, 1), (1, 1, 0)]


def test_walk_of_zero_length():
    grid = unit_grid()
    (voxels, occupied), = grid.trace(0, [[1.2, 2.3, 3.4]], [[1.2, 2.3, 3.4]])  # fmt: skip
    assert [tuple(v) for v in voxels] == [(1, 2, 3)] and occupied
    (voxels, _), = grid.trace(0, [[-1.0, 2.0, 2.0]], [[-1.0, 2.0, 2.0]])  # fmt: skip
    assert len(voxels) == 0


def test_hit_outside_the_grid_is_dropped_but_carves_its_path():
    grid = unit_grid()
    (voxels, occupied), = grid.trace(0, [[0.5, 0.5, 0.5]], [[7.0, 0.5, 0.5]])  # fmt: skip
    assert [tuple(v) for v in voxels] == [(0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0)] and not occupied
    (voxels, _), = grid.trace(0, [[-1.0, 5.0, 0.5]], [[7.0, 5.0, 0.5]])  # passes beside the grid  # fmt: skip
    assert len(voxels) == 0


def test_walk_matches_reference_on_random_segments():
    rng = np.random.default_rng(7)
    shape = (5, 6, 7)
    bounds = np.array([[[-1.3, 0.4, -0.2], [2.1, 3.3, 4.5]]])
    grid = OccupancyGrid(1, shape, bounds=bounds)
    lower = bounds[0, 0].astype(F32)
    per_m = (np.asarray(shape) / (bounds[0, 1] - bounds[0, 0])).astype(F32)
    low, high = bounds[0, 0] - 2.0, bounds[0, 1] + 2.0
    origins = rng.uniform(low, high, (3000, 3)).astype(F32)
    ends = rng.uniform(low, high, (3000, 3)).astype(F32)
    ends[:200] = origins[:200]  # zero length
    ends[200:400, 1:] = origins[200:400, 1:]  # along x
    ends[400:600, :2] = origins[400:600, :2]  # along z
    walks = grid.trace(0, origins, ends)
    entered_from_outside = 0
    for po, pe, (voxels, occupied) in zip(origins, ends, walks):
        expected, expected_occupied = reference_walk(lower, per_m, shape, po, pe)
        assert [tuple(v) for v in voxels] == expected, (po, pe)
        assert occupied == expected_occupied
        if len(voxels) > 1:
            assert np.all(np.abs(np.diff(voxels, axis=0)).sum(axis=1) == 1)  # 6-connected, no voxel twice
        entered_from_outside += len(expected) > 0 and bool(np.any((po < bounds[0, 0]) | (po > bounds[0, 1])))
    assert entered_from_outside > 300


# ------------------------------------------------------------------------------------ the grid


def test_integrate_matches_reference_grid_exactly():
    rng = np.random.default_rng(3)
    shape = (6, 5, 4)
    frame, poses = random_frame(rng, n=3, a=2, h=6, w=8)
    bounds = np.stack([np.array([[-6.0, -6.0, 0.0], [6.0, 6.0, 7.0]]) + rng.uniform(-1, 1, (2, 3)) for _ in range(3)])
    grid = OccupancyGrid(3, shape, bounds=bounds, **EXACT)
    rays = reference_rays(frame, poses)
    expected = reference_grid(bounds, shape, rays, **EXACT)
    grid.integrate(frame, poses)
    np.testing.assert_array_equal(grid.log_odds(), expected)
    assert np.count_nonzero(expected) > 50
    # A second frame accumulates on top and clamps.
    frame2, poses2 = random_frame(rng, n=3, a=2, h=6, w=8)
    expected = reference_grid(bounds, shape, reference_rays(frame2, poses2), **EXACT, log_odds=expected)
    grid.integrate(frame2, poses2)
    np.testing.assert_array_equal(grid.log_odds(), expected)


def test_integrate_with_paper_constants_matches_reference():
    rng = np.random.default_rng(4)
    frame, poses = random_frame(rng, n=2, a=1, h=8, w=8)
    bounds = np.array([[-6.0, -6.0, 0.0], [6.0, 6.0, 7.0]])
    grid = OccupancyGrid.from_config(2, OccupancyConfig(), bounds=bounds)
    grid.integrate(frame, poses)
    expected = reference_grid(np.stack([bounds] * 2), (20, 20, 20), reference_rays(frame, poses), -0.01, 0.2, -2, 3.5)
    np.testing.assert_allclose(grid.log_odds(), expected, atol=1e-6)


def test_integration_is_bit_for_bit_deterministic():
    rng = np.random.default_rng(5)
    frame, poses = random_frame(rng, n=4, a=2, h=64, w=64)
    grids = [OccupancyGrid(4, (20, 20, 20), bounds=np.array([[-6.0, -6, 0], [6, 6, 7]])) for _ in range(2)]
    for grid in grids:
        for _ in range(3):
            grid.integrate(frame, poses)
    a, b = (g.log_odds() for g in grids)
    assert np.array_equal(a.view(np.uint32), b.view(np.uint32))


def test_each_ray_adds_l_free_once_per_voxel_passed_and_l_occ_at_its_end():
    grid = unit_grid((8, 1, 1), **EXACT)
    # Five pixels of a 5 x 1 image; all hit at z-depth 6 (x = 6.5), their rays stay inside the row y, z in [0, 1).
    frame = {"depth": np.full((1, 1, 1, 5), 6.0, F32), "hit_kind": np.full((1, 1, 1, 5), 2, np.uint8), "fov_deg": 1.0}
    poses = np.array([[[0.5, 0.5, 0.5, 0.0, 0.0]]], F32)
    grid.integrate(frame, poses)
    expected = np.array([5 * -0.0625] * 6 + [5 * 0.25, 0.0], F32)
    np.testing.assert_array_equal(grid.log_odds()[0, :, 0, 0], expected)
    for _ in range(3):  # 4 frames x 5 hits x 0.25 = 5 > l_max: clamped
        grid.integrate(frame, poses)
    assert grid.log_odds()[0, 6, 0, 0] == 3.5
    assert grid.log_odds()[0, 0, 0, 0] == -1.25  # 4 x 5 x -0.0625, inside the clamp
    for _ in range(3):
        grid.integrate(frame, poses)
    assert grid.log_odds()[0, 0, 0, 0] == -2.0


def test_several_drones_share_their_environment_grid():
    rng = np.random.default_rng(6)
    frame, poses = random_frame(rng, n=1, a=2, h=5, w=5)
    bounds = np.array([[-6.0, -6, 0], [6, 6, 7]])
    together = OccupancyGrid(1, (10, 10, 10), bounds=bounds, **EXACT)
    together.integrate(frame, poses)
    expected = np.zeros((1, 10, 10, 10), F32)
    for k in range(2):
        single = OccupancyGrid(1, (10, 10, 10), bounds=bounds, **EXACT)
        single.integrate({**frame, "depth": frame["depth"][:, k : k + 1], "hit_kind": frame["hit_kind"][:, k : k + 1]},
                         poses[:, k : k + 1])  # fmt: skip
        expected += single.log_odds()
    np.testing.assert_array_equal(together.log_odds(), expected)


def test_states_follow_thresholds():
    grid = unit_grid((8, 1, 1))
    frame = {"depth": np.full((1, 1, 1, 3), 6.0, F32), "hit_kind": np.full((1, 1, 1, 3), 2, np.uint8), "fov_deg": 1.0}
    poses = np.array([[[0.5, 0.5, 0.5, 0.0, 0.0]]], F32)
    grid.integrate({**frame, "depth": frame["depth"][..., :2], "hit_kind": frame["hit_kind"][..., :2]}, poses)
    # Two hits: L = 0.4 <= 0.5, unknown; passed voxels L = -0.02 < 0, free; the rest 0, unknown.
    np.testing.assert_array_equal(grid.states()[0, :, 0, 0], [-1, -1, -1, -1, -1, -1, 0, 0])
    grid.integrate(frame, poses)  # three more hits: L = 1.0 > 0.5
    assert grid.states().dtype == np.int8
    np.testing.assert_array_equal(grid.states()[0, :, 0, 0], [-1, -1, -1, -1, -1, -1, 1, 0])
    strict = unit_grid((8, 1, 1), occupied_threshold=1.5, free_threshold=-0.03)
    strict.integrate(frame, poses)
    strict.integrate(frame, poses)  # passed: -0.06, end: 1.2
    np.testing.assert_array_equal(strict.states()[0, :, 0, 0], [-1, -1, -1, -1, -1, -1, 0, 0])


def test_log_odds_field_holds_what_log_odds_copies():
    rng = np.random.default_rng(4)
    frame, poses = random_frame(rng, n=2, a=1, h=6, w=6)
    grid = OccupancyGrid(2, (6, 5, 4), bounds=np.array([[-6.0, -6, 0], [6, 6, 7]]))
    grid.integrate(frame, poses)
    assert grid.log_odds().any()
    np.testing.assert_array_equal(grid.log_odds_field.to_numpy(), grid.log_odds())


def test_observation_layout():
    bounds = np.array([[[-1.0, -2.0, 0.0], [3.0, 2.0, 1.0]], [[0.0, 0.0, 0.0], [2.0, 2.0, 2.0]]])
    grid = OccupancyGrid(2, (4, 2, 1), bounds=bounds)
    frame = {"depth": np.zeros((2, 1, 1, 1), F32), "hit_kind": np.zeros((2, 1, 1, 1), np.uint8), "fov_deg": 90.0}
    frame["depth"][0], frame["hit_kind"][0] = 6.5, 2
    poses = np.array([[[-5.0, -1.0, 0.5, 0.0, 0.0]], [[0.0, 0.0, 0.0, 0.0, 0.0]]], F32)
    grid.integrate(frame, poses)  # env 0: passes x voxels 0..1, ends in voxel (2, 0, 0)
    obs = grid.observation()
    assert obs.shape == (2, 4, 2, 1, 4) and obs.dtype == np.float32
    np.testing.assert_allclose(obs[0, 2, 1, 0, :3], [1.5, 1.0, 0.5])
    np.testing.assert_allclose(obs[1, 3, 0, 0, :3], [1.75, 0.5, 1.0])
    np.testing.assert_array_equal(obs[..., 3], grid.states().astype(F32))
    assert obs[0, 0, 0, 0, 3] == -1 and obs[0, 2, 0, 0, 3] == 0 and not obs[1, ..., 3].any()
    probability = grid.observation(probability=True)
    np.testing.assert_allclose(probability[..., 3], 1 / (1 + np.exp(-grid.log_odds())), rtol=1e-6)
    out = np.empty_like(obs)
    assert grid.observation(out=out) is out


def test_observation_with_an_env_mask_refreshes_only_those_envs():
    rng = np.random.default_rng(5)
    frame, poses = random_frame(rng, n=3, a=1, h=8, w=8)
    grid = OccupancyGrid(3, (5, 4, 3), bounds=np.array([[-6.0, -6.0, 0.0], [6.0, 6.0, 7.0]]))
    grid.integrate(frame, poses)
    full = grid.observation()
    out = np.full_like(full, 7.0)
    assert grid.observation(out=out, env_mask=np.array([True, False, True])) is out
    np.testing.assert_array_equal(out[[0, 2]], full[[0, 2]])
    assert (out[1] == 7.0).all()
    with pytest.raises(ValueError, match="env_mask needs the out array"):
        grid.observation(env_mask=np.array([True, False, True]))


def test_ground_hits_and_misses_are_optional():
    frame, poses = one_pixel_frame((0.5, 0.5, 0.5), 2.0, kind=1)
    grid = unit_grid()
    grid.integrate(frame, poses)
    assert not grid.log_odds().any()
    grid = unit_grid(integrate_ground=True)
    grid.integrate(frame, poses)
    assert grid.log_odds()[0, 2, 0, 0] == np.float32(0.2)
    frame, poses = one_pixel_frame((0.5, 0.5, 0.5), 0.0, kind=0)
    grid = unit_grid(carve_misses=True, miss_range_m=2.0)  # carves voxels 0..2 (ends at x = 2.5)
    grid.integrate(frame, poses)
    np.testing.assert_allclose(grid.log_odds()[0, :, 0, 0], [-0.01, -0.01, -0.01, 0.0])


def test_ground_hit_on_the_grid_floor_counts_as_inside():
    grid = OccupancyGrid(1, (4, 4, 4), bounds=np.array([[-2.0, -2, 0], [2, 2, 4]]), integrate_ground=True)
    frame = {"depth": np.full((1, 1, 1, 1), 3.0, F32), "hit_kind": np.ones((1, 1, 1, 1), np.uint8), "fov_deg": 1.0}
    poses = np.array([[[0.3, 0.3, 3.0, np.pi / 2, 0.0]]], F32)  # straight down onto z = 0
    grid.integrate(frame, poses)
    assert grid.log_odds()[0, 2, 2, 0] == np.float32(0.2)


def test_reset_clears_only_given_envs_and_sets_bounds():
    rng = np.random.default_rng(8)
    frame, poses = random_frame(rng, n=3, a=1, h=8, w=8)
    grid = OccupancyGrid(3, (8, 8, 8), bounds=np.array([[-6.0, -6, 0], [6, 6, 7]]))
    grid.integrate(frame, poses)
    before = grid.log_odds()
    assert all(before[e].any() for e in range(3))
    new_bounds = np.array([[[0.0, 0, 0], [1, 2, 3]]])
    grid.reset([1], bounds=new_bounds)
    after = grid.log_odds()
    assert not after[1].any()
    np.testing.assert_array_equal(after[[0, 2]], before[[0, 2]])
    np.testing.assert_allclose(grid.bounds[1], new_bounds[0])
    np.testing.assert_allclose(grid.voxel_size[1], [1 / 8, 2 / 8, 3 / 8])
    with pytest.raises(ValueError, match="env_idx"):
        grid.reset([3])


@pytest.mark.parametrize(
    ("mutate", "match"),
    [
        (lambda f, p: f["depth"].__setitem__((0, 0, 1, 1), np.nan), "depth"),
        (lambda f, p: f["depth"].__setitem__((1, 0, 0, 2), -1.0), "depth"),
        (lambda f, p: p.__setitem__((0, 0, 3), np.nan), "poses"),
        (lambda f, p: f.__setitem__("hit_kind", f["hit_kind"][:, :, :2]), "hit_kind"),
        (lambda f, p: f.__setitem__("hit_kind", f["hit_kind"] + 5), "hit_kind"),
        (lambda f, p: f.__setitem__("depth", f["depth"][:1]), "depth"),
        (lambda f, p: f.pop("fov_deg"), "fov_deg"),
    ],
)
def test_bad_input_is_a_value_error_naming_the_argument(mutate, match):
    rng = np.random.default_rng(9)
    frame, poses = random_frame(rng, n=2, a=1, h=4, w=4)
    grid = OccupancyGrid(2, (4, 4, 4), bounds=np.array([[-6.0, -6, 0], [6, 6, 7]]))
    mutate(frame, poses)
    with pytest.raises(ValueError, match=match):
        grid.integrate(frame, poses)
    assert not grid.log_odds().any()


def test_bad_construction_arguments():
    with pytest.raises(ValueError, match="bounds"):
        OccupancyGrid(2, (4, 4, 4), bounds=np.zeros((3, 2, 3)))
    with pytest.raises(ValueError, match="bounds"):
        OccupancyGrid(1, (4, 4, 4), bounds=np.array([[0.0, 0, 0], [1, -1, 1]]))
    with pytest.raises(ValueError, match="shape"):
        OccupancyGrid(1, (4, 4), bounds=np.array([[0.0, 0, 0], [1, 1, 1]]))


def test_large_grid_matches_reference():
    rng = np.random.default_rng(10)
    frame, poses = random_frame(rng, n=1, a=1, h=4, w=6)
    bounds = np.array([[[-6.0, -6, 0], [6, 6, 7]]])
    grid = OccupancyGrid(1, (128, 128, 128), bounds=bounds, **EXACT)
    grid.integrate(frame, poses)
    expected = reference_grid(bounds, (128, 128, 128), reference_rays(frame, poses), **EXACT)
    np.testing.assert_array_equal(grid.log_odds(), expected)


# ------------------------------------------------------------------------------------ C' and the channels


def test_occupancy_ratio_sets_the_hit_log_odds_from_l_free():
    # The supplement's C' = 20 with |log p(z|v=0)| = 0.01 gives the default l_occ; l_occ is ignored then.
    config = OccupancyConfig(l_free=-0.0625, l_occ=9.0, occupancy_ratio=4.0)
    assert config.hit_log_odds == 0.25
    assert OccupancyConfig(l_occ=0.3).hit_log_odds == 0.3
    rng = np.random.default_rng(11)
    frame, poses = random_frame(rng, n=2, a=1, h=6, w=6)
    bounds = np.array([[-6.0, -6.0, 0.0], [6.0, 6.0, 7.0]])
    grid = OccupancyGrid.from_config(2, config, bounds=bounds)
    grid.integrate(frame, poses)
    rays = reference_rays(frame, poses)
    expected = reference_grid(np.stack([bounds] * 2), config.shape, rays, -0.0625, 0.25, -2.0, 3.5)
    np.testing.assert_array_equal(grid.log_odds(), expected)
    assert (expected > 0).any()


@pytest.mark.parametrize("values", ["probability", "both"])
def test_probability_channel_matches_numpy_on_the_log_odds(values):
    rng = np.random.default_rng(12)
    frame, poses = random_frame(rng, n=2, a=2, h=8, w=8)
    bounds = np.array([[-6.0, -6.0, 0.0], [6.0, 6.0, 7.0]])
    grid = OccupancyGrid(2, (6, 5, 4), bounds=bounds, observation=values)
    state_grid = OccupancyGrid(2, (6, 5, 4), bounds=bounds)
    for g in (grid, state_grid):
        g.integrate(frame, poses)
    obs, state_obs = grid.observation(), state_grid.observation()
    assert obs.shape == (2, 6, 5, 4, grid.observation_channels) and obs.dtype == np.float32
    assert grid.observation_channels == {"probability": 4, "both": 5}[values]
    log_odds = grid.log_odds().astype(np.float64)
    assert (log_odds > 0).any() and (log_odds < 0).any()
    np.testing.assert_allclose(obs[..., -1], 1.0 / (1.0 + np.exp(-log_odds)), rtol=1e-6, atol=0)
    # The centres, and with 'both' the state, are those of the state observation, bit for bit.
    shared = 4 if values == "both" else 3
    np.testing.assert_array_equal(obs[..., :shared], state_obs[..., :shared])
    if values == "both":
        np.testing.assert_array_equal(obs[..., 3], grid.states().astype(F32))
    with pytest.raises(ValueError, match="observation must be one of"):
        OccupancyGrid(1, (2, 2, 2), bounds=bounds, observation="odds")
