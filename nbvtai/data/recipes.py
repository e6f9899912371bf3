"""Dataset recipes: a YAML file that names the inputs and the parameters of a dataset (``datasets/*.yaml``).

A recipe is loaded strictly by :func:`nbvtai.config.load_config`, as the configs are: a misspelt key is
a :class:`nbvtai.config.ConfigError` that names the key and the file. Every preprocessing parameter a
recipe leaves out is :class:`PreprocessParams`'s default.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from nbvtai.config import load_config
from nbvtai.data.inputs import file_jobs, procedural_jobs
from nbvtai.data.params import DatasetError, PreprocessParams
from nbvtai.data.pipeline import PreprocessReport, run_jobs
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
class Recipe(PreprocessParams):
    """A dataset recipe: the preprocessing parameters (inherited, with their defaults) and the inputs."""

    name: str = ""
    """Name of the dataset (default: the recipe file's stem)."""
    description: str = ""
    """One line on what the dataset holds."""
    procedural: ProceduralRecipe = field(default_factory=ProceduralRecipe)
    """Procedural buildings to generate (none by default)."""
    inputs: tuple[str, ...] = ()
    """Mesh files, folders or globs; relative paths from the recipe's folder."""
    split: str | None = DEFAULT_SPLIT
    """Split fractions of the mesh files (``train/``, ``val/`` and ``test/`` folders on a path take precedence)."""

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


def build_recipe(
    recipe_path: str | Path, out_dir: str | Path, workers: int = 1, strict: bool = False, progress: bool = True
) -> PreprocessReport:
    """Build (or complete) the dataset that a recipe describes in ``out_dir``."""
    recipe = load_recipe(recipe_path)
    params = recipe.params
    base = Path(recipe_path).parent
    inputs = [str(p) if Path(p).is_absolute() else str(base / p) for p in recipe.inputs]
    jobs = file_jobs(inputs, recipe.split, params.seed) if inputs else []
    jobs += procedural_jobs(recipe.procedural.train, recipe.procedural.test, params.seed, recipe.procedural.val)
    if not jobs:
        raise DatasetError(f"{recipe_path}: the recipe names no inputs and no procedural houses")
    extra = {"recipe": {"path": str(recipe_path), "name": recipe.name or Path(recipe_path).stem}}
    return run_jobs(jobs, out_dir, params, workers=workers, strict=strict, progress=progress, extra_manifest=extra)
