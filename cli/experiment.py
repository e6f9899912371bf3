"""``nbv experiment``: train, evaluate and tabulate the variants of an experiment file (nbvtai.workflows.experiment)."""

from __future__ import annotations

from pathlib import Path

import typer

from nbvtai.workflows.scale_out import ADDRESS_HELP

from .app import app, console, fail


def _names(text: str | None, option: str) -> list[str] | None:
    if text is None:
        return None
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise fail(f"{option} takes names separated by commas, got {text!r}")
    return names


@app.command("experiment")
def experiment_command(
    file: Path = typer.Argument(..., help="Experiment YAML (configs/experiments/ablation.yaml, ...)."),
    out: Path = typer.Option(
        ...,
        "--out",
        help="Experiment folder: experiment.json, variants/NAME/ runs, table.md, table.json, coverage.png.",
    ),
    budget: int = typer.Option(
        None, "--budget", help="Train every variant for this many env steps (default: the base config's budget)."
    ),
    only: str = typer.Option(None, "--only", help="Run only these variants (names separated by commas)."),
    eval_config: Path = typer.Option(
        None, "--eval-config", help="Env config YAML of the evaluation instead of the file's."
    ),
    base: Path = typer.Option(
        None, "--base", help="Training config YAML to start every variant from instead of the file's."
    ),
    dataset: Path = typer.Option(
        None, "--dataset", help="Dataset folder of every variant instead of the base config's."
    ),
    splits: str = typer.Option(None, "--splits", help="Splits to evaluate instead of the file's (e.g. val,test)."),
    force: bool = typer.Option(
        False,
        "--force",
        help="Accept an OUT planned with another file, budget or evaluation: variants whose training settings changed "
        "are retrained from scratch (their run folders deleted), those whose budget alone changed continue.",
    ),
    ray: str | None = typer.Option(
        None, "--ray", help=ADDRESS_HELP + " Each variant a Ray task (OUT on a filesystem every node shares)."
    ),
    status: bool = typer.Option(
        False,
        "--status",
        help="Only say where each variant of OUT stands (its last checkpoint's env steps of its budget, and the AUC "
        "of each split it is evaluated on); nothing is trained or evaluated.",
    ),
) -> None:
    """Train each variant (a rerun skips finished ones and resumes a killed one), evaluate it on every split,
    and write the table (with the paper's figures beside it) and a coverage plot of all variants."""
    from nbvtai.config import ConfigError
    from nbvtai.data import DatasetError
    from nbvtai.reporting.tables import experiment_table
    from nbvtai.workflows.experiment import run_experiment
    from nbvtai.workflows.experiment_spec import load_experiment

    try:
        experiment = load_experiment(
            file, budget=budget, base=base, eval_config=eval_config, dataset=dataset, splits=_names(splits, "--splits")
        )
        if status:
            _print_status(experiment, out)
            return
        if ray is None:
            data = run_experiment(experiment, out, only=_names(only, "--only"), force=force, log=console.print)
        else:
            from nbvtai.workflows.scale_out import connect, run_experiment_on_ray

            connect(ray)
            data = run_experiment_on_ray(experiment, out, only=_names(only, "--only"), force=force, log=console.print)
    except (ConfigError, DatasetError, ValueError, FileNotFoundError, FileExistsError) as error:
        raise fail(str(error)) from error
    console.print(experiment_table(data), markup=False, highlight=False)
    console.print(f"wrote {out / 'table.md'}, {out / 'table.json'} and {out / 'coverage.png'}")


def _print_status(experiment, out: Path) -> None:
    """The table of :func:`nbvtai.workflows.experiment.variant_status`."""
    from rich.table import Table

    from nbvtai.workflows.experiment import variant_status

    table = Table(title=f"{experiment.name} in {out}")
    table.add_column("variant")
    table.add_column("env steps", justify="right")
    for split in experiment.eval.splits:
        table.add_column(f"{split} AUC %", justify="right")
    rows = variant_status(experiment, out)
    for row in rows:
        steps = "not started" if row["steps"] is None else f"{row['steps']:,} of {row['budget']:,}"
        if row["finished"]:
            steps += " (trained)"
        aucs = [
            "-" if auc is None else f"{100 * auc:.2f}" + ("" if row["current"][split] else " *")
            for split, auc in row["auc"].items()
        ]
        table.add_row(row["variant"], steps, *aucs)
    console.print(table)
    done = sum(all(row["current"].values()) for row in rows)
    console.print(f"{done} of {len(rows)} variants trained and evaluated on every split")
    if any(auc is not None and not row["current"][split] for row in rows for split, auc in row["auc"].items()):
        console.print("*: a report of another checkpoint, evaluation or nbvtai source; a run makes it again")


@app.command("plot-experiment")
def plot_experiment_command(
    table: Path = typer.Argument(..., help="An experiment's table.json (written by nbv experiment into its --out)."),
    out: Path = typer.Option(Path("experiment.png"), "--out", help="Picture to write (PNG)."),
    metric: str = typer.Option("auc", "--metric", help="auc or final_coverage."),
) -> None:
    """Plot each variant's mean AUC (or FCR) on every split of an experiment, the paper's figures beside, the
    variants along the x axis in the experiment file's order."""
    from nbvtai.reporting.plotting import plot_experiment

    try:
        path = plot_experiment(table, out, metric)
    except ValueError as error:
        raise fail(str(error)) from error
    console.print(f"wrote {path}")
