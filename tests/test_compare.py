"""A rerun's reports against the record's: the largest difference of a mean and the tolerance
(nbvtai.reporting.compare, ``nbv table REPORTS --against FOLDER``)."""

from pathlib import Path

import pytest
from typer.testing import CliRunner

from cli.main import app
from nbvtai.reporting.compare import (
    MEAN_TOLERANCE_POINTS,
    compare_with_record,
    difference_table,
    read_record,
    verdict,
)
from nbvtai.reporting.reports import REPORT_VERSION, read_report, write_report

runner = CliRunner()


def _write(folder: Path, policy: str, auc: float, fcr: float, **settings) -> Path:
    """A report of one episode (its metrics the summary's means) as nbv eval writes it, into FOLDER/POLICY.json."""
    episode = {"scene": "house_chalet_0000", "seed": 0, "auc": auc, "final_coverage": fcr, "chamfer_l1_m": 0.03,
               "chamfer_squared_m2": 0.001, "path_length_m": 300.0, "collisions": 0,
               "coverage_curve": [0.5, fcr], "poses_m_rad": []}  # fmt: skip
    means = {k: episode[k] for k in ("auc", "final_coverage", "chamfer_l1_m", "chamfer_squared_m2", "path_length_m")}
    summary = {k: {"mean": v, "std": 0.0, "count": 1.0} for k, v in (means | {"collisions": 0.0}).items()}
    report = {"report_version": REPORT_VERSION, "policy": policy, "split": "test", "views": 2, "seeds": [0],
              "num_scenes": 1, "depth_resolution": [200, 200], "coverage_voxel_m": 0.2, "gt": "all",
              "config": {"collision": {"check": "path"}}, "summary": summary,
              "episodes": [episode]} | settings  # fmt: skip
    folder.mkdir(parents=True, exist_ok=True)
    json_path, _ = write_report(report, folder / f"{policy}.json")
    return json_path


def _write_all(folder: Path, **means: tuple[float, float]) -> list[Path]:
    """One report per policy=(AUC, FCR) into FOLDER."""
    return [_write(folder, policy, auc, fcr) for policy, (auc, fcr) in means.items()]


@pytest.fixture
def record(tmp_path):
    """A record folder of two reports: gennbv_cpu at 88.31 / 97.07 and scan_rl_cpu at 84.19 / 94.21."""
    _write_all(tmp_path / "record", gennbv_cpu=(0.8831, 0.9707), scan_rl_cpu=(0.8419, 0.9421))
    return tmp_path / "record"


def _compare(reports: list[Path], record_folder: Path):
    loaded, sources = read_record(record_folder)
    return compare_with_record([read_report(p) for p in reports], loaded, [str(p) for p in reports], sources)


def test_another_cpus_rerun_is_within_the_tolerance(tmp_path, record):
    # The cross-machine differences the tolerance is chosen from: -0.01 / -0.02 and +0.01 / +0.03 points.
    rerun = _write_all(tmp_path / "rerun", gennbv_cpu=(0.8830, 0.9705), scan_rl_cpu=(0.8420, 0.9424))
    comparison = _compare(rerun, record)
    differences = {(d.policy, d.metric): d.difference_points for d in comparison.differences}
    assert differences == pytest.approx({
        ("gennbv_cpu", "auc"): -0.01, ("gennbv_cpu", "final_coverage"): -0.02,
        ("scan_rl_cpu", "auc"): 0.01, ("scan_rl_cpu", "final_coverage"): 0.03,
    })  # fmt: skip
    largest = comparison.largest
    assert (largest.policy, largest.metric) == ("scan_rl_cpu", "final_coverage")
    assert largest.difference_points == pytest.approx(0.03)
    assert comparison.within_tolerance and not comparison.problems and not comparison.not_rerun
    assert verdict(comparison) == (
        f"largest difference of a mean: 0.030 points (scan_rl_cpu, FCR): within the tolerance of "
        f"{MEAN_TOLERANCE_POINTS:g} points"
    )


def test_a_mean_that_moved_further_is_outside_the_tolerance(tmp_path, record):
    # gennbv_cpu's AUC 0.15 points below the record's (88.16 against 88.31); its FCR and scan_rl_cpu agree.
    rerun = _write_all(tmp_path / "rerun", gennbv_cpu=(0.8816, 0.9707), scan_rl_cpu=(0.8419, 0.9421))
    comparison = _compare(rerun, record)
    assert comparison.largest.difference_points == pytest.approx(-0.15)
    assert not comparison.within_tolerance
    assert verdict(comparison).startswith("largest difference of a mean: 0.150 points (gennbv_cpu, AUC): outside")


def test_the_difference_table_puts_each_mean_beside_the_records(tmp_path, record):
    rerun = _write_all(tmp_path / "rerun", gennbv_cpu=(0.8830, 0.9705), scan_rl_cpu=(0.8420, 0.9424))
    assert difference_table(_compare(rerun, record)).splitlines() == [
        "| policy | AUC % | record AUC % | AUC difference | FCR % | record FCR % | FCR difference |",
        "|---|---|---|---|---|---|---|",
        "| scan_rl_cpu | 84.20 | 84.19 | +0.010 | 94.24 | 94.21 | +0.030 |",
        "| gennbv_cpu | 88.30 | 88.31 | -0.010 | 97.05 | 97.07 | -0.020 |",
    ]


def test_a_report_without_a_counterpart_or_measured_differently_fails_without_a_number(tmp_path, record):
    rerun = [
        _write(tmp_path / "rerun", "gennbv_cpu", 0.8831, 0.9707, num_scenes=2),
        _write(tmp_path / "rerun", "greedy-ig", 0.8595, 0.9617),
    ]
    comparison = _compare(rerun, record)
    assert comparison.differences == () and not comparison.within_tolerance
    assert comparison.problems == (
        f"{rerun[0]}: num_scenes is 2 but {record / 'gennbv_cpu.json'} has 1; not comparable",
        f"{rerun[1]}: the record has no report of greedy-ig",
    )
    assert comparison.not_rerun == ("scan_rl_cpu",)
    assert verdict(comparison).startswith("2 reports not comparable with the record: outside")


def test_a_run_of_fewer_policies_compares_those_and_names_the_rest(tmp_path, record):
    comparison = _compare([_write(tmp_path / "rerun", "gennbv_cpu", 0.8831, 0.9707)], record)
    assert comparison.within_tolerance and comparison.not_rerun == ("scan_rl_cpu",)
    assert [r["policy"] for r in comparison.record_reports] == ["gennbv_cpu"]


def test_two_record_reports_of_one_policy_are_refused(tmp_path, record):
    write_report(read_report(record / "gennbv_cpu.json"), record / "copy.json")
    with pytest.raises(ValueError, match=r"gennbv_cpu\.json: a second report of gennbv_cpu beside .*copy\.json"):
        _compare([_write(tmp_path / "rerun", "gennbv_cpu", 0.8831, 0.9707)], record)


def test_read_record_names_a_missing_folder_and_a_file_that_is_no_report(tmp_path, record):
    with pytest.raises(ValueError, match=r"nowhere: no such folder"):
        read_record(tmp_path / "nowhere")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match=r"empty: holds no reports"):
        read_record(tmp_path / "empty")
    (record / "notes.json").write_text("{}")
    with pytest.raises(ValueError, match=r"notes\.json: not an nbvtai evaluation report"):
        read_record(record)


def test_nbv_table_against_exits_0_within_the_tolerance_and_1_outside(tmp_path, record):
    close = _write_all(tmp_path / "close", gennbv_cpu=(0.8830, 0.9705), scan_rl_cpu=(0.8420, 0.9424))
    result = runner.invoke(app, ["table", *map(str, close), "--against", str(record)])
    assert result.exit_code == 0, result.output
    lines = result.output.splitlines()
    # The rerun's table, then the record's (both sorted by AUC), the means side by side and the verdict.
    assert lines[2:4] == [
        "| scan_rl_cpu | 84.20 | 94.24 | 0.030 | 300 |", "| gennbv_cpu | 88.30 | 97.05 | 0.030 | 300 |"
    ]
    at = lines.index(f"the record ({record}):")
    assert lines[at + 3 : at + 5] == [
        "| scan_rl_cpu | 84.19 | 94.21 | 0.030 | 300 |", "| gennbv_cpu | 88.31 | 97.07 | 0.030 | 300 |"
    ]
    assert "| gennbv_cpu | 88.30 | 88.31 | -0.010 | 97.05 | 97.07 | -0.020 |" in lines
    assert lines[-1].startswith("largest difference of a mean: 0.030 points (scan_rl_cpu, FCR): within")

    far = [_write(tmp_path / "far", "gennbv_cpu", 0.8816, 0.9707)]
    result = runner.invoke(app, ["table", *map(str, far), "--against", str(record)])
    assert result.exit_code == 1, result.output
    assert "in the record but not rerun: scan_rl_cpu" in result.output
    verdict_line = result.output.splitlines()[-1]
    assert verdict_line.startswith("largest difference of a mean: 0.150 points (gennbv_cpu, AUC): outside")


def test_nbv_table_against_a_missing_folder_is_one_error_line(tmp_path, record):
    report = _write(tmp_path / "rerun", "gennbv_cpu", 0.8831, 0.9707)
    result = runner.invoke(app, ["table", str(report), "--against", str(tmp_path / "nowhere")])
    assert result.exit_code == 2
    assert result.output.strip() == f"error: {tmp_path / 'nowhere'}: no such folder of reports"
    result = runner.invoke(app, ["table", str(report), "--against", str(record), "--by-category", "auc"])
    assert result.exit_code == 2 and result.output.strip().startswith("error: --against compares the results table")
