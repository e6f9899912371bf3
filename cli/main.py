"""``nbv``: the command line of nbvtai. This module only gathers the commands, each in its own module.

Run it as ``nbv`` once installed, or as ``python -m cli.main`` from a checkout.
"""

from __future__ import annotations

# Importing a command module registers its commands on `app` (the order of the imports is that of --help).
from . import docs, evaluate, experiment, info, preprocess, render, show, table, train  # noqa: F401
from .app import app

__all__ = ["app"]

if __name__ == "__main__":
    app()
