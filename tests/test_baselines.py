"""Baseline planners: valid, collision-free poses; the hemisphere; the information-gain and oracle scores."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from test_occupancy import reference_walk

from nbvtai.envs.core import BatchedNBVEnv
from nbvtai.geometry.camera import camera_basis, focal_length_px, look_at_pose
from nbvtai.policies.base import GroundTruth, policy_inputs
from nbvtai.policies.baselines import (
    GreedyInformationGainPlanner,
    OracleBeamPlanner,
    OracleGreedyPlanner,
    UniformHemispherePlanner,
    _clear,
    beam_search_views,
    hemisphere_radius,
)
from nbvtai.policies.registry import make_planner, policy_entry, policy_names
from nbvtai.sim import CoverageTracker, OccupancyGrid
from nbvtai.sim.information_gain import InformationGain, ray_range_m

F32 = np.float32
SMALL_CAMERA = dict(depth_size=32, gray_size=16, max_steps=12, voxel_size_m=0.4)
BASELINES = [
    name for name in policy_names("planner") if policy_entry(name).target.startswith("nbvtai.policies.baselines:")
]
"""The planners of this module (the radiance-field planners have their own tests)."""


@pytest.fixture(scope="module")
def small_env(nbv_dataset) -> BatchedNBVEnv:
    """Two test scenes with a small camera (one env built per module: its kernels compile once)."""
    return BatchedNBVEnv(nbv_dataset, "test", num_envs=2, **SMALL_CAMERA)


def set_log_odds(grid: OccupancyGrid, log_odds: np.ndarray) -> None:
    """Write a grid's (N, X, Y, Z) log-odds directly (a crafted map state)."""
    grid._log_odds.from_numpy(np.ascontiguousarray(log_odds, dtype=F32))


def reference_gains(grid: OccupancyGrid, poses: np.ndarray, fan: int, fov_deg: float, unknown_depth: int = 0,
                    next_to_occupied: bool = False):  # fmt: skip
    """(N, C) distinct unknown voxels per candidate (with ``next_to_occupied`` only those with an occupied face
    neighbour): the kernel's rule along the same rays, in plain numpy."""
    log_odds = grid.log_odds()
    occupied = log_odds > grid.occupied_threshold
    padded = np.pad(occupied, ((0, 0), (1, 1), (1, 1), (1, 1)))
    beside = np.zeros_like(occupied)
    for axis in (1, 2, 3):
        for shift in (-1, 1):
            beside |= np.roll(padded, shift, axis=axis)[:, 1:-1, 1:-1, 1:-1]
    n, c = poses.shape[:2]
    shape = grid.shape
    range_m = F32(ray_range_m(poses, grid.bounds))
    fx = F32(focal_length_px(fan, fov_deg))
    forward, right, up = (x.astype(F32) for x in camera_basis(poses))
    counts = np.zeros((n, c), np.int64)
    for e in range(n):
        bounds = grid.bounds[e]
        lower = bounds[0].astype(F32)
        per_m = (np.asarray(shape) / (bounds[1] - bounds[0])).astype(F32)
        for k in range(c):
            seen = set()
            origin = poses[e, k, :3].astype(F32)
            for i, j in np.ndindex(fan, fan):
                da = (F32(j) + F32(0.5) - F32(fan) * F32(0.5)) / fx
                db = (F32(i) + F32(0.5) - F32(fan) * F32(0.5)) / fx
                direction = forward[e, k] + da * right[e, k] - db * up[e, k]
                voxels, _ = reference_walk(lower, per_m, shape, origin, origin + range_m * direction, False)
                unknown = 0
                for v in voxels:
                    value = log_odds[(e, *v)]
                    if value > grid.occupied_threshold:
                        break
                    if value >= grid.free_threshold:
                        if not next_to_occupied or beside[(e, *v)]:
                            seen.add(v)
                        unknown += 1
                        if unknown_depth and unknown >= unknown_depth:
                            break
            counts[e, k] = len(seen)
    return counts


# ------------------------------------------------------------------------------------ every baseline


@pytest.mark.parametrize("name", BASELINES)
def test_baseline_poses_are_in_bounds_and_their_moves_clear(small_env, name):
    env = small_env
    kwargs = {"fan_size": 8} if name == "greedy-ig" else {"image_size": 16} if name == "oracle-greedy" else {}
    planner = make_planner(name, **kwargs)
    env.reset(seed=0, scene_ids=[0, 1])
    view, ground_truth = policy_inputs(planner, env)
    planner.reset(view, seed=0, ground_truth=ground_truth)
    low, high = env.pose_space.low, env.pose_space.high
    for _ in range(4):
        poses = planner.next_poses(view)
        assert poses.shape == (env.num_envs, env.num_drones, 5) and poses.dtype == np.float32
        assert np.all(np.isfinite(poses))
        tol = 1e-5
        assert np.all(poses[..., :4] >= low[:4] - tol) and np.all(poses[..., :4] <= high[:4] + tol)
        assert np.all(np.abs(poses[..., 4]) <= math.pi + tol)  # yaw: the bound's periodic range
        assert _clear(env, env.poses, poses).all()
        _, _, _, _, infos = env.step(env.pose_space.to_action(poses))
        for agent in env.possible_agents:
            assert not infos[agent]["collision"].any()
            assert not infos[agent]["action_clipped"].any()
        np.testing.assert_allclose(env.poses[..., :3], poses[..., :3], atol=1e-4)
    assert "hemisphere_radius_m" in planner.describe(view) or name == "random"


def test_uniform_hemisphere_poses_lie_on_the_hemisphere_and_look_at_the_centre(small_env):
    env = small_env
    planner = UniformHemispherePlanner()
    env.reset(seed=0, scene_ids=[0, 1])
    planner.reset(env, seed=0)
    radii = np.array([hemisphere_radius(env, int(s)) for s in env.scene_ids])
    for _ in range(5):
        poses = planner.next_poses(env).astype(np.float64)
        distance = np.linalg.norm(poses[..., :3], axis=-1)
        np.testing.assert_allclose(distance, np.broadcast_to(radii[:, None], distance.shape), rtol=1e-5)
        assert np.all(poses[..., 2] > 0.0)
        forward, _, _ = camera_basis(poses)
        towards_centre = -poses[..., :3] / distance[..., None]
        np.testing.assert_allclose(forward, towards_centre, atol=1e-5)
        env.step(env.pose_space.to_action(poses))


# ------------------------------------------------------------------------------------ information gain


@pytest.mark.parametrize("unknown_depth, next_to_occupied", [(0, False), (1, False), (0, True)])
def test_information_gain_counts_match_numpy_reference_on_random_grid(unknown_depth, next_to_occupied):
    rng = np.random.default_rng(3)
    shape = (7, 6, 5)
    bounds = np.array([[[-3.5, -3.0, 0.0], [3.5, 3.0, 5.0]], [[-2.0, -4.0, 0.0], [5.0, 2.0, 4.0]]])
    grid = OccupancyGrid(2, shape, bounds=bounds)
    # Occupied (L > 0.5), free (L < 0), unknown (0 <= L <= 0.5, both thresholds included).
    states = rng.choice(np.array([1.0, -0.3, 0.0, 0.2, 0.5], F32), size=(2, *shape), p=[0.1, 0.4, 0.3, 0.1, 0.1])
    set_log_odds(grid, states)
    positions = rng.normal(size=(2, 5, 3))
    positions = 9.0 * positions / np.linalg.norm(positions, axis=-1, keepdims=True)
    positions[..., 2] = np.abs(positions[..., 2]) + 0.5
    positions[0, 0] = [0.3, -0.2, 2.0]  # a camera inside the grid
    poses = look_at_pose(positions, rng.uniform(-1.0, 1.0, (2, 5, 3)) + [0, 0, 2])
    fan = 6
    ig = InformationGain(grid, 5, fan_width=fan, fan_height=fan, fov_deg=80.0, unknown_depth=unknown_depth,
                         next_to_occupied=next_to_occupied)  # fmt: skip
    counts = ig.gains(poses)
    expected = reference_gains(grid, poses, fan, 80.0, unknown_depth, next_to_occupied)
    np.testing.assert_array_equal(counts, expected)
    assert expected.min() > 0 and expected.max() > 5
    if next_to_occupied:  # a strict subset of the unknown voxels seen
        every_unknown = reference_gains(grid, poses, fan, 80.0)
        assert (expected <= every_unknown).all() and (expected < every_unknown).any()
    np.testing.assert_array_equal(ig.gains(poses), counts)  # deterministic, bitsets cleared between calls
    np.testing.assert_array_equal(grid.log_odds(), states)  # read only


def test_greedy_ig_picks_the_candidate_with_most_unknown_voxels(small_env):
    env = small_env
    env.reset(seed=0, scene_ids=[0, 1])
    planner = GreedyInformationGainPlanner(fan_size=6)
    planner.reset(env, seed=0)
    # Crafted map: everything free except an unknown slab on the +x side (env 0) or -y side (env 1)
    # and an occupied wall right behind it, so views from that side see the most unknown voxels.
    shape = env.occupancy.shape
    log_odds = np.full((2, *shape), -1.0, F32)
    log_odds[0, -5:-2] = 0.0
    log_odds[0, -2:] = 2.0
    log_odds[1, :, :4] = 0.0
    log_odds[1, :, 4:6, :4] = 2.0
    set_log_odds(env.occupancy, log_odds)
    expected = reference_gains(env.occupancy, planner.candidates, 6, env.config.camera.fov_deg)
    poses = planner.next_poses(env)
    np.testing.assert_array_equal(planner.last_gains, expected)
    start = np.broadcast_to(env.poses[:, :1], planner.candidates.shape)
    clear = _clear(env, start, planner.candidates)
    best = np.argmax(np.where(clear, expected, -1), axis=1)
    np.testing.assert_allclose(poses[:, 0], planner.candidates[np.arange(2), best])
    assert expected[np.arange(2), best].min() > 0
    assert poses[0, 0, 0] > 0.0 and poses[1, 0, 1] < 0.0  # on the side of the unknown slab


def test_greedy_ig_drones_pick_different_candidates_and_never_revisit(nbv_dataset):
    env = BatchedNBVEnv(nbv_dataset, "test", num_envs=1, num_drones=2, **SMALL_CAMERA)
    env.reset(seed=0, scene_ids=[0])
    planner = GreedyInformationGainPlanner(fan_size=6)
    planner.reset(env, seed=0)
    visited = []
    for _ in range(3):
        poses = planner.next_poses(env)
        visited.extend(map(tuple, np.round(poses[0, :, :3], 4)))
        env.step(env.pose_space.to_action(poses))
    assert len(set(visited)) == len(visited) == 6
    assert planner.visited.sum() == 6


# ------------------------------------------------------------------------------------ oracle


def test_candidate_gain_matches_brute_force_and_leaves_coverage_unchanged():
    rng = np.random.default_rng(5)
    gt_points = [rng.uniform(-1, 1, (3000, 3)), rng.uniform(-1, 1, (1500, 3)) * [1, 1, 0.5]]
    n, c, size = 2, 4, 16
    scene_ids = np.array([0, 1])

    def random_views(count):
        positions = rng.normal(size=(n, count, 3))
        positions = 3.0 * positions / np.linalg.norm(positions, axis=-1, keepdims=True)
        poses = look_at_pose(positions, rng.uniform(-0.3, 0.3, (n, count, 3))).astype(F32)
        depth = rng.uniform(1.5, 4.5, (n, count, size, size)).astype(F32)
        kind = rng.choice(np.array([0, 1, 2, 2, 2], np.uint8), (n, count, size, size))
        depth[kind == 0] = 0
        return {"depth": depth, "hit_kind": kind, "fov_deg": 70.0}, poses

    first, first_poses = random_views(1)
    candidates, candidate_poses = random_views(c)
    tracker = CoverageTracker(gt_points, voxel_size=0.1, num_envs=n)
    tracker.reset([0, 1], scene_ids)
    tracker.update(first, first_poses)
    before = tracker.observed_voxels()
    gains = tracker.candidate_gain(candidates, candidate_poses)
    assert gains.shape == (n, c) and gains.dtype == np.int64
    np.testing.assert_array_equal(tracker.observed_voxels(), before)

    # Brute force: per candidate, a fresh tracker state that saw the first view, then that candidate alone.
    reference = CoverageTracker(gt_points, voxel_size=0.1, num_envs=n)
    expected = np.zeros((n, c), np.int64)
    for k in range(c):
        reference.reset([0, 1], scene_ids)
        reference.update(first, first_poses)
        seen = reference.observed_voxels()
        one = {key: candidates[key][:, k : k + 1] for key in ("depth", "hit_kind")} | {"fov_deg": 70.0}
        reference.update(one, candidate_poses[:, k : k + 1])
        expected[:, k] = reference.observed_voxels() - seen
    np.testing.assert_array_equal(gains, expected)
    assert expected.min() > 0

    # The new voxels themselves: each candidate's set has its gain's size, and the union of all the
    # candidates' sets is what they observe together (coverage is a union of per-view sets).
    sets = tracker.candidate_voxels(candidates, candidate_poses)
    assert sets.shape == (n, c, -(-max(tracker.gt_voxel_counts) // 32)) and sets.dtype == np.uint32
    np.testing.assert_array_equal(np.bitwise_count(sets).sum(-1), expected)
    union = np.bitwise_or.reduce(sets, axis=1)
    np.testing.assert_array_equal(tracker.observed_voxels(), before)

    # The env's observed bits are untouched: a later update counts exactly what the reference counts.
    reference.reset([0, 1], scene_ids)
    reference.update(first, first_poses)
    np.testing.assert_array_equal(
        tracker.update(candidates, candidate_poses), reference.update(candidates, candidate_poses)
    )
    np.testing.assert_array_equal(tracker.observed_voxels() - before, np.bitwise_count(union).sum(-1))


def test_oracle_greedy_reaches_the_coverage_of_uniform_hemisphere(small_env):
    env = small_env
    final = {}
    for planner in (UniformHemispherePlanner(), OracleGreedyPlanner(image_size=32)):
        env.reset(seed=0, scene_ids=[0, 1])
        view, ground_truth = policy_inputs(planner, env)
        planner.reset(view, seed=0, ground_truth=ground_truth)
        curve = [env.coverage.ratio()]
        for _ in range(9):  # T = 10 views, the first one fixed
            env.step(planner.act(view))
            curve.append(env.coverage.ratio())
        final[planner.name] = np.array(curve)
    oracle, uniform = final["oracle-greedy"], final["uniform-hemisphere"]
    assert oracle[-1].mean() >= uniform[-1].mean()
    assert oracle.mean() >= uniform.mean()  # and the area under the curve


# ------------------------------------------------------------------------------------ beam oracle


def _orders_by_brute_force(sets: np.ndarray, observed: int, views: int, allowed: np.ndarray) -> int:
    """The largest sum of observed voxels over ``views`` views of any order of distinct allowed moves."""
    c = sets.shape[0]
    best = -1
    for order in itertools.permutations(range(c), views):
        moves = zip((-1, *order[:-1]), order)
        if not all(allowed[a + 1, b] for a, b in moves):
            continue
        covered, total = np.zeros_like(sets[0]), 0
        for k in order:
            covered |= sets[k]
            total += observed + int(np.bitwise_count(covered).sum())
        best = max(best, total)
    return best


def test_beam_search_with_a_wide_beam_finds_the_best_order_and_a_beam_of_one_is_greedy():
    rng = np.random.default_rng(3)
    n, c, views, words = 12, 5, 3, 2
    sets = rng.integers(0, 2**32, (n, c, words), dtype=np.uint32) & rng.integers(
        0, 2**32, (n, c, words), dtype=np.uint32
    )
    observed = rng.integers(0, 10, n)
    allowed = rng.random((n, c + 1, c)) < 0.8  # row 0: from the start pose

    def clear(last, nxt):
        return allowed[np.arange(n)[:, None], last + 1, nxt]

    # 5 x 4 x 3 = 60 orders: a beam of 64 keeps them all, so it is exhaustive.
    orders, curves = beam_search_views(sets, observed, views, 64, clear)
    greedy_orders, greedy_curves = beam_search_views(sets, observed, views, 1, clear)
    beaten = 0
    for e in range(n):
        optimum = _orders_by_brute_force(sets[e], int(observed[e]), views, allowed[e])
        if optimum < 0:  # no allowed order of three views: the plan holds its pose somewhere
            assert (orders[e] < 0).any()
            continue
        assert curves[e].sum() == optimum
        # The curve is the order's: observed voxels after each view of it.
        covered = np.zeros(words, np.uint32)
        for k, count in zip(orders[e], curves[e]):
            covered |= sets[e, k]
            assert count == observed[e] + np.bitwise_count(covered).sum()
        # Greedy: at each view the allowed unvisited candidate of most new voxels (ties: the lowest index).
        covered, last, reference = np.zeros(words, np.uint32), -1, []
        for _ in range(views):
            gains = np.array([np.bitwise_count(sets[e, k] & ~covered).sum() for k in range(c)], np.int64)
            ok = allowed[e, last + 1] & ~np.isin(np.arange(c), reference)
            if not ok.any():
                break
            last = int(np.argmax(np.where(ok, gains, -1)))
            reference.append(last)
            covered |= sets[e, last]
        np.testing.assert_array_equal(greedy_orders[e, : len(reference)], reference)
        beaten += greedy_curves[e].sum() < optimum
    assert beaten > 0  # the instances include ones where greedy is not the best order


def test_oracle_beam_plans_the_coverage_that_the_env_measures(small_env):
    env = small_env
    sums = {}
    for width in (1, 4):
        env.reset(seed=0, scene_ids=[0, 1])
        planner = OracleBeamPlanner(beam_width=width)
        planner.reset(env, seed=0, ground_truth=GroundTruth(env))
        measured = []
        for _ in range(env.max_steps - 1):
            env.step(planner.act(env))
            measured.append(env.coverage.observed_voxels())
        np.testing.assert_array_equal(np.array(measured).T, planner.planned_voxels)
        sums[width] = planner.planned_voxels.sum(axis=1)
    assert (sums[4] >= sums[1]).all() and (sums[4] > sums[1]).any()
