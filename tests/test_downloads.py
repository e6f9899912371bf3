"""The paper's datasets from a user's download: datasets/houses3k.yaml and datasets/omniobject3d_houses.yaml.

Stand-in folders with the archives' layout and file names hold small procedural houses exported as OBJ
(+y up, as Blender writes them and as OmniObject3D's scans are); the recipes must find them, put them into
the paper's splits, and turn and rescale them as the paper does.
"""

from __future__ import annotations

import dataclasses
import functools
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from cli.main import app
from nbvtai.data import Dataset, DatasetError, load_recipe, recipe_jobs, run_jobs
from nbvtai.geometry.procedural import TRAIN_FAMILIES, generate_building, house_specs

DATASETS = Path(__file__).parents[1] / "datasets"
HOUSES3K, OMNI = DATASETS / "houses3k.yaml", DATASETS / "omniobject3d_houses.yaml"
FAST = {"points": 600, "sampler": "blue-noise", "sdf_cell_m": 1.0, "voxel_m": 0.2}
"""Small preprocessing parameters for the runs here (the recipes' geometry settings are kept)."""


HOUSES = 3
"""Distinct stand-in houses; the files reuse them (generating a house takes seconds on a busy machine)."""


@functools.cache
def _house(seed: int):
    """One of :data:`HOUSES` small procedural houses (z up, metres)."""
    seed %= HOUSES
    return generate_building(house_specs(1, seed=seed, families=[TRAIN_FAMILIES[seed]])[0])


@functools.cache
def _y_up_obj(seed: int) -> str:
    """:func:`_house` as OBJ text, +y up, in centimetres (the recipes rescale it anyway)."""
    mesh = _house(seed)
    v = mesh.vertices * 100.0
    v = np.stack([v[:, 0], v[:, 2], -v[:, 1]], axis=1)  # z-up -> y-up: (x, y, z) -> (x, z, -y)
    lines = [f"v {x:.4f} {y:.4f} {z:.4f}" for x, y, z in v]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.triangles]
    return "\n".join(lines) + "\n"


def _houses3k_files(recipe) -> list[str]:
    """Every path the recipe expects, from its entries (the reference is the recipe's own list)."""
    paths = []
    for entry in recipe.files:
        first, last = entry.numbers
        paths += [entry.path.replace("{i}", str(n)) for n in range(first, last + 1)]
    return paths


@pytest.fixture(scope="module")
def houses3k_folder(tmp_path_factory) -> Path:
    """A full stand-in of the Houses3K layout (set A of all twelve batches, and a set B to be ignored).

    Most files are empty (finding them reads no mesh); the houses of the small run below are real OBJs.
    """
    root = tmp_path_factory.mktemp("Houses3K")
    for batch in range(1, 13):
        for texture_set in ("A", "B"):
            folder = root / f"BATCH_{batch}" / f"Set{texture_set}"
            folder.mkdir(parents=True)
            for house in range(1, 51):
                (folder / f"BAT{batch}_SET{texture_set}_HOUSE{house}.obj").touch()
    return root


def test_houses3k_recipe_gives_the_papers_splits(houses3k_folder):
    recipe = load_recipe(HOUSES3K)
    assert recipe.up_axis == "y" and recipe.size_m == (15.0, 15.0, 8.0)
    jobs = recipe_jobs(recipe, HOUSES3K, root=houses3k_folder)
    batches: dict[str, dict[int, list[int]]] = {"train": {}, "val": {}, "test": {}}
    for job in jobs:
        batch, texture_set, house = re.fullmatch(r"BAT(\d+)_SET([A-E])_HOUSE(\d+)", job.name).groups()
        assert texture_set == "A" and Path(job.path).name == f"{job.name}.obj"
        assert Path(job.path).parent == houses3k_folder / f"BATCH_{batch}" / "SetA"
        batches[job.split].setdefault(int(batch), []).append(int(house))
    assert {split: sum(map(len, b.values())) for split, b in batches.items()} == {"train": 256, "val": 32, "test": 50}
    # GenNBV's released code: set A of batches 1-5 and houses 1-6 of batch 11 train, batch 12 tests.
    assert batches["train"] == {**{b: list(range(1, 51)) for b in range(1, 6)}, 11: list(range(1, 7))}
    assert batches["test"] == {12: list(range(1, 51))}
    # val: held-out houses of a training batch, none of them a training or a test house.
    assert batches["val"] == {11: list(range(7, 39))}
    names = {split: {j.name for j in jobs if j.split == split} for split in batches}
    assert not names["val"] & names["train"] and not names["val"] & names["test"]


def test_houses3k_missing_folder_or_files_is_one_error_naming_what_was_expected(houses3k_folder, tmp_path):
    recipe = load_recipe(HOUSES3K)
    with pytest.raises(DatasetError) as error:
        recipe_jobs(recipe, HOUSES3K, root=tmp_path / "nothing")
    message = str(error.value)
    assert message.startswith(f"{tmp_path / 'nothing'}: no such folder")
    assert "BATCH_1/SetA/BAT1_SETA_HOUSE{1..50}.obj (train)" in message
    assert "BATCH_12/SetA/BAT12_SETA_HOUSE{1..50}.obj (test)" in message

    # A download of batch 1 alone, still in FBX, and a batch 12 missing two houses.
    partial = tmp_path / "partial"
    (partial / "BATCH_1" / "SetA").mkdir(parents=True)
    (partial / "BATCH_1" / "SetA" / "BAT1_SETA_HOUSE1.fbx").touch()
    shutil.copytree(houses3k_folder / "BATCH_12", partial / "BATCH_12")
    for house in (3, 50):
        (partial / "BATCH_12" / "SetA" / f"BAT12_SETA_HOUSE{house}.obj").unlink()
    with pytest.raises(DatasetError) as error:
        recipe_jobs(recipe, HOUSES3K, root=partial)
    message = str(error.value)
    assert "\n" not in message and message.startswith(f"{partial}: not the houses3k download")
    assert "expected BATCH_1/SetA/BAT1_SETA_HOUSE{1..50}.obj (train): found none (but BAT1_SETA_HOUSE1.fbx" in message
    assert "expected BATCH_2/SetA/BAT2_SETA_HOUSE{1..50}.obj (train): found none" in message
    assert "expected BATCH_11/SetA/BAT11_SETA_HOUSE{7..38}.obj (val): found none" in message
    expected_12 = "expected BATCH_12/SetA/BAT12_SETA_HOUSE{1..50}.obj (test): found 48 of 50, missing "
    assert expected_12 + "BATCH_12/SetA/BAT12_SETA_HOUSE3.obj, BATCH_12/SetA/BAT12_SETA_HOUSE50.obj" in message
    assert f"{partial} holds BATCH_1/, BATCH_12/" in message

    with pytest.raises(DatasetError, match="name its folder with --root"):
        recipe_jobs(recipe, HOUSES3K)


def test_cli_houses3k_missing_folder_exits_with_code_2(tmp_path):
    args = ["preprocess", "--recipe", str(HOUSES3K), "--root", str(tmp_path / "none"), "--out", str(tmp_path / "d")]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 2
    assert "no such folder" in result.output and "BAT1_SETA_HOUSE" in " ".join(result.output.split())
    result = CliRunner().invoke(app, ["preprocess", "--root", str(tmp_path), "--out", str(tmp_path / "d")])
    assert result.exit_code == 2 and "--root goes with --recipe" in result.output


def test_cli_builds_houses3k_splits_from_a_few_houses_per_batch(tmp_path):
    """One CLI run of the recipe, its entries cut to a few houses per batch, on real (stand-in) meshes."""
    document = yaml.safe_load(HOUSES3K.read_text())
    ranges = {"train": {b: [1, 1] for b in (1, 2, 3, 4, 5, 11)}, "val": {11: [2, 3]}, "test": {12: [1, 1]}}
    for entry in document["files"]:
        batch = int(re.match(r"BATCH_(\d+)/", entry["path"]).group(1))
        entry["numbers"] = ranges[entry["split"]][batch]
    recipe = tmp_path / "houses3k_small.yaml"
    recipe.write_text(yaml.safe_dump({**document, **FAST}))
    root = tmp_path / "Houses3K"
    small = load_recipe(recipe)
    for seed, path in enumerate(_houses3k_files(small)):
        (root / path).parent.mkdir(parents=True, exist_ok=True)
        (root / path).write_text(_y_up_obj(seed))
    out = tmp_path / "houses3k"
    result = CliRunner().invoke(
        app, ["preprocess", "--recipe", str(recipe), "--root", str(root), "--out", str(out), "--no-progress"]
    )
    assert result.exit_code == 0, result.output
    data = Dataset(out)
    assert data.manifest["splits"] == {
        "test": ["BAT12_SETA_HOUSE1"],
        "train": sorted(f"BAT{b}_SETA_HOUSE1" for b in (1, 2, 3, 4, 5, 11)),
        "val": ["BAT11_SETA_HOUSE2", "BAT11_SETA_HOUSE3"],
    }
    for name in data.scenes():
        low, high = data.load_mesh(name).bounds()
        extent = high - low
        # +y up turned to +z (base on the ground), rescaled into 15 x 15 x 8 m and touching the box.
        assert low[2] == pytest.approx(0.0, abs=1e-4) and np.all(extent <= np.array([15, 15, 8]) + 1e-3)
        assert np.any(np.isclose(extent, [15, 15, 8], atol=1e-3))


def test_omniobject3d_recipe_takes_the_house_category_into_test(tmp_path):
    root = tmp_path / "OmniObject3D" / "raw"
    scans = root / "raw_scans"
    originals = {}
    for seed, object_id in enumerate(("house_001", "house_017")):
        folder = scans / "house" / object_id / "Scan"
        folder.mkdir(parents=True)
        (folder / "Scan.obj").write_text(_y_up_obj(seed))
        (folder / "Scan.mtl").touch()
        originals[object_id] = _house(seed)
    (scans / "toy_car" / "toy_car_001" / "Scan").mkdir(parents=True)
    (scans / "toy_car" / "toy_car_001" / "Scan" / "Scan.obj").write_text(_y_up_obj(2))
    recipe = load_recipe(OMNI)
    assert recipe.up_axis == "y" and recipe.size_m == (15.0, 15.0, 8.0)
    jobs = recipe_jobs(recipe, OMNI, root=root)
    assert sorted((j.name, j.split) for j in jobs) == [("house_001", "test"), ("house_017", "test")]
    params = dataclasses.replace(recipe.params, **FAST)
    run_jobs(jobs, tmp_path / "omni", params, progress=False)
    data = Dataset(tmp_path / "omni")
    assert data.splits == ["test"]
    for name, original in originals.items():
        low, high = data.load_mesh(name).bounds()
        o_low, o_high = original.bounds()
        # The scan's +y became +z: the extents are the original z-up house's, scaled uniformly.
        ratio = (high - low) / (o_high - o_low)
        assert ratio == pytest.approx(np.full(3, ratio[0]), rel=1e-3), name

    with pytest.raises(DatasetError) as error:
        recipe_jobs(recipe, OMNI, root=root.parent)  # the folder above raw/
    message = str(error.value)
    assert "expected raw_scans/house/*/Scan/Scan.obj (test): found none" in message
    assert f"{root.parent} holds raw/" in message
