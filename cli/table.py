"""``nbv table``: the reports of ``nbv eval`` as one markdown table (see nbvtai.reporting.tables)."""

from __future__ import annotations

from pathlib import Path

import typer

from nbvtai.reporting.tables import COVERAGE_TARGET, FLIGHT_SPEED_M_S

from .app import EXIT_FAILED, app, console, fail

AT_VIEWS_HELP = (
    "Instead: coverage (%) and Chamfer L1 (m) after these numbers of views, comma-separated (Hestia's budgets: "
    "5,10,20); n/a beyond a report's T, and for the Chamfer of reports made before it was measured."
)
DRONES_HELP = (
    "Instead: reports of one budget flown by different numbers of drones (nbv eval --drones K): per report the "
    f"drones, AUC and FCR (%), the views and the flight time (s, at {FLIGHT_SPEED_M_S:g} m/s, the longest drone's "
    f"path) until {100 * COVERAGE_TARGET:g} % coverage (over the episodes that reach it, and how many do), and the "
    "flight time of all views."
)
AGAINST_HELP = (
    "Also compare with a record folder of reports (e.g. results/): print its table of the same policies, each "
    "mean AUC and FCR beside the record's, and the largest difference in points; exit 1 unless every report has "
    "a counterpart measured the same way and every difference lies within the tolerance."
)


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
    at_views: str = typer.Option(None, "--at-views", help=AT_VIEWS_HELP),
    drones: bool = typer.Option(False, "--drones", help=DRONES_HELP),
    against: Path = typer.Option(None, "--against", help=AGAINST_HELP),
) -> None:
    """Print a markdown table of reports: policy, AUC %, FCR %, Chamfer L1 (m), path (m); sorted by AUC.

    Given an experiment's table.json instead, print that experiment's table (variants in the file's order).
    With --by-category, print one metric per family or category instead (generalization to unseen ones).
    With --at-views, print coverage and Chamfer after those numbers of views instead.
    With --drones, print the cooperative-drones table instead.
    With --against, compare with a record's reports (nbvtai.reporting.compare)."""
    from nbvtai.files import write_text_atomically
    from nbvtai.reporting.reports import read_report
    from nbvtai.reporting.tables import (
        budget_table,
        category_table,
        drones_table,
        replace_readme_table,
        results_table,
    )

    if against is not None:
        if readme is not None or by_category is not None or at_views is not None or drones:
            raise fail(
                "--against compares the results table; it takes neither --readme, --by-category, --at-views nor "
                "--drones"
            )
        _compare_command(reports, against, mixed_gt)
        return
    if (by_category is not None) + (at_views is not None) + drones > 1:
        raise fail("give one of --by-category, --at-views or --drones")
    budgets = _budgets(at_views)
    try:
        experiment = _experiment_table(reports)
        if experiment is not None:
            if budgets is not None or drones:
                raise ValueError(
                    f"{reports[0]}: --at-views and --drones take reports of nbv eval, not an experiment's table"
                )
            from nbvtai.reporting.tables import readme_section

            table = readme_section(experiment)
        else:
            loaded, sources = [read_report(path) for path in reports], [str(path) for path in reports]
            if budgets is not None:
                table = budget_table(loaded, budgets, sources=sources, mixed_gt=mixed_gt)
            elif drones:
                table = drones_table(loaded, sources=sources, mixed_gt=mixed_gt)
            elif by_category is not None:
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


def _budgets(text: str | None) -> list[int] | None:
    """The view counts of ``--at-views`` (None without it)."""
    if text is None:
        return None
    try:
        budgets = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        budgets = []
    if not budgets or min(budgets) < 1:
        raise fail(f"--at-views takes view counts of at least 1 separated by commas (5,10,20), got {text!r}")
    return budgets


def _compare_command(reports: list[Path], record_folder: Path, mixed_gt: bool) -> None:
    """Print the reports' table, the record's table of the same policies, their means side by side and the
    verdict; exit 1 (EXIT_FAILED) when outside the tolerance or not comparable."""
    from nbvtai.reporting.compare import compare_with_record, difference_table, read_record, verdict
    from nbvtai.reporting.reports import read_report
    from nbvtai.reporting.tables import results_table

    try:
        loaded, sources = [read_report(path) for path in reports], [str(path) for path in reports]
        table = results_table(loaded, sources=sources, mixed_gt=mixed_gt)
        record, record_sources = read_record(record_folder)
        comparison = compare_with_record(loaded, record, sources, record_sources)
        record_table = (
            results_table(list(comparison.record_reports), mixed_gt=mixed_gt) if comparison.record_reports else None
        )
    except ValueError as error:
        raise fail(str(error)) from error
    typer.echo(table)
    typer.echo(f"\nthe record ({record_folder}):")
    typer.echo(record_table if record_table is not None else "(no report of these policies)")
    if comparison.differences:
        typer.echo("\n" + difference_table(comparison))
    typer.echo("")
    for problem in comparison.problems:
        typer.echo(problem)
    if comparison.not_rerun:
        typer.echo(f"in the record but not rerun: {', '.join(comparison.not_rerun)}")
    typer.echo(verdict(comparison))
    if not comparison.within_tolerance:
        raise typer.Exit(EXIT_FAILED)


def _experiment_table(paths: list[Path]) -> dict | None:
    """The data of an experiment's table.json when ``paths`` names one (and nothing else), else None."""
    import json

    from nbvtai.reporting.tables import is_table_data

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
