"""Collision checks of a pose (the drone teleported, as in the paper) against those of a flown path.

The reference is Open3D: its parity test says which points lie inside a house, its distance query how far
a point is from the mesh.
"""

import math

import numpy as np
import open3d as o3d
import pytest

from nbvtai.config import CollisionConfig, EnvConfig
from nbvtai.envs import BatchedNBVEnv

SMALL = {"depth_size": 16, "gray_size": 16, "max_steps": 10, "gray_history": 2, "voxel_size_m": 0.4}


def _scene(mesh) -> o3d.t.geometry.RaycastingScene:
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices.astype(np.float32)),
                        o3d.core.Tensor(mesh.triangles.astype(np.uint32)))  # fmt: skip
    return scene


def _inside(scene, points) -> np.ndarray:
    return scene.compute_occupancy(o3d.core.Tensor(np.asarray(points, np.float32)), nsamples=5).numpy() > 0.5


def _distance(scene, points) -> np.ndarray:
    return scene.compute_distance(o3d.core.Tensor(np.asarray(points, np.float32))).numpy()


@pytest.fixture(scope="module")
def house(nbv_dataset):
    """Scene 0's Open3D scene, a point deep inside its house, and points beside two opposite walls."""
    teleport = EnvConfig(collision=CollisionConfig(check="pose"))
    env = BatchedNBVEnv(nbv_dataset, "train", num_envs=1, seed=0, config=teleport, **_overrides())
    mesh = env.dataset.load_mesh(env.scene_names[0])
    scene = _scene(mesh)
    lo, hi = mesh.bounds()
    axes = [np.linspace(lo[k] + 0.5, hi[k] - 0.5, 15) for k in range(2)] + [np.linspace(1.0, hi[2] * 0.6, 6)]
    candidates = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    inside = candidates[_inside(scene, candidates)]
    deep = inside[np.argmax(_distance(scene, inside))]
    assert _distance(scene, deep[None])[0] > 1.0  # deeper than the field's band: the sphere test cannot see it
    west = np.array([lo[0] - 1.5, deep[1], deep[2]])
    east = np.array([hi[0] + 1.5, deep[1], deep[2]])
    return {"env": env, "scene": scene, "deep": deep, "west": west, "east": east}


def _overrides():
    return dict(SMALL, on_collision="refuse")


def _step_to(env, position, pitch_deg=0.0, yaw_deg=0.0):
    pose = np.array([*position, math.radians(pitch_deg), math.radians(yaw_deg)])
    action = np.broadcast_to(env.pose_space.to_action(pose), (1, 1, 5)).copy()
    _, _, _, _, info = env.step(action)
    return bool(info["drone_0"]["collision"][0])


def test_pose_check_lets_a_move_cross_the_house_and_refuses_a_pose_inside(house):
    env, deep = house["env"], house["deep"]
    env.reset(scene_ids=[0])
    assert not _step_to(env, house["west"])  # teleported from the start, over the roof or not
    assert not _step_to(env, house["east"])  # straight through the house: legal for a teleport
    np.testing.assert_allclose(env.poses[0, 0, :3], house["east"], atol=1e-5)
    # The point deep inside is clear of every wall by more than the radius: only the inside test refuses it.
    touches, _ = env.collision.check(deep[None, None], deep[None, None], env.scene_ids)
    assert not touches[0, 0]
    assert _step_to(env, deep)
    np.testing.assert_allclose(env.poses[0, 0, :3], house["east"], atol=1e-5)  # refused: it stays


def test_path_check_refuses_the_crossing_and_the_pose_inside(house, nbv_dataset):
    env = BatchedNBVEnv(nbv_dataset, "train", num_envs=1, seed=0, **_overrides())
    assert env.config.collision.check == "path"
    west, top = house["west"], 10.1  # buildings are at most 8 m tall
    env.reset(scene_ids=[0])
    assert not _step_to(env, [west[0], west[1], top])
    assert not _step_to(env, west)  # straight down beside the house
    assert _step_to(env, house["east"])
    assert _step_to(env, house["deep"])
    np.testing.assert_allclose(env.poses[0, 0, :3], west, atol=1e-5)


def test_pose_check_refuses_a_pose_within_the_drone_radius_of_a_wall(house):
    env, scene, west = house["env"], house["scene"], house["west"]
    ray = np.array([[*west, 1.0, 0.0, 0.0]], np.float32)
    wall = west + float(scene.cast_rays(o3d.core.Tensor(ray))["t_hit"].numpy()[0]) * np.array([1.0, 0.0, 0.0])
    near, clear = wall - [0.15, 0.0, 0.0], wall - [0.7, 0.0, 0.0]
    assert _distance(scene, near[None])[0] < 0.25 and _distance(scene, clear[None])[0] > 0.5
    env.reset(scene_ids=[0])
    assert _step_to(env, near)
    assert not _step_to(env, clear)


def test_random_starts_lie_outside_the_building(house):
    env, scene = house["env"], house["scene"]
    env.reset(scene_ids=[0])
    env._rng = np.random.default_rng(7)
    starts = np.concatenate([env._random_free_poses(np.array([0]))[0, :, :3] for _ in range(200)])
    assert not _inside(scene, starts).any()
    assert _distance(scene, starts).min() > 0.2  # the radius, less the field's interpolation error
    assert starts[:, 2].min() >= 0.3


def test_interior_agrees_with_open3d_on_random_points(house, nbv_dataset):
    env = house["env"]
    rng = np.random.default_rng(3)
    total_inside = 0
    for scene_id, name in enumerate(env.scene_names):
        mesh = env.dataset.load_mesh(name)
        lo, hi = mesh.bounds()
        points = rng.uniform(lo - [1.0, 1.0, 0.0], hi + [1.0, 1.0, 1.0], (1, 400, 3))
        points[..., 2] = np.maximum(points[..., 2], 0.05)
        expected = _inside(_scene(mesh), points[0])
        contains = env.interior.contains(points, np.array([scene_id]))[0]
        np.testing.assert_array_equal(contains, expected)
        total_inside += expected.sum()
    assert 100 < total_inside < 1100
