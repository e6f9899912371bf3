"""``nbv eval`` and ``nbv plot-coverage``: the paper's evaluation protocol and its coverage plot."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

from nbvtai.policies.registry import planner_help
from nbvtai.workflows.progress import LogProgress
from nbvtai.workflows.scale_out import ADDRESS_HELP

from .app import app, console, error_console, fail


def _seeds(text: str | None) -> list[int] | None:
    if text is None:
        return None
    try:
        return [int(s) for s in text.split(",") if s.strip()]
    except ValueError as error:
        raise fail(f"--seeds takes integers separated by commas, got {text!r}") from error


def _policy_options(items: list[str]) -> dict:
    import yaml

    options = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip().isidentifier():
            raise fail(f"--policy-option takes KEY=VALUE with a keyword of the planner, got {item!r}")
        options[key.strip()] = yaml.safe_load(value)
    return options


def summary_table(reports: list[dict], title: str) -> Table:
    """A rich table of reports: AUC, FCR, Chamfer accuracy, path length, collisions (mean +- std)."""
    table = Table(title=title)
    for column in ("policy", "AUC %", "FCR %", "Chamfer L1 (m)", "path (m)", "collisions", "episodes"):
        table.add_column(column, justify="left" if column == "policy" else "right")
    for report in reports:
        s = report["summary"]

        def cell(key: str, scale: float = 1.0, digits: int = 2, s: dict = s) -> str:
            m, d = s[key]["mean"], s[key]["std"]
            if m is None or m != m:
                return "n/a"
            return f"{scale * m:.{digits}f} ± {scale * d:.{digits}f}"

        table.add_row(
            report["policy"],
            cell("auc", 100),
            cell("final_coverage", 100),
            cell("chamfer_l1_m", 1, 3),
            cell("path_length_m", 1, 1),
            cell("collisions", 1, 2),
            str(int(s["auc"]["count"])),
        )
    return table


EXPORT_HELP = (
    "Also write each episode's reconstruction to DIR/<scene>_seed<seed>/: points.ply (every depth point, with its "
    "view, drone and hit kind), trajectory.csv (view, drone, pose, coverage after the view) and occupancy.npz (the "
    "final grid). Not with --ray or --reuse; every batch runs again."
)
DRONES_HELP = (
    "K drones per scene sharing its map and the --views budget: each takes T / K views (T must be a multiple of "
    "K), kept env.drones.min_separation_m apart; the coverage curve has one value per view, a step's views in "
    "drone order. One drone with --export."
)
REUSE_HELP = (
    "Keep the report at --out if it was made by this same evaluation (the same policy or checkpoint content, "
    "dataset content, split, views, seeds, scenes, --num-envs, env config and nbvtai source) and evaluate "
    "nothing; a script's rerun then redoes only what changed."
)


@app.command("eval")
def eval_command(
    policy: str = typer.Option(
        None,
        "--policy",
        help=f"Baseline planner by name: {planner_help()}.",
    ),
    policy_option: list[str] = typer.Option(
        None,
        "--policy-option",
        help="KEY=VALUE, a keyword of the --policy planner (repeatable; values read as YAML), e.g. "
        "beam_width=64 or elevations=12; the report's policy name lists them.",
    ),
    checkpoint: Path = typer.Option(
        None,
        "--checkpoint",
        help="A trained policy (.safetensors from nbv export-policy or nbv train; an SB3 zip only with "
        "--trust-checkpoint).",
    ),
    dataset: Path = typer.Option(..., "--dataset", help="Dataset folder written by nbv preprocess."),
    split: str = typer.Option("test", "--split", help="Split to evaluate."),
    views: int = typer.Option(
        30, "--views", help="T: views per episode, the fixed first one included (30 houses, 20 objects)."
    ),
    out: Path = typer.Option(..., "--out", help="Report JSON (a CSV of the episodes is written beside it)."),
    seeds: str = typer.Option(
        None, "--seeds", help="Comma-separated seeds (default: 0-4 for stochastic planners, the random ones; else 0)."
    ),
    config: Path = typer.Option(None, "--config", help="Env config YAML (camera, grid, coverage voxel)."),
    num_envs: int = typer.Option(16, "--num-envs", help="Scenes evaluated at once."),
    scene_count: int = typer.Option(
        None, "--scenes", min=1, help="Evaluate only the first N scenes of the split (slow planners, quick checks)."
    ),
    trust_checkpoint: bool = typer.Option(
        False,
        "--trust-checkpoint",
        help="Allow --checkpoint to be an SB3 zip: loading one unpickles it, which can run any code, so only "
        "for a file you trust.",
    ),
    reuse: bool = typer.Option(False, "--reuse", help=REUSE_HELP),
    ray: str | None = typer.Option(
        None, "--ray", help=ADDRESS_HELP + " Ray actors evaluate batches of scenes; the report is the local one."
    ),
    ray_workers: int = typer.Option(
        None, "--ray-workers", help="With --ray: actors (default: one per GPU of the cluster, else one per CPU)."
    ),
    export: Path = typer.Option(None, "--export", help=EXPORT_HELP),
    drones: int = typer.Option(1, "--drones", min=1, help=DRONES_HELP),
) -> None:
    """Evaluate a baseline or a checkpoint on a dataset split: CR curves, AUC, FCR, accuracy, path length."""
    from nbvtai.data import Dataset, DatasetError
    from nbvtai.reporting.reports import read_report, write_report
    from nbvtai.workflows.evaluate import EvalSpec, LocalBatches, is_current, plan_evaluation, run_plan
    from nbvtai.workflows.journal import EvaluationJournal, interrupt_exit_code, terminate_as_interrupt

    if (policy is None) == (checkpoint is None):
        raise fail("give exactly one of --policy NAME or --checkpoint PATH")
    seed_list = _seeds(seeds)
    options = _policy_options(policy_option or [])
    if export is not None:
        if ray is not None or reuse:
            raise fail("--export writes the episodes' files here as they run: give it without --ray and --reuse")
        if drones > 1:
            raise fail("--export writes the views of one drone per scene: give it without --drones")
        try:
            export.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise fail(f"{export}: cannot create the export folder ({error.strerror or error})") from error
    # Finished batches are kept beside the report until it is written: a rerun after a crash, Ctrl-C or SIGTERM
    # runs only the rest, here as on Ray.
    journal = out.with_suffix(".batches")
    try:
        with terminate_as_interrupt():
            try:
                scenes = None
                if scene_count is not None:
                    scenes = tuple(Dataset(dataset).scenes(split)[:scene_count])
                spec = EvalSpec(
                    dataset=dataset, split=split, views=views, policy=policy or "", checkpoint=checkpoint,
                    policy_options=options, seeds=None if seed_list is None else tuple(seed_list), config=config,
                    num_envs=num_envs, scenes=scenes, trust=trust_checkpoint, drones=drones,
                )  # fmt: skip
                plan = plan_evaluation(spec)
                if reuse and out.is_file():
                    try:
                        kept = read_report(out)
                    except ValueError:
                        kept = None  # unreadable: evaluate again
                    if is_current(kept, plan):
                        console.print(f"{out}: up to date (made by this evaluation); nothing to evaluate")
                        return
                with Progress(
                    TextColumn("[bold]eval[/bold] {task.description}"),
                    BarColumn(),
                    MofNCompleteColumn(),
                    TimeElapsedColumn(),
                    TimeRemainingColumn(),
                    console=console,
                    transient=True,
                ) as bar:
                    # The name as text: a policy option's mapping has braces and brackets, which the column would
                    # read as fields and markup.
                    task = bar.add_task(escape(plan.name), total=len(plan.scenes) * len(plan.seeds))
                    runner = LocalBatches(journal) if export is None else LocalBatches(export=export)
                    if ray is not None:
                        from nbvtai.workflows.scale_out import RayBatches, connect

                        connect(ray)
                        runner = RayBatches(ray_workers, journal=journal)

                    lines = LogProgress(console, f"eval {plan.name}", len(plan.scenes) * len(plan.seeds), "episodes")

                    def on_batch(count: float) -> None:
                        bar.update(task, completed=round(bar.tasks[0].completed + count, 6))
                        lines.update(bar.tasks[0].completed)

                    report = run_plan(plan, on_batch, runner)
            except (DatasetError, ValueError, FileNotFoundError) as error:
                raise fail(str(error)) from error
            json_path, csv_path = write_report(report, out)
    except KeyboardInterrupt as interrupt:  # Ctrl-C, or SIGTERM (terminate_as_interrupt)
        error_console.print(
            f"interrupted: {EvaluationJournal.count_in(journal)} finished batches kept in {journal}; the same "
            "nbv eval again runs only the rest",
            soft_wrap=True, highlight=False, markup=False,
        )  # fmt: skip
        raise typer.Exit(interrupt_exit_code(interrupt)) from None
    if journal.is_dir():
        EvaluationJournal.remove_folder(journal)
    flown = "" if drones == 1 else f", {drones} drones"
    console.print(summary_table([report], f"{report['policy']} on {dataset.name}/{split}, T = {views}{flown}"))
    console.print(f"wrote {json_path} and {csv_path} ({report['wall_time_s']:.0f} s)")
    if export is not None:
        console.print(f"wrote the reconstructions of {len(report['episodes'])} episodes into {export}")


@app.command("plot-coverage")
def plot_coverage_command(
    reports: list[Path] = typer.Argument(..., help="Report JSON files from nbv eval."),
    out: Path = typer.Option(Path("coverage.png"), "--out", help="Picture to write (PNG)."),
    per_scene: bool = typer.Option(False, "--per-scene", help="Add one small panel per scene."),
    title: str = typer.Option(None, "--title", help="Title (default: dataset, split and camera)."),
    mixed_gt: bool = typer.Option(
        False,
        "--mixed-gt",
        help="Accept reports scored against different ground truths (nbv preprocess --gt); the legend names each "
        "curve's. Without it such reports are refused: their coverage is not comparable.",
    ),
) -> None:
    """Plot coverage ratio against views for one or more reports (mean and std band, AUC/FCR in the legend)."""
    from nbvtai.reporting.plotting import plot_coverage
    from nbvtai.reporting.reports import read_report

    try:
        loaded = [read_report(path) for path in reports]
        path = plot_coverage(loaded, out, per_scene=per_scene, title=title, mixed_gt=mixed_gt)
    except ValueError as error:
        raise fail(str(error)) from error
    console.print(summary_table(loaded, "coverage"))
    console.print(f"wrote {path}")
