"""``nbv``: the command line of nbvtai. Each command parses its options and calls one library function."""

from __future__ import annotations

import platform
import sys

import typer
from rich.console import Console
from rich.table import Table

import nbvtai

app = typer.Typer(
    name="nbv",
    help="nbvtai: next-best-view active 3D reconstruction (GenNBV) on Taichi, on the CPU or the GPU.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_show_locals=False,
)
# Logs and pipes get a width that fits the report tables (rich assumes 80 columns off a terminal).
console = Console(width=None if sys.stdout.isatty() else 140)


def fail(message: str, code: int = 2) -> typer.Exit:
    """Print a one-line error (never wrapped, so it stays greppable) and return the Exit to raise."""
    console.print(f"[red]error:[/red] {message}", soft_wrap=True, highlight=False)
    return typer.Exit(code)


def _version_callback(value: bool) -> None:
    if value:
        console.print(f"nbvtai {nbvtai.__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: bool = typer.Option(
        False, "--version", callback=_version_callback, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    """nbvtai: next-best-view active 3D reconstruction (GenNBV) on Taichi, on the CPU or the GPU."""


@app.command()
def info(
    arch: str = typer.Option(
        "auto", help="Taichi arch to probe: auto, cpu, cuda or vulkan ($NBVTAI_ARCH overrides auto)."
    ),
) -> None:
    """Show versions of nbvtai and its engines, and the Taichi arch that `auto` would pick here."""
    from importlib.metadata import PackageNotFoundError, version

    from nbvtai import backend

    table = Table(title="nbvtai environment", show_header=True)
    table.add_column("component")
    table.add_column("version / value")
    table.add_row("nbvtai", nbvtai.__version__)
    table.add_row("python", platform.python_version())
    for package in ("taichi", "torch", "open3d-cpu", "open3d", "stable-baselines3", "gymnasium", "pettingzoo"):
        try:
            table.add_row(package, version(package))
        except PackageNotFoundError:
            continue
    try:
        chosen = backend.resolve_arch(arch)
    except backend.BackendError as error:
        console.print(f"[red]error:[/red] {error}")
        raise typer.Exit(2) from error
    table.add_row("taichi arch", chosen)
    console.print(table)


# Commands defined in their own modules register themselves on `app` when imported (one line each).
from cli import evaluate as _evaluate  # noqa: E402,F401
from cli import preprocess as _preprocess  # noqa: E402,F401
from cli import render as _render  # noqa: E402,F401
from cli import train as _train  # noqa: E402,F401

if __name__ == "__main__":
    # Run as a script the module is __main__, and the command modules registered on cli.main's app.
    from cli.main import app as registered_app

    registered_app()
