"""Dataset folders: the preprocessing pipeline (``nbv preprocess``), recipes, splits, and a reader.

- :mod:`~nbvtai.data.params`: the folder format, the errors and :class:`PreprocessParams` (every default);
- :mod:`~nbvtai.data.splits`: split fractions and the hash split of a scene;
- :mod:`~nbvtai.data.inputs`: mesh files, procedural houses, objects and random shapes as scene jobs;
- :mod:`~nbvtai.data.downloads`: the files of a downloaded dataset (Houses3K, OmniObject3D) by split;
- :mod:`~nbvtai.data.scene`: one scene's folder, written atomically;
- :mod:`~nbvtai.data.pipeline`: all scenes in parallel, the manifest, :func:`preprocess`;
- :mod:`~nbvtai.data.recipes`: ``datasets/*.yaml``, loaded strictly;
- :mod:`~nbvtai.data.dataset`: :class:`Dataset`, the reader, and :class:`SceneSources`, several datasets' splits
  read as one training set.
"""

from nbvtai.data.dataset import Dataset, SceneSources, parse_source
from nbvtai.data.downloads import FileSet, download_jobs
from nbvtai.data.inputs import PROCEDURAL_KINDS, SceneJob, file_jobs, find_mesh_files, procedural_jobs
from nbvtai.data.params import (
    ARRAY_FILES,
    FORMAT_VERSION,
    GENERATOR_VERSION,
    SCENE_FILES,
    DatasetError,
    PreprocessError,
    PreprocessParams,
)
from nbvtai.data.pipeline import PreprocessReport, SceneRunner, local_scenes, preprocess, run_jobs, write_manifest
from nbvtai.data.recipes import (
    ObjectsRecipe,
    ProceduralRecipe,
    Recipe,
    ShapesRecipe,
    build_recipe,
    load_recipe,
    recipe_jobs,
)
from nbvtai.data.scene import SceneResult, array_file_sha256, process_scene, scene_is_complete
from nbvtai.data.splits import DEFAULT_SPLIT, hash_split, parse_split

__all__ = [
    "ARRAY_FILES",
    "DEFAULT_SPLIT",
    "FORMAT_VERSION",
    "GENERATOR_VERSION",
    "PROCEDURAL_KINDS",
    "SCENE_FILES",
    "Dataset",
    "DatasetError",
    "FileSet",
    "ObjectsRecipe",
    "PreprocessError",
    "PreprocessParams",
    "PreprocessReport",
    "ProceduralRecipe",
    "Recipe",
    "SceneJob",
    "ShapesRecipe",
    "SceneResult",
    "SceneRunner",
    "SceneSources",
    "array_file_sha256",
    "build_recipe",
    "download_jobs",
    "file_jobs",
    "find_mesh_files",
    "hash_split",
    "load_recipe",
    "local_scenes",
    "parse_source",
    "parse_split",
    "preprocess",
    "procedural_jobs",
    "process_scene",
    "recipe_jobs",
    "run_jobs",
    "scene_is_complete",
    "write_manifest",
]
