"""Placement randomization: a building moved and turned by an episode (``scene.offset_m``, ``scene.yaw_deg``)."""

import gzip
import math

import numpy as np
import pytest

from nbvtai.config import ConfigError, merge, resolve_config
from nbvtai.envs import BatchedNBVEnv
from nbvtai.geometry.camera import camera_basis
from nbvtai.geometry.placement import (
    bounds_to_world,
    draw_placements,
    points_to_scene,
    points_to_world,
    poses_to_scene,
)

SMALL = {"depth_size": 48, "gray_size": 16, "max_steps": 6, "gray_history": 2, "voxel_size_m": 0.4}
PLACEMENT = np.array([3.0, -2.0, math.radians(40.0)])
"""Where the tests put the building: 3 m along x, -2 m along y, turned 40 degrees counter-clockwise."""
START_DEG = (7.0, -6.0, 8.0, 30.0, 150.0)
"""A first view from the side (x, y, z metres, pitch, yaw degrees) that sees the moved building."""


def test_points_move_as_a_hand_computed_rotation_and_offset():
    quarter = np.array([1.0, -2.0, math.pi / 2])
    # (1, 0, 5) turned a quarter counter-clockwise is (0, 1, 5), then moved by (1, -2).
    assert np.allclose(points_to_world(np.array([1.0, 0.0, 5.0]), quarter), [1.0, -1.0, 5.0])
    points = np.random.default_rng(0).normal(size=(50, 3)) * 5
    back = points_to_scene(points_to_world(points, PLACEMENT), PLACEMENT)
    assert np.allclose(back, points, atol=1e-12)
    # Distances are kept (a rigid motion).
    world = points_to_world(points, PLACEMENT)
    assert np.allclose(np.linalg.norm(world[1:] - world[:-1], axis=1), np.linalg.norm(points[1:] - points[:-1], axis=1))


def test_scene_pose_sees_along_the_turned_axes():
    world = np.array([[4.0, 1.0, 6.0, math.radians(25.0), math.radians(-170.0)]])
    scene = poses_to_scene(world, PLACEMENT).astype(np.float64)
    # The scene pose's camera axes, turned into the world, are the world pose's (and its position is the point's).
    for scene_axis, world_axis in zip(camera_basis(scene), camera_basis(world)):
        assert np.allclose(points_to_world(scene_axis, PLACEMENT * [0, 0, 1]), world_axis, atol=1e-6)
    assert np.allclose(points_to_world(scene[:, :3], PLACEMENT), world[:, :3], atol=1e-5)
    assert -math.pi <= scene[0, 4] < math.pi
    # The identity placement gives the poses back to the bit.
    assert np.array_equal(poses_to_scene(world.astype(np.float32), np.zeros(3)), world.astype(np.float32))


def test_world_box_of_a_turned_box():
    box = np.array([[-1.0, -2.0, 0.0], [1.0, 2.0, 3.0]])
    turned = bounds_to_world(box, np.array([10.0, 0.0, math.pi / 2]))
    assert np.allclose(turned, [[8.0, -1.0, 0.0], [12.0, 1.0, 3.0]])
    corners = np.array([[x, y, 0.0] for x in box[:, 0] for y in box[:, 1]])
    world = points_to_world(corners, PLACEMENT)
    assert np.allclose(bounds_to_world(box, PLACEMENT)[:, :2], [world.min(0)[:2], world.max(0)[:2]])


def test_draws_stay_in_their_bounds_and_zero_bounds_draw_nothing():
    rng = np.random.default_rng(5)
    state = rng.bit_generator.state
    assert not draw_placements(rng, 4, 0.0, 0.0).any()
    assert rng.bit_generator.state == state  # a default env reads the same random numbers as before
    drawn = draw_placements(rng, 1000, 4.0, 90.0)
    assert np.abs(drawn[:, :2]).max() <= 4.0 and np.abs(drawn[:, :2]).max() > 3.9
    assert np.abs(drawn[:, 2]).max() <= math.pi / 2
    with pytest.raises(ConfigError, match="yaw_deg"):
        resolve_config(None, yaw_deg=200.0)


def _env(dataset, start_deg, num_envs=1, **kwargs):
    config = merge(resolve_config(None, **SMALL), {"episode": {"start_pose": list(start_deg)}})
    return BatchedNBVEnv(dataset, "train", num_envs=num_envs, seed=0, config=config, **kwargs)


def _start_of(scene_deg, placement):
    """The start pose (degrees) whose pose in the frame of a building placed at ``placement`` is ``scene_deg``:
    ``episode.start_pose`` is read from the moved building's footprint centre."""
    x, y, z, pitch, yaw = scene_deg
    wx, wy, _ = points_to_world(np.array([x, y, z]), placement) - [placement[0], placement[1], 0.0]
    return (float(wx), float(wy), z, pitch, yaw + math.degrees(placement[2]))


SHIFT = np.array([2.5, -1.5, 0.0])
"""A placement that moves the building without turning it."""


@pytest.fixture(scope="module")
def unmoved(nbv_dataset):
    """The dataset's placement, first view from START_DEG."""
    return _env(nbv_dataset, START_DEG)


@pytest.fixture(scope="module")
def placed(nbv_dataset):
    """Two envs whose first view is START_DEG in the frame of a building placed at PLACEMENT; placements are
    drawn within 2 m and any yaw where a reset names none."""
    return _env(nbv_dataset, _start_of(START_DEG, PLACEMENT), num_envs=2, offset_m=2.0, yaw_deg=180.0)


@pytest.fixture(scope="module")
def shifted(nbv_dataset):
    """First view from START_DEG in the frame of a building moved by SHIFT."""
    return _env(nbv_dataset, _start_of(START_DEG, SHIFT))


def test_a_placed_building_gives_what_the_unmoved_one_gives_from_the_scene_pose(placed, unmoved):
    placed.reset(scene_ids=[0, 0], placements=[PLACEMENT, PLACEMENT])
    unmoved.reset(scene_ids=[0])
    world = placed.poses[:1].astype(np.float64)
    np.testing.assert_allclose(poses_to_scene(world, PLACEMENT)[0, 0, :3], START_DEG[:3], atol=1e-4)
    a = {key: value[:1] for key, value in placed.last_frame.items() if isinstance(value, np.ndarray)}
    b = unmoved.last_frame
    assert (b["hit_kind"] == 2).mean() > 0.05  # the view sees the building
    # The same picture, but for pixels on an edge that the poses' rounding moves across.
    assert (a["hit_kind"] == b["hit_kind"]).mean() > 0.995
    same = a["hit_kind"] == b["hit_kind"]
    assert np.allclose(a["depth"][same], b["depth"][same], atol=1e-3)
    assert placed.coverage.ratio()[0] == pytest.approx(unmoved.coverage.ratio()[0], abs=2e-3)
    assert np.allclose(a["poses"], world)  # the frame states the world poses
    # The grid is the world's: its box holds the moved building and its occupied voxels lie where that is.
    box = placed.building_bounds[0]
    assert np.all(placed.occupancy.bounds[0, 0] <= box[0]) and np.all(placed.occupancy.bounds[0, 1] >= box[1])
    grid = placed.observations()["drone_0"]["grid"][0]
    occupied = grid[..., 3] > 0.5
    assert occupied.sum() > 10
    inside = points_to_scene(grid[occupied][:, :3], PLACEMENT)
    lo, hi = unmoved.scene_bounds[0]
    step = placed.occupancy.voxel_size[0]
    assert np.all(inside >= lo - step) and np.all(inside <= hi + step)


def test_an_offset_alone_shifts_the_grid_and_nothing_else(shifted, unmoved):
    shifted.reset(scene_ids=[0], placements=[SHIFT])
    unmoved.reset(scene_ids=[0])
    assert np.allclose(shifted.occupancy.bounds[0] - unmoved.occupancy.bounds[0], [SHIFT, SHIFT])
    same = (shifted.occupancy.states()[0] == unmoved.occupancy.states()[0]).mean()
    assert same > 0.999


def test_collisions_follow_the_moved_building(shifted, unmoved):
    far = np.array([6.0, 5.0, 0.0])
    shifted.reset(scene_ids=[0], placements=[far])
    unmoved.reset(scene_ids=[0])
    hi = unmoved.scene_bounds[0, 1]
    middle = np.array([[[far[0], far[1], 0.5 * hi[2]]]], np.float32)  # the moved building's middle
    start = np.array([[[-11.0, -11.0, 11.0]]], np.float32)
    assert shifted.move_collides(start, middle)[0].all()
    assert not unmoved.move_collides(start, middle)[0].any()  # nothing stands there in the dataset's placement
    # The dataset's own middle is clear once the building has moved away.
    origin = np.array([[[0.0, 0.0, 0.5 * hi[2]]]], np.float32)
    assert unmoved.move_collides(start, origin)[0].all()
    assert not shifted.move_collides(start, origin)[0].any()


def test_placements_are_drawn_per_reset_and_kept_in_the_state(placed):
    placed.reset(seed=4)
    drawn = placed.placements.copy()
    assert np.abs(drawn[:, :2]).max() <= 2.0 and len(np.unique(drawn[:, 2])) == 2
    state = placed.get_state()
    placed.reset(seed=5)
    assert not np.array_equal(placed.placements, drawn)
    placed.set_state(state)
    assert np.array_equal(placed.placements, drawn)
    # A state saved before placements existed reads as the dataset's placement.
    del state["placements"]
    placed.set_state(state)
    assert not placed.placements.any()
    with pytest.raises(ValueError, match="placements must be 2"):
        placed.reset(placements=np.zeros((3, 3)))


def test_an_evaluation_records_each_placement_and_its_replay_flies_it(nbv_dataset, tmp_path):
    from typer.testing import CliRunner

    from cli.main import app
    from nbvtai.reporting.reports import PLACEMENT_COLUMNS, episodes_path, read_report
    from nbvtai.reporting.show import replay_episode

    config = tmp_path / "placed.yaml"
    config.write_text(
        "camera: {depth_width: 48, depth_height: 48, gray_size: 16}\ncoverage: {voxel_size_m: 0.4}\n"
        "scene: {offset_m: 3.0, yaw_deg: 180.0}\n"
    )
    out = tmp_path / "placed.json"
    args = ["eval", "--policy", "uniform-hemisphere", "--dataset", str(nbv_dataset), "--views", "5", "--out", str(out),
            "--config", str(config)]  # fmt: skip
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    report = read_report(out)
    header = gzip.decompress(episodes_path(out).read_bytes()).decode().splitlines()[0].split(",")
    assert tuple(header[-3:]) == PLACEMENT_COLUMNS
    placements = np.array([episode["placement"] for episode in report["episodes"]])
    assert placements.shape == (len(report["episodes"]), 3)
    assert np.abs(placements[:, :2]).max() <= 3.0 and len(np.unique(placements[:, 2])) == len(placements)
    # The replay flies the recorded world poses about the placed building: the report's curve comes back.
    episode = report["episodes"][0]
    replay = replay_episode(report, episode)
    np.testing.assert_array_equal(replay.coverage_curve, episode["coverage_curve"])
    world = np.asarray(episode["poses_m_rad"], np.float32)
    np.testing.assert_allclose(replay.poses, poses_to_scene(world, placements[0]), atol=1e-6)


def test_a_moved_building_is_flown_and_seen_as_the_unmoved_one(nbv_dataset):
    # The orbit action circles the footprint centre, the start pose is read from it, and the observation's
    # voxel centres and pose history are relative to it: moved without a turn, the building is flown and seen
    # as the unmoved one, shifted (to the rounding of float32 poses).
    from nbvtai.policies.base import PolicyEnv
    from nbvtai.policies.registry import make_planner

    # Bounds wide enough that no move of either env reaches them (the workspace does not move with the building).
    config = merge(resolve_config(None, **SMALL), {"action": {"kind": "orbit", "x_m": [-20, 20], "y_m": [-20, 20]}})
    moved = BatchedNBVEnv(nbv_dataset, "train", num_envs=1, seed=0, config=config)
    unmoved = BatchedNBVEnv(nbv_dataset, "train", num_envs=1, seed=0, config=config)
    moved.reset(scene_ids=[0], placements=[SHIFT])
    unmoved.reset(scene_ids=[0])
    np.testing.assert_allclose(moved.footprint_centres, [SHIFT])
    assert unmoved.orbit_centres() is None
    actions = np.random.default_rng(3).uniform(-1.0, 1.0, size=(4, 1, 1, 5))
    for action in actions:
        moved.step(action)
        unmoved.step(action)
        np.testing.assert_allclose(moved.poses[..., :3] - SHIFT, unmoved.poses[..., :3], atol=1e-4)
        np.testing.assert_allclose(moved.poses[..., 3:], unmoved.poses[..., 3:], atol=1e-5)
        assert moved.coverage.ratio()[0] == pytest.approx(unmoved.coverage.ratio()[0], abs=2e-3)
        a, b = moved.observations()["drone_0"], unmoved.observations()["drone_0"]
        np.testing.assert_allclose(a["grid"][..., :3], b["grid"][..., :3], atol=1e-4)
        assert (a["grid"][..., 3] == b["grid"][..., 3]).mean() > 0.995
        np.testing.assert_allclose(a["poses"], b["poses"], atol=1e-5)
    assert not moved.collided.any() and moved.step_count[0] == 5
    # The action that reaches a pose is the unmoved one's for the shifted pose.
    target = unmoved.poses.copy()
    target[..., 0] += 1.0
    shifted_target = target.copy()
    shifted_target[..., :3] += SHIFT.astype(np.float32)
    np.testing.assert_allclose(moved.to_action(shifted_target), unmoved.to_action(target), atol=1e-4)
    # The hemisphere baselines fly their schedule about the moved centre.
    schedules = []
    for env in (moved, unmoved):
        planner = make_planner("uniform-hemisphere")
        planner.reset(PolicyEnv(env))
        schedules.append(planner.schedules)
    np.testing.assert_allclose(schedules[0][..., :3] - SHIFT, schedules[1][..., :3], atol=1e-5)
    np.testing.assert_allclose(schedules[0][..., 3:], schedules[1][..., 3:], atol=1e-6)


def test_the_hemisphere_of_a_moved_building_stays_in_the_workspace(shifted):
    # The workspace does not move with the building: the views of the hemisphere about the moved centre that
    # would leave it are moved into it, still looking at the centre, so that a planner checks the move it flies.
    from nbvtai.geometry.camera import look_at_pose
    from nbvtai.policies.base import PolicyEnv
    from nbvtai.policies.registry import make_planner

    far = np.array([5.0, -4.0, 0.0])
    shifted.reset(scene_ids=[0], placements=[far])
    planner = make_planner("uniform-hemisphere")
    planner.reset(PolicyEnv(shifted))
    positions = planner.schedules[0, :, :3]
    low, high = shifted.pose_space.low[:3], shifted.pose_space.high[:3]
    assert np.all(positions >= low - 1e-9) and np.all(positions <= high + 1e-9)
    assert np.isclose(positions[:, 0], high[0]).any()  # some views were moved in from beyond x = 12 m
    expected = look_at_pose(positions, np.broadcast_to(far, positions.shape))
    np.testing.assert_allclose(planner.schedules[0], expected, atol=1e-6)
