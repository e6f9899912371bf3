"""Policy files and run state load without running code; an SB3 zip loads only when trusted."""

import base64
import contextlib
import json
import pickle
import zipfile

import numpy as np
import pytest
import torch
import yaml
from gymnasium import spaces
from test_train import _config
from typer.testing import CliRunner

from cli.main import app
from nbvtai.config import TrainConfig, load_config, to_dict
from nbvtai.policies.learned import (
    build_network,
    load_policy,
    read_policy_file,
    save_policy,
    space_from_json,
    space_to_json,
)
from nbvtai.workflows.run_state import read_training_state
from nbvtai.workflows.train import export_policy, make_model, train

runner = CliRunner()


class CreatesFile:
    """Unpickling this creates ``path``: what a hostile checkpoint would do instead."""

    def __init__(self, path):
        self.path = str(path)

    def __reduce__(self):
        return open, (self.path, "w")


def _sb3_zip_with_payload(path, marker):
    """An SB3-style checkpoint zip whose ``data`` entry holds a cloudpickled object, as ``PPO.save`` writes."""
    payload = base64.b64encode(pickle.dumps(CreatesFile(marker))).decode()
    data = {"policy_class": {":type:": "<class 'abc.ABCMeta'>", ":serialized:": payload}}
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("data", json.dumps(data))
        archive.writestr("_stable_baselines3_version", "2.3.0")
    return path


def test_crafted_sb3_zip_is_refused_without_running_it(nbv_dataset, tmp_path):
    from stable_baselines3.common.save_util import load_from_zip_file

    # The crafted zip is really hostile: SB3's own loader runs its payload.
    probe = tmp_path / "probe_created"
    with contextlib.suppress(Exception):  # whatever fails after the payload ran
        load_from_zip_file(_sb3_zip_with_payload(tmp_path / "probe.zip", probe), device="cpu")
    assert probe.exists()

    marker = tmp_path / "created"
    crafted = _sb3_zip_with_payload(tmp_path / "policy.zip", marker)
    (tmp_path / "policy.yaml").write_text(yaml.safe_dump(to_dict(TrainConfig())))
    with pytest.raises(ValueError, match="policy.zip: an SB3 checkpoint zip .*--trust-checkpoint") as error:
        load_policy(crafted)
    assert "\n" not in str(error.value)
    with pytest.raises(ValueError, match="--trust-checkpoint"):
        export_policy(crafted, tmp_path / "out.safetensors")
    result = runner.invoke(
        app, ["eval", "--checkpoint", str(crafted), "--dataset", str(nbv_dataset), "--out", str(tmp_path / "r.json")]
    )
    assert result.exit_code == 2 and "policy.zip" in result.output and "--trust-checkpoint" in result.output
    assert not marker.exists() and not (tmp_path / "r.json").exists()


def test_crafted_run_state_is_refused_without_running_it(tmp_path):
    marker = tmp_path / "created"
    state = tmp_path / "last_state.json"
    state.write_text(json.dumps({"format": "nbvtai-training-state/1", "num_timesteps": 64, "state": {"array": "a0"}}))
    # An object array in the npz: numpy would unpickle it if asked to.
    np.savez(tmp_path / "last_state.npz", num_timesteps=np.array(64), a0=np.array([CreatesFile(marker)], dtype=object))
    with pytest.raises(ValueError, match="last_state.npz: array 'a0' cannot be read without pickle") as error:
        read_training_state(state)
    assert "\n" not in str(error.value)
    # A pickle under the npz name (the earlier format's state, renamed) is refused as well.
    (tmp_path / "last_state.npz").write_bytes(pickle.dumps({"state": CreatesFile(marker)}))
    with pytest.raises(ValueError, match="last_state.npz: not an npz archive") as error:
        read_training_state(state)
    assert "\n" not in str(error.value)
    assert not marker.exists()


def test_run_of_the_pickled_format_is_not_resumed(tmp_path):
    marker = tmp_path / "created"
    checkpoints = tmp_path / "run" / "checkpoints"
    checkpoints.mkdir(parents=True)
    _sb3_zip_with_payload(checkpoints / "last.zip", marker)
    (checkpoints / "last_state.pkl").write_bytes(pickle.dumps(CreatesFile(marker)))
    with pytest.raises(FileNotFoundError, match="last.safetensors: no checkpoint to resume from .*last.zip"):
        train(TrainConfig(), tmp_path / "run", resume=True, progress=False)
    with pytest.raises(FileExistsError, match="holds a run already"):
        train(TrainConfig(), tmp_path / "run", progress=False)
    assert not marker.exists()


def test_broken_policy_file_is_named(tmp_path):
    broken = tmp_path / "broken.safetensors"
    broken.write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00{not json header}")
    with pytest.raises(ValueError, match="broken.safetensors: not a safetensors policy file"):
        read_policy_file(broken)
    foreign = tmp_path / "foreign.safetensors"
    from safetensors.torch import save_file

    save_file({"w": torch.zeros(2)}, str(foreign))
    with pytest.raises(ValueError, match="foreign.safetensors: not an nbvtai policy file"):
        read_policy_file(foreign)


def test_spaces_round_trip_through_json():
    box = spaces.Box(np.array([-1.0, 0.0], np.float32), np.array([1.0, 5.0], np.float32), dtype=np.float32)
    original = spaces.Dict(
        {"a": box, "g": spaces.Box(0, 255, shape=(2, 3, 3), dtype=np.uint8), "m": spaces.MultiDiscrete([3, 4, 5])}
    )
    restored = space_from_json(json.loads(json.dumps(space_to_json(original))))
    assert restored == original
    assert restored["g"].dtype == np.uint8 and np.array_equal(restored["a"].high, [1.0, 5.0])


@pytest.fixture(scope="module")
def trained(nbv_dataset, tmp_path_factory, tiny_train_config):
    """A small PPO on the tiny dataset, one optimizer step taken, and observations of its env."""
    from nbvtai.envs.sb3 import NBVVecEnv

    config = load_config(_config(tmp_path_factory.mktemp("config"), nbv_dataset, tiny_train_config), TrainConfig)
    vec = NBVVecEnv(config.dataset, config.train_split, config.num_envs, config.num_drones, config.env, config.seed)
    model = make_model(config, vec)
    observations = vec.reset()
    observations = {key: np.concatenate([value, value[::-1]]) for key, value in observations.items()}
    # Adam's moments exist after a first step; perturb the weights so that rounding shows in the actions.
    loss = sum((parameter**2).sum() for parameter in model.policy.parameters())
    loss.backward()
    model.policy.optimizer.step()
    with torch.no_grad():
        for parameter in model.policy.parameters():
            parameter.add_(0.05 * torch.randn_like(parameter))
    return config, model, observations


def _actions(network, observations):
    return network.predict(observations, deterministic=True)[0]


def test_checkpoint_round_trip_gives_the_same_actions_and_optimizer_state(trained, tmp_path):
    config, model, observations = trained
    path = tmp_path / "checkpoints" / "last.safetensors"
    save_policy(path, model.policy, config.policy, num_timesteps=96, with_optimizer=True)
    stored = read_policy_file(path)
    assert stored.num_timesteps == 96 and stored.settings == config.policy
    policy, env_config = load_policy(path)
    assert env_config is None and policy.name == "gennbv"
    np.testing.assert_array_equal(_actions(policy.network, observations), _actions(model, observations))
    expected, saved = model.policy.optimizer.state_dict(), stored.optimizer_state()
    assert saved["param_groups"] == expected["param_groups"] and saved["state"].keys() == expected["state"].keys()
    for index, values in expected["state"].items():
        for name, value in values.items():
            assert torch.equal(saved["state"][index][name], value), (index, name)


def test_export_round_trip_gives_the_actions_of_the_rounded_model(trained, tmp_path):
    config, model, observations = trained
    run = tmp_path / "run"
    (run / "checkpoints").mkdir(parents=True)
    (run / "config.yaml").write_text(yaml.safe_dump(to_dict(config)))
    checkpoint = run / "checkpoints" / "step_000000096.safetensors"
    save_policy(checkpoint, model.policy, config.policy, num_timesteps=96, with_optimizer=True)
    exported = export_policy(checkpoint, tmp_path / "shipped" / "mine.safetensors")
    assert exported.stat().st_size < checkpoint.stat().st_size / 2
    policy, env_config = load_policy(exported)
    assert policy.name == "mine" and env_config == config.env and policy.num_timesteps == 96
    # The export stores float16: the original's weights rounded the same way give the same actions.
    rounded = build_network(config.policy, model.observation_space, model.action_space)
    weights = model.policy.state_dict()
    rounded.load_state_dict({k: v.half().float() if v.is_floating_point() else v for k, v in weights.items()})
    np.testing.assert_array_equal(_actions(policy.network, observations), _actions(rounded, observations))
    with pytest.raises(ValueError, match="mine.zip: a policy file's name ends in .safetensors"):
        export_policy(checkpoint, tmp_path / "mine.zip")


def test_trusted_sb3_zip_loads_and_warns(trained, tmp_path):
    config, model, observations = trained
    zipped = tmp_path / "ppo.zip"
    model.save(str(zipped))
    (tmp_path / "ppo.yaml").write_text(yaml.safe_dump(to_dict(config)))
    with pytest.raises(ValueError, match="ppo.zip: .*--trust-checkpoint"):
        load_policy(zipped)
    with pytest.warns(UserWarning, match="ppo.zip: loading an SB3 zip unpickles its entries, which can run any code"):
        policy, env_config = load_policy(zipped, trust=True)
    assert env_config == config.env
    np.testing.assert_array_equal(_actions(policy.network, observations), _actions(model, observations))


def test_evaluate_and_train_import_without_torch():
    import os
    import subprocess
    import sys
    from pathlib import Path

    # Imports of torch, SB3 or safetensors fail in the child; the env package's own adapters are skipped
    # (nbvtai.envs.core is what evaluation needs), so only nbvtai's policy and run code is tested here.
    script = """
import sys, types
class Refuse:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in ("torch", "stable_baselines3", "safetensors"):
            raise ImportError("refused: " + name)
sys.meta_path.insert(0, Refuse())
import nbvtai
envs = types.ModuleType("nbvtai.envs")
envs.__path__ = [nbvtai.__path__[0] + "/envs"]
sys.modules["nbvtai.envs"] = envs
import nbvtai.workflows.evaluate, nbvtai.workflows.train, nbvtai.policies.learned
"""
    root = Path(__file__).parent.parent
    result = subprocess.run([sys.executable, "-c", script], cwd=root, capture_output=True, text=True,
                            env={**os.environ, "PYTHONPATH": str(root)})  # fmt: skip
    assert result.returncode == 0, result.stderr[-2000:]
