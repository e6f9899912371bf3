"""PPO training of the GenNBV policy on the batched environment (``nbv train``) and the export of a trained
policy (``nbv export-policy``).

The run folder's layout and its exact-resume state are :mod:`nbvtai.workflows.run_state`; the callback that
checkpoints and evaluates during a run is :mod:`nbvtai.workflows.callback`. ``nbv export-policy`` writes a
checkpoint's policy alone, as float16.
"""

from __future__ import annotations

import os
import time
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from nbvtai.config import TrainConfig, load_config, to_dict
from nbvtai.files import provenance
from nbvtai.policies.learned import POLICY_SUFFIX, find_run_config, load_policy, read_policy_file, save_policy
from nbvtai.policies.registry import policy_entry
from nbvtai.workflows.run_state import (
    BEST_CHECKPOINT,
    EVAL_LOG,
    LAST_CHECKPOINT,
    LAST_STATE,
    drop_rows_after,
    read_training_state,
    restore_training_state,
    save_checkpoint,
    write_yaml,
)

if TYPE_CHECKING:
    from stable_baselines3.common.vec_env import VecMonitor

    from nbvtai.data import Dataset, SceneSources


def training_data(config: TrainConfig) -> Dataset | SceneSources:
    """Where the training scenes are read from: ``config.train_sources`` together, or ``config.dataset``."""
    from nbvtai.data import Dataset, SceneSources

    return SceneSources(config.train_sources) if config.train_sources else Dataset(config.dataset)


def training_scenes(config: TrainConfig, data: Dataset | SceneSources | None = None) -> list[str]:
    """The scenes the training envs draw from: the first ``config.train_scenes`` of ``config.train_sources``
    (in order) or of ``config.dataset``'s ``train_split``; all of them when ``train_scenes`` is 0. ``data``:
    :func:`training_data`'s reader, when the caller has it already.

    Raises:
        DatasetError: a dataset, split or source is missing.
        ValueError: there are fewer training scenes than ``train_scenes`` asks for.
    """
    names = (data if data is not None else training_data(config)).scenes(config.train_split)
    if config.train_scenes > len(names):
        where = ", ".join(config.train_sources) or f"split {config.train_split!r} of {config.dataset}"
        raise ValueError(f"train_scenes is {config.train_scenes}, but {where} has {len(names)} scenes")
    return names[: config.train_scenes] if config.train_scenes else names


def training_env(config: TrainConfig) -> VecMonitor:
    """The SB3 VecEnv that PPO trains on: ``config.num_envs`` scenes of :func:`training_scenes`, monitored
    (episode returns, lengths and the final coverage ratio in the rollout logs)."""
    from stable_baselines3.common.vec_env import VecMonitor

    from nbvtai.envs.sb3 import NBVVecEnv

    data = training_data(config)
    env = NBVVecEnv(
        data,
        config.train_split,
        config.num_envs,
        config.num_drones,
        config.env,
        config.seed,
        scenes=training_scenes(config, data),
    )
    return VecMonitor(env, info_keywords=("coverage_ratio",))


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

    from nbvtai import backend

    out = Path(out_dir)
    if isinstance(config, str | Path):
        config = load_config(config, TrainConfig)
    if total_timesteps is not None:
        config.total_timesteps = int(total_timesteps)
    teacher = config.imitation.teacher
    if teacher is not None:
        policy_entry(teacher, "planner", key="imitation.teacher")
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
    write_yaml(out / "config.yaml", to_dict(config))
    backend.init(config.env.arch)
    vec = training_env(config)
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
        drop_rows_after(progress_csv, "time/total_timesteps", start)
        drop_rows_after(out / EVAL_LOG, "step", start)
        if remaining and progress_csv.is_file():
            # SB3's CSV logger starts its file afresh: keep the earlier segment under the step it resumes from.
            os.replace(progress_csv, progress_csv.with_name(f"progress_{start:09d}.csv"))
    # A run resumed at its budget trains nothing, and its log gets no empty segment.
    model.set_logger(configure(str(out / "logs"), ["csv", "tensorboard"] if remaining else []))
    from nbvtai.workflows.callback import NBVTrainCallback

    callback = NBVTrainCallback(config, out, progress, start, counters)
    callback.init_callback(model)  # learn() does it too; a run at its budget is evaluated without learn()
    started = time.time()
    if remaining:
        model.learn(total_timesteps=remaining, callback=callback, reset_num_timesteps=not resume, progress_bar=False)
        callback.save_checkpoint()
    wall = time.time() - started
    done = callback.last_row is not None and callback.last_row["step"] == model.num_timesteps
    final = callback.last_row if done else callback.evaluate()
    if not (out / BEST_CHECKPOINT).is_file():
        save_checkpoint(model, config, out / BEST_CHECKPOINT)
    summary = {
        "steps": int(model.num_timesteps),
        "steps_this_run": int(model.num_timesteps - start),
        "wall_time_s": wall,
        "steps_per_second": (model.num_timesteps - start) / max(wall, 1e-9),
        "eval_split": config.eval_split,
        "final_eval": final,
        "best_auc": float(callback.best_auc),
    }
    # The returned summary is the run's; the file also says how it was made (commit, command, versions).
    write_yaml(out / "summary.yaml", summary | {"provenance": provenance()})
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
    write_yaml(out.with_suffix(".yaml"), to_dict(config))
    return out
