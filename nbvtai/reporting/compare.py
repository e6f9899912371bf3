"""A rerun's evaluation reports against the committed record's: the largest difference of a mean, and whether
it lies within :data:`MEAN_TOLERANCE_POINTS` (``nbv table REPORTS --against results/``, the end of
``make demo``).

Each report is matched with the record's report of the same policy name (its planner options included, e.g.
``oracle-beam (beam_width=64)``); the pair must have been measured the same way (the table's
:data:`~nbvtai.reporting.tables.COMPARED_SETTINGS` and the seeds), otherwise the comparison fails without
a number. Like the tables, it reads reports without Taichi or torch.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from nbvtai.reporting.reports import read_report
from nbvtai.reporting.tables import COMPARED_SETTINGS, policy_label, report_setting

MEAN_TOLERANCE_POINTS = 0.1
"""Largest absolute difference, in points (percent), between a rerun's mean AUC or FCR and the record's that
still counts as the same result. The same evaluation on another host's CPU gives means 0.01 to 0.03 points
apart (88.30 / 97.05 against the record's 88.31 / 97.07 for the shipped policy on the test houses, 84.20 /
94.24 against 84.19 / 94.21 for Scan-RL's; likely floating-point sums in another order, which a policy that
reacts to what it saw turns into slightly different poses); 0.1 points is over three times the largest of
those, and a mean that moved further has changed for a reason worth finding (the code, the data or a
setting)."""

COMPARED_MEANS = ("auc", "final_coverage")
"""The summary means compared, each shown in points (percent)."""

_MEAN_NAMES = {"auc": "AUC", "final_coverage": "FCR"}


@dataclass(frozen=True)
class MeanDifference:
    """One mean of one policy in a rerun and in the record, both in points (percent)."""

    policy: str
    """The row's policy label (:func:`nbvtai.reporting.tables.policy_label`)."""
    metric: str
    """A key of :data:`COMPARED_MEANS`."""
    rerun_points: float
    record_points: float

    @property
    def difference_points(self) -> float:
        """Rerun minus record, in points."""
        return self.rerun_points - self.record_points


@dataclass(frozen=True)
class RecordComparison:
    """A rerun's reports against the record's: every compared mean, and what could not be compared."""

    differences: tuple[MeanDifference, ...]
    problems: tuple[str, ...]
    """One line per report that has no counterpart in the record or was measured differently from it."""
    not_rerun: tuple[str, ...]
    """Policy labels of record reports that the rerun has no report of (a run of fewer policies)."""
    record_reports: tuple[Mapping[str, Any], ...]
    """The record's counterparts of the rerun's reports, in the rerun's order (for the record's table)."""
    tolerance_points: float = MEAN_TOLERANCE_POINTS

    @property
    def largest(self) -> MeanDifference | None:
        """The difference of largest magnitude (None without any)."""
        return max(self.differences, key=lambda d: abs(d.difference_points), default=None)

    @property
    def within_tolerance(self) -> bool:
        """Every report had a counterpart measured the same way, and every mean lies within the tolerance."""
        return (
            not self.problems
            and bool(self.differences)
            and all(abs(d.difference_points) <= self.tolerance_points for d in self.differences)
        )


def read_record(folder: str | Path) -> tuple[list[dict[str, Any]], list[str]]:
    """The reports of a record folder (its ``*.json`` files, not its subfolders) and their paths.

    Raises:
        ValueError: the folder is missing or holds no JSON file, or one of them is not a report; the
            message names it.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"{folder}: no such folder of reports")
    paths = sorted(folder.glob("*.json"))
    if not paths:
        raise ValueError(f"{folder}: holds no reports (*.json)")
    return [read_report(path) for path in paths], [str(path) for path in paths]


def compare_with_record(
    reports: Sequence[Mapping[str, Any]],
    record: Sequence[Mapping[str, Any]],
    sources: Sequence[str] | None = None,
    record_sources: Sequence[str] | None = None,
    tolerance_points: float = MEAN_TOLERANCE_POINTS,
) -> RecordComparison:
    """Match each report with the record's report of the same policy and compare their means.

    Args:
        reports: the rerun's reports (as :func:`nbvtai.reporting.reports.read_report` returns them).
        record: the record's reports (e.g. :func:`read_record` of ``results/``).
        sources: a name per report for messages (e.g. its file); default: the policies' names.
        record_sources: the same for the record's reports.
        tolerance_points: the largest absolute difference of a mean, in points, that still agrees.

    Raises:
        ValueError: no reports, or two of the record's (or of the rerun's) reports have the same policy name.
    """
    if not reports:
        raise ValueError("a comparison with the record needs at least one report")
    names = list(sources) if sources is not None else [str(r["policy"]) for r in reports]
    record_names = list(record_sources) if record_sources is not None else [str(r["policy"]) for r in record]
    by_policy = _by_policy(record, record_names)
    _by_policy(reports, names)
    differences, problems, counterparts = [], [], []
    for name, report in zip(names, reports):
        match = by_policy.get(str(report["policy"]))
        if match is None:
            problems.append(f"{name}: the record has no report of {report['policy']}")
            continue
        record_report, record_name = match
        counterparts.append(record_report)
        mismatch = _setting_mismatch(report, record_report)
        if mismatch is not None:
            key, ours, theirs = mismatch
            problems.append(f"{name}: {key} is {ours!r} but {record_name} has {theirs!r}; not comparable")
            continue
        for metric in COMPARED_MEANS:
            rerun, recorded = _mean_points(report, metric), _mean_points(record_report, metric)
            if math.isnan(rerun) or math.isnan(recorded):
                problems.append(f"{name}: no mean {_MEAN_NAMES[metric]} to compare with {record_name}")
                continue
            differences.append(MeanDifference(policy_label(report), metric, rerun, recorded))
    rerun_policies = {str(r["policy"]) for r in reports}
    not_rerun = tuple(policy_label(r) for r, _ in by_policy.values() if str(r["policy"]) not in rerun_policies)
    return RecordComparison(tuple(differences), tuple(problems), not_rerun, tuple(counterparts), tolerance_points)


def difference_table(comparison: RecordComparison) -> str:
    """A markdown table of the compared means: per policy, the rerun's, the record's and their difference
    (points, two decimals as in the results table, the difference signed with three); rows sorted by the
    rerun's mean AUC, lowest first, as the results table."""
    header = ["policy"]
    for metric in COMPARED_MEANS:
        label = _MEAN_NAMES[metric]
        header += [f"{label} %", f"record {label} %", f"{label} difference"]
    rows: dict[str, list[str]] = {}
    order = {d.policy: d.rerun_points for d in comparison.differences if d.metric == "auc"}
    for difference in sorted(comparison.differences, key=lambda d: order.get(d.policy, -math.inf)):
        cells = rows.setdefault(difference.policy, [difference.policy] + [""] * (len(header) - 1))
        at = 1 + 3 * COMPARED_MEANS.index(difference.metric)
        cells[at : at + 3] = [
            f"{difference.rerun_points:.2f}", f"{difference.record_points:.2f}", f"{difference.difference_points:+.3f}"
        ]  # fmt: skip
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(cells) + " |" for cells in rows.values()])


def verdict(comparison: RecordComparison) -> str:
    """One line: the largest difference of a mean (which policy and mean) and whether it lies within the
    tolerance, or why the reports could not be compared."""
    tolerance = f"the tolerance of {comparison.tolerance_points:g} points"
    if comparison.problems:
        count = len(comparison.problems)
        return f"{count} report{'s' if count > 1 else ''} not comparable with the record: outside {tolerance}"
    largest = comparison.largest
    if largest is None:
        return f"no mean to compare: outside {tolerance}"
    where = "within" if comparison.within_tolerance else "outside"
    return (
        f"largest difference of a mean: {abs(largest.difference_points):.3f} points "
        f"({largest.policy}, {_MEAN_NAMES[largest.metric]}): {where} {tolerance}"
    )


def _by_policy(reports: Sequence[Mapping[str, Any]], names: Sequence[str]) -> dict[str, tuple[Mapping, str]]:
    """Each report (with its name) by its policy; ValueError when two share a policy name."""
    found: dict[str, tuple[Mapping, str]] = {}
    for name, report in zip(names, reports):
        policy = str(report["policy"])
        if policy in found:
            raise ValueError(f"{name}: a second report of {policy} beside {found[policy][1]}; which one to compare?")
        found[policy] = (report, name)
    return found


def _setting_mismatch(report: Mapping[str, Any], record: Mapping[str, Any]) -> tuple[str, Any, Any] | None:
    """The first setting (of the table's and the seeds) in which the two reports differ, else None."""
    for key in (*COMPARED_SETTINGS, "seeds"):
        ours = report.get(key) if key == "seeds" else report_setting(report, key)
        theirs = record.get(key) if key == "seeds" else report_setting(record, key)
        if ours != theirs:
            return key, ours, theirs
    return None


def _mean_points(report: Mapping[str, Any], metric: str) -> float:
    """The summary's mean of ``metric`` in points; NaN where the report has none (JSON writes NaN as null)."""
    mean = report["summary"][metric].get("mean")
    return math.nan if mean is None else 100.0 * float(mean)
