"""``nbv table``: the reports of ``nbv eval`` as one markdown table (see nbvtai.reporting.tables)."""

from __future__ import annotations

from pathlib import Path

import typer

from .app import EXIT_FAILED, app, console, fail


@app.command("table")
def table_command(
    reports: list[Path] = typer.Argument(
        ...,
        help="Report JSON files from nbv eval (e.g. results/*.json), or one experiment's table.json from nbv "
        "experiment (its settings line and table, the paper's figures beside).",
    ),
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
    by_category: str = typer.Option(
        None,
        "--by-category",
        help="Instead: one metric (auc or final_coverage, %) per house family or object category of the reports' "
        "scenes (from their names: house_chalet_0003 is a chalet; any other scene a column of its own), then all "
        "scenes; the reports must cover the same scenes.",
    ),
) -> None:
    """Print a markdown table of reports: policy, AUC %, FCR %, Chamfer L1 (m), path (m); sorted by AUC.

    Given an experiment's table.json instead, print that experiment's table (variants in the file's order).
    With --by-category, print one metric per family or category instead (generalization to unseen ones)."""
    from nbvtai.files import write_text_atomically
    from nbvtai.reporting.reports import read_report
    from nbvtai.reporting.tables import category_table, replace_readme_table, results_table

    try:
        experiment = _experiment_table(reports)
        if experiment is not None:
            from nbvtai.workflows.experiment import readme_section

            table = readme_section(experiment)
        else:
            loaded, sources = [read_report(path) for path in reports], [str(path) for path in reports]
            if by_category is not None:
                table = category_table(loaded, sources=sources, mixed_gt=mixed_gt, metric=by_category)
            else:
                table = results_table(loaded, sources=sources, mixed_gt=mixed_gt)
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


def _experiment_table(paths: list[Path]) -> dict | None:
    """The data of an experiment's table.json when ``paths`` names one (and nothing else), else None."""
    import json

    from nbvtai.workflows.experiment import is_table_data

    tables = []
    for path in paths:
        try:
            data = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue  # read_report names what is wrong with it
        if is_table_data(data):
            tables.append(path)
    if not tables:
        return None
    if len(paths) > 1:
        raise ValueError(f"{tables[0]}: an experiment's table.json is printed alone, not beside other files")
    return data
