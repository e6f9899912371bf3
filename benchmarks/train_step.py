"""Training throughput of ``nbv train`` against the simulator alone, with a breakdown per rollout.

In one process: (i) the env-only rate of a training preset's env (configs/train_cpu.yaml by default): random
actions through the same SB3 VecEnv (NBVVecEnv in a VecMonitor) that training steps; (ii) the training
rate of the real training loop (``nbvtai.workflows.train.train``, PPO's updates included) over a few rollouts, with
the periodic evaluations and checkpoints switched off (the final evaluation that ``train`` runs after
``learn`` is outside the timed rollouts). The first rollout and update are a warm-up and are not counted.
The ratio of the two is the figure of merit (the target is at least 75 %).

Compute bound: the convolution and matrix-product FLOPs of one minibatch's forward and backward pass
(``torch.utils.flop_counter``, on observations drawn from the env's space), times the minibatches the
timed updates ran (PPO's ``target_kl`` may end an update's epochs early), against this machine's dense
matrix-product rate in the extractor's precision (``torch.mm`` of up to 2048 x 2048, the same torch threads;
``policy.extractor_precision``): no implementation of the same network and PPO settings updates faster than
that, so it bounds the ratio from above. Both precisions' rates are printed, and whether the CPU has native
bfloat16 (without it, AVX2 only, bfloat16 is emulated and slower than float32).

Breakdown per rollout + update (wrappers around the training loop's own objects, timed with
``perf_counter``): the simulator's step (``BatchedNBVEnv.step``), the SB3 adapter around it
(observation flattening, infos, resets in ``NBVVecEnv.step_wait``), policy inference during the rollout
(actions, values and the truncated episodes' terminal values), buffer and observation handling
(numpy -> torch, ``RolloutBuffer.add``/``reset``/returns), and the PPO update split into minibatch
copies, forward (``evaluate_actions``), backward and the optimizer step (gradient clipping and losses in
"rest").

Several ``--config`` presets are measured in turn in one process and summed up in a last table per
network: its parameters, the update's GFLOP and seconds per rollout, the rollout's seconds and the training
rate. ``--experiment FILE`` measures the training configs of an experiment's variants instead, such as the
network sizes of ``configs/experiments/cpu_recipe.yaml``.

Run: ``PYTHONPATH=$PWD .venv/bin/python benchmarks/train_step.py [--dataset data/default] [--rollouts 3]
[--config configs/train_cpu.yaml ... | --experiment configs/experiments/cpu_recipe.yaml]`` (a couple of
minutes per preset on an idle 2-core machine at the default three timed rollouts).
The wrappers, ``torch.Tensor.backward``'s among them, stay in place until the process ends.
"""

from __future__ import annotations

import argparse
import functools
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


class Timers:
    """Seconds spent in wrapped callables, by name; nested wrappers each count their own time."""

    def __init__(self):
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self.enabled = True

    def wrap(self, owner, attr: str, name: str) -> None:
        """Replace ``owner.attr`` (a bound method or function) by a timed one that adds into ``name``."""
        original = getattr(owner, attr)

        @functools.wraps(original)
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                if self.enabled:
                    self.seconds[name] += time.perf_counter() - start
                    self.calls[name] += 1

        setattr(owner, attr, timed)

    def reset(self) -> None:
        self.seconds.clear()
        self.calls.clear()


def env_only_rate(config, steps: int, warmup: int = 5) -> float:
    """Env-steps/s of the training VecEnv under uniform random actions in [-1, 1]."""
    from stable_baselines3.common.vec_env import VecMonitor

    from nbvtai.envs.sb3 import NBVVecEnv

    vec = VecMonitor(
        NBVVecEnv(config.dataset, config.train_split, config.num_envs, config.num_drones, config.env, config.seed),
        info_keywords=("coverage_ratio",),
    )
    rng = np.random.default_rng(0)
    shape = (vec.num_envs,) + vec.action_space.shape
    vec.reset()
    for _ in range(warmup):  # kernels compile (or load from the offline cache) here
        vec.step(rng.uniform(-1, 1, shape).astype(np.float32))
    start = time.perf_counter()
    for _ in range(steps):
        vec.step(rng.uniform(-1, 1, shape).astype(np.float32))
    wall = time.perf_counter() - start
    vec.close()
    return steps * vec.num_envs / wall


def instrument(model, timers: Timers) -> None:
    """Wrap the parts of one PPO model's training loop that the breakdown names; the timers restart when
    the first (warm-up) update ends."""
    import torch
    from stable_baselines3.common import on_policy_algorithm

    vec = model.get_env().venv
    timers.wrap(vec.core, "step", "rollout: simulator (BatchedNBVEnv.step)")
    timers.wrap(vec, "step_wait", "step_wait")
    timers.wrap(model.policy, "forward", "rollout: policy inference")
    timers.wrap(model.policy, "predict_values", "rollout: policy inference")
    timers.wrap(on_policy_algorithm, "obs_as_tensor", "rollout: buffer + observations")
    timers.wrap(model.policy, "obs_to_tensor", "rollout: buffer + observations")
    buffer = model.rollout_buffer
    for attr in ("add", "reset", "compute_returns_and_advantage"):
        timers.wrap(buffer, attr, "rollout: buffer + observations")
    timers.wrap(buffer, "swap_and_flatten", "update: minibatch copies")
    timers.wrap(buffer, "_get_samples", "update: minibatch copies")
    timers.wrap(model.policy, "evaluate_actions", "update: forward")
    timers.wrap(model.policy.optimizer, "step", "update: optimizer step")
    timers.wrap(torch.Tensor, "backward", "update: backward")
    timers.wrap(model, "collect_rollouts", "rollout")
    timers.wrap(model, "train", "update")
    update = model.train
    updates = [0]

    def train_then_restart_after_warmup():
        update()
        updates[0] += 1
        if updates[0] == 1:
            timers.reset()

    model.train = train_then_restart_after_warmup


def minibatch_flops(policy, batch_size: int) -> float:
    """Convolution and matrix-product FLOPs of one PPO minibatch: ``evaluate_actions`` and the backward pass
    of its outputs, on ``batch_size`` observations and actions drawn from the policy's spaces."""
    import torch
    from torch.utils.flop_counter import FlopCounterMode

    spaces = policy.observation_space.spaces
    observations = {
        key: torch.as_tensor(np.stack([space.sample() for _ in range(batch_size)])).float()
        for key, space in spaces.items()
    }
    actions = torch.as_tensor(np.stack([policy.action_space.sample() for _ in range(batch_size)])).float()
    with FlopCounterMode(display=False) as counter:
        values, log_prob, entropy = policy.evaluate_actions(observations, actions)
        loss = values.sum() + log_prob.sum() + (0.0 if entropy is None else entropy.sum())
        loss.backward()
    policy.optimizer.zero_grad()
    return float(counter.get_total_flops())


def matmul_rate(dtype: str = "float32", size: int = 2048, seconds: float = 2.0) -> float:
    """This machine's dense matrix-product rate in FLOP/s in ``dtype`` (``torch.mm``, the current torch threads).

    Squares of ``size``, or smaller where one such product would take over half of ``seconds``: an
    AVX2-only CPU emulates bfloat16 and needs about a minute for one product of 2048 x 2048."""
    import torch

    def square(n: int) -> torch.Tensor:
        return torch.randn(n, n).to(getattr(torch, dtype))

    probe = square(256)
    torch.mm(probe, probe)  # warm-up
    start = time.perf_counter()
    torch.mm(probe, probe)
    # A product's time grows as the cube of its side.
    fitting = int(256 * (seconds / 2 / max(time.perf_counter() - start, 1e-9)) ** (1 / 3))
    size = max(256, min(size, fitting))
    a, b = square(size), square(size)
    torch.mm(a, b)  # warm-up
    products, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        torch.mm(a, b)
        products += 1
    return products * 2.0 * size**3 / (time.perf_counter() - start)


def training_rate(config, rollouts: int) -> tuple[float, dict[str, float], dict]:
    """Env-steps/s of ``nbvtai.workflows.train.train`` over ``rollouts`` timed rollouts + updates after one warm-up,
    the breakdown in seconds per rollout + update, and the compute bound's inputs (``minibatches`` per
    update, ``minibatch_flops``)."""
    import nbvtai.workflows.train as training

    steps_per_rollout = config.ppo.n_steps * config.num_envs * config.num_drones
    config.total_timesteps = (rollouts + 1) * steps_per_rollout
    timers = Timers()
    make_model = training.make_model

    models = []

    def make_instrumented_model(config, vec_env):
        model = make_model(config, vec_env)
        instrument(model, timers)
        models.append(model)
        return model

    training.make_model = make_instrumented_model
    try:
        with tempfile.TemporaryDirectory(prefix="nbv-train-bench-") as run:
            training.train(config, Path(run) / "run", progress=False)
    finally:
        training.make_model = make_model
    timers.enabled = False  # the FLOP count's own forward and backward pass is not the training loop's
    compute = {
        "minibatches": timers.calls["update: forward"] / rollouts,
        "minibatch_flops": minibatch_flops(models[0].policy, config.ppo.batch_size),
        "parameters": sum(parameter.numel() for parameter in models[0].policy.parameters()),
    }
    seconds = {name: value / rollouts for name, value in timers.seconds.items()}
    cycle = seconds["rollout"] + seconds["update"]
    # The adapter is step_wait less the simulator's step inside it.
    seconds["rollout: SB3 adapter (NBVVecEnv.step_wait)"] = (
        seconds.pop("step_wait") - seconds["rollout: simulator (BatchedNBVEnv.step)"]
    )
    for stage, rest in (
        ("rollout", "callbacks, action clipping, episode infos"),
        ("update", "losses, clipping, logging"),
    ):
        named = sum(value for name, value in seconds.items() if name.startswith(f"{stage}:"))
        seconds[f"{stage}: rest ({rest})"] = seconds.pop(stage) - named
    return steps_per_rollout / cycle, seconds, compute


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--config", nargs="+", default=[str(ROOT / "configs" / "train_cpu.yaml")],
        help="training presets, measured in turn in this process (a network variant against the shipped one)",
    )  # fmt: skip
    parser.add_argument(
        "--experiment", type=Path, default=None,
        help="an experiment file: measure each of its variants' training configs instead of --config",
    )  # fmt: skip
    parser.add_argument("--dataset", default="data/default")
    parser.add_argument("--rollouts", type=int, default=3, help="timed rollouts (after one warm-up)")
    parser.add_argument("--env-steps", type=int, default=64, help="VecEnv steps of the env-only rate")
    args = parser.parse_args()

    # nbvtai.backend first, as in ``nbv train``: it sets torch's OpenMP wait policy, which torch reads
    # when it loads.
    from nbvtai import backend  # isort: skip

    from nbvtai.config import TrainConfig, load_config
    from nbvtai.policies.precision import EXTRACTOR_PRECISIONS

    if args.experiment is None:
        presets = {Path(path).name: load_config(path, TrainConfig) for path in args.config}
    else:
        from nbvtai.workflows.experiment_spec import load_experiment

        presets = {variant.name: variant.config for variant in load_experiment(args.experiment).variants}
    print(f"Taichi arch: {backend.init(next(iter(presets.values())).env.arch)}; host: {backend.host_description()}")
    rates = {dtype: matmul_rate(dtype) for dtype in EXTRACTOR_PRECISIONS}
    summary = [measure(name, config, args, rates) for name, config in presets.items()]
    if len(summary) > 1:
        print("\nper network (the same rollouts of the same env):")
        print(
            f"{'preset':32s} {'parameters':>11s} {'GFLOP/update':>13s} {'update s':>9s} {'rollout s':>10s} "
            f"{'env-steps/s':>12s}"
        )
        for row in summary:
            print(
                f"{row['preset']:32s} {row['parameters']:>11,d} {row['update_gflop']:>13.0f} {row['update_s']:>9.2f} "
                f"{row['rollout_s']:>10.2f} {row['rate']:>12.1f}"
            )


def measure(name: str, config, args, rates: dict[str, float]) -> dict:
    """Measure one preset and print its block; returns its row of the per-network summary."""
    import torch

    from nbvtai.policies.precision import native_bfloat16

    config.dataset = args.dataset
    config.eval_every = 0
    config.eval_scenes = min(2, config.num_envs)  # train()'s final evaluation, outside the timing
    config.checkpoint_every = 10**12
    cam, ppo, net = config.env.camera, config.ppo, config.policy
    print(f"--- {name}")
    print(f"preset {name}: {config.num_envs} envs x {config.num_drones} drones, "
          f"{cam.depth_width} x {cam.depth_height} depth, {config.env.action.kind} action, n_steps {ppo.n_steps}, "
          f"batch {ppo.batch_size}, {ppo.n_epochs} epochs, extractor in {net.extractor_precision}, network "
          f"{net.network} (grid channels {tuple(net.grid_channels)}, gray channels {tuple(net.gray_channels)}, "
          f"embedding {net.embed_dim})"
          )  # fmt: skip

    env_rate = env_only_rate(config, args.env_steps)
    train_rate, seconds, compute = training_rate(config, args.rollouts)
    # The extractor holds nearly all of the FLOPs: at its precision's rate the bound stays an upper bound.
    precision = net.extractor_precision
    peak = rates[precision]
    steps = ppo.n_steps * config.num_envs * config.num_drones
    cycle = steps / train_rate
    print(f"\nenv only (random actions, same VecEnv): {env_rate:8.1f} env-steps/s")
    print(
        f"training (workflows.train, PPO updates):   {train_rate:8.1f} env-steps/s over {args.rollouts} rollouts "
        f"of {steps} steps (torch threads {torch.get_num_threads()}, interop {torch.get_num_interop_threads()})"
    )
    print(f"ratio training / env only:              {100 * train_rate / env_rate:8.1f} %  (target >= 75 %)")
    # The best case: the env-only rollout (inference free) followed by an update at the matmul rate.
    update_flops = compute["minibatches"] * compute["minibatch_flops"]
    bound_s, env_rollout_s = update_flops / peak, steps / env_rate
    measured_s = seconds["update: forward"] + seconds["update: backward"]
    print(
        f"compute bound:                          {100 * env_rollout_s / (env_rollout_s + bound_s):8.1f} %  at most: "
        f"{update_flops / 1e9:.0f} GFLOP per update ({compute['minibatches']:.0f} minibatches of {ppo.batch_size}, "
        f"{compute['minibatch_flops'] / 1e9:.2f} GFLOP each forward + backward) take at least {bound_s:.2f} s at "
        f"this machine's {peak / 1e9:.0f} GFLOP/s of dense {precision} matrix products (measured: {measured_s:.2f} s "
        f"forward + backward), after an env-only rollout of {env_rollout_s:.2f} s"
    )
    print(
        "dense matrix products:                  "
        + ", ".join(f"{dtype} {rate / 1e9:.3g} GFLOP/s" for dtype, rate in rates.items())
        + f" (native bfloat16: {'yes' if native_bfloat16('cpu') else 'no, emulated'})"
    )
    print(f"\nper rollout + update ({cycle:.2f} s):")
    for stage in sorted(seconds, key=lambda n: (not n.startswith("rollout"), n)):
        print(f"  {stage:55s} {seconds[stage]:7.2f} s  {100 * seconds[stage] / cycle:5.1f} %")
    update_s = sum(value for name, value in seconds.items() if name.startswith("update"))
    return {
        "preset": name,
        "parameters": compute["parameters"],
        "update_gflop": update_flops / 1e9,
        "update_s": update_s,
        "rollout_s": cycle - update_s,
        "rate": train_rate,
    }


if __name__ == "__main__":
    main()
