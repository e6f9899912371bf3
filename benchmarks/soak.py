"""Resident memory over a long run: stepping a batch of envs with resets, then a training run.

An env step is one env's view: a ``VecEnv.step`` of N envs is N env steps, and a training's budget counts them
the same way (``total_timesteps``, all its envs together). Two phases:

1. ``--num-envs`` envs (64) at a small camera (32 x 32 depth) step under random actions for ``--env-steps``
   env steps (20,000); the episodes end after their views and the envs reset as SB3's VecEnv resets them.
2. A training (``nbvtai.workflows.train``, the orbit config of configs/train_cpu.yaml on the same small camera,
   8 envs, a small network) of ``--train-steps`` env steps (100,000).

Each phase prints the process's resident memory (RSS, ``VmRSS`` of /proc/self/status) every 1,000 env steps,
then its growth from the end of the first tenth (kernels compiled, buffers allocated) to the end, with PASS
below 5 % and FAIL above it. A leak shows there long before it would crash a run hours in.

Run: ``.venv/bin/python benchmarks/soak.py [--dataset data/default] [--env-steps 20000] [--train-steps 100000]``
(without a dataset folder a tiny procedural one is built in a temporary folder first; a phase of 0 steps is left
out).
"""

from __future__ import annotations

import argparse
import tempfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

GROWTH_LIMIT = 0.05
"""The largest RSS growth from the end of the first tenth of a phase to its end that passes."""
REPORT_EVERY = 1000
"""Env steps between two RSS lines."""
SOAK_CAMERA = {"depth_width": 32, "depth_height": 32, "gray_size": 16}
"""The small camera of both phases: memory, not speed, is measured."""


def rss_mb() -> float:
    """Resident memory of this process now (VmRSS), MB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024 / 1e6
    raise OSError("/proc/self/status has no VmRSS line")


class RssLog:
    """RSS samples of one phase, one per :data:`REPORT_EVERY` env steps, printed as they are taken."""

    def __init__(self, phase: str, total: int) -> None:
        self.phase, self.total = phase, total
        self.samples: list[tuple[int, float]] = []
        self.next_report = REPORT_EVERY

    def count(self, env_steps: int) -> None:
        """Called with the phase's env steps so far; prints a line at every multiple of REPORT_EVERY crossed."""
        if env_steps >= self.next_report:
            rss = rss_mb()
            self.samples.append((env_steps, rss))
            print(f"soak {self.phase}: {env_steps} env steps, RSS {rss:.1f} MB", flush=True)
            self.next_report = (env_steps // REPORT_EVERY + 1) * REPORT_EVERY

    def summary(self) -> bool:
        """Print the growth from the end of the first tenth to the end and whether it passes; return that."""
        if not self.samples:
            print(f"soak {self.phase}: fewer than {REPORT_EVERY} env steps, no growth measured")
            return True
        tenth = next((s for s in self.samples if s[0] >= self.total / 10), self.samples[0])
        last = self.samples[-1]
        growth = (last[1] - tenth[1]) / tenth[1]
        verdict = "PASS" if growth < GROWTH_LIMIT else "FAIL"
        print(f"soak {self.phase}: RSS {tenth[1]:.1f} MB at {tenth[0]} env steps (first tenth), {last[1]:.1f} MB "
              f"at {last[0]}: growth {100 * growth:+.2f} % (limit {100 * GROWTH_LIMIT:.0f} %) {verdict}")  # fmt: skip
        return verdict == "PASS"


def ensure_dataset(path: str | None) -> Path:
    """The dataset at ``path``, or a tiny procedural one built in a temporary folder."""
    if path and Path(path, "manifest.json").is_file():
        return Path(path)
    from nbvtai.data import PreprocessParams, procedural_jobs, run_jobs

    out = Path(tempfile.mkdtemp(prefix="nbv-soak-"))
    print(f"building a tiny dataset in {out}")
    run_jobs(procedural_jobs(8, 2, seed=0, val=2), out, PreprocessParams(points=4000, sampler="blue-noise"),
             progress=False)  # fmt: skip
    return out


def step_envs(dataset: Path, num_envs: int, env_steps: int) -> bool:
    """Phase 1: ``num_envs`` envs under random actions for ``env_steps`` env steps; True when RSS stays flat."""
    from nbvtai.envs import NBVVecEnv

    vec = NBVVecEnv(dataset, "train", num_envs=num_envs, seed=0, **SOAK_CAMERA)
    log = RssLog("envs", env_steps)
    rng = np.random.default_rng(0)
    low, high = vec.action_space.low, vec.action_space.high
    vec.reset()
    done_steps = 0
    while done_steps < env_steps:
        vec.step(rng.uniform(low, high, (vec.num_envs, *vec.action_space.shape)).astype(np.float32))
        done_steps += vec.num_envs
        log.count(done_steps)
    vec.close()
    return log.summary()


def counting_env_steps(vec_env_class: type, on_steps: Callable[[int], None]) -> Callable[[], None]:
    """Wrap ``vec_env_class.step_wait`` so that ``on_steps`` hears the env steps of every instance so far;
    returns the function that undoes it."""
    original = vec_env_class.step_wait
    counted = [0]

    def step_wait(self):
        result = original(self)
        counted[0] += self.num_envs
        on_steps(counted[0])
        return result

    vec_env_class.step_wait = step_wait
    return lambda: setattr(vec_env_class, "step_wait", original)


def train_run(dataset: Path, train_steps: int) -> bool:
    """Phase 2: a small CPU training of ``train_steps`` env steps in a temporary run folder; True when flat."""
    from nbvtai.config import TrainConfig, load_config, merge
    from nbvtai.envs.sb3 import NBVVecEnv
    from nbvtai.workflows.train import train

    root = Path(__file__).resolve().parent.parent
    config = merge(
        load_config(root / "configs" / "train_cpu.yaml", TrainConfig),
        {
            "dataset": str(dataset),
            "num_envs": 8,
            # Twice in the first tenth of a full run: the evaluation env and the checkpoint files are made before
            # it ends, so that the growth measured after it is what the run itself adds.
            "checkpoint_every": max(REPORT_EVERY, train_steps // 20),
            "eval_every": max(REPORT_EVERY, train_steps // 20),
            "eval_views": 4,
            "eval_scenes": 2,
            "env": {"camera": SOAK_CAMERA, "coverage": {"voxel_size_m": 0.4}, "episode": {"max_steps": 10}},
            "ppo": {"n_steps": 64, "batch_size": 128, "n_epochs": 1},
            "policy": {"embed_dim": 32, "head_layers": [32]},
        },
    )
    log = RssLog("train", train_steps)
    undo = counting_env_steps(NBVVecEnv, log.count)
    try:
        with tempfile.TemporaryDirectory(prefix="nbv-soak-run-") as out:
            train(config, out, progress=False, total_timesteps=train_steps)
    finally:
        undo()
    return log.summary()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", default="data/default")
    parser.add_argument("--num-envs", type=int, default=64)
    parser.add_argument("--env-steps", type=int, default=20_000, help="env steps of phase 1 (envs x steps)")
    parser.add_argument("--train-steps", type=int, default=100_000, help="env steps of the training (phase 2)")
    parser.add_argument("--arch", default="cpu")
    args = parser.parse_args()
    from nbvtai import backend

    print(f"Taichi arch: {backend.init(args.arch)}; host: {backend.host_description()}")
    dataset = ensure_dataset(args.dataset)
    passed = True
    if args.env_steps > 0:
        passed &= step_envs(dataset, args.num_envs, args.env_steps)
    if args.train_steps > 0:
        passed &= train_run(dataset, args.train_steps)
    print(f"soak: {'PASS' if passed else 'FAIL'}")


if __name__ == "__main__":
    main()
