"""PPO training of the GenNBV policy on the batched environment (``nbv train``).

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
read with ``allow_pickle=False``. ``nbv export-policy`` writes a checkpoint's policy alone, as float16.
"""

from __future__ import annotations

import csv
import json
import os
import random
import time
import warnings
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from nbvtai.config import TrainConfig, load_config, to_dict
from nbvtai.files import write_atomically, write_json_atomically, write_text_atomically
from nbvtai.geometry.cells import PointAccumulator
from nbvtai.policies.baselines import PLANNERS
from nbvtai.policies.learned import POLICY_SUFFIX, find_run_config, load_policy, read_policy_file, save_policy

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


def _save_checkpoint(model: Any, config: TrainConfig, path: Path) -> None:
    """A training checkpoint: the actor-critic and its optimizer at the model's step count."""
    save_policy(path, model.policy, config.policy, num_timesteps=model.num_timesteps, with_optimizer=True)


def _write_yaml(path: Path, data: dict[str, Any]) -> None:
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


def training_scenes(config: TrainConfig) -> list[str] | None:
    """The scenes the training envs draw from: the first ``config.train_scenes`` of the training split, or
    None (the whole split) when ``train_scenes`` is 0.

    Raises:
        ValueError: the split has fewer scenes than ``train_scenes`` asks for.
    """
    if not config.train_scenes:
        return None
    from nbvtai.data import Dataset

    names = Dataset(config.dataset).scenes(config.train_split)
    if config.train_scenes > len(names):
        raise ValueError(f"train_scenes is {config.train_scenes}, but split {config.train_split!r} of "
                         f"{config.dataset} has {len(names)} scenes")  # fmt: skip
    return names[: config.train_scenes]


def _extractors(policy: Any) -> list[Any]:
    """The features extractors of an SB3 actor-critic (one shared, or the policy's and the value's)."""
    names = ("features_extractor", "pi_features_extractor", "vf_features_extractor")
    return [getattr(policy, name) for name in names if getattr(policy, name, None) is not None]


def _rollout_buffer_class() -> type:
    """SB3's ``DictRolloutBuffer`` less one copy of every minibatch.

    Its ``_get_samples`` gathers each minibatch by fancy indexing, which copies, and hands the copies to
    ``to_torch``, which copies them again (``torch.tensor``): about 38 MB per minibatch of 256 at the CPU
    preset. Here ``to_torch`` wraps them instead (``torch.as_tensor``, the same values; on another device it
    copies to it, as before). ``_get_samples`` is its only caller in a rollout buffer.
    """
    import torch
    from stable_baselines3.common.buffers import DictRolloutBuffer

    class GatheredDictRolloutBuffer(DictRolloutBuffer):
        def to_torch(self, array: np.ndarray, copy: bool = True) -> torch.Tensor:
            return torch.as_tensor(array, device=self.device)

    return GatheredDictRolloutBuffer


def make_model(config: TrainConfig, vec_env: Any) -> Any:
    """A fresh SB3 PPO with the GenNBV extractor and the config's hyper-parameters."""
    from stable_baselines3 import PPO

    from nbvtai.policies.gennbv import network_kwargs

    p = config.ppo
    return PPO(
        "MultiInputPolicy",
        vec_env,
        n_steps=p.n_steps,
        batch_size=p.batch_size,
        n_epochs=p.n_epochs,
        learning_rate=p.learning_rate,
        gamma=p.gamma,
        gae_lambda=p.gae_lambda,
        clip_range=p.clip_range,
        vf_coef=p.vf_coef,
        ent_coef=p.ent_coef,
        max_grad_norm=p.max_grad_norm,
        target_kl=p.target_kl,
        seed=config.seed,
        device=config.device,
        policy_kwargs=network_kwargs(config.policy, log_std_init=p.log_std_init),
        rollout_buffer_class=_rollout_buffer_class(),
        verbose=0,
    )


def _callback(config: TrainConfig, out: Path, progress: bool, start_step: int, counters: dict[str, int]):
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
    from stable_baselines3.common.callbacks import BaseCallback

    from nbvtai.metrics import summarize
    from nbvtai.policies.learned import LearnedPolicy
    from nbvtai.workflows.evaluate import run_episodes

    class NBVTrainCallback(BaseCallback):
        """Progress bar, periodic checkpoints, evaluation on ``config.eval_split`` and the best-by-AUC checkpoint."""

        def __init__(self):
            super().__init__()
            self.last_checkpoint = int(counters.get("last_checkpoint", start_step))
            self.last_eval = int(counters.get("last_eval", start_step))
            self.best_auc = -np.inf
            self.coverage: list[float] = []
            self.returns: list[float] = []
            self.started = time.time()
            self.bar = None
            self.eval_env = None
            self.last_row: dict[str, float] | None = None
            # A resumed run's evaluations so far: the best AUC to beat, and the last one.
            if (out / EVAL_LOG).is_file():
                with open(out / EVAL_LOG, newline="") as handle:
                    rows = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(handle)]
                if rows:
                    self.best_auc = max(row["auc"] for row in rows)
                    self.last_row = rows[-1] | {"step": int(rows[-1]["step"])}

        def _on_training_start(self) -> None:
            self.started = time.time()
            self.started_step = self.num_timesteps
            if progress:
                self.bar = Progress(
                    TextColumn("[bold]train"),
                    BarColumn(),
                    MofNCompleteColumn(),
                    TextColumn("{task.fields[rate]} steps/s  CR {task.fields[cr]}  R {task.fields[ret]}"),
                    TimeElapsedColumn(),
                )
                self.task = self.bar.add_task(
                    "train", total=config.total_timesteps, completed=self.num_timesteps, rate="-", cr="-", ret="-"
                )
                self.bar.start()
            if config.imitation.teacher is not None and self.num_timesteps == 0 and config.eval_every:
                # The learning curve starts at the cloned teacher, so that PPO's gain over it can be read off.
                self.evaluate()

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                if "episode" in info:
                    self.returns.append(float(info["episode"]["r"]))
                    self.coverage.append(float(info.get("coverage_ratio", np.nan)))
            if self.bar is not None:
                elapsed = max(time.time() - self.started, 1e-9)
                self.bar.update(
                    self.task,
                    completed=self.num_timesteps,
                    rate=f"{(self.num_timesteps - self.started_step) / elapsed:.0f}",
                    cr=f"{np.mean(self.coverage[-100:]):.3f}" if self.coverage else "-",
                    ret=f"{np.mean(self.returns[-100:]):.2f}" if self.returns else "-",
                )
            return True

        def _on_rollout_start(self) -> None:
            # Between an update and the next rollout the whole run is in the model, the envs and the
            # generators: a checkpoint taken here resumes exactly (see save_training_state).
            if self.num_timesteps - self.last_checkpoint >= config.checkpoint_every:
                self.save_checkpoint()

        def _on_rollout_end(self) -> None:
            if self.coverage:
                self.logger.record("nbv/episode_coverage_ratio", float(np.mean(self.coverage[-100:])))
            elapsed = max(time.time() - self.started, 1e-9)
            self.logger.record("nbv/steps_per_second", (self.num_timesteps - self.started_step) / elapsed)
            if config.eval_every and self.num_timesteps - self.last_eval >= config.eval_every:
                self.evaluate()

        def save_checkpoint(self) -> None:
            self.last_checkpoint = self.num_timesteps
            checkpoints = out / "checkpoints"
            _save_checkpoint(self.model, config, checkpoints / f"step_{self.num_timesteps:09d}{POLICY_SUFFIX}")
            save_training_state(self.model, {"last_checkpoint": self.last_checkpoint, "last_eval": self.last_eval},
                                checkpoints / LAST_STATE)  # fmt: skip
            _save_checkpoint(self.model, config, checkpoints / LAST_CHECKPOINT)

        def evaluate(self) -> dict[str, float]:
            from nbvtai.data import Dataset
            from nbvtai.envs.core import BatchedNBVEnv

            self.last_eval = self.num_timesteps
            data = Dataset(config.dataset)
            names = data.scenes(config.eval_split)
            if config.eval_scenes:
                names = names[: config.eval_scenes]
            if self.eval_env is None:
                self.eval_env = BatchedNBVEnv(
                    data,
                    config.eval_split,
                    num_envs=min(len(names), config.num_envs),
                    config=config.env,
                    seed=0,
                    keep_points=True,
                )
            episodes, _ = run_episodes(
                LearnedPolicy(self.model.policy), data, config.eval_split, config.eval_views, (0,), scenes=names,
                env=self.eval_env,
            )  # fmt: skip
            summary = summarize(episodes)
            auc, fcr = summary["auc"]["mean"], summary["final_coverage"]["mean"]
            self.logger.record("eval/auc", auc)
            self.logger.record("eval/final_coverage", fcr)
            row = {"step": self.num_timesteps, "auc": auc, "final_coverage": fcr, "time_s": time.time() - self.started}
            path = out / EVAL_LOG
            new = not path.is_file()
            with open(path, "a", newline="") as handle:
                writer = csv.DictWriter(handle, fieldnames=list(row))
                if new:
                    writer.writeheader()
                writer.writerow(row)
            if auc > self.best_auc:
                self.best_auc = auc
                _save_checkpoint(self.model, config, out / BEST_CHECKPOINT)
            self.last_row = row
            return row

        def _on_training_end(self) -> None:
            if self.bar is not None:
                self.bar.stop()

    return NBVTrainCallback()


def check_eval_split(config: TrainConfig) -> None:
    """Fail at once, before any env is built, when the dataset has no scenes in ``config.eval_split``.

    Raises:
        DatasetError: the dataset is missing, or its split is empty; the message names the dataset, the
            split and how to add it.
    """
    from nbvtai.data import Dataset, DatasetError

    data, split = Dataset(config.dataset), config.eval_split
    if data.manifest["splits"].get(split):
        return
    recipe = (data.manifest.get("recipe") or {}).get("path")
    if recipe:
        how = f"give {recipe} a {split} split (procedural houses: `val: N` under `procedural:`, as in "
        how += f"datasets/default.yaml) and rerun `nbv preprocess --recipe {recipe} --out {config.dataset}`, "
        how += "which adds those scenes and skips the others"
    else:
        how = f"rerun `nbv preprocess` with a --split that names {split} (the default train=0.7,val=0.1,test=0.2)"
        how += f" or with the files in a {split}/ folder"
    raise DatasetError(
        f"{config.dataset}: no scenes in eval_split {split!r} (splits: {', '.join(data.splits) or 'none'}); "
        f"to add them, {how}; or set eval_split in the training config"
    )


def _drop_rows_after(path: Path, step_column: str, last_step: int) -> None:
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


def train(
    config: TrainConfig | str | Path,
    out_dir: str | Path,
    resume: bool = False,
    progress: bool = True,
    total_timesteps: int | None = None,
) -> dict[str, Any]:
    """Train (or resume) a GenNBV policy; return a summary (steps, wall time, steps/s, the split evaluated on
    and its last evaluation).

    Args:
        config: a :class:`TrainConfig` or a YAML file of one.
        out_dir: the run folder.
        resume: continue from ``out_dir/checkpoints/last.safetensors`` (its step count included) and the
            training state beside it.
        progress: show a rich progress bar.
        total_timesteps: override the config's budget (env steps, all sub-environments together).
    """
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import VecMonitor

    from nbvtai import backend
    from nbvtai.envs.sb3 import NBVVecEnv

    out = Path(out_dir)
    if isinstance(config, str | Path):
        config = load_config(config, TrainConfig)
    if total_timesteps is not None:
        config.total_timesteps = int(total_timesteps)
    teacher = config.imitation.teacher
    if teacher is not None and teacher not in PLANNERS:
        raise ValueError(f"imitation.teacher: unknown planner {teacher!r}; choose one of {', '.join(sorted(PLANNERS))}")
    last = out / "checkpoints" / LAST_CHECKPOINT
    earlier = last.with_suffix(".zip")
    if resume and not last.is_file():
        hint = f" ({earlier.name} is an SB3 zip of an earlier version; nbvtai does not unpickle it)" * earlier.is_file()
        raise FileNotFoundError(f"{last}: no checkpoint to resume from{hint}")
    if not resume and (last.is_file() or earlier.is_file()):
        raise FileExistsError(f"{out}: holds a run already; pass --resume to continue it or choose another --out")
    check_eval_split(config)
    counters: dict[str, int] = {}
    state = last.with_name(LAST_STATE)
    # Both read (and checked) before the envs are built: a broken file fails at once.
    checkpoint = read_policy_file(last) if resume else None
    saved_state = read_training_state(state) if resume and state.is_file() else None
    out.mkdir(parents=True, exist_ok=True)
    _write_yaml(out / "config.yaml", to_dict(config))
    backend.init(config.env.arch)
    vec = VecMonitor(
        NBVVecEnv(
            config.dataset,
            config.train_split,
            config.num_envs,
            config.num_drones,
            config.env,
            config.seed,
            scenes=training_scenes(config),
        ),  # fmt: skip
        info_keywords=("coverage_ratio",),
    )
    model = make_model(config, vec)
    if checkpoint is not None:
        checkpoint.load_into(model.policy)
        optimizer_state = checkpoint.optimizer_state()
        if optimizer_state is not None:
            model.policy.optimizer.load_state_dict(optimizer_state)
        model.num_timesteps = checkpoint.num_timesteps
        if saved_state is not None:
            counters = restore_training_state(model, saved_state, state)
        else:
            # A checkpoint without its training state: the policy and the step count go on, the episodes restart.
            warnings.warn(f"{state} is missing: resuming with fresh episodes, not where the run stopped", stacklevel=2)
    elif config.imitation.teacher is not None:
        from nbvtai.workflows.imitation import warm_start

        # A resumed run's checkpoint already holds the warm-started policy; a fresh one clones the teacher first.
        warm_start(model, vec.venv, config, out, progress=progress)
    if config.imitation.teacher is not None and config.imitation.freeze_batch_norm:
        # Fresh or resumed alike, PPO goes on with the statistics the warm start fitted.
        for extractor in {id(e): e for e in _extractors(model.policy)}.values():
            extractor.freeze_batch_norm()
    progress_csv = out / "logs" / "progress.csv"
    start = model.num_timesteps
    remaining = max(0, config.total_timesteps - start)
    if resume:
        # A run stopped between checkpoints logged steps that the resume trains again: drop them, so that the
        # segments and eval.csv read as one run (a sum of the segments' times counts each step once).
        _drop_rows_after(progress_csv, "time/total_timesteps", start)
        _drop_rows_after(out / EVAL_LOG, "step", start)
        if remaining and progress_csv.is_file():
            # SB3's CSV logger starts its file afresh: keep the earlier segment under the step it resumes from.
            os.replace(progress_csv, progress_csv.with_name(f"progress_{start:09d}.csv"))
    # A run resumed at its budget trains nothing, and its log gets no empty segment.
    model.set_logger(configure(str(out / "logs"), ["csv", "tensorboard"] if remaining else []))
    callback = _callback(config, out, progress, start, counters)
    callback.init_callback(model)  # learn() does it too; a run at its budget is evaluated without learn()
    started = time.time()
    if remaining:
        model.learn(total_timesteps=remaining, callback=callback, reset_num_timesteps=not resume, progress_bar=False)
        callback.save_checkpoint()
    wall = time.time() - started
    done = callback.last_row is not None and callback.last_row["step"] == model.num_timesteps
    final = callback.last_row if done else callback.evaluate()
    if not (out / BEST_CHECKPOINT).is_file():
        _save_checkpoint(model, config, out / BEST_CHECKPOINT)
    summary = {
        "steps": int(model.num_timesteps),
        "steps_this_run": int(model.num_timesteps - start),
        "wall_time_s": wall,
        "steps_per_second": (model.num_timesteps - start) / max(wall, 1e-9),
        "eval_split": config.eval_split,
        "final_eval": final,
        "best_auc": float(callback.best_auc),
    }
    _write_yaml(out / "summary.yaml", summary)
    return summary


def export_policy(checkpoint: str | Path, out: str | Path, trust: bool = False) -> Path:
    """Write a checkpoint's policy for sharing: its tensors alone (no optimizer state), as float16.

    ``out`` is a policy file (``.safetensors``, half the size of the float32 weights, a sixth of a
    checkpoint); the weights are cast back to float32 on loading and a policy's actions do not notice the
    rounding. The run's config goes beside it as ``<out stem>.yaml`` so that ``nbv eval`` finds the
    observation settings the policy was trained with. ``checkpoint`` is a run's ``.safetensors``
    checkpoint, or an SB3 zip with ``trust`` (its loading unpickles, and so can run, whatever it holds).
    """
    checkpoint, out = Path(checkpoint), Path(out)
    if out.suffix != POLICY_SUFFIX:
        raise ValueError(f"{out}: a policy file's name ends in {POLICY_SUFFIX}")
    if not checkpoint.is_file():
        raise FileNotFoundError(f"{checkpoint}: no such checkpoint")
    config = find_run_config(checkpoint)
    if config is None:
        raise FileNotFoundError(f"{checkpoint}: no config.yaml of its run beside it or above it")
    policy, _ = load_policy(checkpoint, device="cpu", trust=trust)
    save_policy(out, policy.network, config.policy, num_timesteps=policy.num_timesteps, float16=True)
    _write_yaml(out.with_suffix(".yaml"), to_dict(config))
    return out
