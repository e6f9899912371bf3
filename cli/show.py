"""``nbv show``: what the policy did in one episode of a report, as a picture or an interactive 3-D page."""

from __future__ import annotations

from pathlib import Path

import typer

from .app import app, console, fail

HTML_HELP = "Write a self-contained interactive 3-D page (HTML, opens offline) instead of the PNG."
SEED_HELP = "The episode's seed, where the report ran several (default: the report's first)."
DATASET_HELP = "The report's dataset folder, where it has moved (default: the path in the report)."
EXPORT_HELP = (
    "One episode's folder of nbv eval --export (DIR/<scene>_seed<seed>) to show with --html, instead of a report "
    "and --scene: its point cloud by view, its frusta and path, and its coverage."
)


@app.command()
def show(
    reports: list[Path] = typer.Argument(
        None,
        help="Report JSON from nbv eval (one that records the poses of its views); several with --html, side by side.",
    ),
    scene: str = typer.Option(None, "--scene", help="The scene whose episode to draw (a scene of the report)."),
    out: Path = typer.Option(Path("trajectory.png"), "--out", help="Picture to write (PNG)."),
    html: Path = typer.Option(None, "--html", help=HTML_HELP),
    seed: int = typer.Option(None, "--seed", help=SEED_HELP),
    dataset: Path = typer.Option(None, "--dataset", help=DATASET_HELP),
    export: Path = typer.Option(None, "--export", help=EXPORT_HELP),
) -> None:
    """Draw one episode of a report: the scene's mesh, the camera frusta of its views (numbered in order, with
    the path between them), the ground truth covered and missed at the end, beside its coverage curve.

    With --html: one HTML file to turn with the mouse, with a slider over the views that colours the ground
    truth by the view that first covered it; several reports of the scene stand side by side under one camera.

    The episode's recorded poses are replayed with the report's env config on its dataset (or --dataset).

    The replay must give the report's coverage curve: a dataset changed since the report is refused.

    It builds one env per report: allow a minute for its kernels to compile on a CPU.

    With --export EPISODE_DIR --html OUT.html: the page of an episode's folder of nbv eval --export (no report,
    no env): its building hits coloured by the view that saw them, its frusta, path and coverage, and no mesh.
    """
    from nbvtai.data import DatasetError
    from nbvtai.reporting.reports import read_report

    if export is not None:
        given = {"a report": bool(reports), "--scene": scene is not None, "--seed": seed is not None,
                 "--dataset": dataset is not None}  # fmt: skip
        _show_export(export, html, mixed=[name for name, present in given.items() if present])
        return
    if not reports or scene is None:
        raise fail("give a report and --scene NAME, or --export EPISODE_DIR --html OUT.html")
    if html is None and len(reports) > 1:
        raise fail(f"--out draws one report, got {len(reports)}: give --html OUT.html to show them side by side")
    loaded = []
    for report in reports:
        try:
            loaded.append(read_report(report))
        except ValueError as error:
            raise fail(str(error)) from error
    names = ", ".join(map(str, reports))
    try:
        if html is None:
            from nbvtai.reporting.show import show_episode

            path, replay = show_episode(loaded[0], scene, out, seed=seed, dataset=dataset)
            replays = [replay]
        else:
            from nbvtai.reporting.viewer import show_episodes_html

            path, replays = show_episodes_html(loaded, scene, html, seed=seed, dataset=dataset)
    except (DatasetError, ValueError, FileNotFoundError) as error:
        raise fail(f"{names}: {error}") from error
    summaries = [
        f"{report['policy']} on {scene} (seed {replay.seed}): {len(replay.poses)} views, "
        f"{100 * replay.coverage_curve[-1]:.1f}% of the ground-truth voxels covered"
        for report, replay in zip(loaded, replays)
    ]
    if html is None:
        console.print(f"{summaries[0]}; wrote {path}")
    else:
        console.print("\n".join(summaries) + f"\nwrote {path} ({path.stat().st_size / 1e6:.1f} MB)")


def _show_export(folder: Path, html: Path | None, mixed: list[str]) -> None:
    """``nbv show --export FOLDER --html OUT``: write the page of one episode's export folder."""
    if mixed:
        raise fail(f"--export shows an episode's export folder on its own: drop {', '.join(mixed)}")
    if html is None:
        raise fail("--export writes the interactive page only: give --html OUT.html")
    from nbvtai.reporting.viewer import show_export_html

    try:
        path, data = show_export_html(folder, html)
    except (ValueError, OSError) as error:
        raise fail(str(error)) from error
    panel = data["panels"][0]
    console.print(
        f"{data['scene']} (seed {panel['seed']}): {panel['views']} views, {100 * panel['final_coverage']:.1f}% of "
        f"the ground-truth voxels covered; wrote {path} ({path.stat().st_size / 1e6:.1f} MB)"
    )
