"""Scan-RL: the 3-D hemisphere action, the RGB history observation and the RGB-only network."""

import math

import gymnasium
import numpy as np
import pytest
import torch

from nbvtai.config import EnvConfig, PolicyConfig, merge
from nbvtai.envs import BatchedNBVEnv
from nbvtai.envs.actions import PoseSpace
from nbvtai.policies.gennbv import network_kwargs
from nbvtai.policies.learned import LearnedPolicy, build_network, load_policy, save_policy
from nbvtai.policies.scan_rl import ScanRLExtractor

SMALL = {"depth_size": 32, "gray_size": 16, "max_steps": 6, "gray_history": 2, "voxel_size_m": 0.4}
RGB = {**SMALL, "rgb": True, "rgb_history": 3, "action_kind": "hemisphere"}


def _hemisphere_space() -> PoseSpace:
    return PoseSpace(merge(EnvConfig(), {"action": {"kind": "hemisphere"}}))


def _forward(pose: np.ndarray) -> np.ndarray:
    pitch, yaw = pose[..., 3], pose[..., 4]
    return np.stack([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), -np.sin(pitch)], axis=-1)


def test_hemisphere_action_is_a_view_on_the_hemisphere_looking_at_the_centre():
    space = _hemisphere_space()
    assert space.action_space().shape == (3,)
    radius = np.array(8.0)
    # Hand-computed: azimuth -180 + (0.5 + 1) / 2 x 360 = 90 degrees, elevation 10 + (-1 + 1) / 2 x 65 = 10
    # degrees, distance (0.9 + (1 + 1) / 2 x 0.4) x 8 m = 10.4 m.
    pose, clipped = space.to_pose(np.array([0.5, -1.0, 1.0]), radius=radius)
    assert not clipped
    elevation = math.radians(10.0)
    expected = 10.4 * np.array([0.0, math.cos(elevation), math.sin(elevation)])
    np.testing.assert_allclose(pose[:3], expected, atol=1e-4)
    np.testing.assert_allclose(_forward(pose), -expected / np.linalg.norm(expected), atol=1e-5)
    # Out of the box: clipped and counted.
    _, clipped = space.to_pose(np.array([1.5, 0.0, 0.0]), radius=radius)
    assert clipped
    with pytest.raises(ValueError, match="hemisphere radii"):
        space.to_pose(np.zeros(3))


def test_hemisphere_actions_round_trip_through_poses():
    space = _hemisphere_space()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1.0, 1.0, size=(300, 3))
    radius = rng.uniform(7.0, 9.0, size=300)  # 1.3 x 9 m stays inside the +-12 m bounds
    poses, clipped = space.to_pose(actions, radius=radius)
    assert not clipped.any()
    np.testing.assert_allclose(space.to_action(poses, radius=radius), actions, atol=2e-4)


@pytest.fixture(scope="module")
def rgb_env(nbv_dataset):
    """Two envs with the hemisphere action and 3 RGB views in the observation (each test resets it)."""
    return BatchedNBVEnv(nbv_dataset, "train", num_envs=2, seed=0, **RGB)


def test_hemisphere_env_steps_three_values_per_drone_and_flies_round_the_building(rgb_env):
    env = rgb_env
    env.reset(scene_ids=[0, 1])
    with pytest.raises(ValueError, match=r"\(2, 1, 3\)"):
        env.step(np.zeros((2, 1, 5)))
    env.step(np.array([[[0.0, -0.5, 0.0]], [[0.0, -0.5, 0.0]]]))
    start, flown = env.poses[..., :3].copy(), env.flown_m.copy()
    env.step(np.array([[[1.0, -0.5, 0.0]], [[1.0, -0.5, 0.0]]]))  # the opposite side: 180 degrees round
    horizontal = np.linalg.norm(start[0, 0, :2])
    # Hand-computed: an arc of half the circle at the same height (12 chords of it), not the chord through
    # the building, which is shorter.
    arc = 12 * 2 * horizontal * math.sin(math.pi / 24)
    assert env.flown_m[0, 0] - flown[0, 0] == pytest.approx(arc, rel=1e-4)
    assert arc > np.linalg.norm(start[0, 0] - env.poses[0, 0, :3])
    assert env.poses[0, 0, 2] == pytest.approx(start[0, 0, 2], abs=1e-4)
    # A planner's poses reach the env through to_action as for every other action kind.
    assert env.to_action(env.poses).shape == (2, 1, 3)


def test_rgb_history_stacks_the_rendered_colour_views(rgb_env):
    env = rgb_env
    assert env.observation_space()["rgb"].shape == (9, 16, 16)
    obs, _ = env.reset(scene_ids=[0, 1])
    first = np.moveaxis(env.last_frame["rgb"][:, 0], -1, 1)  # (N, 3, G, G)
    rgb = obs["drone_0"]["rgb"]
    assert rgb.shape == (2, 9, 16, 16) and rgb.dtype == np.uint8
    np.testing.assert_array_equal(rgb[:, 6:], first)
    assert not rgb[:, :6].any()  # the slots before the first view are empty
    assert first.any()
    obs, *_ = env.step(np.array([[[0.3, 0.0, 0.0]], [[-0.3, 0.0, 0.0]]]))
    second = np.moveaxis(env.last_frame["rgb"][:, 0], -1, 1)
    rgb = obs["drone_0"]["rgb"]
    np.testing.assert_array_equal(rgb[:, 3:6], first)
    np.testing.assert_array_equal(rgb[:, 6:], second)
    # The grayscale views are the luma of the same colour views (Rec. 709), within rounding.
    luma = np.tensordot(np.moveaxis(second, 1, -1).astype(np.float64), [0.2126, 0.7152, 0.0722], axes=1)
    assert np.abs(obs["drone_0"]["gray"][:, -1] - luma).max() <= 1.0
    # The views are part of an episode's state.
    state = env.get_state()
    env.reset(scene_ids=[0, 1])
    env.set_state(state)
    np.testing.assert_array_equal(env.observations()["drone_0"]["rgb"], rgb)


def test_rgb_history_needs_the_colour_camera(nbv_dataset):
    with pytest.raises(ValueError, match="camera.rgb"):
        BatchedNBVEnv(nbv_dataset, "train", num_envs=1, seed=0, **{**RGB, "rgb": False})


def _scan_rl_network(env: BatchedNBVEnv):
    settings = PolicyConfig(network="scan-rl", embed_dim=32, head_layers=(16,))
    torch.manual_seed(0)
    return settings, build_network(settings, env.observation_space(), env.action_space())


def test_scan_rl_network_reads_the_rgb_history_only(rgb_env):
    env = rgb_env
    obs, _ = env.reset(scene_ids=[0, 1])
    _, network = _scan_rl_network(env)
    extractor = network.features_extractor
    assert isinstance(extractor, ScanRLExtractor)
    # Scan-RL's encoder: 3 blocks of (convolution, ReLU, 2 x 2 max pooling), 32 / 64 / 64 filters of 8 / 4 / 3.
    convs = [m for m in extractor.rgb_net if isinstance(m, torch.nn.Conv2d)]
    assert [(c.in_channels, c.out_channels, c.kernel_size) for c in convs] == [
        (9, 32, (8, 8)),
        (32, 64, (4, 4)),
        (64, 64, (3, 3)),
    ]
    assert sum(isinstance(m, torch.nn.MaxPool2d) for m in extractor.rgb_net) == 3
    batch = {key: torch.as_tensor(value) for key, value in obs["drone_0"].items()}
    batch["rgb"] = batch["rgb"].float() / 255.0
    with torch.no_grad():
        features = extractor(batch)
        # Every other source changed: the features stay; the RGB views changed: they move.
        others = {**batch, "grid": torch.rand_like(batch["grid"]), "gray": torch.rand(batch["gray"].shape)}
        others["poses"] = torch.rand_like(batch["poses"])
        np.testing.assert_array_equal(extractor(others).numpy(), features.numpy())
        assert not torch.equal(extractor({**batch, "rgb": torch.rand_like(batch["rgb"])}), features)
    # Without RGB views in the observation there is nothing for it to read.
    plain = gymnasium.spaces.Dict({k: v for k, v in env.observation_space().spaces.items() if k != "rgb"})
    with pytest.raises(ValueError, match="rgb_history"):
        ScanRLExtractor(plain)
    assert network_kwargs(PolicyConfig())["features_extractor_class"].__name__ == "GenNBVExtractor"


def test_scan_rl_policy_file_round_trip_acts_with_three_values(rgb_env, tmp_path):
    env = rgb_env
    obs, _ = env.reset(scene_ids=[0, 1])
    settings, network = _scan_rl_network(env)
    path = save_policy(tmp_path / "scan_rl.safetensors", network, settings, num_timesteps=64)
    loaded, _ = load_policy(path)
    assert isinstance(loaded, LearnedPolicy)
    assert isinstance(loaded.network.features_extractor, ScanRLExtractor)
    actions = loaded.act(env, obs)
    assert actions.shape == (2, 1, 3)
    np.testing.assert_allclose(actions, LearnedPolicy(network).act(env, obs), atol=1e-6)
    env.step(actions)


def test_hemisphere_rgb_env_passes_sb3_check_env(nbv_dataset):
    from stable_baselines3.common.env_checker import check_env

    from nbvtai.envs import NBVEnv

    env = NBVEnv(nbv_dataset, "train", **RGB)
    assert env.action_space.shape == (3,) and env.observation_space["rgb"].shape == (9, 16, 16)
    check_env(env, warn=False)
