"""nbv table: reports of nbv eval as the README's markdown results table."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from cli.main import app
from nbvtai.config import TrainConfig, load_config
from nbvtai.reporting.reports import read_report
from nbvtai.reporting.tables import (
    README_BEGIN,
    README_END,
    readme_markers,
    readme_table,
    replace_readme_table,
    results_table,
)

ROOT = Path(__file__).resolve().parent.parent
HEADER = ["| policy | AUC % | FCR % | Chamfer L1 (m) | path (m) |", "|---|---|---|---|---|"]
runner = CliRunner()


def _readme_words() -> str:
    """The README with every run of whitespace one space, so that a claim matches across line breaks."""
    return " ".join(ROOT.joinpath("README.md").read_text().split())


def _assert_readme_says(claims) -> None:
    text = _readme_words()
    for claim in claims:
        assert claim in text, claim


def _log_segments(folder: Path) -> list[tuple[int, float]]:
    """(env steps at its end, wall seconds) of each segment of a run's SB3 log, in order: a resumed run keeps
    the segments before the resume as logs/progress_STEP.csv and the last one as logs/progress.csv."""
    import csv

    paths = [*sorted((folder / "logs").glob("progress_*.csv")), folder / "logs" / "progress.csv"]
    last_rows = [list(csv.DictReader(path.open()))[-1] for path in paths]
    return [(int(row["time/total_timesteps"]), float(row["time/time_elapsed"])) for row in last_rows]


def _training_record(folder: Path) -> tuple[list[dict], int, float]:
    """A shipped run's periodic evaluations (eval.csv rows), its env steps and its wall time in seconds (all
    segments of SB3's log together)."""
    import csv

    evals = list(csv.DictReader((folder / "eval.csv").open()))
    segments = _log_segments(folder)
    return evals, segments[-1][0], sum(seconds for _, seconds in segments)


def _report(policy, seeds, auc, fcr, chamfer, path, **settings):
    """A report as nbv eval writes it, reduced to what a table reads (a summary of means)."""
    means = {"auc": auc, "final_coverage": fcr, "chamfer_l1_m": chamfer, "path_length_m": path}
    report = {"policy": policy, "seeds": seeds, "summary": {k: {"mean": v, "std": 0.0} for k, v in means.items()}}
    return report | {"split": "test", "views": 30, "num_scenes": 50, "depth_resolution": [200, 200]} | settings


def test_results_table_rows_sorted_by_auc_with_the_readmes_number_formats():
    reports = [
        _report("greedy-ig", [0], 0.859549, 0.961651, 0.028449, 308.6),
        _report("random", [0, 1, 2, 3, 4], 0.480949, 0.672549, 0.17049, 354.4),
        _report("uniform-hemisphere", [0], 0.829751, 0.969849, 0.02551, 241.6),
    ]
    assert results_table(reports).splitlines() == HEADER + [
        "| random (5 seeds) | 48.09 | 67.25 | 0.170 | 354 |",
        "| uniform-hemisphere | 82.98 | 96.98 | 0.026 | 242 |",
        "| greedy-ig | 85.95 | 96.17 | 0.028 | 309 |",
    ]


def test_results_table_says_na_for_a_missing_mean():
    # JSON stores NaN as null: a policy that reconstructed nothing has no Chamfer distance (and no AUC here).
    reports = [_report("a", [0], 0.5, 0.6, None, 10.0), _report("b", [0], None, 0.1, 0.2, 1.0)]
    assert results_table(reports).splitlines()[2:] == [
        "| b | n/a | 10.00 | 0.200 | 1 |",
        "| a | 50.00 | 60.00 | n/a | 10 |",
    ]


@pytest.mark.parametrize("key, value", [("views", 20), ("depth_resolution", [400, 400]), ("split", "val")])
def test_results_table_refuses_reports_measured_differently(key, value):
    reports = [_report("a", [0], 0.5, 0.6, 0.1, 10.0), _report("b", [0], 0.4, 0.6, 0.1, 10.0, **{key: value})]
    with pytest.raises(ValueError, match=rf"^b\.json: {key} is .* but a\.json has "):
        results_table(reports, sources=["a.json", "b.json"])
    with pytest.raises(ValueError, match="at least one report"):
        results_table([])


def test_read_report_names_the_file_and_the_problem(tmp_path):
    with pytest.raises(ValueError, match=r"gone\.json: no such report"):
        read_report(tmp_path / "gone.json")
    broken = tmp_path / "broken.json"
    broken.write_text('{"policy": ')
    with pytest.raises(ValueError, match=r"broken\.json: not a JSON report"):
        read_report(broken)
    other = tmp_path / "other.json"
    other.write_text('{"policy": "x", "views": 30, "episodes": [], "summary": {"auc": {"mean": 1.0}}}')
    with pytest.raises(ValueError, match=r"other\.json: the report's summary lacks final_coverage, chamfer_l1_m"):
        read_report(other)
    other.write_text("[1, 2]")
    with pytest.raises(ValueError, match=r"other\.json: not an nbvtai evaluation report"):
        read_report(other)


def test_readme_table_is_replaced_between_its_markers_only():
    text = f"# title\n\nbefore\n{README_BEGIN}\n\n| old |\n\n{README_END}\nafter\n"
    new = replace_readme_table(text, "| new |")
    assert new == f"# title\n\nbefore\n{README_BEGIN}\n\n| new |\n\n{README_END}\nafter\n"
    assert readme_table(new) == "| new |"
    with pytest.raises(ValueError, match=r"^NOTES\.md: no generated results table"):
        readme_table("# no markers\n", source="NOTES.md")


def test_a_named_table_is_replaced_between_its_own_markers():
    begin, end = readme_markers("teleport")
    text = f"{README_BEGIN}\n| results |\n{README_END}\n{begin} nbv table t/*.json -->\n| old |\n{end}\n"
    new = replace_readme_table(text, "| new |", section="teleport")
    assert readme_table(new, section="teleport") == "| new |" and readme_table(new) == "| results |"
    assert f"{begin} nbv table t/*.json -->" in new
    with pytest.raises(ValueError, match=r"^NOTES\.md: no generated other table"):
        readme_table(text, source="NOTES.md", section="other")


def test_reports_of_two_collision_rules_are_refused_in_one_table():
    path_rule = _report("a", [0], 0.5, 0.6, 0.1, 10.0)  # a report without the key: the path rule
    pose_rule = _report("b", [0], 0.6, 0.6, 0.1, 10.0, config={"collision": {"check": "pose"}})
    assert len(results_table([path_rule, {**path_rule, "config": {"collision": {"check": "path"}}}]).splitlines()) == 4
    with pytest.raises(ValueError, match="collision_check is 'pose' but a.json has 'path'"):
        results_table([path_rule, pose_rule], sources=["a.json", "b.json"])


@pytest.fixture(scope="module")
def real_reports(nbv_dataset, tmp_path_factory):
    """Two reports of nbv eval on the tiny dataset: uniform-hemisphere (seed 0) and random (seeds 0-4)."""
    folder = tmp_path_factory.mktemp("reports")
    config = folder / "eval.yaml"
    config.write_text("camera: {depth_width: 48, depth_height: 48, gray_size: 16}\ncoverage: {voxel_size_m: 0.4}\n")
    paths = []
    for policy in ("uniform-hemisphere", "random"):
        out = folder / f"{policy}.json"
        args = ["eval", "--policy", policy, "--dataset", str(nbv_dataset), "--views", "4", "--config", str(config)]
        result = runner.invoke(app, [*args, "--out", str(out)])
        assert result.exit_code == 0, result.output
        paths.append(out)
    return paths


def test_nbv_table_prints_the_means_of_the_reports_episodes(real_reports):
    result = runner.invoke(app, ["table", *map(str, real_reports)])
    assert result.exit_code == 0, result.output
    rows = []
    for path in real_reports:
        report = json.loads(path.read_text())
        episodes = report["episodes"]
        values = {key: [np.nan if e[key] is None else e[key] for e in episodes] for key in episodes[0]}
        mean = {key: np.nanmean(values[key]) for key in ("auc", "final_coverage", "chamfer_l1_m", "path_length_m")}
        seeds = sorted({e["seed"] for e in episodes})
        label = report["policy"] + (f" ({len(seeds)} seeds)" if len(seeds) > 1 else "")
        cells = [label, f"{100 * mean['auc']:.2f}", f"{100 * mean['final_coverage']:.2f}"]
        cells += [f"{mean['chamfer_l1_m']:.3f}", f"{mean['path_length_m']:.0f}"]
        rows.append((mean["auc"], "| " + " | ".join(cells) + " |"))
    assert result.stdout.splitlines() == HEADER + [row for _, row in sorted(rows)]
    assert any("random (5 seeds)" in row for _, row in rows)


def test_nbv_table_writes_it_into_a_readme(real_reports, tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{README_BEGIN}\n| stale |\n{README_END}\noutro\n")
    result = runner.invoke(app, ["table", *map(str, real_reports), "--readme", str(readme)])
    assert result.exit_code == 0, result.output
    text = readme.read_text()
    assert readme_table(text) == results_table([read_report(p) for p in real_reports])
    assert text.startswith("intro\n") and text.endswith(f"{README_END}\noutro\n") and "stale" not in text
    assert not list(tmp_path.glob(".*tmp*"))


def test_readme_results_table_is_what_nbv_table_prints_of_results():
    reports = sorted(ROOT.joinpath("results").glob("*.json"))
    assert reports, "results/ holds no reports: run `make demo`, then `nbv table results/*.json --readme README.md`"
    result = runner.invoke(app, ["table", *map(str, reports)])
    assert result.exit_code == 0, result.output
    assert readme_table(ROOT.joinpath("README.md").read_text()) == result.stdout.strip()


def _views_to_reach(report: dict, level: float) -> int:
    """The first view (1-based) at which the report's mean coverage curve reaches ``level``."""
    views = report["views"]
    curves = [list(e["coverage_curve"]) + [e["coverage_curve"][-1]] * (views - len(e["coverage_curve"]))
              for e in report["episodes"]]  # fmt: skip
    mean = np.mean(np.array(curves, dtype=np.float64), axis=0)
    return int(np.argmax(mean >= level)) + 1 if np.any(mean >= level) else -1


def test_readme_views_to_80_and_90_percent_coverage_follow_the_reports():
    reports = {
        name: read_report(ROOT / "results" / f"{name}.json")
        for name in ("gennbv_cpu", "uniform-hemisphere", "greedy-ig")
    }
    g, u, i = ([_views_to_reach(reports[n], level) for level in (0.8, 0.9)] for n in reports)
    claim = (
        f"Its mean coverage passes 80 % at view {g[0]} and 90 % at view {g[1]}, where uniform-hemisphere "
        f"needs {u[0]} and {u[1]} views and greedy-ig {i[0]} and {i[1]}."
    )
    assert claim in _readme_words()


@pytest.mark.parametrize(
    ("section", "folder", "split", "views"),
    [("teleport", "teleport", "test", 30), ("objects", "objects", "test_objects", 20)],
)
def test_readme_section_table_is_what_nbv_table_prints_of_its_reports(section, folder, split, views):
    reports = sorted(ROOT.joinpath("results", folder).glob("*.json"))
    assert reports, f"results/{folder}/ holds no reports"
    _assert_readme_table_of(reports, section, split, views)


def test_readme_claims_about_the_box_policy_follow_the_teleport_reports():
    box, uniform = (
        read_report(ROOT / "results" / "teleport" / f"{n}.json") for n in ("gennbv_box_cpu", "uniform-hemisphere")
    )
    b, u = ([_views_to_reach(report, level) for level in (0.8, 0.9)] for report in (box, uniform))
    by_scene = {e["scene"]: e["auc"] for e in uniform["episodes"]}
    wins = sum(e["auc"] > by_scene[e["scene"]] for e in box["episodes"])
    fcr_gap = 100 * (uniform["summary"]["final_coverage"]["mean"] - box["summary"]["final_coverage"]["mean"])
    claims = (
        f"It beats `uniform-hemisphere`, its teacher, on {wins} of the {len(box['episodes'])} test houses.",
        f"Its mean coverage passes 80 % at view {b[0]} and 90 % at view {b[1]}, where uniform-hemisphere needs "
        f"{u[0]} and {u[1]}.",
        f"It ends {fcr_gap:.1f} points lower in FCR,",
    )
    _assert_readme_says(claims)


@pytest.mark.parametrize(("folder", "variants"), [("ablation", 6), ("scan_rl_representation", 4)])
def test_readme_experiment_table_is_the_experiments_table_of_its_committed_reports(folder, variants):
    folder = ROOT / "results" / folder
    table = json.loads((folder / "table.json").read_text())
    result = runner.invoke(app, ["table", str(folder / "table.json")])
    assert result.exit_code == 0, result.output
    readme = ROOT.joinpath("README.md").read_text()
    assert readme_table(readme, section=folder.name) == result.stdout.strip()
    assert len(table["rows"]) == table["variants_planned"] == variants
    # Every number of the table is the mean of the variant's committed report on that split.
    for row in table["rows"]:
        for split in table["splits"]:
            report = read_report(folder / "variants" / row["variant"] / f"eval_{split}.json")
            assert report["split"] == split and report["views"] == table["views"]
            for metric in ("auc", "final_coverage"):
                assert row[metric][split] == pytest.approx(report["summary"][metric]["mean"], abs=1e-12)


def test_readme_ablation_claims_follow_its_table():
    table = json.loads(ROOT.joinpath("results", "ablation", "table.json").read_text())
    # The summary's range and ranking claims follow the table.
    test_auc = {row["variant"]: 100 * row["auc"]["test"] for row in table["rows"]}
    text = _readme_words()
    assert f"within one point of test AUC ({min(test_auc.values()):.2f} to {max(test_auc.values()):.2f} %)" in text
    assert max(test_auc.values()) - min(test_auc.values()) < 1.0
    ranked = sorted(test_auc, key=test_auc.get, reverse=True)
    assert ranked[:2] == ["all_three", "pose_only"]


def test_readme_scan_rl_representation_claims_follow_its_table():
    table = json.loads(ROOT.joinpath("results", "scan_rl_representation", "table.json").read_text())
    auc = {row["variant"]: {split: 100 * row["auc"][split] for split in table["splits"]} for row in table["rows"]}
    teleport = {name: 100 * read_report(ROOT / "results" / "teleport" / f"{name}.json")["summary"]["auc"]["mean"]
                for name in ("uniform-hemisphere", "gennbv_box_cpu")}  # fmt: skip
    scan, gray = ("scan_rl_repr", "rgb_only")
    # In AUC the grayscale branch leads on val with two views only.
    leads = {(views, split): auc[f"{gray}_{views}"][split] > auc[f"{scan}_{views}"][split]
             for views in (2, 6) for split in ("val", "test")}  # fmt: skip
    assert [key for key, lead in leads.items() if lead] == [(2, "val")]
    six = auc[f"{scan}_6"]["test"]
    assert all(auc[name]["test"] < teleport["uniform-hemisphere"] for name in auc)
    _assert_readme_says(
        (
            f"by {six - auc[f'{scan}_2']['test']:.1f} and {auc[f'{gray}_6']['test'] - auc[f'{gray}_2']['test']:.1f} "
            "points of test AUC",
            f"by {six - auc[f'{gray}_6']['test']:.1f} points on test with six.",
            f"reaches {six:.2f} % test AUC, below `uniform-hemisphere` ({teleport['uniform-hemisphere']:.2f} %), its "
            f"teacher, and the box policy with all three sources ({teleport['gennbv_box_cpu']:.2f} %,",
        )
    )


def test_readme_radiance_table_and_its_claims_follow_the_radiance_reports():
    reports = sorted(ROOT.joinpath("results", "radiance").glob("*.json"))
    result = runner.invoke(app, ["table", *map(str, reports)])
    assert result.exit_code == 0, result.output
    assert readme_table(ROOT.joinpath("README.md").read_text(), section="radiance") == result.stdout.strip()
    loaded = {read_report(path)["policy"]: read_report(path) for path in reports}
    assert {"uncertainty-nerf", "activermap"} <= set(loaded)
    assert {report["num_scenes"] for report in loaded.values()} == {10}
    text = _readme_words()

    def per_view(name: str) -> float:
        return loaded[name]["wall_time_s"] / (loaded[name]["views"] - 1)

    def at_view(name: str, view: int) -> float:
        curves = [e["coverage_curve"] for e in loaded[name]["episodes"]]
        return 100 * float(np.mean([c[min(view, len(c)) - 1] for c in curves]))

    nerf, rmap = per_view("uncertainty-nerf"), per_view("activermap")
    assert f"They cost {nerf:.1f} s (`uncertainty-nerf`) and {rmap:.1f} s" in text
    assert f"{per_view('uncertainty-nerf') / 10:.1f} s per view per house" in text
    assert f"`uniform-hemisphere` took {per_view('uniform-hemisphere'):.1f} s per view for the 10" in text
    claim = (
        f"{at_view('uncertainty-nerf', 5):.1f} and {at_view('activermap', 5):.1f} % mean coverage at view 5, against "
        f"{at_view('uniform-hemisphere', 5):.1f} % for `uniform-hemisphere` and {at_view('greedy-ig', 5):.1f} %"
    )
    assert claim in text
    for name in ("uncertainty-nerf", "activermap"):
        assert at_view("random-hemisphere", 20) - at_view(name, 20) < 2.0
    # Scan-RL's place among them, on these houses and on all test houses.
    auc = {name: 100 * report["summary"]["auc"]["mean"] for name, report in loaded.items()}
    below = ("uncertainty-nerf", "activermap", "random-hemisphere")
    assert all(auc["scan_rl_cpu"] > auc[name] for name in below) and auc["scan_rl_cpu"] < auc["uniform-hemisphere"]
    full = {name: read_report(ROOT / "results" / f"{name}.json")["summary"]["auc"]["mean"]
            for name in ("scan_rl_cpu", "uniform-hemisphere")}  # fmt: skip
    assert full["scan_rl_cpu"] > full["uniform-hemisphere"]
    assert f"the shipped Scan-RL policy (`scan_rl_cpu`, {auc['scan_rl_cpu']:.2f} %)" in text


def _episodes_report(policy, aucs, **settings):
    """A report with one episode per (scene, auc) pair and a summary of their means."""
    episodes = [{"scene": scene, "auc": auc, "final_coverage": auc + 0.1} for scene, auc in aucs]
    mean = float(np.mean([auc for _, auc in aucs]))
    return _report(policy, [0], mean, mean + 0.1, 0.03, 200.0, **settings) | {"episodes": episodes}


def test_category_table_means_each_family_and_category_by_hand():
    from nbvtai.reporting.tables import category_table

    scenes = ("house_chalet_0000", "house_chalet_0001", "object_ring_0004", "drone_scan")
    a = _episodes_report("a", list(zip(scenes, (0.5, 0.7, 0.9, 0.2))))
    b = _episodes_report("b", list(zip(scenes, (0.8, 0.8, 0.4, 0.4))))
    assert category_table([b, a]).splitlines() == [
        "| policy | chalet | drone_scan | ring | all |",
        "|---|---|---|---|---|",
        "| a | 60.00 | 20.00 | 90.00 | 57.50 |",
        "| b | 80.00 | 40.00 | 40.00 | 60.00 |",
    ]
    assert category_table([a], metric="final_coverage").splitlines()[2] == "| a | 70.00 | 30.00 | 100.00 | 67.50 |"
    with pytest.raises(ValueError, match="its scenes differ"):
        category_table([a, _episodes_report("c", [("house_chalet_0000", 0.5)])], sources=["a.json", "c.json"])
    with pytest.raises(ValueError, match="metric must be one of"):
        category_table([a], metric="chamfer")


def test_scene_group_reads_the_generated_names():
    from nbvtai.geometry.procedural import house_specs, object_specs, scene_group

    assert {scene_group(s.name) for s in house_specs(12)} == {s.family for s in house_specs(12)}
    assert [scene_group(s.name) for s in object_specs(3, categories=["ring"])] == ["ring"] * 3
    assert scene_group("house_chalet_12") is None and scene_group("my_mesh") is None


def test_nbv_table_by_category_prints_the_committed_object_reports_per_category():
    reports = sorted(ROOT.joinpath("results", "objects").glob("*.json"))
    result = runner.invoke(app, ["table", *map(str, reports), "--by-category", "auc"])
    assert result.exit_code == 0, result.output
    header = result.stdout.splitlines()[0]
    assert header == "| policy | canopy | ring | shell | all |"


def _category_means(report: dict, metric: str = "auc") -> dict[str, float]:
    """Mean of ``metric`` in percent per family or category of the report's scenes."""
    from nbvtai.geometry.procedural import scene_group

    groups: dict[str, list[float]] = {}
    for episode in report["episodes"]:
        groups.setdefault(scene_group(episode["scene"]) or episode["scene"], []).append(episode[metric])
    return {group: 100 * float(np.mean(values)) for group, values in groups.items()}


def test_readme_claims_about_the_box_policy_on_objects_follow_its_reports():
    box, uniform = (
        read_report(ROOT / "results" / "objects_teleport" / f"{n}.json")
        for n in ("gennbv_box_cpu", "uniform-hemisphere")
    )
    gap = {m: 100 * (uniform["summary"][m]["mean"] - box["summary"][m]["mean"]) for m in ("auc", "final_coverage")}
    by_box, by_uniform = _category_means(box), _category_means(uniform)
    gaps = {c: by_uniform[c] - by_box[c] for c in ("ring", "canopy", "shell")}
    claims = (
        f"falls {gap['auc']:.1f} points of AUC and {gap['final_coverage']:.1f} of FCR below `uniform-hemisphere`",
        f"by category it is {gaps['ring']:.1f} points below `uniform-hemisphere` on the rings, "
        f"{gaps['canopy']:.1f} on the canopies and {gaps['shell']:.1f} on the shells.",
    )
    _assert_readme_says(claims)


def test_readme_claims_about_the_shipped_policy_follow_its_reports():
    def load(*parts):
        return read_report(ROOT.joinpath("results", *parts))

    def mean(report, metric):
        return 100 * report["summary"][metric]["mean"]

    houses, uniform = load("gennbv_cpu.json"), load("uniform-hemisphere.json")
    by_scene = {e["scene"]: e["auc"] for e in uniform["episodes"]}
    wins = sum(e["auc"] > by_scene[e["scene"]] for e in houses["episodes"])
    objects, objects_uniform, objects_greedy = (
        load("objects", f"{n}.json") for n in ("gennbv_cpu", "uniform-hemisphere", "greedy-ig")
    )
    ours, theirs = _category_means(objects), _category_means(objects_uniform)
    real, real_uniform, real_greedy = (
        load("real", f"{n}.json") for n in ("gennbv_cpu", "uniform-hemisphere", "greedy-ig")
    )
    # The two policies shipped before: the coarse camera's (the same recipe with a 96 x 96 camera on 0.3 m
    # voxels) and, before it, the houses-only one.
    coarse = {
        name: load("training", "orbit_coarse_camera", f"{name}.json") for name in ("test", "test_objects", "real")
    }
    before = {
        name: load("training", "orbit_houses_only", f"{name}.json")
        for name in ("test_textured", "test_objects", "real")
    }
    for earlier in (coarse, before):
        assert {(earlier[n]["split"], earlier[n]["dataset"]) for n in earlier} == {
            ("test", "data/default"),
            ("test_objects", "data/default"),
            ("test", "data/real"),
        }
    claims = (
        f"It beats `uniform-hemisphere` on {wins} of the {len(houses['episodes'])} test houses, by "
        f"{mean(houses, 'auc') - mean(uniform, 'auc'):.1f} points of AUC on average, and ends "
        f"{mean(houses, 'final_coverage') - mean(uniform, 'final_coverage'):.1f} points above it in FCR;",
        f"scored {mean(coarse['test'], 'auc'):.2f} % AUC on the same test houses; its record and reports are in "
        "`results/training/orbit_coarse_camera/`.",
        f"scores {mean(before['test_textured'], 'auc'):.2f} % AUC on the same test houses, below this one;",
        f"is {mean(objects_uniform, 'auc') - mean(objects, 'auc'):.1f} points of AUC below `uniform-hemisphere` on "
        f"these three and {mean(objects_uniform, 'final_coverage') - mean(objects, 'final_coverage'):.1f} points "
        "below it in FCR, and beats `greedy-ig` on both.",
        f"it is {ours['ring'] - theirs['ring']:.1f} points of AUC above `uniform-hemisphere` on the rings, "
        f"{theirs['canopy'] - ours['canopy']:.1f} below it on the canopies and {theirs['shell'] - ours['shell']:.1f} "
        "below it on the shells.",
        "The policy shipped before it, trained with the coarser camera, scored "
        f"{mean(coarse['test_objects'], 'auc'):.2f} % AUC on the same objects",
        f"the houses-only policy before that one {mean(before['test_objects'], 'auc'):.2f} %",
        f"The shipped policy is {mean(real, 'auc') - mean(real_uniform, 'auc'):.1f} points of AUC above "
        f"`uniform-hemisphere` and {mean(real, 'auc') - mean(real_greedy, 'auc'):.1f} above `greedy-ig`, and above "
        "both in FCR;",
        f"the policy shipped before it scored {mean(coarse['real'], 'auc'):.2f} % AUC and "
        f"{mean(coarse['real'], 'final_coverage'):.2f} % FCR on the same meshes",
        f"the houses-only policy before that one {mean(before['real'], 'auc'):.2f} % AUC and "
        f"{mean(before['real'], 'final_coverage'):.2f} % FCR",
    )
    assert ours["shell"] < theirs["shell"] and ours["canopy"] < theirs["canopy"] and ours["ring"] > theirs["ring"]
    assert mean(houses, "final_coverage") > mean(uniform, "final_coverage")
    assert mean(before["test_textured"], "auc") < mean(houses, "auc")
    assert mean(objects, "final_coverage") < mean(objects_uniform, "final_coverage")
    assert all(mean(objects, m) > mean(objects_greedy, m) for m in ("auc", "final_coverage"))
    assert mean(real, "final_coverage") > max(mean(r, "final_coverage") for r in (real_uniform, real_greedy))
    assert mean(real, "auc") > mean(real_uniform, "auc")
    _assert_readme_says(claims)


def test_readme_claims_about_the_shipped_policys_training_follow_its_logs():
    training = ROOT / "nbvtai" / "policies" / "pretrained" / "training"
    evals, steps, elapsed_s = _training_record(training)
    best = max(evals, key=lambda row: float(row["auc"]))
    last = evals[-1]
    claims = (
        f"{steps:,} env steps in {round(elapsed_s / 60)} minutes ({round(steps / elapsed_s)} steps/s",
        f"Its checkpoint is the one of {int(best['step']):,} steps, the best of the {len(evals)} periodic "
        f"evaluations on the val split (48 scenes: 32 houses, 16 objects), at {100 * float(best['auc']):.2f} % "
        f"val AUC; the last evaluation, at {int(last['step']):,} steps, was "
        f"{100 * (float(best['auc']) - float(last['auc'])):.2f} points below it.",
    )
    assert int(last["step"]) == steps
    config = load_config(training / "config.yaml", TrainConfig)
    assert config.eval_split == "val" and config.eval_scenes == 0
    # It trained with the evaluation camera and voxel, and configs/train_cpu.yaml is its recipe.
    evaluation = load_config(ROOT / "configs" / "eval_cpu.yaml")
    assert (config.env.camera, config.env.coverage) == (evaluation.camera, evaluation.coverage)
    recipe = load_config(ROOT / "configs" / "train_cpu.yaml", TrainConfig)
    assert dataclasses.replace(config, total_timesteps=recipe.total_timesteps) == recipe
    _assert_readme_says(claims)


def test_readme_claims_about_the_scan_rl_policy_follow_its_reports_and_logs():
    evals, steps, elapsed_s = _training_record(ROOT / "nbvtai" / "policies" / "pretrained" / "training_scan_rl")
    aucs = [100 * float(row["auc"]) for row in evals]
    assert max(aucs) == aucs[-1] and int(evals[-1]["step"]) == steps
    houses = read_report(ROOT / "results" / "scan_rl_cpu.json")
    objects, gennbv_objects = (
        read_report(ROOT / "results" / "objects" / f"{n}.json") for n in ("scan_rl_cpu", "gennbv_cpu")
    )
    gap = {
        m: 100 * (objects["summary"][m]["mean"] - gennbv_objects["summary"][m]["mean"])
        for m in ("auc", "final_coverage")
    }
    assert gap["auc"] > 0 > gap["final_coverage"]
    # Above uniform-hemisphere and below greedy-ig and GenNBV in AUC on the test houses, below all three in FCR.
    others = {
        n: read_report(ROOT / "results" / f"{n}.json")["summary"]
        for n in ("uniform-hemisphere", "greedy-ig", "gennbv_cpu")
    }
    auc, fcr = houses["summary"]["auc"]["mean"], houses["summary"]["final_coverage"]["mean"]
    assert (
        others["uniform-hemisphere"]["auc"]["mean"]
        < auc
        < min(others[n]["auc"]["mean"] for n in ("greedy-ig", "gennbv_cpu"))
    )
    assert fcr < min(summary["final_coverage"]["mean"] for summary in others.values())
    claims = (
        f"{steps:,} env steps in {round(elapsed_s / 60)} minutes ({round(steps / elapsed_s)} steps/s)",
        f"the best of the {len(evals)} periodic val evaluations at {aucs[-1]:.2f} % val AUC; the val curve still "
        f"rose by {aucs[-1] - aucs[-3]:.2f} points over the last {int(evals[-1]['step']) - int(evals[-3]['step']):,}",
        f"it scores {100 * houses['summary']['auc']['mean']:.2f} % AUC and "
        f"{100 * houses['summary']['final_coverage']['mean']:.2f} % FCR",
        f"it is {gap['auc']:.1f} points of AUC above the GenNBV policy and {-gap['final_coverage']:.1f} points "
        "below it in FCR",
    )
    _assert_readme_says(claims)


def _assert_val_study_table(report: Path, section: str) -> None:
    """The README's table ``section`` is nbv table of a val study's report beside the val references
    (results/orbit_teacher/val_reference/: the shipped policy and two baselines, the evaluation camera, T = 30)."""
    references = sorted((ROOT / "results" / "orbit_teacher" / "val_reference").glob("*.json"))
    _assert_readme_table_of([*references, report], section)


def _assert_readme_table_of(reports: list[Path], section: str, split: str = "val", views: int = 30) -> None:
    """The README's table ``section`` is what nbv table prints of ``reports``, all of ``split`` at T = ``views``."""
    assert {(read_report(p)["split"], read_report(p)["views"]) for p in reports} == {(split, views)}
    result = runner.invoke(app, ["table", *map(str, reports)])
    assert result.exit_code == 0, result.output
    assert readme_table(ROOT.joinpath("README.md").read_text(), section=section) == result.stdout.strip()


def test_readme_orbit_teacher_table_and_claims_follow_its_reports_and_logs():
    folder = ROOT / "results" / "orbit_teacher"
    variant = folder / "variants" / "oracle_greedy_teacher"
    _assert_val_study_table(variant / "eval_val.json", "orbit_teacher_val")

    teacher_run, teacher_steps, teacher_s = _training_record(variant)
    scratch_run, _, _ = _training_record(ROOT / "results" / "training" / "orbit_coarse_camera")
    scratch = {int(row["step"]): 100 * float(row["auc"]) for row in scratch_run}
    teacher = {int(row["step"]): 100 * float(row["auc"]) for row in teacher_run}
    imitation = json.loads((variant / "imitation.json").read_text())
    assert imitation["teacher"] == "oracle-greedy" and [r["flown_by"] for r in imitation["rounds"]] == [
        "teacher", "clone", "clone"
    ]  # fmt: skip
    ours, shipped = read_report(variant / "eval_val.json"), read_report(folder / "val_reference" / "gennbv_cpu.json")

    def gap(metric):
        return 100 * (ours["summary"][metric]["mean"] - shipped["summary"][metric]["mean"])

    from nbvtai.geometry.procedural import scene_group

    ours_by, shipped_by = _category_means(ours), _category_means(shipped)
    houses = {scene_group(e["scene"]) for e in ours["episodes"] if e["scene"].startswith("house_")}
    objects = set(ours_by) - houses
    leads = sum(ours_by[g] > shipped_by[g] for g in houses)
    claims = (
        f"{imitation['samples']:,} samples) and trains PPO for {teacher_steps:,} env steps after it "
        f"({round(teacher_s / 60)} minutes in all,",
        f"the clone starts at {teacher[0]:.2f} % AUC and PPO takes it to {teacher[102400]:.2f} % at 102,400 steps, "
        f"where the run then shipped, trained from scratch, stood at {scratch[102400]:.2f} %; it ends at "
        f"{teacher[teacher_steps]:.2f} %, that run at {scratch[max(scratch)]:.2f} % after "
        f"{max(scratch):,} steps.",
        f"The teacher's run is {gap('auc'):.2f} points of AUC above the policy then shipped on val and "
        f"{-gap('final_coverage'):.2f} points below it in FCR:",
        f"it leads on {leads} of the {len(houses)} house families and trails on all {len(objects)} object categories",
    )
    assert all(ours_by[g] < shipped_by[g] for g in objects)
    _assert_readme_says(claims)


def test_readme_beam_teacher_table_and_claims_follow_its_reports_and_logs():
    from nbvtai.workflows.experiment_spec import load_experiment

    variant = ROOT / "results" / "beam_teacher" / "variants" / "oracle_beam_teacher"
    _assert_val_study_table(variant / "eval_val.json", "beam_teacher_val")
    (study,) = load_experiment(ROOT / "configs" / "experiments" / "beam_teacher.yaml").variants
    recorded = load_config(variant / "config.yaml", TrainConfig)
    assert recorded == dataclasses.replace(study.config, total_timesteps=102400)
    teacher_run, steps, seconds = _training_record(variant)
    scratch_run, _, _ = _training_record(ROOT / "nbvtai" / "policies" / "pretrained" / "training")
    teacher = {int(row["step"]): 100 * float(row["auc"]) for row in teacher_run}
    scratch = {int(row["step"]): 100 * float(row["auc"]) for row in scratch_run}
    imitation = json.loads((variant / "imitation.json").read_text())
    assert imitation["teacher"] == "oracle-beam" and [r["flown_by"] for r in imitation["rounds"]] == ["teacher"]
    errors = [epoch["action_mse"] for epoch in imitation["epochs"]]
    assert min(errors[2:]) > errors[1] - 0.002  # hardly lower after the second pass
    # The best checkpoint is the last: the val report is of 102,400 steps.
    assert steps == max(teacher) == 102400 and max(teacher, key=teacher.get) == steps
    assert round(100 * read_report(variant / "eval_val.json")["summary"]["auc"]["mean"], 2) == round(teacher[steps], 2)
    claims = (
        f"12 teacher episodes per training env ({imitation['samples']:,} samples, "
        f"{100 * imitation['teacher_final_coverage_mean']:.2f} % final coverage)",
        f"falls from {errors[0]:.3f} to {errors[1]:.3f} in the first two passes and ends at {errors[-1]:.3f} after "
        f"{len(errors)}:",
        f"the clone starts at {teacher[0]:.2f} % AUC, below `uniform-hemisphere`, and PPO takes it to "
        f"{teacher[51200]:.2f} % at 51,200 env steps and {teacher[102400]:.2f} % at 102,400, where the same recipe "
        f"trained from scratch (the first segment of the shipped run) stood at {scratch[51200]:.2f} % and "
        f"{scratch[102400]:.2f} %.",
        f"the run was stopped at {steps:,} ({round(seconds / 60)} minutes of PPO on the same 2-core machine), "
        f"{scratch[102400] - teacher[102400]:.2f} points behind.",
    )
    uniform = read_report(ROOT / "results" / "orbit_teacher" / "val_reference" / "uniform-hemisphere.json")
    assert teacher[0] < 100 * uniform["summary"]["auc"]["mean"]
    _assert_readme_says(claims)


def _house_and_object_means(report: dict, metric: str) -> tuple[float, float]:
    """Mean of ``metric`` in percent over a val report's 32 houses, then over its 16 objects."""
    houses = [e[metric] for e in report["episodes"] if e["scene"].startswith("house_")]
    others = [e[metric] for e in report["episodes"] if not e["scene"].startswith("house_")]
    assert len(houses) == 32 and len(others) == 16
    return 100 * float(np.mean(houses)), 100 * float(np.mean(others))


def test_readme_training_set_table_and_claims_follow_its_reports_and_logs():
    folder = ROOT / "results" / "training_set" / "variants" / "houses_only"
    _assert_val_study_table(folder / "eval_val.json", "training_set_val")

    houses_run, steps, seconds = _training_record(folder)
    shipped_run, shipped_steps, _ = _training_record(ROOT / "results" / "training" / "orbit_coarse_camera")
    assert steps == shipped_steps
    ours_curve = {int(row["step"]): 100 * float(row["auc"]) for row in houses_run}
    shipped_curve = {int(row["step"]): 100 * float(row["auc"]) for row in shipped_run}
    assert ours_curve.keys() == shipped_curve.keys()
    trail = [shipped_curve[s] - ours_curve[s] for s in ours_curve]
    assert min(trail) > 0  # the houses-only run trails at every periodic evaluation

    ours = read_report(folder / "eval_val.json")
    shipped = read_report(ROOT / "results" / "orbit_teacher" / "val_reference" / "gennbv_cpu.json")
    house_auc, object_auc = _house_and_object_means(ours, "auc")
    shipped_house_auc, shipped_object_auc = _house_and_object_means(shipped, "auc")
    house_fcr = _house_and_object_means(ours, "final_coverage")[0]
    shipped_house_fcr = _house_and_object_means(shipped, "final_coverage")[0]
    before = read_report(ROOT / "results" / "training" / "orbit_houses_only" / "test_textured.json")
    shipped_test = read_report(ROOT / "results" / "training" / "orbit_coarse_camera" / "test.json")
    claims = (
        f"budget ({steps:,} env steps) on the 256 training houses alone ({round(seconds / 60)} minutes on",
        f"by {min(trail):.2f} to {max(trail):.2f} points of AUC, and end at {ours_curve[steps]:.2f} % against "
        f"{shipped_curve[steps]:.2f} %.",
        f"On the 32 val houses the houses-only run is {house_auc - shipped_house_auc:.2f} points of AUC above the "
        f"mixed-set policy ({house_auc:.2f} against {shipped_house_auc:.2f} %) and {house_fcr - shipped_house_fcr:.2f} "
        f"points above it in FCR; on the 16 val objects, of the seven training categories, it is "
        f"{shipped_object_auc - object_auc:.2f} points below ({object_auc:.2f} against {shipped_object_auc:.2f} %).",
        "The houses-only policy is "
        f"{100 * (before['summary']['auc']['mean'] - shipped_test['summary']['auc']['mean']):.2f} points above the "
        "mixed-set one on the test houses;",
    )
    assert ours["summary"]["auc"]["mean"] < shipped["summary"]["auc"]["mean"]  # so the shipped policy stays
    _assert_readme_says(claims)


def test_readme_training_camera_table_and_claims_follow_its_reports_and_logs():
    study = ROOT / "results" / "training_camera" / "variants" / "evaluation_camera"
    _assert_val_study_table(study / "eval_val.json", "training_camera_val")
    # The study's run is the first segment of the shipped run, which was resumed after it.
    shipped = ROOT / "nbvtai" / "policies" / "pretrained" / "training"
    evals, steps, _ = _training_record(shipped)
    curve = {int(row["step"]): 100 * float(row["auc"]) for row in evals}
    fcr_curve = {int(row["step"]): 100 * float(row["final_coverage"]) for row in evals}
    summary = yaml.safe_load((study / "summary.yaml").read_text())
    (study_steps, study_seconds), (_, resumed_seconds) = _log_segments(shipped)
    study_curve = {step: auc for step, auc in curve.items() if step <= study_steps}
    assert summary["steps"] == study_steps and 100 * summary["best_auc"] == max(study_curve.values())
    study_best = max(study_curve, key=study_curve.get)
    best = max(curve, key=curve.get)
    later = [curve[step] for step in curve if step > study_steps]

    ours = read_report(study / "eval_val.json")
    resumed = read_report(ROOT / "results" / "training_camera" / "resumed" / "eval_val.json")
    coarse = read_report(ROOT / "results" / "orbit_teacher" / "val_reference" / "gennbv_cpu.json")
    assert round(100 * resumed["summary"]["auc"]["mean"], 2) == round(curve[best], 2)  # the periodic evaluation

    def gap(metric, a=ours, b=coarse):
        return 100 * (a["summary"][metric]["mean"] - b["summary"][metric]["mean"])

    (house, obj), (coarse_house, coarse_obj) = (_house_and_object_means(r, "auc") for r in (ours, coarse))
    resumed_house, resumed_obj = _house_and_object_means(resumed, "auc")
    others = [
        read_report(path)
        for path in (
            ROOT / "results" / "orbit_teacher" / "variants" / "oracle_greedy_teacher" / "eval_val.json",
            ROOT / "results" / "training_set" / "variants" / "houses_only" / "eval_val.json",
        )
    ]
    assert all(ours["summary"]["auc"]["mean"] > r["summary"]["auc"]["mean"] for r in [coarse, *others])

    def percent(report: Path, metric="auc"):
        return f"{100 * read_report(report)['summary'][metric]['mean']:.2f} %"

    def points(metric, *parts):
        """The shipped policy's lead over uniform-hemisphere in points (reports under results, in PARTS)."""
        folder = ROOT.joinpath("results", *parts)
        shipped_mean, uniform_mean = (
            read_report(folder / f"{name}.json")["summary"][metric]["mean"]
            for name in ("gennbv_cpu", "uniform-hemisphere")
        )
        return 100 * (shipped_mean - uniform_mean)

    before = ROOT / "results" / "training" / "orbit_coarse_camera"
    claims = (
        f"budget ({study_steps:,} env steps) with the evaluation camera ({round(study_seconds / 60)} minutes on the "
        "same",
        f"rise from {curve[min(curve)]:.2f} % AUC at {min(curve):,} steps to {curve[study_best]:.2f} % at "
        f"{study_best:,} (the chosen checkpoint) and end at {curve[study_steps]:.2f} %.",
        f"The evaluation camera's run is {gap('auc'):.2f} points of AUC above the coarse camera's on val and "
        f"{-gap('final_coverage'):.2f} points below it in FCR; by split it is {house - coarse_house:.2f} points above "
        f"it on the 32 val houses ({house:.2f} against {coarse_house:.2f} %) and {coarse_obj - obj:.2f} below on the "
        f"16 val objects ({obj:.2f} against {coarse_obj:.2f} %).",
        f"on the test houses {percent(study / 'test.json')} AUC against the coarse camera's "
        f"{percent(before / 'test.json')} and {percent(study / 'test.json', 'final_coverage')} FCR against "
        f"{percent(before / 'test.json', 'final_coverage')}, on the unseen object categories "
        f"{percent(study / 'test_objects.json')} against {percent(before / 'test_objects.json')}, and on the real "
        f"meshes {percent(study / 'real.json')} against {percent(before / 'real.json')}",
        f"to {steps:,} steps, the houses-only policy's budget, another {round(resumed_seconds / 60)} minutes.",
        f"to {curve[best]:.2f} % at {best:,} steps ({curve[steps]:.2f} % at {steps:,}).",
        f"That checkpoint, {gap('auc', resumed, ours):.2f} points of val AUC above the one of {study_best:,} steps and "
        f"{gap('final_coverage', resumed, ours):.2f} above it in FCR ({resumed_house:.2f} % on the val houses, "
        f"{resumed_obj:.2f} % on the val objects;",
        f"on the test houses it is {points('auc'):.1f} points of AUC above `uniform-hemisphere` and "
        f"{points('final_coverage'):.1f} above it in FCR, on the unseen object categories "
        f"{-points('auc', 'objects'):.1f} points of AUC and {-points('final_coverage', 'objects'):.1f} of FCR below "
        f"it, on the real meshes {points('auc', 'real'):.1f} points of AUC above it.",
    )
    # The resumed run's val AUC rose at each evaluation but the last, and its best is the shipped checkpoint.
    assert (
        all(b > a for a, b in zip([curve[study_steps], *later[:-2]], later[:-1], strict=True)) and later[-1] < later[-2]
    )
    assert best > study_steps and fcr_curve[best] > fcr_curve[study_best]
    assert points("auc") > 0 and points("final_coverage") > 0 and points("auc", "real") > 0
    assert points("auc", "objects") < 0 and points("final_coverage", "objects") < 0
    _assert_readme_says(claims)


def test_readme_claims_about_the_nbv_show_pictures_follow_the_shipped_policys_reports():
    def curve(parts, scene):
        (episode,) = [e for e in read_report(ROOT.joinpath("results", *parts))["episodes"] if e["scene"] == scene]
        return [100 * c for c in episode["coverage_curve"]]

    house = curve(["gennbv_cpu.json"], "house_chalet_0000")
    shell = curve(["objects", "gennbv_cpu.json"], "object_shell_0003")
    assert len(shell) == 20
    claims = (
        f"On the house the policy flies arcs around it and passes 80 % coverage at view "
        f"{next(view for view, c in enumerate(house, 1) if c >= 80.0)};",
        f"coverage is at {shell[7]:.1f} % after 8 views and gains {shell[-1] - shell[7]:.1f} points in the 12 after "
        "them;",
    )
    _assert_readme_says(claims)


def test_readme_oracle_beam_table_and_claims_follow_its_reports():
    folder = ROOT / "results" / "oracle_beam"
    references = ROOT / "results" / "orbit_teacher" / "val_reference"
    val = sorted(folder.glob("val_*.json"))
    reports = [references / "uniform-hemisphere.json", references / "greedy-ig.json",
               ROOT / "results" / "training_camera" / "resumed" / "eval_val.json", *val]  # fmt: skip
    _assert_readme_table_of(reports, "oracle_beam_val")

    def auc(path: Path, metric: str = "auc") -> float:
        return 100 * read_report(path)["summary"][metric]["mean"]

    v = {path.stem.removeprefix("val_"): auc(path) for path in val}
    assert read_report(folder / "val_dense.json")["policy_options"] == {"elevations": 12, "azimuths": 32}
    assert [read_report(folder / f"val_{b}.json")["policy_options"] for b in ("b1", "b64")] == [
        {"beam_width": 1}, {"beam_width": 64}]  # fmt: skip
    results, objects = ROOT / "results", ROOT / "results" / "objects"
    dense_houses, dense_objects = auc(folder / "test_dense.json"), auc(folder / "test_objects_dense.json")
    target = auc(objects / "uniform-hemisphere.json") + 5.0
    schedule = ROOT / "results" / "objects_schedule" / "test_objects_uniform_4x5.json"
    default = objects / "uniform-hemisphere.json"
    claims = (
        f"is already {v['b1'] - v['oracle_greedy']:.2f} points of AUC above `oracle-greedy`",
        f"A beam of 16 adds {v['b16'] - v['b1']:.2f} points and one of 64 another {v['b64'] - v['b16']:.2f},",
        f"azimuths=32`) add {v['dense'] - v['b16']:.2f} points to the default's 100.",
        f"`oracle-beam` is {auc(results / 'oracle-beam.json') - auc(results / 'oracle-greedy.json'):.2f} points of "
        f"AUC above `oracle-greedy` on the houses and "
        f"{auc(objects / 'oracle-beam.json') - auc(objects / 'oracle-greedy.json'):.2f} on the objects.",
        f"it reaches {dense_houses:.2f} % on the houses and {dense_objects:.2f} % on the objects",
        f"the shipped policy is {dense_houses - auc(results / 'gennbv_cpu.json'):.2f} points of AUC below that planner "
        f"on the test houses and {dense_objects - auc(objects / 'gennbv_cpu.json'):.2f} below it on the unseen "
        f"objects. A policy 5 points above `uniform-hemisphere` on the objects ({target:.2f} %) would come within "
        f"{dense_objects - target:.2f} points of a planner that knows the mesh.",
        f"scores {auc(schedule):.2f} % AUC and {auc(schedule, 'final_coverage'):.2f} % FCR on the same objects",
        f"{auc(schedule) - auc(default):.2f} points of AUC above the default and "
        f"{auc(default, 'final_coverage') - auc(schedule, 'final_coverage'):.2f} below it in FCR.",
    )
    assert read_report(schedule)["policy_options"] == {"heights": 4, "azimuths": 5}
    _assert_readme_says(claims)


def _curves_table(steps: list[int], rows: list[tuple[str, list[float]]]) -> str:
    """A markdown table of periodic evaluations: one column per env step, one row per (label, values in %)."""
    lines = ["| env steps | " + " | ".join(f"{step:,}" for step in steps) + " |", "|---|" + "---|" * len(steps)]
    lines += [f"| {label} | " + " | ".join(f"{value:.2f}" for value in values) + " |" for label, values in rows]
    return "\n".join(lines)


def test_readme_pose_encoding_curves_table_and_claims_follow_both_runs_records():
    from nbvtai.workflows.experiment_spec import load_experiment

    run = ROOT / "results" / "pose_encoding" / "variants" / "sincos"
    (variant,) = load_experiment(ROOT / "configs" / "experiments" / "pose_encoding.yaml").variants
    recorded = load_config(run / "config.yaml", TrainConfig)
    assert recorded == dataclasses.replace(variant.config, total_timesteps=409600)
    sincos, steps, seconds = _training_record(run)
    shipped, _, _ = _training_record(ROOT / "nbvtai" / "policies" / "pretrained" / "training")
    distinct = {int(row["step"]): row for row in shipped}
    at = [int(row["step"]) for row in sincos]
    assert at[-1] == steps == 409600 and [end for end, _ in _log_segments(run)] == [256000, steps]

    def values(rows, key):
        return [100 * float(row[key]) for row in rows]

    ours, theirs = sincos, [distinct[step] for step in at]
    table = _curves_table(at, [
        ("distinct AUC %", values(theirs, "auc")), ("sincos AUC %", values(ours, "auc")),
        ("distinct FCR %", values(theirs, "final_coverage")), ("sincos FCR %", values(ours, "final_coverage")),
    ])  # fmt: skip
    assert table in ROOT.joinpath("README.md").read_text()
    gaps = [a - b for a, b in zip(values(theirs, "auc"), values(ours, "auc"), strict=True)]
    later = gaps[at.index(204800) :]
    assert min(gaps[:3]) > 0 and min(later) < 0 < max(later)  # behind at first, then each ahead in turn

    # The best checkpoints of both runs on val, beside two baselines.
    distinct_report = ROOT / "results" / "training_camera" / "variants" / "evaluation_camera" / "eval_val.json"
    references = [ROOT / "results" / "orbit_teacher" / "val_reference" / f"{name}.json"
                  for name in ("uniform-hemisphere", "greedy-ig")]  # fmt: skip
    _assert_readme_table_of([*references, distinct_report, run / "eval_val.json"], "pose_encoding_val")
    a, b = read_report(run / "eval_val.json"), read_report(distinct_report)
    assert round(100 * a["summary"]["auc"]["mean"], 2) == round(max(values(ours, "auc")), 2)
    (a_houses, a_objects), (b_houses, b_objects) = (_house_and_object_means(r, "auc") for r in (a, b))
    claims = (
        f"stopped at {at[-4]:,} steps and resumed from that checkpoint, {round(seconds / 60)} minutes in all",
        f"`sincos` trails `distinct` by {min(gaps[:3]):.2f} to {max(gaps[:3]):.2f} points of val AUC at the first "
        f"three evaluations; from 204,800 steps on the two are within {max(map(abs, later)):.2f} points of each other",
        f"The best checkpoints are {100 * (a['summary']['auc']['mean'] - b['summary']['auc']['mean']):.2f} points of "
        f"val AUC apart: {a_houses - b_houses:.2f} points in favour of `sincos` on the 32 val houses ({a_houses:.2f} "
        f"against {b_houses:.2f} %) and {b_objects - a_objects:.2f} in favour of `distinct` on the 16 val objects "
        f"({a_objects:.2f} against {b_objects:.2f} %).",
    )
    _assert_readme_says(claims)
