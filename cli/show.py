"""``nbv show``: what the policy did in one episode of a report, as a picture."""

from __future__ import annotations

from pathlib import Path

import typer

from .app import app, console, fail


@app.command()
def show(
    report: Path = typer.Argument(..., help="Report JSON from nbv eval (one that records the poses of its views)."),
    scene: str = typer.Option(..., "--scene", help="The scene whose episode to draw (a scene of the report)."),
    out: Path = typer.Option(Path("trajectory.png"), "--out", help="Picture to write (PNG)."),
    seed: int = typer.Option(
        None, "--seed", help="The episode's seed, where the report ran several (default: the report's first)."
    ),
    dataset: Path = typer.Option(
        None, "--dataset", help="The report's dataset folder, where it has moved (default: the path in the report)."
    ),
) -> None:
    """Draw one episode of a report: the scene's mesh, the camera frusta of its views (numbered in order, with
    the path between them), the ground truth covered and missed at the end, beside its coverage curve.

    The episode's recorded poses are replayed with the report's env config on its dataset (or --dataset).

    The replay must give the report's coverage curve: a dataset changed since the report is refused.

    It builds one env: allow a minute for its kernels to compile on a CPU.
    """
    from nbvtai.data import DatasetError
    from nbvtai.reporting.reports import read_report
    from nbvtai.reporting.show import show_episode

    try:
        loaded = read_report(report)
    except ValueError as error:
        raise fail(str(error)) from error
    try:
        path, replay = show_episode(loaded, scene, out, seed=seed, dataset=dataset)
    except (DatasetError, ValueError, FileNotFoundError) as error:
        raise fail(f"{report}: {error}") from error
    console.print(
        f"{loaded['policy']} on {scene} (seed {replay.seed}): {len(replay.poses)} views, "
        f"{100 * replay.coverage_curve[-1]:.1f}% of the ground-truth voxels covered; wrote {path}"
    )
