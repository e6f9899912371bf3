"""``nbv train``: PPO training of the GenNBV policy."""

from __future__ import annotations

from pathlib import Path

import typer

from .app import app, console, error_console, fail


@app.command("train")
def train_command(
    config: Path = typer.Option(
        ..., "--config", help="Training config YAML (configs/train_cpu.yaml, configs/train_paper.yaml)."
    ),
    out: Path = typer.Option(..., "--out", help="Run folder (checkpoints, logs, best.safetensors)."),
    resume: bool = typer.Option(
        False,
        "--resume",
        help="Continue from OUT/checkpoints/last.safetensors and last_state.json/.npz (episodes, random "
        "generators), exactly.",
    ),
    steps: int = typer.Option(None, "--steps", help="Override the config's total_timesteps (env steps)."),
    dataset: Path = typer.Option(None, "--dataset", help="Override the config's dataset folder."),
) -> None:
    """Train GenNBV with Stable-Baselines3's PPO on the batched environment; keep the best checkpoint by its AUC
    on the config's eval_split (val by default).

    A config with a ``scorer:`` section (configs/train_scorer_cpu.yaml) trains the learned view scorer instead:
    rounds of labelling every candidate view with its true coverage gain and fitting a ranking network (DAgger);
    the round with the best val AUC is OUT/best.safetensors.

    Checkpoints are weights-only (safetensors tensors, JSON and npz state): nothing in the run folder is unpickled.
    """
    from nbvtai.config import ConfigError, TrainConfig, is_scorer_config, load_config
    from nbvtai.data import DatasetError
    from nbvtai.workflows.journal import interrupt_exit_code, terminate_as_interrupt
    from nbvtai.workflows.run_state import LAST_CHECKPOINT
    from nbvtai.workflows.train import train

    try:
        if is_scorer_config(config):
            return train_scorer_command(config, out, resume, steps, dataset)
    except (ConfigError, DatasetError, ValueError, FileNotFoundError) as error:
        raise fail(str(error)) from error
    try:
        # A SIGTERM unwinds as Ctrl-C does: a checkpoint being written is finished first (interrupts_deferred).
        with terminate_as_interrupt():
            train_config = load_config(config, TrainConfig)
            if dataset is not None:
                train_config.dataset = str(dataset)
            summary = train(train_config, out, resume=resume, total_timesteps=steps)
    except (ConfigError, DatasetError, ValueError, FileNotFoundError, FileExistsError) as error:
        raise fail(str(error)) from error
    except KeyboardInterrupt as interrupt:  # Ctrl-C, or SIGTERM
        last = out / "checkpoints" / LAST_CHECKPOINT
        kept = f"{last} and its resume state are kept; --resume continues from them"
        if not last.is_file():
            kept = "no checkpoint was written yet; a rerun starts afresh"
        error_console.print(f"interrupted: {kept}", soft_wrap=True, highlight=False, markup=False)
        raise typer.Exit(interrupt_exit_code(interrupt)) from None
    final = summary["final_eval"]
    console.print(
        f"at {summary['steps']} steps ({summary['steps_this_run']} in this run, "
        f"{summary['steps_per_second']:.0f} steps/s); "
        f"{summary['eval_split']} AUC {100 * final['auc']:.1f}%, FCR {100 * final['final_coverage']:.1f}%; "
        f"checkpoints in {out}"
    )


def train_scorer_command(config: Path, out: Path, resume: bool, steps: int | None, dataset: Path | None) -> None:
    """``nbv train`` of a learned view scorer (``nbvtai.workflows.train_scorer``), with a progress bar per round."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from nbvtai.config import ScorerTrainConfig, load_config
    from nbvtai.workflows.train_scorer import train_scorer

    if steps is not None or dataset is not None:
        raise ValueError("--steps and --dataset are PPO options; a scorer's budget is its rounds and train_sources")
    settings = load_config(config, ScorerTrainConfig)
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=console, transient=True) as bar:  # fmt: skip
        tasks: dict[str, int] = {}

        def progress(task: str, done: int, total: int) -> None:
            if task not in tasks:
                tasks[task] = bar.add_task(task, total=total)
            bar.update(tasks[task], completed=done, total=total)

        log = train_scorer(settings, out, resume=resume, progress=progress)
    for entry in log["rounds"]:
        console.print(
            f"round {entry['round']}: {entry['states']} states ({entry['label_s']:.0f} s), fit {entry['fit_s']:.0f} s, "
            f"val AUC {entry['val_auc']:.2f}%, FCR {entry['val_fcr']:.2f}%"
        )
    console.print(f"best round {log['best_round']}: {out / 'best.safetensors'}")


@app.command("plot-training")
def plot_training_command(
    run: Path = typer.Argument(..., help="Run folder of nbv train."),
    out: Path = typer.Option(Path("training.png"), "--out", help="Picture to write (PNG)."),
) -> None:
    """Plot a training run's learning curves: returns, coverage, and the AUC / FCR of its periodic evaluations
    (on its eval_split) against env steps."""
    from nbvtai.reporting.plotting import plot_training

    try:
        path = plot_training(run, out)
    except ValueError as error:
        raise fail(str(error)) from error
    console.print(f"wrote {path}")


@app.command("plot-time-to-quality")
def plot_time_to_quality_command(
    runs: list[Path] = typer.Argument(..., help="Run folders of nbv train (each with its eval.csv)."),
    out: Path = typer.Option(Path("time_to_quality.png"), "--out", help="Picture to write (PNG)."),
    target_auc: float = typer.Option(
        None, "--target-auc", help="An AUC (%) to draw, and to print each run's wall minutes to."
    ),
    label: list[str] = typer.Option(
        None, "--label", help="A legend label per run, in order (default: the folders' names)."
    ),
) -> None:
    """Plot the periodic evaluations' AUC of several training runs against wall time (minutes), to compare two
    recipes timed in turn on one machine; with --target-auc, print when each run first reached it."""
    from nbvtai.reporting.plotting import minutes_to_auc, plot_time_to_quality

    try:
        path = plot_time_to_quality(runs, out, target_auc, label or None)
        if target_auc is not None:
            for run in runs:
                minutes = minutes_to_auc(run, target_auc)
                reached = "never" if minutes is None else f"after {minutes:.1f} min"
                console.print(f"{run}: {target_auc:.2f} % AUC {reached}")
    except ValueError as error:
        raise fail(str(error)) from error
    console.print(f"wrote {path}")


@app.command("export-policy")
def export_policy_command(
    checkpoint: Path = typer.Argument(..., help="A checkpoint of nbv train (e.g. RUN/best.safetensors)."),
    out: Path = typer.Option(
        ..., "--out", help="The policy file to write (.safetensors; its config goes beside it as .yaml)."
    ),
    trust_checkpoint: bool = typer.Option(
        False,
        "--trust-checkpoint",
        help="Allow CHECKPOINT to be an SB3 zip of an earlier version: loading one unpickles it, which can run "
        "any code, so only for a file you trust.",
    ),
) -> None:
    """Export a checkpoint for sharing: float16 policy tensors in safetensors (no optimizer state, nothing
    pickled, safe for anyone to load), with its training config beside it."""
    from nbvtai.workflows.train import export_policy

    try:
        path = export_policy(checkpoint, out, trust=trust_checkpoint)
    except (ValueError, FileNotFoundError) as error:
        raise fail(str(error)) from error
    console.print(f"wrote {path} ({path.stat().st_size / 1e6:.1f} MB) and {path.with_suffix('.yaml')}")
