"""The batched NBV environment and its PettingZoo, Stable-Baselines3 and Gymnasium faces."""

import math

import numpy as np
import pytest

from nbvtai.envs import BatchedNBVEnv, NBVEnv, NBVParallelEnv, NBVVecEnv

SMALL = {"depth_size": 32, "gray_size": 16, "max_steps": 6, "gray_history": 2, "voxel_size_m": 0.4}


@pytest.fixture(scope="module")
def core(nbv_dataset):
    return BatchedNBVEnv(nbv_dataset, "train", num_envs=3, num_drones=1, seed=0, **SMALL)


def _action_for(env: BatchedNBVEnv, x, y, z, pitch_deg, yaw_deg):
    pose = np.array([x, y, z, math.radians(pitch_deg), math.radians(yaw_deg)])
    return np.broadcast_to(env.pose_space.to_action(pose), (env.num_envs, env.num_drones, 5)).copy()


def test_core_reset_observation_layout(core):
    obs, infos = core.reset(seed=1)
    assert core.possible_agents == ["drone_0"]
    o = obs["drone_0"]
    assert o["grid"].shape == (3, 20, 20, 20, 4) and o["grid"].dtype == np.float32
    assert o["gray"].shape == (3, 2, 16, 16) and o["gray"].dtype == np.uint8
    assert o["poses"].shape == (3, 6, 5) and o["step"].shape == (3, 1)
    # View 1 is taken at reset: the first gray slot is still empty, the last holds the top-down view.
    assert (o["gray"][:, 0] == 0).all() and (o["gray"][:, -1] > 0).any()
    assert np.count_nonzero(o["poses"][:, 1:]) == 0
    assert (infos["drone_0"]["coverage_ratio"] > 0).all()
    space = core.observation_space("drone_0")
    assert all(space[k].contains(o[k][0]) for k in o)


def test_core_pose_mask_marks_the_flown_history_slots(core):
    obs, _ = core.reset(seed=1)
    np.testing.assert_array_equal(obs["drone_0"]["pose_mask"], np.tile([1, 0, 0, 0, 0, 0], (3, 1)))
    obs, *_ = core.step(_action_for(core, 11.0, 0.0, 6.0, 20, 180))
    mask = obs["drone_0"]["pose_mask"]
    assert mask.dtype == np.float32
    np.testing.assert_array_equal(mask, np.tile([1, 1, 0, 0, 0, 0], (3, 1)))
    # The mask and the history agree: the flown slots hold the poses, the others zeros.
    assert np.count_nonzero(obs["drone_0"]["poses"][:, 2:]) == 0 and np.count_nonzero(obs["drone_0"]["poses"][:, 1])


def test_core_is_deterministic(nbv_dataset):
    def run():
        env = BatchedNBVEnv(nbv_dataset, "train", num_envs=2, seed=3, **SMALL)
        obs, _ = env.reset(seed=5)
        rng = np.random.default_rng(0)
        trace = [obs["drone_0"]["grid"].copy()]
        for _ in range(3):
            obs, rew, _, _, _ = env.step(rng.uniform(-1, 1, (2, 1, 5)))
            trace += [obs["drone_0"]["grid"].copy(), obs["drone_0"]["gray"].copy(), rew["drone_0"].copy()]
        return trace

    first, second = run(), run()
    assert all(np.array_equal(a, b) for a, b in zip(first, second))


def test_core_partial_reset_keeps_other_envs(core):
    core.reset(seed=0, scene_ids=[0, 1, 2])
    core.step(_action_for(core, 11.0, 0.0, 6.0, 20, 180))
    before = core.coverage.ratio().copy()
    grid_before = core.occupancy.log_odds()
    core.reset(env_idx=[1], scene_ids=[0])
    after = core.coverage.ratio()
    assert after[0] == before[0] and after[2] == before[2]
    assert core.scene_ids.tolist() == [0, 0, 2]
    assert core.step_count.tolist() == [2, 1, 2]
    np.testing.assert_array_equal(core.occupancy.log_odds()[[0, 2]], grid_before[[0, 2]])
    # Env 1 restarted on scene 0 from the first view: its coverage is that of view 1 alone.
    fresh = BatchedNBVEnv(core.dataset, "train", num_envs=1, seed=0, **SMALL)
    fresh.reset(scene_ids=[0])
    assert after[1] == pytest.approx(fresh.coverage.ratio()[0])


def test_core_partial_reset_renders_only_the_reset_envs(core, monkeypatch):
    core.reset(seed=0, scene_ids=[0, 1, 2])
    core.step(_action_for(core, 11.0, 0.0, 6.0, 20, 180))
    rendered = []
    render = core.renderer.render

    def counting(poses, scene_ids):
        rendered.append(len(scene_ids))
        return render(poses, scene_ids)

    monkeypatch.setattr(core.renderer, "render", counting)
    core.reset(env_idx=[1], scene_ids=[0])
    assert rendered == [1]
    # The others' frame is their latest view, which is what rendering them again gives.
    full = render(core.poses, core.scene_ids)
    for key in ("depth", "hit_kind", "triangle_id", "gray"):
        np.testing.assert_array_equal(core.last_frame[key], full[key])
    np.testing.assert_array_equal(core.observations()["drone_0"]["grid"], core.occupancy.observation())


def test_core_shared_coverage_of_two_drones(nbv_dataset):
    poses = [(11.0, 0.0, 5.0, 15, 180), (-11.0, 0.0, 5.0, 15, 0)]
    single = []
    for pose in poses:
        env = BatchedNBVEnv(nbv_dataset, "train", num_envs=1, seed=0, **SMALL)
        env.reset(scene_ids=[0])
        env.step(_action_for(env, *pose))
        single.append(env.coverage.ratio()[0])
    both = BatchedNBVEnv(nbv_dataset, "train", num_envs=1, num_drones=2, seed=0, **SMALL)
    both.reset(scene_ids=[0])
    actions = np.concatenate([_action_for(both, *p)[:, :1] for p in poses], axis=1)
    obs, rew, *_ = both.step(actions)
    assert both.coverage.ratio()[0] >= max(single) - 1e-12
    assert both.coverage.ratio()[0] > min(single)
    assert np.array_equal(obs["drone_0"]["grid"], obs["drone_1"]["grid"])  # one shared grid
    assert rew["drone_0"][0] == rew["drone_1"][0]  # cooperative reward


def test_core_collision_with_building_and_ground(core):
    core.reset(seed=0, scene_ids=[0, 1, 2])
    # Straight down from the first view (0, 0, 10.1) through the roof.
    _, rew, term, _, info = core.step(_action_for(core, 0.0, 0.0, 1.0, 90, 0))
    assert info["drone_0"]["collision"].all() and term["drone_0"].all()
    assert np.allclose(rew["drone_0"], core.config.reward.collision_penalty)
    assert np.allclose(core.poses[:, 0, :3], [0.0, 0.0, 10.1], atol=1e-5)  # the drone never got there
    core.reset(seed=0)
    _, _, term, _, info = core.step(_action_for(core, 11.5, 11.5, 10.0, 30, -135))
    assert not info["drone_0"]["collision"].any() and not term["drone_0"].any()
    _, _, term, _, info = core.step(_action_for(core, 11.5, 11.5, 0.1, 0, -135))  # below the 0.3 m radius
    assert info["drone_0"]["collision"].all() and term["drone_0"].all()


def test_core_refuse_mode_keeps_drone_in_place(nbv_dataset):
    env = BatchedNBVEnv(nbv_dataset, "train", num_envs=1, seed=0, on_collision="refuse", **SMALL)
    env.reset(scene_ids=[0])
    _, rew, term, _, info = env.step(_action_for(env, 0.0, 0.0, 1.0, 90, 0))
    assert info["drone_0"]["collision"][0] and not term["drone_0"][0]
    assert rew["drone_0"][0] <= env.config.reward.collision_penalty + 1e-6


def test_core_clips_and_counts_out_of_bounds_actions(core):
    core.reset(seed=0)
    actions = np.zeros((3, 1, 5))
    actions[0, 0, 2] = 3.0  # above the top of the z range
    _, _, _, _, info = core.step(actions)
    assert info["drone_0"]["action_clipped"].tolist() == [True, False, False]
    assert info["drone_0"]["clipped_actions"].tolist() == [1, 0, 0]
    assert core.poses[0, 0, 2] == pytest.approx(core.pose_space.high[2])


def test_core_nan_action_names_env_and_drone(core):
    core.reset(seed=0)
    actions = np.zeros((3, 1, 5))
    actions[2, 0, 4] = np.nan
    with pytest.raises(ValueError, match="env 2, drone 0"):
        core.step(actions)
    with pytest.raises(ValueError, match="shape"):
        core.step(np.zeros((2, 1, 5)))


def test_core_dict_actions_and_truncation(core):
    core.reset(seed=0)
    action = {"drone_0": _action_for(core, 11.0, 0.0, 6.0, 20, 180)[:, 0]}
    for step in range(2, 7):
        _, _, term, trunc, info = core.step(action)
        assert info["drone_0"]["step"].tolist() == [step] * 3
    assert trunc["drone_0"].all() and not term["drone_0"].any()


def test_core_bad_dataset_is_a_clear_error(tmp_path, nbv_dataset):
    from nbvtai.data import DatasetError

    with pytest.raises(DatasetError, match="no such dataset folder"):
        BatchedNBVEnv(tmp_path / "missing", "train", num_envs=1)
    with pytest.raises(DatasetError, match="split 'validation'"):
        BatchedNBVEnv(nbv_dataset, "validation", num_envs=1)
    with pytest.raises(TypeError, match="depth_sise"):
        BatchedNBVEnv(nbv_dataset, "train", num_envs=1, depth_sise=32)


def test_multidiscrete_grid_of_the_released_bounds_is_the_released_grid():
    from nbvtai.config import ActionConfig, EnvConfig
    from nbvtai.envs.actions import PoseSpace

    # The released code's bounds and steps: x, y in [-8, 8] m, z in [0.1, 10.1] m, 0.2 m; pitch [-90, 90]
    # in 15 degree steps; yaw [0, 360) in 30 degree steps (360 is 0 again).
    action = ActionConfig(kind="multidiscrete", x_m=(-8.0, 8.0), y_m=(-8.0, 8.0), z_m=(0.1, 10.1),
                          pitch_deg=(-90.0, 90.0), yaw_deg=(0.0, 360.0))  # fmt: skip
    space = PoseSpace(EnvConfig(action=action))
    assert space.nvec.tolist() == [81, 81, 51, 13, 12]
    assert space.action_space().nvec.tolist() == [81, 81, 51, 13, 12]
    last, _ = space.to_pose(space.nvec - 1)
    np.testing.assert_allclose(last[:3], [8.0, 8.0, 10.1], atol=1e-5)
    assert np.degrees(last[3:]) == pytest.approx([90.0, 330.0], abs=1e-4)
    # A yaw of 360 degrees is the grid's yaw index 0.
    assert space.to_action(np.array([0.0, 0.0, 10.1, math.pi / 2, 2 * math.pi]))[4] == 0


def test_multidiscrete_actions_reach_the_grid_of_the_default_bounds(nbv_dataset):
    # nbvtai's default bounds (x, y in [-12, 12] m, z in [0.1, 12] m) with the released steps.
    env = BatchedNBVEnv(nbv_dataset, "train", num_envs=1, seed=0, action_kind="multidiscrete", **SMALL)
    space = env.action_space("drone_0")
    assert space.nvec.tolist() == [121, 121, 60, 13, 12]
    env.reset(scene_ids=[0])
    env.step(np.array([[[110, 60, 30, 7, 6]]]))
    x, y, z, pitch, yaw = env.poses[0, 0]
    assert (x, y, z) == pytest.approx((10.0, 0.0, 6.1), abs=1e-5)
    assert math.degrees(pitch) == pytest.approx(15.0, abs=1e-4) and math.degrees(yaw) == pytest.approx(0.0, abs=1e-4)


# ------------------------------------------------------------------------------------------- checkers


def test_gymnasium_env_passes_check_env(nbv_dataset):
    import gymnasium
    from gymnasium.utils.env_checker import check_env

    env = NBVEnv(nbv_dataset, "train", **SMALL)
    check_env(env, skip_render_check=True)
    made = gymnasium.make("nbvtai/NBV-v0", dataset=str(nbv_dataset), **SMALL)
    obs, _ = made.reset(seed=0)
    assert made.observation_space.contains(obs)


def test_gymnasium_env_passes_sb3_check_env(nbv_dataset):
    from stable_baselines3.common.env_checker import check_env

    check_env(NBVEnv(nbv_dataset, "train", **SMALL), warn=False)


def test_pettingzoo_parallel_api_and_seed_tests(nbv_dataset):
    from pettingzoo.test import parallel_api_test, parallel_seed_test

    parallel_api_test(NBVParallelEnv(nbv_dataset, "test", num_drones=2, **SMALL), num_cycles=10)
    parallel_seed_test(lambda: NBVParallelEnv(nbv_dataset, "test", num_drones=2, **SMALL), num_cycles=5)


@pytest.mark.slow  # pettingzoo's own wrapper of the parallel env, whose api and seed tests run above
def test_pettingzoo_aec_api_and_seed_tests(nbv_dataset):
    from pettingzoo.test import api_test, seed_test
    from pettingzoo.utils import parallel_to_aec

    api_test(parallel_to_aec(NBVParallelEnv(nbv_dataset, "test", num_drones=2, **SMALL)), num_cycles=10)
    seed_test(lambda: parallel_to_aec(NBVParallelEnv(nbv_dataset, "test", num_drones=2, **SMALL)), num_cycles=5)


def test_pettingzoo_render_returns_a_picture(nbv_dataset):
    env = NBVParallelEnv(nbv_dataset, "test", num_drones=2, render_mode="rgb_array", **SMALL)
    env.reset(seed=0)
    picture = env.render()
    assert picture.ndim == 3 and picture.shape[2] == 3 and picture.dtype == np.uint8
    assert len(np.unique(picture.reshape(-1, 3), axis=0)) > 3


def test_sb3_vecenv_terminal_observation_and_auto_reset(nbv_dataset):
    vec = NBVVecEnv(nbv_dataset, "train", num_envs=2, num_drones=2, seed=0, **SMALL)
    assert vec.num_envs == 4
    obs = vec.reset()
    assert obs["grid"].shape == (4, 20, 20, 20, 4)
    hover = vec.core.pose_space.to_action(np.array([11.0, 0.0, 6.0, math.radians(20), math.pi]))
    # The two drones of a scene hover on opposite sides: drones sent to one point are kept apart (test_drones.py).
    across = vec.core.pose_space.to_action(np.array([-11.0, 0.0, 6.0, math.radians(20), 0.0]))
    actions = np.stack([hover, across, hover, across])  # sub-environments: scene by scene, drones within
    for _ in range(4):
        obs, rewards, dones, infos = vec.step(actions)
        assert not dones.any()
    obs, rewards, dones, infos = vec.step(actions)
    assert dones.all()
    for info in infos:
        assert info["TimeLimit.truncated"] is True
        assert set(info["terminal_observation"]) == {"grid", "gray", "poses", "pose_mask", "step"}
        assert info["terminal_observation"]["step"][0] == pytest.approx(1.0)
    assert obs["step"][:, 0] == pytest.approx(np.full(4, 1.0 / 6.0))  # already reset: view 1 of 6
    assert vec.get_attr("num_drones") == [2] * 4
    assert vec.env_is_wrapped(object) == [False] * 4
    assert vec.env_method("hemisphere_radius", 0, indices=[0])[0] >= 9.0


def test_sb3_vecenv_under_wrappers_and_ppo(nbv_dataset):
    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from nbvtai.policies.gennbv import policy_kwargs

    vec = VecNormalize(VecMonitor(NBVVecEnv(nbv_dataset, "train", num_envs=2, seed=0, **SMALL)), norm_obs=False)
    model = PPO(
        "MultiInputPolicy",
        vec,
        n_steps=16,
        batch_size=16,
        n_epochs=1,
        seed=0,
        device="cpu",
        policy_kwargs=policy_kwargs(embed_dim=32, head_layers=(32,)),
    )
    model.learn(total_timesteps=64)
    assert model.num_timesteps >= 64
    mean_reward, _ = evaluate_policy(model, vec, n_eval_episodes=2, warn=False)
    assert np.isfinite(mean_reward)


def test_core_state_restores_episodes_in_progress(nbv_dataset):
    def play(env, steps, rng):
        record = []
        for _ in range(steps):
            obs, rew, term, trunc, _ = env.step(rng.uniform(-1.0, 1.0, size=(2, 1, 5)))
            record.append((obs["drone_0"], rew["drone_0"], env.coverage.ratio().copy()))
            done = np.nonzero(term["drone_0"] | trunc["drone_0"])[0]
            if done.size:
                env.reset(env_idx=done)
        return record

    first = BatchedNBVEnv(nbv_dataset, "train", num_envs=2, seed=5, action_kind="orbit", **SMALL)
    first.reset()
    play(first, 3, np.random.default_rng(0))
    state = first.get_state()
    expected = play(first, 5, np.random.default_rng(1))
    second = BatchedNBVEnv(nbv_dataset, "train", num_envs=2, seed=99, action_kind="orbit", **SMALL)
    second.reset()
    second.set_state(state)
    for (obs_a, rew_a, cr_a), (obs_b, rew_b, cr_b) in zip(expected, play(second, 5, np.random.default_rng(1))):
        assert all(np.array_equal(obs_a[key], obs_b[key]) for key in obs_a)
        assert np.array_equal(rew_a, rew_b) and np.array_equal(cr_a, cr_b)
    other = BatchedNBVEnv(nbv_dataset, "test", num_envs=2, seed=0, **SMALL)
    with pytest.raises(ValueError, match="other scenes"):
        other.set_state(state)


# ------------------------------------------------------------------------------------------- plumbing


def test_importing_the_core_loads_no_learning_library():
    import os
    import subprocess
    import sys
    from pathlib import Path

    import nbvtai

    heavy = "{'torch', 'pettingzoo', 'stable_baselines3'}"
    code = (
        "import nbvtai.envs.core, nbvtai.policies.baselines, sys; "
        f"assert not {heavy} & set(sys.modules), sorted({heavy} & set(sys.modules)); "
        "import gymnasium, nbvtai.envs; "
        "assert gymnasium.spec('nbvtai/NBV-v0').entry_point == 'nbvtai.envs.gymnasium:NBVEnv'; "
        f"assert not {heavy} & set(sys.modules); "
        "from nbvtai.envs import NBVVecEnv; assert 'stable_baselines3' in sys.modules"
    )
    # The child imports the same nbvtai as this test, wherever it is installed.
    root = str(Path(nbvtai.__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")]))}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    assert result.returncode == 0, result.stderr


def test_resolve_config_maps_keyword_overrides(tmp_path):
    from nbvtai.config import ConfigError, EnvConfig, resolve_config

    config = resolve_config(depth_size=128, grid_shape=(10, 12, 14), on_collision="refuse")
    assert (config.camera.depth_width, config.camera.depth_height) == (128, 128)
    assert config.occupancy.shape == (10, 12, 14) and config.collision.on_collision == "refuse"
    assert resolve_config() == EnvConfig()
    path = tmp_path / "env.yaml"
    path.write_text("episode:\n  max_steps: 30\n")
    assert resolve_config(path, max_steps=12).episode.max_steps == 12
    assert resolve_config(str(path)).episode.max_steps == 30
    with pytest.raises(ConfigError, match="keyword overrides: key 'episode.max_steps' expects an integer"):
        resolve_config(max_steps="many")
    with pytest.raises(TypeError, match="unknown environment option 'depth_sise'"):
        resolve_config(depth_sise=32)
    with pytest.raises(TypeError, match="config must be a YAML path"):
        resolve_config(42)


def test_core_builds_the_simulator_from_its_config(nbv_dataset):
    from nbvtai.config import EnvConfig, merge

    config = merge(EnvConfig(), {"camera": {"far_m": 30.0}, "collision": {"drone_radius_m": 0.4}})
    env = BatchedNBVEnv(nbv_dataset, "train", num_envs=1, config=config, seed=0, **SMALL)
    assert env.renderer.far == 30.0 and env.renderer.width == 32 and env.renderer.gray_size == 16
    assert env.occupancy.miss_range_m == 30.0  # misses are carved up to the camera's far range
    assert env.coverage.voxel_size == 0.4
    assert env.collision.radius_m == pytest.approx(0.4)


def test_scene_arrays_read_each_scene_when_asked_and_keep_none():
    from nbvtai.envs.core import SceneArrays

    reads = []

    def read(name):
        reads.append(name)
        return np.full(3, len(reads))

    arrays = SceneArrays(read, ["a", "b", "c"])
    assert len(arrays) == 3 and reads == []
    # One pass, as the coverage tracker and the collision checker make: each scene read once, in order.
    assert [int(x[0]) for x in arrays] == [1, 2, 3] and reads == ["a", "b", "c"]
    # Nothing is cached: asking again reads again.
    assert int(arrays[1][0]) == 4 and reads[-1] == "b"
    assert [int(x[0]) for x in arrays[1:]] == [5, 6]
