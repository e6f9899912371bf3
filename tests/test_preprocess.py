import inspect
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app
from nbvtai.config import ConfigError
from nbvtai.data import (
    DEFAULT_SPLIT,
    Dataset,
    DatasetError,
    PreprocessError,
    PreprocessParams,
    file_jobs,
    hash_split,
    load_recipe,
    parse_split,
    preprocess,
    procedural_jobs,
    run_jobs,
)
from nbvtai.geometry.procedural import TEST_FAMILIES, TRAIN_FAMILIES, generate_building, house_specs
from nbvtai.geometry.sampling import surface_distance

FAST = dict(points=2000, sampler="blue-noise", sdf_cell=1.0, progress=False)


def _write_obj(path: Path, family: str = "cottage", seed: int = 0, up_axis: str = "z") -> None:
    mesh = generate_building(house_specs(1, seed=seed, families=[family])[0])
    v = mesh.vertices * 0.1  # a model in decimetres: the pipeline rescales it anyway
    if up_axis == "y":
        v = np.stack([v[:, 0], v[:, 2], -v[:, 1]], axis=1)
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in mesh.triangles]
    path.write_text("\n".join(lines) + "\n")


@pytest.fixture(scope="module")
def mesh_folder(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("meshes")
    (root / "train").mkdir()
    (root / "test").mkdir()
    _write_obj(root / "train" / "a.obj", "cottage", 0)
    _write_obj(root / "train" / "b.obj", "modern", 1, up_axis="y")
    _write_obj(root / "test" / "c.obj", "manor", 2)
    (root / "train" / "broken.obj").write_text("v 0 0 0\nv 0 0 0\nv 0 0 0\nf 1 2 3\n")
    return root


@pytest.fixture(scope="module")
def built(mesh_folder, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("dataset")
    preprocess([mesh_folder], out, up_axis="z", **FAST)
    return out


def test_preprocess_splits_from_folders_and_reports_bad_meshes(built):
    manifest = json.loads((built / "manifest.json").read_text())
    assert manifest["splits"] == {"test": ["c"], "train": ["a", "b"]}
    assert [f["name"] for f in manifest["failed"]] == ["broken"]
    assert "broken.obj" in manifest["failed"][0]["reason"]
    assert manifest["format_version"] == 1 and manifest["parameters"]["points"] == 2000


def test_preprocess_rescaled_bounds_fit_the_box_and_touch_it(built):
    data = Dataset(built)
    for name in data.scenes():
        lo, hi = data.load_mesh(name).bounds()
        extent = hi - lo
        assert np.all(extent <= np.array([15.0, 15.0, 8.0]) + 1e-3)
        assert np.any(np.isclose(extent, [15.0, 15.0, 8.0], atol=1e-3))
        assert abs(lo[2]) < 1e-4 and abs(lo[0] + hi[0]) < 1e-3 and abs(lo[1] + hi[1]) < 1e-3


def test_preprocess_gt_points_lie_on_the_surface_and_voxels_match(built):
    data = Dataset(built)
    for name in data.scenes():
        mesh, points = data.load_mesh(name), data.gt_points(name)
        assert points.shape == (2000, 3)
        assert surface_distance(mesh, points).max() < 1e-3
        keys, origin, voxel = data.gt_voxels(name)
        reference = np.unique(np.floor((points.astype(np.float64) - origin) / voxel).astype(np.int64), axis=0)
        np.testing.assert_array_equal(keys, reference)
        values, sdf_origin, cell = data.sdf(name)
        assert values.dtype == np.float32 and cell == 1.0 and values.min() >= 0.0
        meta = data.meta(name)
        assert 0.0 < meta["left_out_area_fraction"] < 0.5
        assert meta["counts"]["gt_points"] == 2000 and len(meta["content_hash"]) == 64


def test_preprocess_rerun_skips_complete_scenes_and_redoes_broken_ones(built, mesh_folder):
    (built / "a" / "sdf.npz").unlink()  # a damaged scene
    report = preprocess([mesh_folder], built, **FAST)
    assert {r.name: r.status for r in report.results} == {
        "a": "done",
        "b": "skipped",
        "c": "skipped",
        "broken": "failed",
    }
    # Other parameters make every scene stale.
    other = built.parent / (built.name + "_copy")
    os.system(f"cp -r {built} {other}")
    report = preprocess([mesh_folder], other, **{**FAST, "points": 1500})
    assert report.count("done") == 3


def test_preprocess_all_inputs_failing_is_an_error(tmp_path):
    bad = tmp_path / "bad.obj"
    bad.write_text("not a mesh\n")
    with pytest.raises(PreprocessError, match="every input failed"):
        preprocess([bad], tmp_path / "out", **FAST)
    assert json.loads((tmp_path / "out" / "manifest.json").read_text())["failed"][0]["name"] == "bad"


def test_preprocess_strict_stops_at_the_first_failure(mesh_folder, tmp_path):
    with pytest.raises(PreprocessError, match="strict"):
        preprocess([mesh_folder / "train" / "broken.obj", mesh_folder / "test"], tmp_path, strict=True, **FAST)


def test_preprocess_hash_split_is_deterministic():
    fractions = parse_split("train=0.8,test=0.2")
    names = [f"scene{i}" for i in range(400)]
    splits = [hash_split(n, fractions, seed=0) for n in names]
    assert splits == [hash_split(n, fractions, seed=0) for n in names]
    assert 0.7 < splits.count("train") / 400 < 0.9
    assert splits != [hash_split(n, fractions, seed=1) for n in names]
    with pytest.raises(ValueError):
        parse_split("train=x")


def test_preprocess_procedural_splits_use_unseen_families(tmp_path):
    jobs = procedural_jobs(6, 3, seed=0)
    train = {j.spec.family for j in jobs if j.split == "train"}
    test = {j.spec.family for j in jobs if j.split == "test"}
    assert train <= set(TRAIN_FAMILIES) and test <= set(TEST_FAMILIES) and not train & test


def test_procedural_val_split_adds_houses_and_leaves_train_and_test_as_they_were():
    # The reference: what the train and test jobs were before val existed, straight from the generator.
    old_train = [(s.name, s.seed) for s in house_specs(256, 0, TRAIN_FAMILIES)]
    old_test = [(s.name, s.seed) for s in house_specs(50, 0, TEST_FAMILIES)]
    jobs = procedural_jobs(256, 50, seed=0, val=32)
    by_split = {split: [(j.name, j.spec.seed) for j in jobs if j.split == split] for split in ("train", "val", "test")}
    assert by_split["train"] == old_train and by_split["test"] == old_test
    assert [(j.name, j.spec.seed) for j in procedural_jobs(256, 50, seed=0)] == old_train + old_test
    val = by_split["val"]
    assert len(val) == 32 and len(set(val)) == 32
    names, seeds = {n for n, _ in val}, {s for _, s in val}
    for other in (old_train, old_test):
        assert not names & {n for n, _ in other} and not seeds & {s for _, s in other}
    families = {j.spec.family for j in jobs if j.split == "val"}
    assert families == set(TRAIN_FAMILIES)  # 32 houses reach every training family, and only those


def test_default_and_tiny_recipes_have_a_val_split():
    datasets = Path(__file__).parents[1] / "datasets"
    default, tiny = load_recipe(datasets / "default.yaml").procedural, load_recipe(datasets / "tiny.yaml").procedural
    assert (default.train, default.val, default.test) == (256, 32, 50)
    assert (tiny.train, tiny.val, tiny.test) == (16, 4, 8)


def test_default_file_split_has_val_and_keeps_every_test_file_in_test():
    names = [f"mesh_{i:04d}" for i in range(2000)]
    new = [hash_split(n, parse_split(DEFAULT_SPLIT), seed=0) for n in names]
    old = [hash_split(n, parse_split("train=0.8,test=0.2"), seed=0) for n in names]
    assert [n == "test" for n in new] == [o == "test" for o in old]
    assert all(o == "train" for n, o in zip(new, old) if n == "val")
    assert 0.08 < new.count("val") / len(names) < 0.12


def test_preprocess_procedural_count_takes_the_val_share_from_the_training_families(monkeypatch):
    from nbvtai.data import pipeline

    seen = []
    monkeypatch.setattr(pipeline, "run_jobs", lambda jobs, *args, **kwargs: seen.extend(jobs))
    pipeline.preprocess([], "unused", procedural_count=10)  # DEFAULT_SPLIT: 0.7 / 0.1 / 0.2
    counts = {split: sum(j.split == split for j in seen) for split in ("train", "val", "test")}
    assert counts == {"train": 7, "val": 1, "test": 2}
    assert {j.spec.family for j in seen if j.split != "test"} <= set(TRAIN_FAMILIES)


def test_recipe_rerun_with_val_adds_the_val_scenes_and_leaves_the_others(tmp_path):
    recipe, out = tmp_path / "r.yaml", tmp_path / "d"
    common = "points: 800\nsdf_cell_m: 1.0\nsampler: blue-noise\n"
    recipe.write_text("procedural: {kind: houses, train: 2, test: 1}\n" + common)
    args = ["preprocess", "--recipe", str(recipe), "--out", str(out), "--no-progress"]
    assert CliRunner().invoke(app, args).exit_code == 0
    before = Dataset(out)
    metas = {name: (out / name / "meta.json").read_bytes() for name in before.scenes()}
    recipe.write_text("procedural: {kind: houses, train: 2, val: 2, test: 1}\n" + common)
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    after = Dataset(out)
    assert after.splits == ["test", "train", "val"] and len(after.scenes("val")) == 2
    assert after.scenes("train") == before.scenes("train") and after.scenes("test") == before.scenes("test")
    for name, meta in metas.items():  # skipped, not rebuilt
        assert (out / name / "meta.json").read_bytes() == meta
    assert set(after.scenes("val")).isdisjoint(before.scenes())


def test_preprocess_parallel_workers(tmp_path):
    params = PreprocessParams(points=1000, sampler="blue-noise", sdf_cell_m=1.0)
    report = run_jobs(procedural_jobs(2, 1, seed=4), tmp_path, params, workers=2, progress=False)
    assert report.count("done") == 3
    data = Dataset(tmp_path)
    assert len(data.scenes("train")) == 2 and len(data.scenes("test")) == 1


def test_dataset_reader_errors(tmp_path, built):
    with pytest.raises(DatasetError, match="no such dataset folder"):
        Dataset(tmp_path / "missing")
    with pytest.raises(DatasetError, match="manifest"):
        Dataset(tmp_path)
    with pytest.raises(DatasetError, match="empty or missing"):
        Dataset(built).scenes("val")
    with pytest.raises(DatasetError, match="no scene"):
        Dataset(built).gt_points("nope")


def test_preprocess_file_jobs_names_and_globs(mesh_folder):
    jobs = file_jobs([str(mesh_folder / "**" / "*.obj")], split="train=1.0")
    assert sorted(j.name for j in jobs) == ["a", "b", "broken", "c"]
    with pytest.raises(DatasetError):
        file_jobs([str(mesh_folder / "nothing_here.obj")])


def test_cli_preprocess_procedural_smoke(tmp_path, procedural_cli):
    out = tmp_path / "houses"
    assert "done" in procedural_cli("houses", out).output
    data = Dataset(out)
    assert len(data.scenes()) == 3 and set(data.splits) == {"train", "test"}
    assert "3 │" in procedural_cli("houses", out).output  # three skipped


def test_cli_preprocess_bad_input_exit_code(tmp_path):
    bad = tmp_path / "bad.stl"
    bad.write_text("solid nothing\nendsolid\n")
    result = CliRunner().invoke(app, ["preprocess", str(bad), "--out", str(tmp_path / "o"), "--no-progress"])
    assert result.exit_code == 1
    assert "every input failed" in result.output


def test_cli_preprocess_recipe_smoke(tmp_path):
    recipe = tmp_path / "r.yaml"
    recipe.write_text(
        "procedural: {kind: houses, train: 2, test: 1}\npoints: 800\nsdf_cell_m: 1.0\nsampler: blue-noise\n"
    )
    result = CliRunner().invoke(
        app, ["preprocess", "--recipe", str(recipe), "--out", str(tmp_path / "d"), "--no-progress"]
    )
    assert result.exit_code == 0, result.output
    assert Dataset(tmp_path / "d").manifest["recipe"]["path"] == str(recipe)
    recipe.write_text("procedural: {kind: houses, train: 1}\npointz: 5\n")
    result = CliRunner().invoke(app, ["preprocess", "--recipe", str(recipe), "--out", str(tmp_path / "e")])
    assert result.exit_code == 2 and "unknown key 'pointz'" in result.output


def test_preprocess_interrupted_run_then_rerun_is_complete(tmp_path):
    """Kill `nbv preprocess` mid-way, rerun it: every scene is complete and loads."""
    out = tmp_path / "killed"
    args = [str(Path(sys.executable).parent / "nbv")]
    args += ["preprocess", "--procedural", "houses", "--count", "6", "--out", str(out), "--points", "3000"]
    args += ["--sampler", "poisson", "--sdf-cell", "0.5", "--no-progress"]
    process = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    # Wait for two finished scenes however loaded the machine is (the limit only stops a hung run).
    deadline = time.time() + 900
    while time.time() < deadline and process.poll() is None and len(list(out.glob("*/meta.json"))) < 2:
        time.sleep(0.05)
    process.kill()
    process.wait()
    assert not (out / "manifest.json").exists()
    finished_before = len(list(out.glob("*/meta.json")))
    assert 0 < finished_before < 6
    result = CliRunner().invoke(app, args[1:])
    assert result.exit_code == 0, result.output
    data = Dataset(out)
    assert len(data.scenes()) == 6
    for name in data.scenes():
        assert data.gt_points(name).shape == (3000, 3)
        assert data.load_mesh(name).num_triangles > 0
        assert data.sdf(name)[0].shape == (52, 52, 28)
    assert not list(out.glob("*/.*tmp*")) and not list(out.glob("*/*.tmp.npz"))


def test_preview_writes_a_thumbnail_grid(tmp_path):
    from nbvtai.reporting.preview import write_preview

    params = PreprocessParams(points=500, sampler="blue-noise", sdf_cell_m=1.0)
    run_jobs(procedural_jobs(2, 1, seed=7), tmp_path / "d", params, progress=False)
    path = write_preview(tmp_path / "d", tmp_path / "grid.png", size_px=48, columns=2)
    import matplotlib.image

    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[0] > 100 and image.std() > 0.05


# ----------------------------------------------------------------------------------------------------
# Recipes and defaults
# ----------------------------------------------------------------------------------------------------


def test_recipe_misspelt_key_is_a_config_error_naming_key_and_file(tmp_path):
    recipe = tmp_path / "typo.yaml"
    recipe.write_text("procedural: {kind: houses, train: 1}\nvoxel: 0.2\n")
    with pytest.raises(ConfigError, match="unknown key 'voxel'") as error:
        load_recipe(recipe)
    assert str(recipe) in str(error.value)
    recipe.write_text("procedural: {kind: houses, trian: 1}\n")
    with pytest.raises(ConfigError, match=r"unknown key 'procedural\.trian'"):
        load_recipe(recipe)
    recipe.write_text("procedural: {kind: castles, train: 1}\n")
    with pytest.raises(ConfigError, match="procedural.kind"):
        load_recipe(recipe)
    recipe.write_text("points: many\n")
    with pytest.raises(ConfigError, match="'points' expects an integer"):
        load_recipe(recipe)


def test_recipe_starts_from_the_preprocess_defaults(tmp_path):
    recipe = tmp_path / "plain.yaml"
    recipe.write_text("procedural: {kind: houses, train: 2, test: 1}\nsize_m: [10, 10, 5]\n")
    loaded = load_recipe(recipe)
    assert loaded.params == PreprocessParams(size_m=(10.0, 10.0, 5.0))
    assert loaded.split == DEFAULT_SPLIT and (loaded.procedural.train, loaded.procedural.test) == (2, 1)
    shipped = load_recipe(Path(__file__).parents[1] / "datasets" / "default.yaml").params
    assert shipped == PreprocessParams(sampler="blue-noise")


def test_preprocess_function_and_cli_take_their_defaults_from_preprocess_params():
    import typer.main

    defaults = PreprocessParams()
    # The paper's values, written out here as the independent reference.
    assert (defaults.points, defaults.voxel_m, defaults.sdf_cell_m, defaults.sampler) == (100_000, 0.1, 0.25, "poisson")
    library = inspect.signature(preprocess).parameters
    cli = {p.name: p.default for p in typer.main.get_command(app).commands["preprocess"].params}
    arguments = {"up_axis": "up_axis", "points": "points", "voxel_m": "voxel", "sdf_cell_m": "sdf_cell"}
    arguments |= {"sampler": "sampler", "seed": "seed"}
    for field, argument in arguments.items():
        assert library[argument].default == getattr(defaults, field) == cli[argument], field
    assert library["size"].default == defaults.size_m and cli["size"] == "15,15,8"
    assert library["split"].default == DEFAULT_SPLIT == cli["split"]


# ----------------------------------------------------------------------------------------------------
# Content hash and the coverage denominator
# ----------------------------------------------------------------------------------------------------

SMALL = PreprocessParams(points=600, sampler="blue-noise", sdf_cell_m=1.0, voxel_m=0.2)


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("small")
    run_jobs(procedural_jobs(2, 1, seed=5), out, SMALL, progress=False)
    return out


def test_content_hash_survives_a_rerun_and_follows_the_scene_files(small, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(small, copy)  # copies mtimes too: the recorded hashes stay valid
    before = Dataset(copy).content_sha256()
    assert len(before) == 64 and before == Dataset(small).content_sha256()
    manifest_bytes = (copy / "manifest.json").read_bytes()
    report = run_jobs(procedural_jobs(2, 1, seed=5), copy, SMALL, progress=False)
    assert report.count("skipped") == 3
    assert (copy / "manifest.json").read_bytes() != manifest_bytes  # the run time changed
    assert Dataset(copy).content_sha256() == before
    name = Dataset(copy).scenes("train")[0]
    points = np.load(copy / name / "gt_points.npy")
    points[0, 2] += 0.01
    np.save(copy / name / "gt_points.npy", points)
    assert Dataset(copy).content_sha256() != before


def test_a_scene_without_recorded_hashes_is_hashed_from_its_files_and_rebuilt_by_a_rerun(small, tmp_path):
    """A scene whose meta.json lacks the array hashes and the GT voxel lattice (and that has a gt_voxels.npz):
    hashed from its files on demand, and rebuilt, to the same content, by a rerun of the preprocessing."""
    copy = tmp_path / "old"
    shutil.copytree(small, copy)
    before = Dataset(copy).content_sha256()
    counts = {}
    for meta_path in copy.glob("*/meta.json"):
        meta = json.loads(meta_path.read_text())
        counts[meta["name"]] = meta["counts"]["gt_voxels"]
        del meta["arrays"], meta["gt_voxel_origin_m"]
        meta["counts"]["gt_voxels"] = 1  # counted on another lattice
        meta_path.write_text(json.dumps(meta))
        keys = np.zeros((1, 3), dtype=np.int32)
        np.savez_compressed(meta_path.parent / "gt_voxels.npz", keys=keys, origin=np.zeros(3), voxel_size=0.2)
    assert Dataset(copy).content_sha256() == before
    report = run_jobs(procedural_jobs(2, 1, seed=5), copy, SMALL, progress=False)
    assert report.count("done") == 3
    data = Dataset(copy)
    assert data.content_sha256() == before
    for name, count in counts.items():  # the rebuilt scenes record the hashes and the coverage denominator
        assert data.meta(name)["counts"]["gt_voxels"] == count == data.manifest["scenes"][name]["gt_voxels"]
        assert set(data.meta(name)["arrays"]) == {"mesh.npz", "gt_points.npy", "sdf.npz"}
        assert not (copy / name / "gt_voxels.npz").exists()


def test_gt_voxel_count_is_the_coverage_trackers_denominator(small):
    from nbvtai.sim.coverage import CoverageTracker

    data = Dataset(small)
    for name in data.scenes():
        points = data.gt_points(name)
        tracker = CoverageTracker([points], voxel_size=SMALL.voxel_m)
        meta = data.meta(name)
        assert meta["counts"]["gt_voxels"] == tracker.gt_voxel_counts[0]
        assert data.manifest["scenes"][name]["gt_voxels"] == tracker.gt_voxel_counts[0]
        assert len(data.gt_voxels(name)[0]) == tracker.gt_voxel_counts[0]
        assert not (small / name / "gt_voxels.npz").exists()
