"""``nbv docs``: the study pages and the README's tables rendered from the records (see nbvtai.reporting.docs)."""

from __future__ import annotations

from pathlib import Path

import typer

from .app import EXIT_FAILED, app, console, fail

CHECK_HELP = (
    "Render into memory only and compare: exit 1 listing every page that differs from its file (with a diff "
    "excerpt), 0 when all match."
)


@app.command("docs")
def docs_command(
    check: bool = typer.Option(False, "--check", help=CHECK_HELP),
    root: Path = typer.Option(
        Path("."), "--root", help="The repository root: templates in results/pages/, pages in docs/studies/."
    ),
) -> None:
    """Render every study page, results/pages/<study>.md -> docs/studies/<study>.md, and the README's generated
    tables from the records (reports, experiment tables, training logs)."""
    from nbvtai.reporting.docs import check_pages, write_pages

    try:
        if check:
            differences = check_pages(root)
        else:
            changed = write_pages(root)
    except OSError as error:
        raise fail(f"{error.filename}: cannot read or write ({error.strerror or error})", EXIT_FAILED) from error
    except ValueError as error:
        raise fail(str(error)) from error
    if not check:
        console.print(f"rendered the pages: {len(changed)} changed" + "".join(f"\n  {p}" for p in changed))
        return
    for page, excerpt in differences.items():
        typer.echo(f"{page} differs from what the records give:\n{excerpt}\n")
    if differences:
        raise fail(f"{len(differences)} page(s) differ from the records: run `nbv docs`", EXIT_FAILED)
    console.print("every page matches the records")
