"""nbv experiment: strict experiment files, the plan guard, and an end-to-end run that resumes a killed variant."""

import dataclasses
import hashlib
import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from cli.main import app
from nbvtai.config import ConfigError, TrainConfig, load_config
from nbvtai.reporting.reports import read_report
from nbvtai.reporting.tables import readme_table
from nbvtai.workflows.experiment import prepare_folder
from nbvtai.workflows.experiment_spec import ExperimentError, apply_budget, load_experiment

runner = CliRunner()
EXPERIMENTS = Path(__file__).resolve().parent.parent / "configs" / "experiments"

# The published ablation (docs/paper.md, "Ablation of the state embedding"): sources seen -> AUC, FCR (per cent).
PAPER_ABLATION = {
    (True, False, False): (81.06, 84.56),
    (False, False, True): (69.53, 76.61),
    (False, True, False): (81.24, 87.90),
    (True, False, True): (88.66, 96.67),
    (True, True, False): (89.77, 95.31),
    (True, True, True): (91.19, 98.26),
}


def _tiny_configs(tmp_path, dataset, tiny_train_config):
    """A training config small enough for a test (2 envs, 32 x 32 depth) and an evaluation config to match."""
    train = tiny_train_config(dataset, total_timesteps=1_000_000, checkpoint_every=100_000, eval_every=0)
    train["ppo"]["n_steps"] = 16
    evaluation = {"arch": "cpu", "camera": {"depth_width": 32, "depth_height": 32, "gray_size": 16},
                  "coverage": {"voxel_size_m": 0.4}}  # fmt: skip
    (tmp_path / "train.yaml").write_text(yaml.safe_dump(train))
    (tmp_path / "eval.yaml").write_text(yaml.safe_dump(evaluation))
    return tmp_path / "train.yaml", tmp_path / "eval.yaml"


def _write(path: Path, data) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


def _digests(folder: Path) -> dict[str, tuple[str, int]]:
    """Content hash and modification time (ns) of every file under ``folder``."""
    return {
        str(p.relative_to(folder)): (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns)
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.mark.parametrize("path", sorted(EXPERIMENTS.glob("*.yaml")), ids=lambda p: p.stem)
def test_shipped_experiments_load_with_the_published_figures(path):
    # The paper's studies carry its figures; nbvtai's own studies (orbit_teacher, training_set,
    # training_camera, pose_encoding, beam_teacher and cpu_recipe, selected on val alone) carry none and claim none.
    experiment = load_experiment(path)
    paper_studies = {
        "ablation", "occupancy_threshold", "occupancy_ratio", "training_objects", "gray_history",
        "scan_rl_representation"}  # fmt: skip
    assert {path.stem for path in EXPERIMENTS.glob("*.yaml")} == {
        *paper_studies, "orbit_teacher", "training_set", "training_camera", "pose_encoding", "beam_teacher",
        "cpu_recipe",
    }  # fmt: skip
    for variant in experiment.variants:
        assert variant.eval_config is not None and variant.eval_config.camera.depth_width == 200
    if path.stem not in paper_studies:
        assert not experiment.source and all(variant.paper is None for variant in experiment.variants)
        assert experiment.eval.splits == ("val",)
        return
    assert experiment.source and len(experiment.variants) >= 2
    # The supplement's Tables 1 and 2 and its gray study are evaluated on both test splits, the paper's other
    # tables on houses.
    both = path.stem in ("occupancy_threshold", "occupancy_ratio", "gray_history", "training_objects")
    assert experiment.eval.splits == (("val", "test", "test_objects") if both else ("val", "test"))
    for variant in experiment.variants:
        if path.stem == "gray_history" and variant.name == "gray_5":
            continue  # 5 stacked views: the full policy's history, which the supplement's study does not report
        if path.stem == "training_objects" and (variant.config.train_scenes == 0 or variant.config.train_sources):
            continue  # past the supplement's 256 houses: the objects and the random shapes
        assert variant.paper is not None and 0 < variant.paper.auc <= variant.paper.fcr <= 100, variant.name


def test_the_representation_study_sets_scan_rls_encoder_against_gennbvs_grayscale_branch():
    experiment = load_experiment(EXPERIMENTS / "scan_rl_representation.yaml")
    seen = {}
    for variant in experiment.variants:
        config = variant.config
        # GenNBV's free 5-D action, teleported, for every variant.
        assert config.env.action.kind == "continuous" and config.env.collision.check == "pose"
        if config.policy.network == "scan-rl":
            assert config.env.camera.rgb
            seen[("scan-rl", config.env.episode.rgb_history)] = variant.paper.auc
        else:
            p = config.policy
            assert (p.use_grid, p.use_gray, p.use_poses) == (False, True, False)
            assert config.env.episode.rgb_history == 0
            seen[("gray", config.env.episode.gray_history)] = variant.paper.auc
    # The supplement's table: 2 frames 76.31 / 81.24 AUC, 6 frames 87.39 / 87.95.
    assert seen == {("scan-rl", 2): 76.31, ("gray", 2): 81.24, ("scan-rl", 6): 87.39, ("gray", 6): 87.95}


def test_the_ablation_switches_the_papers_sources_and_carries_its_figures():
    experiment = load_experiment(EXPERIMENTS / "ablation.yaml")
    seen = {}
    for variant in experiment.variants:
        p = variant.config.policy
        seen[(p.use_grid, p.use_gray, p.use_poses)] = (variant.paper.auc, variant.paper.fcr)
    assert seen == PAPER_ABLATION


def test_the_occupancy_and_training_set_studies_set_what_the_supplement_varies():
    ratio = load_experiment(EXPERIMENTS / "occupancy_ratio.yaml")
    # C' = l_occ / |l_free| with |l_free| = 0.01 (supplement, Sec. 1.1).
    assert [round(v.config.env.occupancy.hit_log_odds / -v.config.env.occupancy.l_free) for v in ratio.variants] == [
        5,
        10,
        20,
        40,
    ]
    threshold = load_experiment(EXPERIMENTS / "occupancy_threshold.yaml")
    assert [v.config.env.occupancy.occupied_threshold for v in threshold.variants] == [0.5, 1.0, 1.5, 2.5]
    objects = load_experiment(EXPERIMENTS / "training_objects.yaml")
    assert [v.config.train_scenes for v in objects.variants] == [1, 2, 4, 8, 16, 32, 64, 128, 256, 0, 0, 1408, 0]
    # Past 256: every scene of data/default's train split, then those and data/shapes' 256 random shapes, then
    # those and the first 1,024 or all 4,096 of data/shapes_large.
    large = ("data/default:train", "data/shapes_large:train")
    assert [v.config.train_sources for v in objects.variants[-4:]] == [
        (), ("data/default:train", "data/shapes:train"), large, large
    ]
    gray = load_experiment(EXPERIMENTS / "gray_history.yaml")
    assert [v.config.env.episode.gray_history for v in gray.variants] == [2, 5, 6]
    assert all(not v.config.policy.use_grid and not v.config.policy.use_poses for v in gray.variants)


def test_the_pose_encoding_study_changes_the_code_alone_and_its_reference_is_the_camera_studys_run():
    base = load_config(EXPERIMENTS.parent / "train_cpu.yaml", TrainConfig)
    (sincos,) = load_experiment(EXPERIMENTS / "pose_encoding.yaml").variants
    assert base.policy.pose_encoding == "distinct" and sincos.config.policy.pose_encoding == "sincos"
    same_policy = dataclasses.replace(sincos.config.policy, pose_encoding="distinct")
    assert dataclasses.replace(sincos.config, policy=same_policy) == base
    # The distinct run it is compared with: the camera study's evaluation_camera variant, the same recipe.
    camera = {v.name: v for v in load_experiment(EXPERIMENTS / "training_camera.yaml").variants}
    assert camera["evaluation_camera"].config == base
    assert sincos.eval_config == camera["evaluation_camera"].eval_config


def test_the_beam_teacher_study_adds_the_warm_start_alone_to_the_shipped_recipe():
    from nbvtai.config import ImitationConfig

    base = load_config(EXPERIMENTS.parent / "train_cpu.yaml", TrainConfig)
    (variant,) = load_experiment(EXPERIMENTS / "beam_teacher.yaml").variants
    imitation = variant.config.imitation
    # oracle-beam plans once per episode, so it labels no states off its plan: no DAgger rounds.
    assert (imitation.teacher, imitation.dagger_rounds) == ("oracle-beam", 0)
    assert dataclasses.replace(variant.config, imitation=ImitationConfig()) == base
    camera = {v.name: v for v in load_experiment(EXPERIMENTS / "training_camera.yaml").variants}
    assert variant.eval_config == camera["evaluation_camera"].eval_config


def test_the_camera_studies_train_with_the_camera_they_say_and_change_nothing_else():
    base = load_config(EXPERIMENTS.parent / "train_cpu.yaml", TrainConfig)
    study = load_experiment(EXPERIMENTS / "training_camera.yaml")
    coarse, fine = study.variants
    # The shipped recipe trains with the evaluation camera and voxel: the study's evaluation_camera variant.
    assert (fine.name, fine.config) == ("evaluation_camera", base)
    assert (base.env.camera, base.env.coverage) == (fine.eval_config.camera, fine.eval_config.coverage)
    # The camera of before (96 x 96 depth, 0.3 m voxels) is the one change of the other variant, and the
    # studies of that time pin it, so that a rerun reproduces their records.
    assert (coarse.config.env.camera.depth_width, coarse.config.env.coverage.voxel_size_m) == (96, 0.3)
    same_env = dataclasses.replace(coarse.config.env, camera=base.env.camera, coverage=base.env.coverage)
    assert dataclasses.replace(coarse.config, env=same_env) == base
    for name in ("training_set", "orbit_teacher"):
        (variant,) = load_experiment(EXPERIMENTS / f"{name}.yaml").variants
        assert (variant.config.env.camera, variant.config.env.coverage) == (
            coarse.config.env.camera,
            coarse.config.env.coverage,
        )


def test_budget_scales_the_length_and_keeps_a_checkpoint_and_an_evaluation_within_it():
    config = TrainConfig(total_timesteps=1_000_000, checkpoint_every=50_000, eval_every=50_000)
    small = apply_budget(config, 300)
    assert (small.total_timesteps, small.checkpoint_every, small.eval_every) == (300, 300, 300)
    large = apply_budget(config, 2_000_000)
    assert (large.total_timesteps, large.checkpoint_every, large.eval_every) == (2_000_000, 50_000, 50_000)
    assert apply_budget(TrainConfig(eval_every=0), 300).eval_every == 0  # 0: only at the end, still
    with pytest.raises(ConfigError, match="budget"):
        apply_budget(config, 0)


def test_an_unknown_key_or_a_bad_override_fails_naming_the_file_and_the_key(tmp_path):
    base = "../train_cpu.yaml"
    good = {"base": str(EXPERIMENTS.parent / "train_cpu.yaml"), "variants": {"a": {"overrides": {"seed": 1}}}}
    assert load_experiment(_write(tmp_path / "good.yaml", good)).variants[0].config.seed == 1
    cases = {
        "top.yaml": ({**good, "varients": {}}, "'varients'"),
        "entry.yaml": ({**good, "variants": {"a": {"overide": {}}}}, "variant 'a': unknown key 'overide'"),
        "override.yaml": ({**good, "variants": {"a": {"overrides": {"policy": {"use_gird": 1}}}}}, "'policy.use_gird'"),
        "range.yaml": ({**good, "variants": {"a": {"overrides": {"num_envs": 0}}}}, "'num_envs'"),
        "eval.yaml": ({**good, "eval": {"views": 0}}, "'eval.views'"),
        "base.yaml": ({**good, "base": base}, "train_cpu.yaml"),  # relative to the file's folder: missing there
        "empty.yaml": (None, "'base' and 'variants'"),
        "nobase.yaml": ({"variants": good["variants"]}, "key 'base'"),
        "novariants.yaml": ({**good, "variants": {}}, "key 'variants'"),
        "name.yaml": ({**good, "variants": {"../a": {}}}, "variant '../a'"),
        "paper.yaml": ({**good, "variants": {"a": {"paper": {"auc": "high"}}}}, "'paper"),
    }  # fmt: skip
    for name, (data, words) in cases.items():
        path = _write(tmp_path / name, data)
        with pytest.raises(ConfigError) as error:
            load_experiment(path)
        assert str(path) in str(error.value) and words in str(error.value), (name, str(error.value))


def test_the_base_and_the_evaluation_config_load_over_bases_of_their_own(tmp_path):
    configs, studies = tmp_path / "configs", tmp_path / "studies"
    configs.mkdir()
    studies.mkdir()
    (configs / "train.yaml").write_text(f"base: {EXPERIMENTS.parent / 'train_cpu.yaml'}\nseed: 3\n")
    (configs / "eval.yaml").write_text(f"base: {EXPERIMENTS.parent / 'eval_cpu.yaml'}\ncollision: {{check: pose}}\n")
    path = _write(studies / "study.yaml", {"base": "../configs/train.yaml", "eval": {"config": "../configs/eval.yaml"},
                                           "variants": {"a": {"overrides": {"num_envs": 2}}}})  # fmt: skip
    (variant,) = load_experiment(path).variants
    shipped = load_config(EXPERIMENTS.parent / "train_cpu.yaml", TrainConfig)
    assert variant.config == dataclasses.replace(shipped, seed=3, num_envs=2)
    assert variant.eval_config == load_config(EXPERIMENTS.parent / "eval_teleport_cpu.yaml")  # eval_cpu + the teleport
    # A misspelt key in the base's base names that file, after the experiment file and the training file.
    (configs / "typo.yaml").write_text("ppo: {gama: 0.9}\n")
    (configs / "train.yaml").write_text("base: typo.yaml\n")
    with pytest.raises(ConfigError) as error:
        load_experiment(path)
    assert str(error.value).startswith(
        f"{path}: key 'base': {configs / 'train.yaml'}: key 'base': {configs / 'typo.yaml'}: "
        "unknown key 'ppo.gama'"
    ), str(error.value)


def test_a_bad_override_fails_before_anything_trains_through_the_cli(tmp_path):
    bad = {"base": str(EXPERIMENTS.parent / "train_cpu.yaml"),
           "variants": {"a": {}, "b": {"overrides": {"env": {"camera": {"depth_widht": 8}}}}}}  # fmt: skip
    out = tmp_path / "out"
    result = runner.invoke(app, ["experiment", str(_write(tmp_path / "bad.yaml", bad)), "--out", str(out)])
    assert result.exit_code == 2 and "env.camera.depth_widht" in result.output, result.output
    assert not out.exists()
    result = runner.invoke(app, ["experiment", str(EXPERIMENTS / "ablation.yaml"), "--out", str(out), "--only", "nope"])
    assert result.exit_code == 2 and "'nope'" in result.output and "grid_only" in result.output, result.output
    assert not out.exists()


def test_training_scenes_are_the_first_k_of_the_split(nbv_dataset):
    from nbvtai.data import Dataset
    from nbvtai.workflows.train import training_scenes

    names = Dataset(nbv_dataset).scenes("train")
    assert training_scenes(TrainConfig(dataset=str(nbv_dataset))) == names
    assert training_scenes(TrainConfig(dataset=str(nbv_dataset), train_scenes=2)) == names[:2]
    with pytest.raises(ValueError, match=f"has {len(names)} scenes"):
        training_scenes(TrainConfig(dataset=str(nbv_dataset), train_scenes=len(names) + 1))


def test_a_folder_planned_differently_is_refused_unless_forced(tmp_path):
    path = EXPERIMENTS / "occupancy_ratio.yaml"
    out = tmp_path / "out"
    prepare_folder(load_experiment(path, budget=1000), out)
    for name in ("ratio_5", "ratio_10"):
        (out / "variants" / name).mkdir(parents=True)
        (out / "variants" / name / "marker").write_text("trained")
    prepare_folder(load_experiment(path, budget=1000), out)  # the same plan: accepted, nothing removed
    with pytest.raises(ExperimentError, match=r"budget \(1000 -> 2000 env steps\)\. Pass --force"):
        prepare_folder(load_experiment(path, budget=2000), out)
    # Forced with a new budget alone: the runs stay, to continue from their checkpoints.
    prepare_folder(load_experiment(path, budget=2000), out, force=True)
    assert (out / "variants" / "ratio_5" / "marker").is_file()
    assert json.loads((out / "experiment.json").read_text())["budget"] == 2000
    # Another base changes every variant's training: their runs are removed, forced only.
    other = EXPERIMENTS.parent / "train_paper.yaml"
    with pytest.raises(ExperimentError, match="variant 'ratio_5'"):
        prepare_folder(load_experiment(path, budget=2000, base=other), out)
    prepare_folder(load_experiment(path, budget=2000, base=other), out, force=True)
    assert not (out / "variants" / "ratio_5").exists() and not (out / "variants" / "ratio_10").exists()


def _study_args(tmp_path, dataset, out, tiny_train_config):
    """CLI arguments that run the shipped occupancy_ratio.yaml at a tiny budget on the tiny configs."""
    base, evaluation = _tiny_configs(tmp_path, dataset, tiny_train_config)
    options = ["--base", str(base), "--eval-config", str(evaluation), "--splits", "test", "--budget", "64"]
    return ["experiment", str(EXPERIMENTS / "occupancy_ratio.yaml"), "--out", str(out), *options]


def test_a_shipped_experiment_runs_end_to_end_and_a_rerun_skips_what_is_finished(
    nbv_dataset, tmp_path, tiny_train_config
):
    out = tmp_path / "study"
    # One variant of the four (the slow test below runs two, and kills one): each costs a training run and
    # an evaluation with their envs.
    args = [*_study_args(tmp_path, nbv_dataset, out, tiny_train_config), "--only", "ratio_40"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "variant 1/1: ratio_40" in result.output

    table = json.loads((out / "table.json").read_text())
    assert [row["variant"] for row in table["rows"]] == ["ratio_40"]
    assert table["budget"] == 64 and table["splits"] == ["test"]
    assert set(table["provenance"]) == {"commit", "dirty", "command", "versions"}
    for row in table["rows"]:
        run = out / "variants" / row["variant"]
        report = read_report(run / "eval_test.json")
        assert report["policy"] == row["variant"] and len(report["episodes"]) == 2
        assert row["auc"]["test"] == pytest.approx(report["summary"]["auc"]["mean"])
        assert row["steps"] == yaml.safe_load((run / "summary.yaml").read_text())["steps"] == 64
    assert (
        yaml.safe_load((out / "variants" / "ratio_40" / "config.yaml").read_text())["env"]["occupancy"][
            "occupancy_ratio"
        ]
        == 40.0
    )
    assert table["rows"][0]["paper"]["auc"] == pytest.approx(0.8697)
    markdown = (out / "table.md").read_text()
    assert "| ratio_40 |" in markdown and "| 86.97 | 94.12 |" in markdown and "1 of 4 variants finished" in markdown
    assert "Budget: 64 env steps per variant" in markdown
    assert (out / "coverage.png").read_bytes()[:4] == b"\x89PNG"
    assert json.loads((out / "experiment.json").read_text())["budget"] == 64
    # nbv table puts the experiment's table into a README section (settings line and rows), and nothing else.
    readme = tmp_path / "README.md"
    readme.write_text(
        "# x\n<!-- generated table study: from table.json -->\nold\n<!-- end of the generated study table -->\n"
    )
    result = runner.invoke(app, ["table", str(out / "table.json"), "--readme", str(readme), "--section", "study"])
    assert result.exit_code == 0, result.output
    assert readme_table(readme.read_text(), section="study") == markdown.split("\n", 2)[2].strip()
    result = runner.invoke(app, ["table", str(out / "table.json"), str(run / "eval_test.json")])
    assert result.exit_code != 0 and "printed alone" in result.output

    # A rerun finds both variants finished: nothing is trained or evaluated again.
    before = _digests(out / "variants")
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert result.output.count("training finished before") == 1 and result.output.count("evaluated before") == 1
    assert _digests(out / "variants") == before

    # --status says where every variant stands, from the run folders alone, and changes nothing.
    status_args = [arg for arg in args if arg not in ("--only", "ratio_40")] + ["--status"]
    result = runner.invoke(app, status_args)
    assert result.exit_code == 0, result.output
    assert "1 of 4 variants trained and evaluated on every split" in result.output
    assert _digests(out / "variants") == before
    from nbvtai.workflows.experiment import variant_status
    from nbvtai.workflows.experiment_spec import load_experiment

    base, evaluation = _tiny_configs(tmp_path, nbv_dataset, tiny_train_config)
    experiment = load_experiment(EXPERIMENTS / "occupancy_ratio.yaml", budget=64, base=base, eval_config=evaluation,
                                 splits=["test"])  # fmt: skip
    rows = {row["variant"]: row for row in variant_status(experiment, out)}
    assert (rows["ratio_40"]["steps"], rows["ratio_40"]["budget"], rows["ratio_40"]["finished"]) == (64, 64, True)
    assert rows["ratio_40"]["auc"] == {"test": pytest.approx(table["rows"][0]["auc"]["test"])}
    assert rows["ratio_40"]["current"] == {"test": True}
    assert rows["ratio_5"] == {"variant": "ratio_5", "steps": None, "budget": 64, "finished": False,
                               "auc": {"test": None}, "current": {"test": False}}  # fmt: skip
    # A report of another evaluation keeps its AUC in the status, marked as one a run makes again.
    report_file = out / "variants" / "ratio_40" / "eval_test.json"
    report = json.loads(report_file.read_text())
    report_file.write_text(json.dumps(report | {"evaluation_key_sha256": "0" * 64}))
    (row,) = [row for row in variant_status(experiment, out) if row["variant"] == "ratio_40"]
    assert row["auc"]["test"] == pytest.approx(table["rows"][0]["auc"]["test"]) and row["current"] == {"test": False}
    result = runner.invoke(app, status_args)
    assert "0 of 4 variants" in result.output and "a run makes it again" in result.output


@pytest.mark.slow  # three training runs with their envs (about 2 minutes on 2 busy cores); `pytest -m slow` runs it
def test_a_killed_variant_resumes_from_its_checkpoint_and_a_finished_one_is_not_retrained(
    nbv_dataset, tmp_path, tiny_train_config
):
    from nbvtai.workflows.train import train

    out = tmp_path / "study"
    args = _study_args(tmp_path, nbv_dataset, out, tiny_train_config)
    result = runner.invoke(app, [*args, "--only", "ratio_5"])
    assert result.exit_code == 0, result.output
    assert "1 of 4 variants finished" in (out / "table.md").read_text()

    # The second variant killed after its first rollout (32 of 64 steps): a checkpoint, no finished run.
    base, evaluation = _tiny_configs(tmp_path, nbv_dataset, tiny_train_config)
    experiment = load_experiment(EXPERIMENTS / "occupancy_ratio.yaml", budget=64, base=base, eval_config=evaluation,
                                 splits=["test"])  # fmt: skip
    killed = next(v for v in experiment.variants if v.name == "ratio_40")
    train(killed.config, out / "variants" / "ratio_40", progress=False, total_timesteps=32)
    first = _digests(out / "variants" / "ratio_5")

    result = runner.invoke(app, [*args, "--only", "ratio_5,ratio_40"])
    assert result.exit_code == 0, result.output
    assert "training finished before" in result.output and "training resumed" in result.output
    assert _digests(out / "variants" / "ratio_5") == first  # not retrained, not re-evaluated
    summary = yaml.safe_load((out / "variants" / "ratio_40" / "summary.yaml").read_text())
    assert (summary["steps"], summary["steps_this_run"]) == (64, 32)
    assert [row["variant"] for row in json.loads((out / "table.json").read_text())["rows"]] == ["ratio_5", "ratio_40"]


def test_the_table_says_when_the_checkpoint_was_chosen_on_a_reported_split():
    from nbvtai.reporting.tables import experiment_table

    row = {
        "variant": "a",
        "steps": 64,
        "auc": {"val": 0.5, "test": 0.25},
        "final_coverage": {"val": 0.75, "test": None},
        "paper": {"auc": 0.8106, "fcr": None},
    }
    data = {"experiment": "x", "source": "Table 9", "budget": 64, "splits": ["val", "test"], "views": 30,
            "seeds": [0], "scenes": 0, "checkpoint": "best", "checkpoint_selected_on": "val", "variants_planned": 2,
            "rows": [row]}  # fmt: skip
    markdown = experiment_table(data)
    assert "| a | 50.00 | 75.00 | 25.00 | n/a | 64 | 81.06 | n/a |" in markdown
    assert "1 of 2 variants finished" in markdown and "biased" not in markdown
    assert "`test` columns chose it" in experiment_table({**data, "checkpoint_selected_on": "test"})
    assert "`val` columns chose it" in experiment_table({**data, "splits": ["val"]})


def test_plot_experiment_draws_each_splits_means_and_the_papers_figures(tmp_path):
    from nbvtai.reporting.plotting import experiment_series

    table = {
        "experiment": "toy", "budget": 1000, "splits": ["val", "test"], "source": "a paper",
        "rows": [
            {"variant": "a", "auc": {"val": 0.5, "test": 0.25}, "final_coverage": {"val": 0.75, "test": 0.5},
             "paper": {"auc": 0.6, "fcr": 0.7}},
            {"variant": "b", "auc": {"val": 0.875, "test": None}, "final_coverage": {"val": 1.0, "test": None},
             "paper": None},
        ],
    }  # fmt: skip
    series = experiment_series(table)
    assert series["variants"] == ["a", "b"]
    assert series["splits"] == {"val": [50.0, 87.5], "test": [25.0, None]}
    assert series["paper"] == [60.0, None]
    assert experiment_series(table, "final_coverage")["paper"] == [70.0, None]
    path = tmp_path / "table.json"
    path.write_text(json.dumps(table))
    picture = tmp_path / "toy.png"
    result = runner.invoke(app, ["plot-experiment", str(path), "--out", str(picture)])
    assert result.exit_code == 0, result.output
    assert picture.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # A file that is not an experiment's table is named in the error, and nothing is written.
    (tmp_path / "report.json").write_text(json.dumps({"policy": "random"}))
    result = runner.invoke(app, ["plot-experiment", str(tmp_path / "report.json"), "--out", str(tmp_path / "x.png")])
    assert result.exit_code != 0 and "report.json" in result.output and not (tmp_path / "x.png").exists()
