"""Inputs of a preprocessing run: mesh files found on disk, procedural houses, objects and random shapes, each a
:class:`SceneJob`."""

from __future__ import annotations

import glob
import hashlib
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from nbvtai.data.params import GENERATOR_VERSION, DatasetError
from nbvtai.data.splits import DEFAULT_SPLIT, hash_split, parse_split
from nbvtai.files import file_sha256
from nbvtai.geometry import procedural
from nbvtai.geometry.mesh import MESH_SUFFIXES


@dataclass(frozen=True)
class SceneJob:
    """One scene to preprocess: a mesh file, or a procedural house or object spec."""

    name: str
    split: str
    path: str | None = None
    spec: procedural.BuildingSpec | procedural.ObjectSpec | procedural.ShapeSpec | None = None

    @property
    def source(self) -> str:
        """The mesh file's path, or the generator's description of the house or object."""
        return self.path if self.path is not None else self.spec.source  # type: ignore[union-attr]

    def input_hash(self) -> str:
        """SHA-256 of the input file's bytes, or of the generator's spec and version (an object spec also
        carries the object generator's version, so a new one makes only object scenes stale)."""
        if self.path is not None:
            return file_sha256(self.path)
        return hashlib.sha256(f"{self.spec}|generator={GENERATOR_VERSION}".encode()).hexdigest()


def scene_name(text: str) -> str:
    """A scene (folder) name from a file's name: letters, digits, '-', '_' and '.'; anything else becomes '_'."""
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in text)


def is_scene_name(text: str) -> bool:
    """Whether ``text`` is a scene name :func:`scene_name` could give, other than '.' or '..': a plain folder name
    (no path separator), so that a dataset's folder joined with it stays inside the dataset."""
    return isinstance(text, str) and bool(text) and scene_name(text) == text and set(text) != {"."}


def find_mesh_files(inputs: Iterable[str | Path]) -> list[tuple[Path, Path]]:
    """Mesh files named by ``inputs`` (files, folders searched recursively, or globs), each with its root."""
    found: list[tuple[Path, Path]] = []
    for item in inputs:
        text = str(item)
        matches = [Path(m) for m in sorted(glob.glob(text, recursive=True))] if glob.has_magic(text) else [Path(text)]
        if not matches:
            raise DatasetError(f"{text}: no file matches")
        for path in matches:
            if path.is_dir():
                for file in sorted(path.rglob("*")):
                    if file.is_file() and file.suffix.lower() in MESH_SUFFIXES:
                        found.append((file, path))
            elif path.exists():
                found.append((path, path.parent))
            else:
                raise DatasetError(f"{path}: no such file or folder")
    return found


def file_jobs(inputs: Iterable[str | Path], split: str | None = DEFAULT_SPLIT, seed: int = 0) -> list[SceneJob]:
    """Jobs for mesh files; the split is a ``train/``, ``val/`` or ``test/`` folder on the path, else the hash."""
    fractions = parse_split(split) if split else {"train": 1.0}
    files = find_mesh_files(inputs)
    stems: dict[str, int] = {}
    for file, _ in files:
        stems[file.stem] = stems.get(file.stem, 0) + 1
    jobs, names = [], set()
    for file, root in files:
        name = file.stem
        if stems[name] > 1:  # the same stem in several folders: tell them apart by the path
            name = f"{name}_{hashlib.sha256(str(file.resolve()).encode()).hexdigest()[:8]}"
        name = scene_name(name)
        if name in names:
            continue
        names.add(name)
        parts = file.relative_to(root).parts[:-1] if file.is_relative_to(root) else ()
        parts = tuple(root.parts[-1:]) + tuple(parts)
        folder_split = next((p for p in reversed(parts) if p in ("train", "test", "val")), None)
        jobs.append(SceneJob(name, folder_split or hash_split(name, fractions, seed), path=str(file)))
    return jobs


PROCEDURAL_KINDS = ("houses", "objects", "shapes")
"""The procedural generators: houses (families of buildings), objects (categories of other shapes) and random
shapes (unions and differences of primitives, for training only)."""


def procedural_jobs(
    train: int, test: int, seed: int = 0, val: int = 0, kind: str = "houses", test_split: str = "test"
) -> list[SceneJob]:
    """Jobs for procedural houses or objects: ``train`` and ``val`` of the training families (categories),
    ``test`` of the unseen ones, in the split ``test_split``.

    The validation scenes are the specs that follow the training ones in the same round-robin over the
    training families, so they are new seeds of those families, and the first ``train`` specs (names and
    seeds) are the same whatever ``val`` is: adding a validation split to a dataset leaves its training
    and test scenes as they were. Houses and objects have names (``house_...``, ``object_...``) and seed
    streams of their own, so adding objects leaves every house as it was.

    Random shapes (``shape_random_...``) are for training only: ``train`` and ``val`` of them, never a test
    split (a shape has no family or category to hold out).
    """
    if kind == "shapes":
        if test:
            raise DatasetError(f"procedural shapes are for train and val only, not a test split (asked for {test})")
        drawn = procedural.shape_specs(train + val, seed)
        return [SceneJob(s.name, "train" if i < train else "val", spec=s) for i, s in enumerate(drawn)]
    if kind == "houses":
        specs, seen, unseen = procedural.house_specs, procedural.TRAIN_FAMILIES, procedural.TEST_FAMILIES
    elif kind == "objects":
        specs, seen, unseen = procedural.object_specs, procedural.TRAIN_CATEGORIES, procedural.TEST_CATEGORIES
    else:
        raise DatasetError(f"procedural kind {kind!r}: expected one of {', '.join(PROCEDURAL_KINDS)}")
    drawn = specs(train + val, seed, seen)
    jobs = [SceneJob(s.name, "train", spec=s) for s in drawn[:train]]
    jobs += [SceneJob(s.name, "val", spec=s) for s in drawn[train:]]
    jobs += [SceneJob(s.name, test_split, spec=s) for s in specs(test, seed, unseen)]
    return jobs
