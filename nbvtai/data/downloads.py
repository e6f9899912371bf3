"""Mesh files of a dataset the user downloaded (Houses3K, OmniObject3D), put into splits by a recipe's ``files``.

A recipe's ``files`` entry names one split's files by their path inside the download folder, either a
pattern filled with a range of numbers (``BATCH_1/SetA/BAT1_SETA_HOUSE{i}.obj`` for i = 1..50) or a glob
(``raw_scans/house/*/Scan/Scan.obj``). Every file an entry expects must be there: a missing or
mis-arranged download is one :class:`DatasetError` that names the folder, what the recipe expected
and what the folder holds, rather than a dataset with a silently different split.
"""

from __future__ import annotations

import glob
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from nbvtai.data.inputs import SceneJob, scene_name
from nbvtai.data.params import DatasetError
from nbvtai.geometry.mesh import MESH_SUFFIXES

NUMBER = "{i}"
"""The placeholder of a ``files`` path that each number of its range replaces."""
LISTED = 8
"""How many names an error lists of what a folder holds, or of the files that are missing."""


@dataclass(frozen=True)
class FileSet:
    """The mesh files of one split inside a download folder."""

    split: str
    """The split the files go to ('train', 'val', 'test')."""
    path: str
    """Path inside the download folder, '/'-separated: ``{i}`` is replaced by each number of ``numbers``;
    without ``numbers`` the path is a glob (``*`` matches within one name), which must match a file."""
    numbers: tuple[int, int] | None = None
    """First and last number, inclusive, put in for ``{i}``."""

    def expected(self) -> str:
        """What the entry expects, for messages: ``BATCH_1/SetA/BAT1_SETA_HOUSE{1..50}.obj``."""
        if self.numbers is None:
            return self.path
        first, last = self.numbers
        return self.path.replace(NUMBER, f"{{{first}..{last}}}")

    def check(self, source: str) -> None:
        """Raise DatasetError when the entry cannot name files: a ``{i}`` without numbers, or the reverse."""
        if (NUMBER in self.path) != (self.numbers is not None):
            raise DatasetError(f"{source}: files entry {self.path!r}: {NUMBER} and numbers go together")
        if self.numbers is not None and self.numbers[0] > self.numbers[1]:
            raise DatasetError(f"{source}: files entry {self.path!r}: numbers {list(self.numbers)} run backwards")
        if Path(self.path).is_absolute() or ".." in Path(self.path).parts:
            raise DatasetError(f"{source}: files entry {self.path!r} must be a path inside the download folder")
        if Path(self.path).suffix.lower() not in MESH_SUFFIXES:
            raise DatasetError(f"{source}: files entry {self.path!r} names no mesh format nbvtai reads")

    def find(self, root: Path) -> tuple[list[Path], list[str]]:
        """The files of the entry under ``root`` (sorted as the entry names them) and the expected paths missing."""
        if self.numbers is None:
            found = [Path(p) for p in sorted(glob.glob(str(Path(glob.escape(str(root))) / self.path)))]
            return found, [] if found or glob.has_magic(self.path) else [self.path]
        first, last = self.numbers
        paths = [self.path.replace(NUMBER, str(n)) for n in range(first, last + 1)]
        return [root / p for p in paths if (root / p).is_file()], [p for p in paths if not (root / p).is_file()]

    def name(self, file: Path, root: Path) -> str:
        """The scene name of one of the entry's files: the parts of its path that the pattern varies.

        ``BATCH_1/SetA/BAT1_SETA_HOUSE{i}.obj`` gives ``BAT1_SETA_HOUSE7``, ``raw_scans/house/*/Scan/Scan.obj``
        gives ``house_001``; a path that varies nowhere gives the file's stem.
        """
        parts = file.relative_to(root).parts
        varying = [i for i, part in enumerate(Path(self.path).parts) if NUMBER in part or glob.has_magic(part)]
        names = [Path(parts[i]).stem if i == len(parts) - 1 else parts[i] for i in varying] or [file.stem]
        return scene_name("_".join(names))


def _holds(folder: Path) -> str:
    """What ``folder`` holds, for messages: its first names, sorted, and how many there are."""
    names = sorted(p.name + "/" * p.is_dir() for p in folder.iterdir())
    if not names:
        return f"{folder} is empty"
    more = f" and {len(names) - LISTED} more" if len(names) > LISTED else ""
    return f"{folder} holds {', '.join(names[:LISTED])}{more}"


def _nearest_folder(root: Path, path: str) -> Path:
    """The deepest folder of ``path``'s fixed leading parts that exists under ``root``."""
    folder = root
    for part in Path(path).parts[:-1]:
        if NUMBER in part or glob.has_magic(part) or not (folder / part).is_dir():
            break
        folder = folder / part
    return folder


def _other_formats(root: Path, missing: str) -> list[str]:
    """Files beside a missing one with its name and another suffix (Houses3K ships FBX, for instance)."""
    expected = root / missing
    if not expected.parent.is_dir():
        return []
    return sorted(p.name for p in expected.parent.glob(glob.escape(expected.stem) + ".*") if p != expected)


def download_jobs(root: str | Path, files: Sequence[FileSet], dataset: str, source: str) -> list[SceneJob]:
    """The scene jobs of a recipe's ``files`` in the download folder ``root``.

    Args:
        root: the user's download folder (``~`` is expanded).
        files: the recipe's entries.
        dataset: the dataset's name, for messages ('houses3k').
        source: the recipe file, for messages.

    Raises:
        DatasetError: ``root`` is no folder, or an entry's files are missing; one message names the folder,
            every entry that is not complete (what it expected and what it found) and what the folders
            nearest to the missing files hold.
    """
    for entry in files:
        entry.check(source)
    folder = Path(root).expanduser()
    expected = "; ".join(f"{e.expected()} ({e.split})" for e in files)
    if not folder.is_dir():
        raise DatasetError(f"{folder}: no such folder; {source} expects the {dataset} download there: {expected}")
    jobs, problems, nearest = [], [], {}
    for entry in files:
        found, missing = entry.find(folder)
        if not missing and found:
            jobs += [SceneJob(entry.name(file, folder), entry.split, path=str(file)) for file in found]
            continue
        total = len(found) + len(missing)
        what = f"found {len(found)} of {total}" if found else "found none"
        if found:
            more = f" and {len(missing) - LISTED} more" if len(missing) > LISTED else ""
            what += f", missing {', '.join(missing[:LISTED])}{more}"
        others = _other_formats(folder, missing[0]) if missing else []
        if others:
            what += f" (but {', '.join(others[:LISTED])}: convert the meshes to OBJ, keeping their names)"
        problems.append(f"expected {entry.expected()} ({entry.split}): {what}")
        near = _nearest_folder(folder, entry.path)
        nearest.setdefault(near, _holds(near))
    if problems:
        raise DatasetError(
            f"{folder}: not the {dataset} download {source} expects: {'; '.join(problems)}; "
            f"what is there: {'; '.join(nearest.values())}"
        )
    return jobs
