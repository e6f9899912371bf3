"""The ``nbv`` command line: Typer commands, each a thin call into the ``nbvtai`` library."""
