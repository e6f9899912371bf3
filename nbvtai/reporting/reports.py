"""Evaluation reports on disk: the JSON that ``nbv eval`` writes (with a CSV of its episodes) and reads back.

A report holds every episode's coverage curve and metrics, their summary, the settings it was measured
with and where its data came from (see :func:`nbvtai.workflows.evaluate.evaluate`). Reading and writing one needs
neither Taichi nor torch, so that tables and plots of reports start at once.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from nbvtai.files import write_atomically, write_json_atomically
from nbvtai.metrics import SUMMARY_FIELDS

REPORT_VERSION = 2
"""Version of the report layout; a reader that changes what it expects raises it. 2: every episode records the
pose of each view (``poses_m_rad``, which ``nbv show`` replays); 1 had none."""


def write_report(report: dict[str, Any], out: str | Path) -> tuple[Path, Path]:
    """Write the report as JSON and its episodes as CSV beside it (``.csv``), atomically; return both paths."""
    out = write_json_atomically(out, _jsonable(report))
    views = report["views"]

    def write_csv(tmp: Path) -> None:
        with open(tmp, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(
                ["policy", "scene", "seed", "auc", "final_coverage", "chamfer_l1_m", "chamfer_squared_m2",
                 "path_length_m", "collisions"] + [f"cr_{t + 1}" for t in range(views)]
            )  # fmt: skip
            for e in report["episodes"]:
                curve = list(e["coverage_curve"]) + [e["coverage_curve"][-1]] * (views - len(e["coverage_curve"]))
                writer.writerow(
                    [report["policy"], e["scene"], e["seed"], e["auc"], e["final_coverage"], e["chamfer_l1_m"],
                     e["chamfer_squared_m2"], e["path_length_m"], e["collisions"]] + curve[:views]
                )  # fmt: skip

    return out, write_atomically(out.with_suffix(".csv"), write_csv)


def read_report(path: str | Path) -> dict[str, Any]:
    """Read a report written by :func:`write_report`.

    Raises:
        ValueError: the file is missing, not JSON, not a report, or its summary lacks a metric of
            :data:`nbvtai.metrics.SUMMARY_FIELDS`; the message names the file.
    """
    path = Path(path)
    try:
        report = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as error:
        raise ValueError(f"{path}: no such report") from error
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not a JSON report ({error.msg} at line {error.lineno})") from error
    if not isinstance(report, dict) or not {"policy", "views", "episodes", "summary"} <= set(report):
        raise ValueError(f"{path}: not an nbvtai evaluation report (no 'policy', 'views', 'episodes' or 'summary')")
    summary = report["summary"] if isinstance(report["summary"], dict) else {}
    missing = [metric for metric in SUMMARY_FIELDS if not isinstance(summary.get(metric), dict)]
    if missing:
        raise ValueError(f"{path}: the report's summary lacks {', '.join(missing)}")
    return report


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
