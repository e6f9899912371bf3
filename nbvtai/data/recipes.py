"""Dataset recipes: a YAML file that names the inputs and the parameters of a dataset (``datasets/*.yaml``).

A recipe is loaded strictly by :func:`nbvtai.config.load_config`, as the configs are: a misspelt key is
a :class:`nbvtai.config.ConfigError` that names the key and the file. Every preprocessing parameter a
recipe leaves out is :class:`PreprocessParams`'s default.

Inputs come from four places: procedural houses (``procedural``), procedural objects of other shapes
(``objects``) and random shapes for training (``shapes``), mesh files split by folder or hash
(``inputs``, relative to the recipe's folder), and the files of a dataset the user downloaded
(``files``, relative to ``root``, the download folder, which ``nbv preprocess --root`` gives; see
:mod:`nbvtai.data.downloads`).
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from nbvtai.config import load_config
from nbvtai.data.downloads import FileSet, download_jobs
from nbvtai.data.inputs import SceneJob, file_jobs, procedural_jobs
from nbvtai.data.params import DatasetError, PreprocessParams
from nbvtai.data.pipeline import PreprocessReport, SceneRunner, run_jobs
from nbvtai.data.splits import DEFAULT_SPLIT


@dataclass(frozen=True)
class ProceduralRecipe:
    """Procedural buildings of a recipe."""

    kind: Literal["houses"] = "houses"
    """The generator: 'houses' (nbvtai.geometry.procedural)."""
    train: int = 0
    """Houses of the training families, in the train split."""
    val: int = 0
    """Further houses of the training families (seeds no training house has), in the val split."""
    test: int = 0
    """Houses of the unseen test families, in the test split."""


@dataclass(frozen=True)
class ObjectsRecipe:
    """Procedural objects of a recipe (nbvtai.geometry.procedural.objects): towers, arches, rings, ..."""

    train: int = 0
    """Objects of the training categories, in the train split."""
    val: int = 0
    """Further objects of the training categories (seeds no training object has), in the val split."""
    test: int = 0
    """Objects of the unseen test categories, in the split ``test_split``."""
    test_split: str = "test"
    """The split of the test objects: ``test`` joins them to the test houses; another name (the default
    dataset's ``test_objects``) keeps a second test set, evaluated with ``nbv eval --split NAME``."""


@dataclass(frozen=True)
class ShapesRecipe:
    """Random shapes of a recipe (nbvtai.geometry.procedural.shapes), for training only: no test split."""

    train: int = 0
    """Random shapes in the train split."""
    val: int = 0
    """Further random shapes (seeds no training shape has), in the val split."""


@dataclass(frozen=True)
class Recipe(PreprocessParams):
    """A dataset recipe: the preprocessing parameters (inherited, with their defaults) and the inputs."""

    name: str = ""
    """Name of the dataset (default: the recipe file's stem)."""
    description: str = ""
    """One line on what the dataset holds."""
    procedural: ProceduralRecipe = field(default_factory=ProceduralRecipe)
    """Procedural buildings to generate (none by default)."""
    objects: ObjectsRecipe = field(default_factory=ObjectsRecipe)
    """Procedural objects to generate (none by default)."""
    shapes: ShapesRecipe = field(default_factory=ShapesRecipe)
    """Random shapes to generate for train and val (none by default)."""
    inputs: tuple[str, ...] = ()
    """Mesh files, folders or globs; relative paths from the recipe's folder."""
    split: str | None = DEFAULT_SPLIT
    """Split fractions of the mesh files (``train/``, ``val/`` and ``test/`` folders on a path take precedence)."""
    root: str = ""
    """The download folder that ``files`` lie in; ``nbv preprocess --root`` overrides it (relative paths from
    the recipe's folder here, from the working directory on the command line)."""
    files: tuple[FileSet, ...] = ()
    """Mesh files of a downloaded dataset by split, found under ``root`` (see :mod:`nbvtai.data.downloads`)."""

    @property
    def params(self) -> PreprocessParams:
        """The preprocessing parameters alone."""
        return PreprocessParams(**{f.name: getattr(self, f.name) for f in dataclasses.fields(PreprocessParams)})


def load_recipe(path: str | Path) -> Recipe:
    """Read a dataset recipe (YAML) strictly.

    Raises:
        ConfigError: the file is unreadable or not YAML, or a key is unknown or of the wrong type.
    """
    return load_config(path, Recipe)


def recipe_jobs(recipe: Recipe, source: str | Path, root: str | Path | None = None) -> list[SceneJob]:
    """The scene jobs of a recipe loaded from the file ``source``; ``root`` overrides the recipe's ``root``.

    Raises:
        DatasetError: the recipe names no inputs; its ``files`` have no download folder, or the folder
            lacks some of them (the message names the folder, what was expected and what is there).
    """
    params = recipe.params
    base = Path(source).parent
    inputs = [str(p) if Path(p).is_absolute() else str(base / p) for p in recipe.inputs]
    jobs = file_jobs(inputs, recipe.split, params.seed) if inputs else []
    if recipe.files:
        name = recipe.name or Path(source).stem
        if root is None and not recipe.root:
            raise DatasetError(
                f"{source}: the recipe reads the files of your {name} download; name its folder with --root "
                f"(nbv preprocess --recipe {source} --root FOLDER --out DATASET)"
            )
        folder = Path(root) if root is not None else base / Path(recipe.root).expanduser()
        jobs += download_jobs(folder, recipe.files, name, str(source))
    jobs += procedural_jobs(recipe.procedural.train, recipe.procedural.test, params.seed, recipe.procedural.val)
    objects = recipe.objects
    if objects.test and not re.fullmatch(r"[A-Za-z0-9_-]+", objects.test_split):
        raise DatasetError(
            f"{source}: objects.test_split {objects.test_split!r} is not a split name (letters, digits, _ and -)"
        )
    jobs += procedural_jobs(objects.train, objects.test, params.seed, objects.val, "objects", objects.test_split)
    jobs += procedural_jobs(recipe.shapes.train, 0, params.seed, recipe.shapes.val, "shapes")
    if not jobs:
        raise DatasetError(f"{source}: the recipe names no inputs and no procedural houses or objects")
    return jobs


def build_recipe(
    recipe_path: str | Path,
    out_dir: str | Path,
    workers: int = 1,
    strict: bool = False,
    progress: bool = True,
    root: str | Path | None = None,
    scenes: SceneRunner | None = None,
) -> PreprocessReport:
    """Build (or complete) the dataset that a recipe describes in ``out_dir``.

    ``root`` is the download folder of a recipe with ``files`` (``nbv preprocess --root``); it overrides
    the recipe's ``root``. ``scenes`` runs the scenes elsewhere (see :func:`nbvtai.data.pipeline.run_jobs`).
    """
    recipe = load_recipe(recipe_path)
    jobs = recipe_jobs(recipe, recipe_path, root)
    extra = {"recipe": {"path": str(recipe_path), "name": recipe.name or Path(recipe_path).stem}}
    params = recipe.params
    return run_jobs(
        jobs, out_dir, params, workers=workers, strict=strict, progress=progress, extra_manifest=extra, scenes=scenes
    )
