"""The orbit action: a move around the building (azimuth step, elevation, radius, look-at offsets)."""

import math

import numpy as np
import pytest

from nbvtai.config import EnvConfig, merge
from nbvtai.envs import BatchedNBVEnv, NBVEnv
from nbvtai.envs.actions import PoseSpace
from nbvtai.policies.baselines import hemisphere_pose, hemisphere_radius

SMALL = {"depth_size": 32, "gray_size": 16, "max_steps": 6, "gray_history": 2, "voxel_size_m": 0.4}


def _orbit_space() -> PoseSpace:
    return PoseSpace(merge(EnvConfig(), {"action": {"kind": "orbit"}}))


def _forward(pose: np.ndarray) -> np.ndarray:
    pitch, yaw = float(pose[3]), float(pose[4])
    return np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), -math.sin(pitch)])


def test_zero_orbit_action_steps_sixty_degrees_and_looks_at_the_centre():
    space = _orbit_space()
    current = np.array([10.0 * math.cos(0.3), 10.0 * math.sin(0.3), 2.0, 0.0, 0.0])
    pose, clipped = space.to_pose(np.zeros(5), current, np.array(8.0))
    assert not clipped
    # Hand-computed: azimuth 0.3 rad + 60 deg, elevation (10 + 75) / 2 deg, distance (0.9 + 1.3) / 2 x 8 m.
    azimuth, elevation, distance = 0.3 + math.radians(60.0), math.radians(42.5), 1.1 * 8.0
    expected = distance * np.array(
        [math.cos(elevation) * math.cos(azimuth), math.cos(elevation) * math.sin(azimuth), math.sin(elevation)]
    )
    np.testing.assert_allclose(pose[:3], expected, atol=1e-4)
    to_centre = -expected / np.linalg.norm(expected)
    np.testing.assert_allclose(_forward(pose), to_centre, atol=1e-5)


def test_orbit_action_extremes_and_offsets():
    space = _orbit_space()
    current = np.array([0.0, -9.0, 3.0, 0.0, 0.0])  # azimuth -90 deg
    pose, _ = space.to_pose(np.array([-1.0, 1.0, -1.0, -1.0, -1.0]), current, np.array(8.0))
    # Step -30 deg, elevation 75 deg, distance 0.9 x 8 m; pitch 30 deg less down, yaw 30 deg clockwise.
    azimuth, elevation, distance = math.radians(-120.0), math.radians(75.0), 7.2
    np.testing.assert_allclose(np.hypot(pose[0], pose[1]), distance * math.cos(elevation), atol=1e-4)
    assert math.atan2(pose[1], pose[0]) == pytest.approx(azimuth, abs=1e-5)
    assert pose[2] == pytest.approx(distance * math.sin(elevation), abs=1e-4)
    assert pose[3] == pytest.approx(elevation - math.radians(30.0), abs=1e-5)
    look_yaw = azimuth + math.pi
    assert pose[4] == pytest.approx(look_yaw - math.radians(30.0), abs=1e-5)
    # 75 + 30 degrees of pitch is past straight down: clipped to the pitch bound.
    steep, _ = space.to_pose(np.array([-1.0, 1.0, -1.0, 1.0, -1.0]), current, np.array(8.0))
    assert steep[3] == pytest.approx(math.pi / 2, abs=1e-6)


def test_orbit_actions_round_trip_through_poses():
    space = _orbit_space()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.0, 1.0, size=(200, 5))
    # Keep the pitch (elevation + offset) short of straight down, where it is clipped.
    elevation_deg = 10.0 + (actions[:, 1] + 1.0) / 2.0 * 65.0
    actions[:, 3] = np.minimum(actions[:, 3], (89.0 - elevation_deg) / 30.0)
    current = np.concatenate([rng.uniform(-9.0, 9.0, size=(200, 2)), rng.uniform(1.0, 9.0, size=(200, 1))], axis=1)
    current = np.concatenate([current, np.zeros((200, 2))], axis=1)
    radius = rng.uniform(7.0, 9.0, size=200)  # 1.3 x 9 m stays inside the +-12 m bounds
    poses, clipped = space.to_pose(actions, current, radius)
    assert not clipped.any()
    np.testing.assert_allclose(space.to_action(poses, current, radius), actions, atol=2e-4)


def test_orbit_action_needs_its_context_and_sane_ranges():
    space = _orbit_space()
    with pytest.raises(ValueError, match="current poses"):
        space.to_pose(np.zeros(5))
    with pytest.raises(ValueError, match="upper end"):
        PoseSpace(merge(EnvConfig(), {"action": {"kind": "orbit", "orbit_elevation_deg": [40.0, 20.0]}}))


def test_orbit_path_goes_around_the_building(nbv_dataset):
    env = BatchedNBVEnv(nbv_dataset, "train", num_envs=1, seed=0, action_kind="orbit", **SMALL)
    env.reset(scene_ids=[0])
    radius = min(env.hemisphere_radius(0), 11.5)  # inside the +-12 m bounds, which clip waypoints
    start = np.array([[[radius, 0.0, 1.5]]], np.float32)
    end = np.array([[[radius * math.cos(math.radians(150)), radius * math.sin(math.radians(150)), 1.5]]], np.float32)
    # The straight chord between two low points 150 degrees apart passes close to the centre.
    straight, _ = env.collision.check(start, end, env.scene_ids)
    assert straight.all()
    assert not env.move_collides(start, end)[0].any()
    path = env.pose_space.orbit_path(start, end)
    distance = np.linalg.norm(path[..., :2], axis=-1)
    np.testing.assert_allclose(distance, radius, rtol=1e-5)
    # The waypoints follow the azimuth step, counter-clockwise.
    azimuth = np.unwrap(np.arctan2(path[0, 0, :, 1], path[0, 0, :, 0]))
    assert np.all(np.diff(azimuth) > 0) and azimuth[-1] == pytest.approx(math.radians(150), abs=1e-5)


def test_orbit_zero_actions_circle_the_building(nbv_dataset):
    env = BatchedNBVEnv(nbv_dataset, "train", num_envs=2, seed=0, action_kind="orbit", **SMALL)
    env.reset(scene_ids=[0, 1])
    azimuths = []
    for _ in range(4):
        _, _, term, _, info = env.step(np.zeros((2, 1, 5)))
        assert not info["drone_0"]["collision"].any() and not term["drone_0"].any()
        azimuths.append(np.arctan2(env.poses[:, 0, 1], env.poses[:, 0, 0]))
    steps = np.mod(np.diff(np.array(azimuths), axis=0), 2 * math.pi)
    np.testing.assert_allclose(steps, math.radians(60.0), atol=1e-4)
    assert (env.coverage.ratio() > 0.2).all()


def test_hemisphere_poses_are_reached_through_orbit_actions(nbv_dataset):
    env = BatchedNBVEnv(nbv_dataset, "test", num_envs=2, seed=0, action_kind="orbit", **SMALL)
    env.reset(scene_ids=[0, 1])
    radius = np.array([hemisphere_radius(env, int(s)) for s in env.scene_ids])[:, None, None]
    # A ring of 45 degree steps at 20 degrees, then one at 50 degrees: the uniform baseline's kind of poses.
    for k, (elevation_deg, azimuth_deg) in enumerate([(20, 0), (20, 45), (20, 90), (50, 112.5), (50, 157.5)]):
        target = hemisphere_pose(radius, np.radians(elevation_deg), np.radians(azimuth_deg)).reshape(2, 1, 5)
        _, _, _, _, info = env.step(env.to_action(target))
        assert not info["drone_0"]["collision"].any(), k
        np.testing.assert_allclose(env.poses[..., :3], target[..., :3], atol=1e-3)
        np.testing.assert_allclose(_unit_forward(env.poses), _unit_forward(target), atol=1e-4)


def _unit_forward(poses: np.ndarray) -> np.ndarray:
    pitch, yaw = poses[..., 3], poses[..., 4]
    return np.stack([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), -np.sin(pitch)], axis=-1)


def test_orbit_env_passes_sb3_check_env(nbv_dataset):
    from stable_baselines3.common.env_checker import check_env

    check_env(NBVEnv(nbv_dataset, "train", action_kind="orbit", **SMALL), warn=False)


def test_orbit_moves_count_the_arc_they_fly(nbv_dataset):
    env = BatchedNBVEnv(nbv_dataset, "train", num_envs=1, seed=0, action_kind="orbit", **SMALL)
    env.reset(scene_ids=[0])
    env.step(np.zeros((1, 1, 5)))
    before = env.poses.copy()
    flown = env.flown_m.copy()
    env.step(np.zeros((1, 1, 5)))  # 60 degrees along the same circle
    distance = float(np.linalg.norm(before[0, 0, :3]))
    horizontal = distance * math.cos(math.radians(42.5))
    # Hand-computed: the arc of 60 degrees on the circle of that horizontal radius (12 chords of it).
    arc = 12 * 2 * horizontal * math.sin(math.radians(60.0) / 24)
    assert env.flown_m[0, 0] - flown[0, 0] == pytest.approx(arc, rel=1e-4)
    assert arc > np.linalg.norm(env.poses[0, 0, :3] - before[0, 0, :3])  # longer than the straight chord
