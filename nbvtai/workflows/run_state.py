"""A training run's folder and its exact-resume state.

A run folder holds ``config.yaml`` (the resolved :class:`TrainConfig`), ``checkpoints/last.safetensors``
(written atomically every ``checkpoint_every`` steps, with the step count in its name kept as
``checkpoints/step_<N>.safetensors``) with ``checkpoints/last_state.json`` and ``last_state.npz`` (the
episodes in progress and the random generators, so that ``--resume`` continues exactly as an
uninterrupted run would), ``best.safetensors`` (best AUC of the periodic evaluation on
``config.eval_split``, the validation split by default, so that the test split stays unseen by every
choice), ``logs/`` (SB3's CSV ``progress.csv`` and TensorBoard events) and ``eval.csv``
(one row per evaluation).

Nothing in a run folder is pickled, so resuming or evaluating a run from elsewhere runs no code of
its files: a checkpoint is a policy file (``nbvtai.policies.learned``: the actor-critic's and the Adam
optimizer's tensors in safetensors, the network settings in its header); the training state is JSON
(counters, the random generators, the structure of the env's state) plus its arrays in an ``.npz``
read with ``allow_pickle=False``.
"""

from __future__ import annotations

import csv
import json
import random
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from nbvtai.config import TrainConfig
from nbvtai.files import write_atomically, write_json_atomically, write_text_atomically
from nbvtai.geometry.cells import PointAccumulator
from nbvtai.policies.learned import POLICY_SUFFIX, save_policy

STATE_FORMAT = "nbvtai-training-state/1"
"""The ``format`` entry of a run's ``last_state.json``."""
LAST_CHECKPOINT = f"last{POLICY_SUFFIX}"
"""The latest checkpoint, in the run's ``checkpoints/`` folder (``--resume`` continues from it)."""
LAST_STATE = "last_state.json"
"""The training state of :data:`LAST_CHECKPOINT`, beside it (its arrays in ``last_state.npz``)."""
BEST_CHECKPOINT = f"best{POLICY_SUFFIX}"
"""The checkpoint of the best periodic evaluation (by AUC), in the run folder."""
EVAL_LOG = "eval.csv"
"""The periodic evaluations (step, AUC, FCR, seconds), one row each, in the run folder."""


def save_checkpoint(model: Any, config: TrainConfig, path: Path) -> None:
    """A training checkpoint: the actor-critic and its optimizer at the model's step count."""
    save_policy(path, model.policy, config.policy, num_timesteps=model.num_timesteps, with_optimizer=True)


def write_yaml(path: Path, data: dict[str, Any]) -> None:
    write_text_atomically(path, yaml.safe_dump(data, sort_keys=False))


def _encode(value: Any, arrays: dict[str, np.ndarray], where: str) -> Any:
    """JSON data for a state tree; its arrays go to ``arrays`` under names the JSON refers to.

    Dicts, lists and tuples nest; arrays, numpy scalars, deques and point accumulators are tagged so that
    :func:`_decode` gives back the same types. Anything else (an object only pickle could store) is an error.
    """
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, np.ndarray):
        if value.dtype == object:
            raise TypeError(f"training state: {where} is an object array, which only pickle could store")
        name = f"a{len(arrays)}"
        arrays[name] = value
        return {"array": name}
    if isinstance(value, np.generic):
        return {"scalar": value.item(), "dtype": value.dtype.str}
    if isinstance(value, dict):
        if not all(isinstance(key, str) for key in value):
            raise TypeError(f"training state: {where} has keys that are not strings")
        return {"dict": {key: _encode(item, arrays, f"{where}.{key}") for key, item in value.items()}}
    if isinstance(value, list | tuple):
        items = [_encode(item, arrays, f"{where}[{k}]") for k, item in enumerate(value)]
        return {"list" if isinstance(value, list) else "tuple": items}
    if isinstance(value, deque):
        return {"deque": [_encode(item, arrays, f"{where}[{k}]") for k, item in enumerate(value)],
                "maxlen": value.maxlen}  # fmt: skip
    if isinstance(value, PointAccumulator):
        return {"point_accumulator": {"resolution_m": value.resolution_m, "origin_m": float(value.origin[0]),
                                      "points": _encode(value.points(), arrays, f"{where}.points")}}  # fmt: skip
    raise TypeError(f"training state: {where} is a {type(value).__name__}, which nbvtai does not store")


def _decode(data: Any, arrays: Any, source: Path) -> Any:
    """The state tree :func:`_encode` described; ``arrays`` reads the ``.npz`` (never pickled)."""
    if data is None or isinstance(data, bool | int | float | str):
        return data
    if not isinstance(data, dict) or len(data) not in (1, 2):
        raise ValueError(f"{source}: not a training state entry: {str(data)[:80]}")
    if "array" in data:
        name = data["array"]
        try:
            return arrays[name]
        except KeyError:
            raise ValueError(f"{source.with_suffix('.npz')}: no array {name!r}") from None
        except ValueError as error:  # an object array: numpy refuses to unpickle it
            raise ValueError(f"{source.with_suffix('.npz')}: array {name!r} cannot be read without pickle "
                             f"({error})") from None  # fmt: skip
    if "scalar" in data:
        return np.dtype(data["dtype"]).type(data["scalar"])
    if "dict" in data:
        return {key: _decode(item, arrays, source) for key, item in data["dict"].items()}
    if "list" in data:
        return [_decode(item, arrays, source) for item in data["list"]]
    if "tuple" in data:
        return tuple(_decode(item, arrays, source) for item in data["tuple"])
    if "deque" in data:
        return deque((_decode(item, arrays, source) for item in data["deque"]), maxlen=data["maxlen"])
    if "point_accumulator" in data:
        spec = data["point_accumulator"]
        accumulator = PointAccumulator(spec["resolution_m"], spec["origin_m"])
        # The kept points (one per cell) re-added give the same set; training envs keep none.
        accumulator.add(_decode(spec["points"], arrays, source))
        return accumulator
    raise ValueError(f"{source}: unknown training state entry {sorted(data)}")


def save_training_state(model: Any, counters: dict[str, int], path: Path) -> None:
    """Write what a checkpoint's tensors leave out, atomically: the envs' episodes in progress, the
    episode statistics of the monitor and of SB3's logger, and the random generators (torch, numpy, Python).

    ``path`` is the JSON file (counters, generators, the state's structure); its arrays go to the ``.npz``
    of the same name, written first. Taken between an update and the next rollout, together with the
    checkpoint it lets :func:`train` resume a run that then gives exactly the weights of an uninterrupted
    one (same machine, same seed).
    """
    import torch

    monitor = model.get_env()
    tree = {
        "env": monitor.venv.get_state(),
        "monitor": {
            "episode_returns": monitor.episode_returns.copy(),
            "episode_lengths": monitor.episode_lengths.copy(),
            "episode_count": int(monitor.episode_count),
        },
        "last_obs": {key: value.copy() for key, value in model._last_obs.items()},
        "last_episode_starts": model._last_episode_starts.copy(),
        "ep_info_buffer": list(model.ep_info_buffer or []),
        "ep_success_buffer": list(model.ep_success_buffer or []),
    }
    arrays: dict[str, np.ndarray] = {}
    encoded = _encode(tree, arrays, "state")
    num_timesteps = int(model.num_timesteps)
    arrays["num_timesteps"] = np.array(num_timesteps, np.int64)

    def write_arrays(tmp: Path) -> None:
        with open(tmp, "wb") as handle:
            np.savez(handle, **arrays)

    write_atomically(path.with_suffix(".npz"), write_arrays)
    numpy_rng = np.random.get_state()
    python_rng = random.getstate()
    write_json_atomically(
        path,
        {
            "format": STATE_FORMAT,
            "num_timesteps": num_timesteps,
            "n_updates": int(model._n_updates),
            "counters": {key: int(value) for key, value in counters.items()},
            "random_generators": {
                "torch": torch.get_rng_state().tolist(),
                "numpy": [numpy_rng[0], numpy_rng[1].tolist(), *numpy_rng[2:]],
                "python": [python_rng[0], list(python_rng[1]), python_rng[2]],
            },
            "state": encoded,
        },
        indent=None,
    )


def read_training_state(path: Path) -> dict[str, Any]:
    """Read a state written by :func:`save_training_state` without unpickling anything.

    Returns the JSON document with its ``state`` entry decoded (arrays from the ``.npz``). A one-line
    ValueError names a broken file, a state of another step than its arrays, or an object array.
    """
    path = Path(path)
    try:
        document = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not a training state ({error.msg} at line {error.lineno})") from None
    if not isinstance(document, dict) or document.get("format") != STATE_FORMAT:
        raise ValueError(f"{path}: not an nbvtai training state (expected format {STATE_FORMAT!r})")
    npz = path.with_suffix(".npz")
    if not npz.is_file():
        raise ValueError(f"{npz}: missing; the training state {path.name} keeps its arrays there")
    try:
        arrays = np.load(npz, allow_pickle=False)
    except (OSError, EOFError, ValueError) as error:
        raise ValueError(f"{npz}: not an npz archive of arrays ({str(error).splitlines()[0]})") from None
    if not isinstance(arrays, np.lib.npyio.NpzFile):
        raise ValueError(f"{npz}: a single array, not the npz archive of a training state")
    with arrays:
        try:
            step = int(arrays["num_timesteps"])
        except (KeyError, ValueError, TypeError) as error:
            raise ValueError(f"{npz}: no readable step count ({str(error).splitlines()[0]})") from None
        if step != document.get("num_timesteps"):
            raise ValueError(f"{npz}: holds the arrays of step {step}, {path.name} is at step "
                             f"{document.get('num_timesteps')}")  # fmt: skip
        try:
            document["state"] = _decode(document["state"], arrays, path)
        except KeyError as error:
            raise ValueError(f"{path}: no {error.args[0]!r} entry") from None
    return document


def restore_training_state(model: Any, document: dict[str, Any], path: Path) -> dict[str, int]:
    """Restore a state read by :func:`read_training_state` from ``path`` into a model (at the checkpoint's
    step) and its env; return the callback's counters (steps of the last checkpoint and evaluation)."""
    import torch

    if document["num_timesteps"] != model.num_timesteps:
        raise ValueError(
            f"{path}: saved at step {document['num_timesteps']}, but the checkpoint is at step {model.num_timesteps}"
        )
    state = document["state"]
    monitor = model.get_env()
    monitor.venv.set_state(state["env"])
    monitor.episode_returns = state["monitor"]["episode_returns"].copy()
    monitor.episode_lengths = state["monitor"]["episode_lengths"].copy()
    monitor.episode_count = state["monitor"]["episode_count"]
    model._last_obs = state["last_obs"]
    model._last_episode_starts = state["last_episode_starts"]
    model._n_updates = document["n_updates"]
    model.ep_info_buffer = deque(state["ep_info_buffer"], maxlen=model._stats_window_size)
    model.ep_success_buffer = deque(state["ep_success_buffer"], maxlen=model._stats_window_size)
    generators = document["random_generators"]
    torch.set_rng_state(torch.tensor(generators["torch"], dtype=torch.uint8))
    name, key, *rest = generators["numpy"]
    np.random.set_state((name, np.array(key, np.uint32), *rest))
    version, python_state, gauss_next = generators["python"]
    random.setstate((version, tuple(python_state), gauss_next))
    return document["counters"]


def drop_rows_after(path: Path, step_column: str, last_step: int) -> None:
    """Rewrite the CSV log ``path`` (if it exists) without its rows of more than ``last_step`` env steps."""
    if not path.is_file():
        return
    with open(path, newline="") as handle:
        reader = csv.DictReader(handle)
        fields, rows = reader.fieldnames, list(reader)
    kept = [row for row in rows if row.get(step_column) in (None, "") or float(row[step_column]) <= last_step]
    if fields is None or len(kept) == len(rows):
        return

    def write(tmp: Path) -> None:
        with open(tmp, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=fields)
            writer.writeheader()
            writer.writerows(kept)

    write_atomically(path, write)
