"""The training callback of ``nbv train``: progress bar, periodic checkpoints with their resume state, the
periodic evaluation on ``config.eval_split`` and the checkpoint of its best AUC.

Importing this module imports Stable-Baselines3 (and torch); :func:`nbvtai.workflows.train.train` imports it
when a run starts.
"""

from __future__ import annotations

import csv
import time
from pathlib import Path

import numpy as np
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
from stable_baselines3.common.callbacks import BaseCallback

from nbvtai.config import TrainConfig
from nbvtai.metrics import summarize
from nbvtai.policies.learned import POLICY_SUFFIX, LearnedPolicy
from nbvtai.workflows.evaluate import EvalSpec, plan_env, plan_evaluation, run_plan_batches
from nbvtai.workflows.journal import interrupts_deferred
from nbvtai.workflows.progress import LogProgress
from nbvtai.workflows.run_state import (
    BEST_CHECKPOINT,
    EVAL_LOG,
    LAST_CHECKPOINT,
    LAST_STATE,
    save_checkpoint,
    save_training_state,
)


def periodic_evaluation(config: TrainConfig, policy: LearnedPolicy) -> EvalSpec:
    """The evaluation a run makes every ``eval_every`` steps (and at its end) of the policy it trains: the
    first ``eval_scenes`` scenes (0: all) of ``eval_split``, ``eval_views`` views, seed 0, with the training
    env config; its best AUC picks the run's best checkpoint."""
    scenes = None
    if config.eval_scenes:
        from nbvtai.data import Dataset

        scenes = tuple(Dataset(config.dataset).scenes(config.eval_split)[: config.eval_scenes])
    return EvalSpec(
        dataset=config.dataset, split=config.eval_split, views=config.eval_views, policy=policy, seeds=(0,),
        config=config.env, num_envs=config.num_envs, scenes=scenes,
    )  # fmt: skip


class NBVTrainCallback(BaseCallback):
    """Progress bar, periodic checkpoints, evaluation on ``config.eval_split`` and the best-by-AUC checkpoint."""

    def __init__(self, config: TrainConfig, out: Path, progress: bool, start_step: int, counters: dict[str, int]):
        """``counters``: the resumed run's steps of its last checkpoint and evaluation (empty for a fresh run);
        ``start_step``: the step the run starts or resumes at."""
        super().__init__()
        self.config, self.out, self.progress = config, out, progress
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
        if (self.out / EVAL_LOG).is_file():
            with open(self.out / EVAL_LOG, newline="") as handle:
                rows = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(handle)]
            if rows:
                self.best_auc = max(row["auc"] for row in rows)
                self.last_row = rows[-1] | {"step": int(rows[-1]["step"])}

    def _on_training_start(self) -> None:
        self.started = time.time()
        self.started_step = self.num_timesteps
        if self.progress:
            self.bar = Progress(
                TextColumn("[bold]train"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[rate]} steps/s  CR {task.fields[cr]}  R {task.fields[ret]}"),
                TimeElapsedColumn(),
            )
            self.task = self.bar.add_task(
                "train", total=self.config.total_timesteps, completed=self.num_timesteps, rate="-", cr="-", ret="-"
            )
            self.bar.start()
            # Off a terminal (a background run's log) the bar shows only at the end: a line every few minutes.
            self.lines = LogProgress(self.bar.console, "train", self.config.total_timesteps, "env steps")
        if self.config.imitation.teacher is not None and self.num_timesteps == 0 and self.config.eval_every:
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
            self.lines.update(self.num_timesteps)
        return True

    def _on_rollout_start(self) -> None:
        # Between an update and the next rollout the whole run is in the model, the envs and the
        # generators: a checkpoint taken here resumes exactly (see save_training_state).
        if self.num_timesteps - self.last_checkpoint >= self.config.checkpoint_every:
            self.save_checkpoint()

    def _on_rollout_end(self) -> None:
        if self.coverage:
            self.logger.record("nbv/episode_coverage_ratio", float(np.mean(self.coverage[-100:])))
        elapsed = max(time.time() - self.started, 1e-9)
        self.logger.record("nbv/steps_per_second", (self.num_timesteps - self.started_step) / elapsed)
        if self.config.eval_every and self.num_timesteps - self.last_eval >= self.config.eval_every:
            self.evaluate()

    def save_checkpoint(self) -> None:
        self.last_checkpoint = self.num_timesteps
        checkpoints = self.out / "checkpoints"
        # A Ctrl-C or SIGTERM waits for the three writes: last.safetensors and last_state at different steps
        # would not resume.
        with interrupts_deferred():
            save_checkpoint(self.model, self.config, checkpoints / f"step_{self.num_timesteps:09d}{POLICY_SUFFIX}")
            save_training_state(self.model, {"last_checkpoint": self.last_checkpoint, "last_eval": self.last_eval},
                                checkpoints / LAST_STATE)  # fmt: skip
            save_checkpoint(self.model, self.config, checkpoints / LAST_CHECKPOINT)

    def evaluate(self) -> dict[str, float]:
        self.last_eval = self.num_timesteps
        plan = plan_evaluation(periodic_evaluation(self.config, LearnedPolicy(self.model.policy)))
        if self.eval_env is None:
            self.eval_env = plan_env(plan)  # built once: its kernels compile at the first evaluation only
        episodes, _ = run_plan_batches(plan, plan.batches, self.eval_env)
        summary = summarize(episodes)
        auc, fcr = summary["auc"]["mean"], summary["final_coverage"]["mean"]
        self.logger.record("eval/auc", auc)
        self.logger.record("eval/final_coverage", fcr)
        row = {"step": self.num_timesteps, "auc": auc, "final_coverage": fcr, "time_s": time.time() - self.started}
        path = self.out / EVAL_LOG
        new = not path.is_file()
        with open(path, "a", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=list(row))
            if new:
                writer.writeheader()
            writer.writerow(row)
        if auc > self.best_auc:
            self.best_auc = auc
            save_checkpoint(self.model, self.config, self.out / BEST_CHECKPOINT)
        self.last_row = row
        return row

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.stop()
