"""Policies trained before the pose encoding and the pose mask existed keep loading and acting as before."""

import json
from pathlib import Path

import numpy as np
import pytest
from gymnasium import spaces

from nbvtai.config import PolicyConfig
from nbvtai.policies.learned import LearnedPolicy, build_network, read_policy_file, save_policy

PRETRAINED = Path(__file__).parent.parent / "nbvtai" / "policies" / "pretrained"


def _space(with_mask: bool, steps: int = 4) -> spaces.Dict:
    entries = {
        "grid": spaces.Box(-100.0, 100.0, shape=(4, 4, 4, 4), dtype=np.float32),
        "poses": spaces.Box(-1.0, 1.0, shape=(steps, 5), dtype=np.float32),
        "step": spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32),
    }
    if with_mask:
        entries["pose_mask"] = spaces.Box(0.0, 1.0, shape=(steps,), dtype=np.float32)
    return spaces.Dict(entries)


def test_a_header_without_pose_encoding_reads_as_sincos(tmp_path):
    # A policy file written before the key existed: its network header lacks pose_encoding and its
    # observations lack pose_mask (as the first shipped orbit policy's did).
    settings = PolicyConfig(use_gray=False, embed_dim=8, head_layers=(8,), pose_encoding="sincos")
    network = build_network(settings, _space(False), spaces.Box(-1.0, 1.0, (5,), np.float32))
    path = save_policy(tmp_path / "old.safetensors", network, settings)
    _drop_network_setting(path, "pose_encoding")
    old = read_policy_file(path)
    assert old.settings.pose_encoding == "sincos"
    assert "pose_mask" not in old.observation_space.spaces


def test_a_written_pose_encoding_is_read_back(tmp_path):
    settings = PolicyConfig(use_gray=False, embed_dim=8, head_layers=(8,))
    network = build_network(settings, _space(True), spaces.Box(-1.0, 1.0, (5,), np.float32))
    path = save_policy(tmp_path / "p.safetensors", network, settings)
    assert json.loads(_header(path)["network"])["pose_encoding"] == "distinct"
    assert read_policy_file(path).settings.pose_encoding == "distinct"


def test_the_extractor_precision_travels_with_the_policy_file(tmp_path):
    settings = PolicyConfig(use_gray=False, embed_dim=8, head_layers=(8,), extractor_precision="bfloat16")
    network = build_network(settings, _space(True), spaces.Box(-1.0, 1.0, (5,), np.float32))
    path = save_policy(tmp_path / "p.safetensors", network, settings)
    assert read_policy_file(path).build().features_extractor.precision == "bfloat16"
    # A file written before the setting existed holds a float32-trained network.
    _drop_network_setting(path, "extractor_precision")
    assert read_policy_file(path).build().features_extractor.precision == "float32"


def test_the_convolution_widths_travel_with_the_policy_file(tmp_path):
    settings = PolicyConfig(use_gray=False, embed_dim=8, head_layers=(8,), grid_channels=(3, 5))
    network = build_network(settings, _space(True), spaces.Box(-1.0, 1.0, (5,), np.float32))
    convolutions = [m for m in network.features_extractor.grid_net if m.__class__.__name__ == "Conv3d"]
    assert [c.out_channels for c in convolutions] == [3, 5]
    # The flattened map feeds the Linear: a 4^3 grid is 1^3 after two stride-2 layers, 5 channels.
    assert network.features_extractor.grid_head[0].in_features == 5
    path = save_policy(tmp_path / "p.safetensors", network, settings)
    assert read_policy_file(path).settings.grid_channels == (3, 5)
    # A file written before the setting existed holds the released network's widths.
    released = PolicyConfig(use_gray=False, embed_dim=8, head_layers=(8,))
    default = build_network(released, _space(True), spaces.Box(-1.0, 1.0, (5,), np.float32))
    path = save_policy(tmp_path / "old.safetensors", default, released)
    _drop_network_setting(path, "grid_channels")
    _drop_network_setting(path, "gray_channels")
    assert read_policy_file(path).settings.grid_channels == (16, 32)
    read_policy_file(path).build()  # the tensors fit the released widths


def _drop_network_setting(path, key: str) -> None:
    """Rewrite a policy file as one written before the network setting ``key`` existed."""
    from safetensors.torch import load_file, save_file

    header = _header(path)
    written = json.loads(header["network"])
    del written[key]
    save_file(load_file(str(path)), str(path), metadata={**header, "network": json.dumps(written)})


def _header(path):
    from safetensors import safe_open

    with safe_open(str(path), framework="pt") as handle:
        return handle.metadata()


class _Env:
    """The little of an env that LearnedPolicy reads: its observation space, agents and batch sizes."""

    possible_agents = ["drone_0"]
    num_envs, num_drones = 2, 1

    def __init__(self, space):
        self.space = space

    def observation_space(self):
        return self.space


def test_an_old_policy_accepts_entries_it_was_not_trained_on_and_refuses_missing_ones():
    settings = PolicyConfig(use_gray=False, embed_dim=8, head_layers=(8,), pose_encoding="sincos")
    network = build_network(settings, _space(False), spaces.Box(-1.0, 1.0, (5,), np.float32))
    policy = LearnedPolicy(network)
    env = _Env(_space(True))
    policy.check_env(env)  # pose_mask is new to it: not its input
    rng = np.random.default_rng(0)
    observations = {"drone_0": {key: rng.uniform(0, 1, (2, *sub.shape)).astype(np.float32)
                                for key, sub in env.space.spaces.items()}}  # fmt: skip
    without_mask = {"drone_0": {k: v for k, v in observations["drone_0"].items() if k != "pose_mask"}}
    np.testing.assert_array_equal(policy.act(env, observations), policy.act(env, without_mask))
    with pytest.raises(ValueError, match="'step'"):
        policy.check_env(_Env(spaces.Dict({k: v for k, v in _space(True).spaces.items() if k != "step"})))
    with pytest.raises(ValueError, match="'poses'"):
        policy.check_env(_Env(_space(True, steps=6)))


def test_evaluating_under_another_collision_rule_warns_and_keeps_the_evaluations_rule():
    from nbvtai.config import EnvConfig, merge
    from nbvtai.policies.learned import observation_compatible

    trained = merge(EnvConfig(), {"collision": {"check": "pose"}, "action": {"kind": "continuous"}})
    with pytest.warns(UserWarning, match="collision.check: pose"):
        evaluated = observation_compatible(EnvConfig(), trained)
    assert evaluated.collision.check == "path" and evaluated.action.kind == "continuous"
    teleported = merge(EnvConfig(), {"collision": {"check": "pose"}})
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert observation_compatible(teleported, trained).collision.check == "pose"
