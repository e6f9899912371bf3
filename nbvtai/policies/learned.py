"""Trained GenNBV policies on disk: a weights-only file format, loading, and the planner that acts with one.

A policy file (``.safetensors``) holds the actor-critic's tensors under ``policy/<name>`` and, in a
training checkpoint, the Adam optimizer's under ``optimizer/<parameter index>/<name>``. Its header
records the network settings (the run config's ``policy`` section), the observation and action spaces
the network was built for and the env steps it was trained for. Loading rebuilds SB3's
``MultiInputActorCriticPolicy`` with the GenNBV extractor and heads from these and copies the tensors
in; nothing is unpickled, so a file from anyone is safe to load. The run's :class:`TrainConfig` YAML
beside it (``<name>.yaml``, or the run folder's ``config.yaml``) gives the env settings to evaluate it with.

An SB3 checkpoint zip (``PPO.save``) unpickles its entries with cloudpickle, so a zip can run any code
when loaded: it loads only when the caller says it trusts the file (``trust=True``, ``--trust-checkpoint``).
torch and SB3 are imported when a policy is loaded, not with this module.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from gymnasium import spaces

from nbvtai.config import (
    ConfigError,
    EnvConfig,
    PolicyConfig,
    ScorerTrainConfig,
    TrainConfig,
    from_dict,
    load_config,
    merge,
    to_dict,
)
from nbvtai.files import write_atomically
from nbvtai.policies.base import GroundTruth, Planner

POLICY_FORMAT = "nbvtai-policy/1"
"""The ``format`` entry of a policy file's header."""
POLICY_SUFFIX = ".safetensors"
TRUST_FLAG = "--trust-checkpoint"
"""The CLI flag (``trust=True`` in the library) that lets an SB3 zip be unpickled."""

_POLICY_PREFIX = "policy/"
_OPTIMIZER_PREFIX = "optimizer/"
_ZIP_MAGIC = b"PK\x03\x04"
"""A zip's first local file header; a safetensors file starts with its header's length instead."""


def find_run_config(checkpoint: str | Path, cls: type = TrainConfig) -> Any:
    """The run config (a ``cls``: :class:`TrainConfig`, or :class:`ScorerTrainConfig` for a learned view scorer)
    of a checkpoint: ``<name>.yaml`` beside it (an exported policy), or its run's ``config.yaml`` beside it or one
    folder up; None when there is none."""
    path = Path(checkpoint).resolve()
    for candidate in (path.with_suffix(".yaml"), path.parent / "config.yaml", path.parent.parent / "config.yaml"):
        if candidate.is_file():
            return load_config(candidate, cls)
    return None


def is_sb3_zip(path: str | Path) -> bool:
    """Whether ``path`` is a zip (SB3's checkpoint format), by its name or its first bytes; opens no entry."""
    path = Path(path)
    with open(path, "rb") as handle:
        return path.suffix == ".zip" or handle.read(4) == _ZIP_MAGIC


class LearnedPolicy(Planner):
    """A trained actor-critic as a planner: deterministic actions from the env's observations (neither
    stochastic nor privileged; its network is one of :mod:`nbvtai.policies.registry`'s).

    Args:
        network: SB3's ``MultiInputActorCriticPolicy`` (or anything with its ``predict`` and
            ``observation_space``).
        name: the policy's name in reports.
        num_timesteps: env steps it was trained for.
    """

    def __init__(self, network: Any, name: str = "gennbv", num_timesteps: int = 0):
        self.network = network
        self.name = name
        self.num_timesteps = int(num_timesteps)

    def reset(self, env: Any, seed: int = 0, ground_truth: GroundTruth | None = None) -> None:
        super().reset(env, seed, ground_truth)
        self.check_env(env)

    def check_env(self, env: Any) -> None:
        """Raise a ValueError naming the first observation entry of the policy's that the env lacks or gives
        in another shape. Entries the policy was not trained on (one added to the env later, such as
        ``pose_mask``) are not its input and pass; :meth:`act` leaves them out."""
        trained = self.network.observation_space.spaces
        given = env.observation_space().spaces
        for key in sorted(trained):
            shape_trained = trained[key].shape
            shape_given = given[key].shape if key in given else None
            if shape_trained != shape_given:
                raise ValueError(
                    f"policy {self.name!r} was trained on observation {key!r} of shape {shape_trained}, the env "
                    f"gives {shape_given}: evaluate it with the env settings it was trained with"
                )

    def act(self, env: Any, observations: dict[str, Any] | None = None) -> np.ndarray:
        if observations is None:
            observations = env.observations()
        agents = env.possible_agents
        # Only the entries the network was trained on: an env may give more than an older policy knows.
        keys = [key for key in observations[agents[0]] if key in self.network.observation_space.spaces]
        flat = {
            key: np.stack([observations[a][key] for a in agents], axis=1).reshape(
                (env.num_envs * env.num_drones,) + observations[agents[0]][key].shape[1:]
            )
            for key in keys
        }
        actions, _ = self.network.predict(flat, deterministic=True)
        return np.asarray(actions).reshape(env.num_envs, env.num_drones, -1)


def space_to_json(space: spaces.Space) -> dict[str, Any]:
    """A gymnasium Dict / Box / MultiDiscrete / Discrete space as JSON data (:func:`space_from_json` inverts it)."""
    if isinstance(space, spaces.Dict):
        return {"Dict": {key: space_to_json(sub) for key, sub in space.spaces.items()}}
    if isinstance(space, spaces.Box):

        def bound(values: np.ndarray) -> Any:
            # Uniform bounds (every space nbvtai builds) as one number, so the header stays small.
            flat = values.reshape(-1)
            return flat[0].item() if flat.size and np.all(flat == flat[0]) else values.tolist()

        return {"Box": {"shape": list(space.shape), "dtype": space.dtype.name, "low": bound(space.low),
                        "high": bound(space.high)}}  # fmt: skip
    if isinstance(space, spaces.MultiDiscrete):
        return {"MultiDiscrete": {"nvec": space.nvec.tolist()}}
    if isinstance(space, spaces.Discrete):
        return {"Discrete": {"n": int(space.n)}}
    raise ValueError(f"cannot record a {type(space).__name__} space in a policy file")


def space_from_json(data: Any) -> spaces.Space:
    """The space described by :func:`space_to_json`'s data; a ValueError for anything else."""
    if not isinstance(data, dict) or len(data) != 1:
        raise ValueError(f"not a space description: {str(data)[:80]}")
    (kind, value), = data.items()  # fmt: skip
    if kind == "Dict":
        return spaces.Dict({str(key): space_from_json(sub) for key, sub in value.items()})
    if kind == "Box":
        shape, dtype = tuple(int(n) for n in value["shape"]), np.dtype(value["dtype"])
        low, high = (np.broadcast_to(np.asarray(value[end], np.float64), shape) for end in ("low", "high"))
        return spaces.Box(low.astype(dtype), high.astype(dtype), shape=shape, dtype=dtype)
    if kind == "MultiDiscrete":
        return spaces.MultiDiscrete(np.asarray(value["nvec"], np.int64))
    if kind == "Discrete":
        return spaces.Discrete(int(value["n"]))
    raise ValueError(f"unknown space kind {kind!r}")


def build_network(network: PolicyConfig, observation_space: spaces.Dict, action_space: spaces.Space,
                  device: str = "cpu", log_std_init: float = 0.0) -> Any:  # fmt: skip
    """A fresh ``MultiInputActorCriticPolicy`` with the GenNBV extractor and heads of ``network``.

    Its optimizer's learning rate is 0: a network built here acts; training builds its own PPO.
    """
    from stable_baselines3.common.policies import MultiInputActorCriticPolicy

    from nbvtai.policies.gennbv import network_kwargs

    policy = MultiInputActorCriticPolicy(
        observation_space, action_space, lambda _: 0.0, **network_kwargs(network, log_std_init=log_std_init)
    )
    return policy.to(device)


def _unique_state(network: Any) -> tuple[dict[str, Any], dict[str, str]]:
    """The network's state dict without aliases, and each alias's original name.

    SB3 registers a shared features extractor three times (``features_extractor``, ``pi_features_extractor``,
    ``vf_features_extractor``); safetensors stores a tensor once, under its first name.
    """
    unique: dict[str, Any] = {}
    aliases: dict[str, str] = {}
    first_name: dict[tuple[int, Any, tuple[int, ...]], str] = {}
    for name, tensor in network.state_dict().items():
        identity = (tensor.data_ptr(), tensor.dtype, tuple(tensor.shape))
        if tensor.numel() and identity in first_name:
            aliases[name] = first_name[identity]
        else:
            first_name.setdefault(identity, name)
            unique[name] = tensor
    return unique, aliases


def save_policy(
    path: str | Path,
    network: Any,
    settings: PolicyConfig,
    num_timesteps: int = 0,
    with_optimizer: bool = False,
    float16: bool = False,
) -> Path:
    """Write ``network`` (an actor-critic of :func:`build_network` or a PPO's ``policy``) as a policy file, atomically.

    Args:
        path: the file to write (``.safetensors``).
        network: the actor-critic whose tensors are written.
        settings: the network settings it was built with (the run config's ``policy`` section).
        num_timesteps: env steps it was trained for.
        with_optimizer: also write its optimizer's state (training checkpoints, for ``--resume``).
        float16: store floating-point tensors as float16 (a shipped policy: half the size; they are cast
            back to float32 on loading).
    """
    from safetensors.torch import save

    unique, _ = _unique_state(network)
    tensors = {}
    for name, tensor in unique.items():
        tensor = tensor.detach().cpu()
        if float16 and tensor.is_floating_point():
            tensor = tensor.half()
        tensors[_POLICY_PREFIX + name] = tensor.contiguous()
    header = {
        "format": POLICY_FORMAT,
        "num_timesteps": str(int(num_timesteps)),
        "network": json.dumps(to_dict(settings)),
        "observation_space": json.dumps(space_to_json(network.observation_space)),
        "action_space": json.dumps(space_to_json(network.action_space)),
    }
    if with_optimizer:
        state = network.optimizer.state_dict()
        for index, values in state["state"].items():
            for name, value in values.items():
                tensors[f"{_OPTIMIZER_PREFIX}{index}/{name}"] = value.detach().cpu().contiguous()
        header["optimizer_param_groups"] = json.dumps(state["param_groups"])
    path = Path(path)
    # Serialised in memory and written by Python: safetensors' own file writer creates files private to the user.
    return write_atomically(path, lambda tmp: tmp.write_bytes(save(tensors, metadata=header)))


@dataclass
class PolicyFile:
    """The contents of a policy file, read without running anything (see :func:`read_policy_file`)."""

    path: Path
    settings: PolicyConfig
    observation_space: spaces.Dict
    action_space: spaces.Space
    num_timesteps: int
    tensors: dict[str, Any] = field(repr=False)
    optimizer_param_groups: list[dict[str, Any]] | None = None

    def load_into(self, network: Any) -> None:
        """Copy the policy tensors into ``network``, which must have their names and shapes."""
        unique, aliases = _unique_state(network)
        stored = {name[len(_POLICY_PREFIX) :]: t for name, t in self.tensors.items() if name.startswith(_POLICY_PREFIX)}
        missing, unexpected = sorted(set(unique) - set(stored)), sorted(set(stored) - set(unique))
        if missing or unexpected:
            raise ValueError(
                f"{self.path}: its tensors do not fit the network (missing {missing[:3]}, unexpected {unexpected[:3]})"
            )
        for name, tensor in unique.items():
            if tuple(stored[name].shape) != tuple(tensor.shape):
                raise ValueError(
                    f"{self.path}: tensor {name!r} has shape {tuple(stored[name].shape)}, the network expects "
                    f"{tuple(tensor.shape)}"
                )
        stored.update({alias: stored[original] for alias, original in aliases.items()})
        network.load_state_dict(stored, strict=True)

    def build(self, device: str = "cpu") -> Any:
        """The network the header describes, with the file's tensors (float32, on ``device``)."""
        network = build_network(self.settings, self.observation_space, self.action_space, device=device)
        self.load_into(network)
        return network

    def optimizer_state(self) -> dict[str, Any] | None:
        """The optimizer's ``state_dict`` of a training checkpoint, or None when the file has none."""
        if self.optimizer_param_groups is None:
            return None
        state: dict[int, dict[str, Any]] = {}
        for name, tensor in self.tensors.items():
            if name.startswith(_OPTIMIZER_PREFIX):
                index, _, entry = name[len(_OPTIMIZER_PREFIX) :].partition("/")
                state.setdefault(int(index), {})[entry] = tensor
        # JSON turned the param groups' tuples (Adam's betas) into lists.
        groups = [{key: tuple(value) if isinstance(value, list) and key != "params" else value
                   for key, value in group.items()} for group in self.optimizer_param_groups]  # fmt: skip
        return {"state": state, "param_groups": groups}


_SAFETENSORS_DTYPE_BYTES = {"BOOL": 1, "U8": 1, "I8": 1, "F8_E4M3": 1, "F8_E5M2": 1, "U16": 2, "I16": 2, "F16": 2,
                            "BF16": 2, "U32": 4, "I32": 4, "F32": 4, "U64": 8, "I64": 8, "F64": 8}  # fmt: skip
"""Bytes per element of the safetensors dtypes."""


def check_safetensors_layout(path: Path) -> None:
    """Refuse a safetensors file whose header claims more than the file holds, before anything is allocated.

    The file is an 8-byte little-endian header length, that many bytes of JSON header, then the tensors'
    bytes; each tensor's ``data_offsets`` must lie within those bytes and span its shape times its dtype's
    size. Python integers compute every size (no overflow), and only the header (at most the file's size)
    is read.

    Raises:
        ValueError: one line naming the file and the first claim the file cannot back.
    """
    size = path.stat().st_size
    prefix = f"{path}: not a safetensors policy file"
    with open(path, "rb") as handle:
        length = int.from_bytes(handle.read(8), "little")
        if size < 8:
            raise ValueError(f"{prefix} ({size} bytes, shorter than the 8-byte header length)")
        if length > size - 8:
            raise ValueError(f"{prefix} (its header claims {length} bytes, the file has {size - 8} after the length)")
        try:
            header = json.loads(handle.read(length))
        except ValueError:
            raise ValueError(f"{prefix} (its header is not JSON)") from None
    if not isinstance(header, dict):
        raise ValueError(f"{prefix} (its header is not a JSON object)")
    data_bytes = size - 8 - length
    for name, entry in header.items():
        if name == "__metadata__":
            continue
        try:
            begin, end = (int(v) for v in entry["data_offsets"])
            elements = 1
            for extent in entry["shape"]:
                elements *= int(extent)
            claimed = elements * _SAFETENSORS_DTYPE_BYTES[entry["dtype"]]
        except (KeyError, TypeError, ValueError):
            raise ValueError(f"{prefix} (tensor {name!r} has no valid dtype, shape and data_offsets)") from None
        if claimed != end - begin or not 0 <= begin <= end <= data_bytes:
            raise ValueError(
                f"{prefix} (tensor {name!r} claims {claimed} bytes at offsets {begin}..{end}; the file holds "
                f"{data_bytes} bytes of tensors)"
            )


def read_safetensors(path: Path) -> tuple[dict[str, str], dict[str, Any]]:
    """The header (metadata) and tensors of a safetensors file, after :func:`check_safetensors_layout`; a
    one-line error names a missing or broken file."""
    from safetensors import SafetensorError, safe_open

    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such policy file")
    check_safetensors_layout(path)
    try:
        with safe_open(str(path), framework="pt", device="cpu") as handle:
            header = handle.metadata() or {}
            tensors = {name: handle.get_tensor(name) for name in handle.keys()}
    except (SafetensorError, OSError) as error:
        raise ValueError(f"{path}: not a safetensors policy file ({error})") from None
    return header, tensors


def read_policy_file(path: str | Path) -> PolicyFile:
    """Read a policy file written by :func:`save_policy`; a one-line ValueError names a broken or foreign file."""
    path = Path(path)
    header, tensors = read_safetensors(path)
    if header.get("format") != POLICY_FORMAT:
        raise ValueError(f"{path}: not an nbvtai policy file (its header's format is {header.get('format')!r}, "
                         f"expected {POLICY_FORMAT!r})")  # fmt: skip
    try:
        groups = header.get("optimizer_param_groups")
        network = json.loads(header["network"])
        # Files written before the pose encoding was a setting hold networks trained on the 'sincos' code.
        if isinstance(network, dict):
            network.setdefault("pose_encoding", "sincos")
        return PolicyFile(
            path=path,
            settings=from_dict(PolicyConfig, network, source=f"{path}: header 'network'"),
            observation_space=space_from_json(json.loads(header["observation_space"])),
            action_space=space_from_json(json.loads(header["action_space"])),
            num_timesteps=int(header["num_timesteps"]),
            tensors=tensors,
            optimizer_param_groups=None if groups is None else json.loads(groups),
        )
    except KeyError as error:
        raise ValueError(f"{path}: the header has no {error.args[0]!r} entry") from None
    except ConfigError:
        raise
    except (ValueError, TypeError, AttributeError) as error:
        raise ValueError(f"{path}: broken header ({str(error).splitlines()[0]})") from None


def refuse_untrusted_zip(path: str | Path, trust: bool) -> None:
    """Refuse an SB3 zip unless ``trust``; with it, warn that loading runs whatever the zip pickled."""
    if not trust:
        raise ValueError(
            f"{path}: an SB3 checkpoint zip is unpickled on loading and can run any code; pass {TRUST_FLAG} "
            "(trust=True) only for a file you trust, or use a .safetensors policy (nbv export-policy)"
        )
    warnings.warn(
        f"{path}: loading an SB3 zip unpickles its entries, which can run any code; convert it once with "
        f"nbv export-policy {TRUST_FLAG} and share the .safetensors file instead",
        UserWarning,
        stacklevel=3,
    )


def load_scorer_file(path: Path, header: dict[str, str], tensors: dict[str, Any]) -> tuple[Planner, EnvConfig | None]:
    """A learned view scorer (``nbvtai.policies.scorer``) and the env config of its training run (a
    :class:`ScorerTrainConfig` found as :func:`find_run_config` finds one; None without one)."""
    from nbvtai.policies.scorer import load_scorer

    run_config = find_run_config(path, ScorerTrainConfig)
    return load_scorer(path, header, tensors), None if run_config is None else run_config.env


def load_policy(
    checkpoint: str | Path, device: str = "cpu", trust: bool = False
) -> tuple[Planner, EnvConfig | None]:
    """Load a trained policy and the env config of its run (None when no config of the run is beside it).

    Args:
        checkpoint: a policy file (``.safetensors``: ``nbv export-policy``'s or a run's checkpoint, or a
            learned view scorer's, format ``nbvtai-scorer/1``), or an SB3 zip when ``trust`` is given.
        device: torch device of the network.
        trust: allow an SB3 zip, whose loading unpickles (and so can run) whatever it holds; warns.
    """
    path = Path(checkpoint)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such checkpoint")
    if is_sb3_zip(path):
        refuse_untrusted_zip(path, trust)
        from stable_baselines3 import PPO

        model = PPO.load(str(path), device=device)
        network, num_timesteps = model.policy, model.num_timesteps
    else:
        from nbvtai.policies.scorer import SCORER_FORMAT

        header, tensors = read_safetensors(path)
        if header.get("format") == SCORER_FORMAT:
            return load_scorer_file(path, header, tensors)
        stored = read_policy_file(path)
        network, num_timesteps = stored.build(device), stored.num_timesteps
    train_config = find_run_config(path)
    name = "gennbv" if path.stem in ("best", "last") else path.stem
    return LearnedPolicy(network, name=name, num_timesteps=num_timesteps), (
        None if train_config is None else train_config.env
    )


def observation_compatible(config: EnvConfig, trained: EnvConfig) -> EnvConfig:
    """``config`` with the settings that shape a trained policy's observation and action taken from ``trained``.

    The evaluation camera and coverage voxel may differ from training (the observation does not depend
    on the depth resolution); the grid, the grayscale and RGB views, the pose history length and the
    action space may not. The collision rule is the evaluation's to choose, but a policy evaluated under another
    rule than it was trained with meets moves it never learnt the consequences of: that warns.
    """
    if config.collision.check != trained.collision.check:
        warnings.warn(
            f"the policy was trained with collision.check: {trained.collision.check} and is evaluated with "
            f"{config.collision.check}; pass an env config with collision: {{check: {trained.collision.check}}} "
            "to evaluate it as trained",
            stacklevel=2,
        )
    return merge(
        config,
        {
            "occupancy": to_dict(trained.occupancy),
            "episode": to_dict(trained.episode),
            "action": to_dict(trained.action),
            # Colour is rendered where the policy sees RGB views (episode.rgb_history) or the evaluation asks.
            "camera": {
                "gray_size": trained.camera.gray_size,
                "fov_deg": trained.camera.fov_deg,
                "rgb": config.camera.rgb or trained.episode.rgb_history > 0,
            },
        },
        source="trained policy's config",
    )
