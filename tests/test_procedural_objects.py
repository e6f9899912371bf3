"""Procedural objects (nbvtai.geometry.procedural.objects): categories, closed surfaces, splits, recipe, CLI."""

import dataclasses
import hashlib
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app
from nbvtai.data import Dataset, DatasetError, ObjectsRecipe, load_recipe, procedural_jobs, recipe_jobs
from nbvtai.geometry.mesh import BUILDING_SIZE_M
from nbvtai.geometry.procedural import (
    CATEGORIES,
    TEST_CATEGORIES,
    TRAIN_CATEGORIES,
    ObjectSpec,
    generate_object,
    object_specs,
)

SEEDS = 3
"""Objects checked per category (each generates in well under a second)."""
DEFAULT_RECIPE = Path(__file__).parents[1] / "datasets" / "default.yaml"


@cache
def _objects(category: str) -> tuple:
    return tuple(generate_object(spec) for spec in object_specs(SEEDS, seed=7, categories=[category]))


def _open3d_topology(mesh) -> tuple[bool, int, int]:
    """(edge- and vertex-manifold, closed and orientable; components; total genus) by Open3D, independently
    of the generator's own count."""
    import open3d as o3d

    o3 = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(mesh.vertices.astype(np.float64)), o3d.utility.Vector3iVector(mesh.triangles)
    )
    closed = o3.is_edge_manifold(allow_boundary_edges=False) and o3.is_vertex_manifold() and o3.is_orientable()
    clusters = np.asarray(o3.cluster_connected_triangles()[0])
    components = len(np.unique(clusters))
    euler = o3.euler_poincare_characteristic()
    return closed, components, (2 * components - euler) // 2


def _down_area_above(mesh, height_m: float) -> float:
    """Area (m^2) of the triangles that face down (normal z < -0.5) with their centroid above ``height_m``."""
    corners = mesh.triangle_vertices().astype(np.float64)
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    area = 0.5 * np.linalg.norm(cross, axis=1)
    down = cross[:, 2] / np.maximum(2.0 * area, 1e-12) < -0.5
    return float(area[down & (corners[:, :, 2].mean(axis=1) > height_m)].sum())


def test_object_categories_split_into_train_and_unseen_test():
    assert len(CATEGORIES) >= 8
    assert set(TRAIN_CATEGORIES).isdisjoint(TEST_CATEGORIES) and TEST_CATEGORIES
    assert set(TRAIN_CATEGORIES) | set(TEST_CATEGORIES) == set(CATEGORIES)


def test_object_generator_is_deterministic_per_seed_and_seeds_differ():
    for category in CATEGORIES:
        a, b = object_specs(2, seed=3, categories=[category])
        first, again, other = generate_object(a), generate_object(a), generate_object(b)
        assert first.content_hash() == again.content_hash() and first.info == again.info
        assert first.content_hash() != other.content_hash(), category
    assert object_specs(6, seed=3) == object_specs(6, seed=3)
    assert object_specs(6, seed=3) != object_specs(6, seed=4)


@pytest.mark.parametrize("category", list(CATEGORIES))
def test_every_object_is_closed_outward_and_in_the_building_box(category, back_face_hits):
    for mesh in _objects(category):
        closed, components, genus = _open3d_topology(mesh)
        assert closed, mesh.source
        assert (components, genus) == (mesh.info["components"], mesh.info["genus"]), mesh.source
        assert back_face_hits(mesh, min_found=0.05) < 1e-3  # outward, no hole, no interior face exposed
        lo, hi = mesh.bounds()
        assert abs(lo[2]) < 1e-6 and abs(lo[0] + hi[0]) < 1e-4 and abs(lo[1] + hi[1]) < 1e-4
        assert np.all(hi - lo <= np.array(BUILDING_SIZE_M) + 1e-4)
        assert np.allclose(mesh.info["bounds_m"], [lo, hi], atol=1e-3)
        assert mesh.info["category"] == category and mesh.source.startswith(f"procedural:objects/{category}/")
        assert len(np.unique(mesh.albedo.round(2))) >= 2  # parts apart in the grayscale views


def test_object_categories_differ_in_topology_and_shape():
    objects = {c: _objects(c) for c in CATEGORIES}

    def genus(category):
        return [m.info["genus"] for m in objects[category]]

    # Through-holes: every arch (spans over a footing), shelf lattice and ring has at least one.
    for category in ("arch", "shelving", "ring"):
        assert min(genus(category)) >= 1, category
    # One closed piece without holes: blobs (star-shaped), towers, terraces, canopies and shells.
    for category in ("blob", "tower", "terrace", "canopy", "shell"):
        assert genus(category) == [0] * SEEDS and all(m.info["components"] == 1 for m in objects[category]), category
    # Scattered boxes: several parts, not always one piece.
    boxes = object_specs(12, seed=7, categories=["boxes"])
    assert max(generate_object(s).info["components"] for s in boxes) >= 2

    def slenderness(mesh):  # height over the side of a square of the footprint's area (yaw-independent)
        points = mesh.vertices[:, :2].astype(np.float64)
        from scipy.spatial import ConvexHull

        return float(mesh.vertices[:, 2].max()) / np.sqrt(ConvexHull(points).volume)

    towers = [slenderness(m) for m in objects["tower"]]
    assert min(towers) > 1.25
    others = {c: np.mean([slenderness(m) for m in objects[c]]) for c in CATEGORIES if c != "tower"}
    assert np.mean(towers) > max(others.values()), others
    # Canopies: a large underside high up, most of what faces down; blobs curve (many triangles).
    for mesh in objects["canopy"]:
        assert _down_area_above(mesh, 2.0) > 5.0
    assert all(m.num_triangles > 1000 for m in objects["blob"])
    # Shells are hollow: their solid fills a small share of their bounding box.
    for mesh in objects["shell"]:
        corners = mesh.triangle_vertices().astype(np.float64)
        volume = np.einsum("ij,ij->i", corners[:, 0], np.cross(corners[:, 1], corners[:, 2])).sum() / 6.0
        lo, hi = mesh.bounds()
        assert 0.0 < volume < 0.35 * np.prod(hi - lo), mesh.source


def test_object_spec_names_sources_and_hash_carry_the_generator_version():
    spec = object_specs(1, seed=0, categories=["ring"])[0]
    assert spec.name == "object_ring_0000" and spec.source == f"procedural:objects/ring/seed={spec.seed}"
    job = procedural_jobs(0, 1, kind="objects")[0]
    newer = dataclasses.replace(job, spec=dataclasses.replace(job.spec, generator=job.spec.generator + 1))
    assert job.input_hash() != newer.input_hash()
    with pytest.raises(ValueError, match="unknown object categor"):
        object_specs(2, categories=["igloo"])
    with pytest.raises(ValueError, match="unknown object category"):
        generate_object(ObjectSpec("x", "igloo", 0))


def test_object_jobs_val_are_new_seeds_of_training_categories():
    jobs = procedural_jobs(14, 6, seed=0, val=7, kind="objects", test_split="test_objects")
    split = {s: [j for j in jobs if j.split == s] for s in ("train", "val", "test_objects")}
    assert {s: len(j) for s, j in split.items()} == {"train": 14, "val": 7, "test_objects": 6}
    assert {j.spec.category for j in split["train"]} == set(TRAIN_CATEGORIES)
    assert {j.spec.category for j in split["val"]} == set(TRAIN_CATEGORIES)
    assert {j.spec.category for j in split["test_objects"]} <= set(TEST_CATEGORIES)
    train_seeds = {j.spec.seed for j in split["train"]}
    assert not train_seeds & {j.spec.seed for j in split["val"]}
    assert not {j.name for j in split["train"]} & {j.name for j in split["val"]}
    # Adding val leaves the training objects as they were.
    assert [j.spec for j in procedural_jobs(14, 6, seed=0, kind="objects")[:14]] == [j.spec for j in split["train"]]
    with pytest.raises(DatasetError, match="procedural kind"):
        procedural_jobs(1, 0, kind="trees")


def test_default_recipe_adds_objects_and_leaves_every_house_as_it_was():
    recipe = load_recipe(DEFAULT_RECIPE)
    jobs = recipe_jobs(recipe, DEFAULT_RECIPE)
    counts = {}
    for job in jobs:
        kind = "object" if job.name.startswith("object_") else "house"
        counts[(job.split, kind)] = counts.get((job.split, kind), 0) + 1
    assert counts == {
        ("train", "house"): 256, ("val", "house"): 32, ("test", "house"): 50,
        ("train", "object"): 128, ("val", "object"): 16, ("test_objects", "object"): 50,
    }  # fmt: skip
    assert {j.spec.category for j in jobs if j.split == "test_objects"} == set(TEST_CATEGORIES)
    assert {j.spec.category for j in jobs if j.name.startswith("object_") and j.split != "test_objects"} == set(
        TRAIN_CATEGORIES
    )
    houses_only = recipe_jobs(dataclasses.replace(recipe, objects=ObjectsRecipe()), DEFAULT_RECIPE)
    houses = [j for j in jobs if j.name.startswith("house_")]
    assert houses == houses_only
    # The house jobs (names, splits, input hashes) as the recipe builds them with textures version 1: a change
    # here makes every house scene of an existing dataset stale, so it must be deliberate.
    digest = hashlib.sha256("".join(j.name + j.split + j.input_hash() for j in houses).encode()).hexdigest()
    assert digest == "ec73b8aa45f491a5e4aae7bbbe70f23df0f18a2fcf19d833aebfea465013db1c"


def test_recipe_objects_test_split_must_be_a_name(tmp_path):
    recipe = tmp_path / "r.yaml"
    recipe.write_text("objects: {train: 1, test: 1, test_split: 'a b'}\n")
    with pytest.raises(DatasetError, match="test_split"):
        recipe_jobs(load_recipe(recipe), recipe)


def test_cli_preprocess_procedural_objects(tmp_path, procedural_cli):
    out = tmp_path / "objects"
    procedural_cli("objects", out)
    data = Dataset(out)
    assert len(data.scenes()) == 3 and set(data.splits) == {"train", "test"}
    assert all(name.startswith("object_") for name in data.scenes())
    for name in data.scenes():
        meta = data.meta(name)
        unseen = meta["generator"]["category"] in TEST_CATEGORIES
        assert unseen == (meta["split"] == "test")
        assert {"category", "seed", "genus", "components", "variant"} <= set(meta["generator"])
        # Objects keep their generated size: the building box maps onto the default target box unscaled.
        assert meta["scale"] == pytest.approx(1.0)
    bad = CliRunner().invoke(app, ["preprocess", "--procedural", "trees", "--count", "1", "--out", str(out)])
    assert bad.exit_code == 2 and "'houses' or 'objects'" in bad.output
