"""``nbv table``: the reports of ``nbv eval`` as one markdown table (see nbvtai.tables)."""

from __future__ import annotations

from pathlib import Path

import typer

from .app import EXIT_FAILED, app, console, fail


@app.command("table")
def table_command(
    reports: list[Path] = typer.Argument(..., help="Report JSON files from nbv eval (e.g. results/*.json)."),
    readme: Path = typer.Option(
        None, "--readme", help="Also write the table into this file, between its two results-table markers."
    ),
    section: str = typer.Option(
        None,
        "--section",
        help="With --readme: write between the markers of this named table instead "
        "('<!-- generated table NAME: ...' and '<!-- end of the generated NAME table -->').",
    ),
    mixed_gt: bool = typer.Option(
        False,
        "--mixed-gt",
        help="Accept reports scored against different ground truths (nbv preprocess --gt); a GT column names each "
        "row's. Without it such reports are refused: their coverage is not comparable.",
    ),
) -> None:
    """Print a markdown table of reports: policy, AUC %, FCR %, Chamfer L1 (m), path (m); sorted by AUC."""
    from nbvtai.files import write_text_atomically
    from nbvtai.reports import read_report
    from nbvtai.tables import replace_readme_table, results_table

    try:
        table = results_table(
            [read_report(path) for path in reports], sources=[str(path) for path in reports], mixed_gt=mixed_gt
        )
        text = (
            None
            if readme is None
            else replace_readme_table(readme.read_text(encoding="utf-8"), table, str(readme), section)
        )
    except FileNotFoundError as error:
        raise fail(f"{readme}: no such file") from error
    except ValueError as error:
        raise fail(str(error)) from error
    typer.echo(table)
    if text is not None:
        try:
            write_text_atomically(readme, text)
        except OSError as error:
            raise fail(f"{readme}: cannot write ({error.strerror or error})", EXIT_FAILED) from error
        console.print(f"wrote the table into {readme}")
