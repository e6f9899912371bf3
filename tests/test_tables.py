"""nbv table: reports of nbv eval as a markdown results table, on hand-made reports (tests/fixtures/reports/)."""

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app
from nbvtai.reporting.reports import read_report
from nbvtai.reporting.tables import (
    README_BEGIN,
    README_END,
    readme_markers,
    readme_table,
    replace_readme_table,
    results_table,
)

FIXTURES = Path(__file__).resolve().parent / "fixtures" / "reports"
"""Three hand-made reports of 4 views on the same three scenes (two chalets, one ring): uniform-hemisphere and
greedy-ig with seed 0, random with seeds 0 and 1."""
HEADER = ["| policy | AUC % | FCR % | Chamfer L1 (m) | path (m) |", "|---|---|---|---|---|"]
runner = CliRunner()


def _fixture_paths() -> list[Path]:
    return [FIXTURES / f"{name}.json" for name in ("uniform-hemisphere", "greedy-ig", "random")]


def _report(policy, seeds, auc, fcr, chamfer, path, **settings):
    """A report as nbv eval writes it, reduced to what a table reads (a summary of means)."""
    means = {"auc": auc, "final_coverage": fcr, "chamfer_l1_m": chamfer, "path_length_m": path}
    report = {"policy": policy, "seeds": seeds, "summary": {k: {"mean": v, "std": 0.0} for k, v in means.items()}}
    settings = {"split": "test", "views": 30, "num_scenes": 50, "depth_resolution": [200, 200], "coverage_voxel_m": 0.2,
                "gt": "all", "config": {"collision": {"check": "path"}}} | settings  # fmt: skip
    return report | settings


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
    path_rule = _report("a", [0], 0.5, 0.6, 0.1, 10.0)
    pose_rule = _report("b", [0], 0.6, 0.6, 0.1, 10.0, config={"collision": {"check": "pose"}})
    assert len(results_table([path_rule, {**path_rule, "policy": "c"}]).splitlines()) == 4
    with pytest.raises(ValueError, match="collision_check is 'pose' but a.json has 'path'"):
        results_table([path_rule, pose_rule], sources=["a.json", "b.json"])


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


def test_nbv_table_prints_the_hand_computed_means_of_the_fixture_reports():
    result = runner.invoke(app, ["table", *map(str, _fixture_paths())])
    assert result.exit_code == 0, result.output
    # AUC: random (0.25 + 0.375 + 0.2 + 0.275 + 0.1 + 0.3) / 6, uniform (0.6 + 0.6 + 0.425) / 3,
    # greedy (0.725 + 0.475 + 0.65) / 3; FCR, Chamfer and path likewise.
    assert result.stdout.splitlines() == HEADER + [
        "| random (2 seeds) | 25.00 | 35.00 | 0.100 | 200 |",
        "| uniform-hemisphere | 54.17 | 76.67 | 0.040 | 100 |",
        "| greedy-ig | 61.67 | 83.33 | 0.030 | 130 |",
    ]


def test_nbv_table_writes_it_into_a_readme(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{README_BEGIN}\n| stale |\n{README_END}\noutro\n")
    result = runner.invoke(app, ["table", *map(str, _fixture_paths()), "--readme", str(readme)])
    assert result.exit_code == 0, result.output
    text = readme.read_text()
    assert readme_table(text) == results_table([read_report(p) for p in _fixture_paths()])
    assert text.startswith("intro\n") and text.endswith(f"{README_END}\noutro\n") and "stale" not in text
    assert not list(tmp_path.glob(".*tmp*"))


def test_nbv_table_by_category_prints_the_hand_computed_category_means():
    result = runner.invoke(app, ["table", *map(str, _fixture_paths()), "--by-category", "auc"])
    assert result.exit_code == 0, result.output
    # random's chalets: (0.25 + 0.375 + 0.2 + 0.275) / 4; its ring: (0.1 + 0.3) / 2.
    assert result.stdout.splitlines() == [
        "| policy | chalet | ring | all |",
        "|---|---|---|---|",
        "| random (2 seeds) | 27.50 | 20.00 | 25.00 |",
        "| uniform-hemisphere | 60.00 | 42.50 | 54.17 |",
        "| greedy-ig | 60.00 | 65.00 | 61.67 |",
    ]
