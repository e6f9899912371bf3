"""Atomic file writing: every file nbvtai writes appears complete or not at all; and what a record says of
how it was made (:func:`provenance`).

A writer writes to a temporary name in the destination's folder and renames it over the destination
(``os.replace``, atomic on POSIX and Windows); a failed write removes its temporary and leaves any
earlier file at the destination untouched, so a rerun after a crash finds either the old file or the
new one, never half of one.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import platform
import shlex
import subprocess
import sys
from collections.abc import Callable
from importlib.metadata import packages_distributions, version
from pathlib import Path
from typing import Any

import numpy as np

import nbvtai

PROVENANCE_PACKAGES = ("taichi", "torch", "numpy", "stable_baselines3", "open3d")
"""The packages (by import name) whose versions a record names, beside python and nbvtai."""


def write_atomically(path: str | Path, write: Callable[[Path], None]) -> Path:
    """Write ``path`` with ``write(tmp)`` to a temporary name beside it, then rename it into place.

    The temporary keeps ``path``'s suffix (writers such as ``np.save`` or ``savefig`` choose the format
    from it) and carries the process id, so that parallel workers never share one. The folder is created
    if missing. Returns ``path``.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}{path.suffix}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


def write_text_atomically(path: str | Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_atomically(path, lambda tmp: tmp.write_text(text, encoding="utf-8"))


def write_json_atomically(path: str | Path, data: Any, indent: int | None = 1) -> Path:
    """Write ``data`` as JSON to ``path`` atomically, flushed to disk before the rename."""

    def write(tmp: Path) -> None:
        with open(tmp, "w", encoding="utf-8") as handle:
            json.dump(data, handle, indent=indent)
            handle.flush()
            os.fsync(handle.fileno())

    return write_atomically(path, write)


def write_npz_atomically(path: str | Path, arrays: dict[str, Any]) -> Path:
    """Write ``arrays`` as a compressed ``.npz`` to ``path`` atomically, whatever ``path``'s suffix."""

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as handle:  # a handle: numpy would append .npz to a path without that suffix
            np.savez_compressed(handle, **arrays)

    return write_atomically(path, write)


def file_sha256(path: str | Path) -> str:
    """SHA-256 (hex) of a file's bytes, read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def provenance() -> dict[str, Any]:
    """How a record (a report, an experiment's table) was made, for the record to hold.

    ``commit``: the git commit of the nbvtai source that ran and ``dirty``: whether its tracked files differed
    from it (both None where nbvtai does not run from a git checkout or git is not installed); ``command``:
    the command line, ``sys.argv`` as run with the program's directory left out (``nbv eval --policy ...``);
    ``versions``: of python, nbvtai and :data:`PROVENANCE_PACKAGES` (None for one not installed), read from
    the installed distributions' metadata (nothing is imported: open3d's is ``open3d-cpu`` on Linux x86_64).
    """
    commit, dirty = source_commit()
    argv = [Path(sys.argv[0]).name, *sys.argv[1:]] if sys.argv and sys.argv[0] else list(sys.argv[1:])
    versions: dict[str, str | None] = {"python": platform.python_version(), "nbvtai": nbvtai.__version__}
    installed = packages_distributions()
    for package in PROVENANCE_PACKAGES:
        versions[package] = version(installed[package][0]) if package in installed else None
    return {"commit": commit, "dirty": dirty, "command": shlex.join(argv) or None, "versions": versions}


@functools.lru_cache(maxsize=1)
def source_sha256() -> str:
    """SHA-256 of nbvtai's Python source as imported (every ``.py`` file under the package, by relative path and
    content), asked once per process: part of an evaluation's key (``EvaluationPlan.key``), so that a
    report made by other code is made again, with or without a git checkout."""
    package = Path(nbvtai.__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


@functools.lru_cache(maxsize=1)
def source_commit() -> tuple[str | None, bool | None]:
    """(commit, dirty) of the git checkout the nbvtai package runs from, or (None, None) where there is none.

    Asked once per process (the code that runs is the code that was imported). A package installed inside
    some other repository (a virtual environment in a project's folder) is not that repository's code: the
    checkout must be the one whose ``nbvtai/`` folder this package is.
    """
    package = Path(nbvtai.__file__).resolve().parent

    def git(*args: str) -> str:
        # --no-optional-locks: status leaves the index alone, so it never blocks a git command running beside it.
        command = ["git", "--no-optional-locks", "-C", str(package), *args]
        return subprocess.run(command, capture_output=True, text=True, timeout=60, check=True).stdout.strip()

    try:
        if Path(git("rev-parse", "--show-toplevel")).resolve() / package.name != package:
            return None, None
        return git("rev-parse", "HEAD"), bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return None, None
