"""Atomic file writing: every file nbvtai writes appears complete or not at all.

A writer writes to a temporary name in the destination's folder and renames it over the destination
(``os.replace``, atomic on POSIX and Windows); a failed write removes its temporary and leaves any
earlier file at the destination untouched, so a rerun after a crash finds either the old file or the
new one, never half of one.
"""

from __future__ import annotations

import hashlib
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np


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
