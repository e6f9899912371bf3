"""Training on the scenes of several datasets at once (``TrainConfig.train_sources``, ``SceneSources``)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from nbvtai.config import TrainConfig, from_dict
from nbvtai.data import Dataset, DatasetError, SceneSources
from nbvtai.geometry.sampling import voxelize
from nbvtai.workflows.train import training_env, training_scenes


@pytest.fixture(scope="module")
def shapes_dataset(tmp_path_factory, procedural_cli):
    """A second dataset folder: 3 random shapes, all in train."""
    out = tmp_path_factory.mktemp("sources") / "shapes"
    procedural_cli("shapes", out)
    return out


def test_sources_list_their_scenes_in_order_and_read_each_from_its_own_folder(nbv_dataset, shapes_dataset):
    houses, shapes = Dataset(nbv_dataset), Dataset(shapes_dataset)
    sources = SceneSources([f"{nbv_dataset}:train", f"{shapes_dataset}:train", f"{nbv_dataset}:val"])
    expected = houses.scenes("train") + shapes.scenes("train") + houses.scenes("val")
    assert sources.scenes() == expected and len(sources) == len(expected)
    for name in expected:
        holder = shapes if name.startswith("shape_") else houses
        assert sources.dataset_of(name).path == holder.path
        np.testing.assert_array_equal(sources.gt_points(name), holder.gt_points(name))
        np.testing.assert_array_equal(sources.load_mesh(name).vertices, holder.load_mesh(name).vertices)
        np.testing.assert_array_equal(sources.sdf(name)[0], holder.sdf(name)[0])


def test_sources_refuse_a_bad_source_a_scene_twice_and_mixed_ground_truths(nbv_dataset, shapes_dataset, tmp_path):
    with pytest.raises(DatasetError, match="DATASET:SPLIT"):
        SceneSources([str(nbv_dataset)])
    with pytest.raises(DatasetError, match="give at least one"):
        SceneSources([])
    with pytest.raises(DatasetError, match="'test' is empty or missing"):
        SceneSources([f"{shapes_dataset}:test"])
    with pytest.raises(DatasetError, match="is in both"):
        SceneSources([f"{nbv_dataset}:train", f"{nbv_dataset}:train"])
    visible = tmp_path / "visible"
    shutil.copytree(shapes_dataset, visible)
    manifest = json.loads((visible / "manifest.json").read_text())
    manifest["parameters"]["gt"] = "visible"
    (visible / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(DatasetError, match="mix ground truths") as error:
        SceneSources([f"{nbv_dataset}:train", f"{visible}:train"])
    assert f"{visible}:train (visible)" in str(error.value)


def test_train_scenes_counts_over_the_sources_in_order(nbv_dataset, shapes_dataset):
    sources = [f"{nbv_dataset}:train", f"{shapes_dataset}:train"]
    houses = Dataset(nbv_dataset).scenes("train")
    everything = houses + Dataset(shapes_dataset).scenes("train")
    config = TrainConfig(dataset=str(nbv_dataset), train_sources=tuple(sources))
    assert training_scenes(config) == everything
    config.train_scenes = len(houses) + 1  # every house and the first shape
    assert training_scenes(config) == houses + ["shape_random_0000"]
    config.train_scenes = len(everything) + 1
    with pytest.raises(ValueError, match=f"{shapes_dataset}:train has {len(everything)} scenes"):
        training_scenes(config)
    # Without sources: the dataset's train_split, as before.
    assert training_scenes(TrainConfig(dataset=str(nbv_dataset))) == houses


def test_the_training_env_flies_the_shapes_with_their_own_ground_truth(nbv_dataset, shapes_dataset, tiny_train_config):
    config = from_dict(
        TrainConfig,
        tiny_train_config(nbv_dataset, train_sources=[f"{nbv_dataset}:train", f"{shapes_dataset}:train"]),
    )
    vec = training_env(config)
    core = vec.venv.core
    assert core.scene_names == training_scenes(config)
    shape = core.scene_names.index("shape_random_0001")
    core.reset(seed=0, scene_ids=[shape, 0])
    # The coverage denominator of the shape is the count of its own GT voxels, read from its own folder.
    voxel_m = config.env.coverage.voxel_size_m
    expected = len(voxelize(Dataset(shapes_dataset).gt_points("shape_random_0001"), voxel_m))
    assert core.coverage.gt_voxel_counts[shape] == expected
    assert core.scene_bounds[shape] == pytest.approx(Dataset(shapes_dataset).load_mesh("shape_random_0001").bounds())
    vec.reset()
    actions = np.stack([vec.action_space.sample() for _ in range(vec.num_envs)])
    vec.step(actions)
