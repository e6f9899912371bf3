"""Evaluation reports on disk: the JSON that ``nbv eval`` writes, with its episodes in a compressed CSV beside it.

A report (see :func:`nbvtai.workflows.evaluate.evaluate`) is written as two files. ``NAME.json`` holds the
settings it was measured with, the summary, where its data came from, its provenance (the commit, the command
and the package versions that made it) and the env config; ``NAME.csv.gz`` holds one row per episode: its
metrics, its coverage curve and the pose of each of its views (:data:`EPISODE_COLUMNS`, then
:func:`episode_columns`), then the quality of its reconstruction and the budgets (:data:`OPTIONAL_COLUMNS`).
Every number is written as the shortest decimal that reads back as the same float,
so a report read back is the report written, value for value. The JSON records the CSV's row count and
SHA-256, so that a CSV cut short or left from another report is refused.

The optional columns extend version 3 forward: a CSV without them (the committed record, made before they were
measured) reads None for each, and a report none of whose episodes has one is written without them, so that
such a report is read and written back byte for byte.

Reading and writing one needs neither Taichi nor torch, so that tables and plots of reports start at once.
"""

from __future__ import annotations

import csv
import gzip
import hashlib
import io
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from nbvtai.files import write_atomically, write_json_atomically
from nbvtai.metrics import OPTIONAL_FIELDS, SUMMARY_FIELDS

REPORT_VERSION = 3
"""Version of the report layout; a reader that changes what it expects raises it. 3: the episodes in a CSV
beside the JSON (``.csv.gz``) and the report's provenance; 2 kept every episode in the JSON."""
EPISODES_SUFFIX = ".csv.gz"
"""The episodes' file: the report's JSON path with this suffix instead of ``.json``."""
EPISODE_COLUMNS = (
    "policy", "scene", "seed", "auc", "final_coverage", "chamfer_l1_m", "chamfer_squared_m2", "path_length_m",
    "collisions",
)  # fmt: skip
"""The first columns of the episodes' CSV: the report's policy, the episode's scene and seed and its metrics
(:class:`nbvtai.metrics.EpisodeMetrics`); an empty cell is a missing value (no seed, no Chamfer distance)."""
OPTIONAL_COLUMNS = OPTIONAL_FIELDS
"""The last columns of the episodes' CSV where its report has them: precision, recall and F-score at 5 and 10 cm,
completeness, and coverage and Chamfer L1 after 5, 10 and 20 views (:data:`nbvtai.metrics.OPTIONAL_FIELDS`);
an empty cell is a value not measured (a budget beyond T) or undefined (no reconstruction)."""
PLACEMENT_COLUMNS = ("placement_x_m", "placement_y_m", "placement_yaw_rad")
"""The CSV's last columns where some episode placed its building elsewhere than the dataset does
(:attr:`nbvtai.metrics.EpisodeMetrics.placement`); empty cells for an episode that did not."""
POSE_FIELDS = ("x_m", "y_m", "z_m", "pitch_rad", "yaw_rad")
"""The five numbers of a pose (docs/design.md), in the order of ``poses_m_rad``."""
SETTINGS = ("policy", "split", "views", "seeds", "num_scenes", "depth_resolution", "coverage_voxel_m", "gt", "config")
"""Keys every report holds besides its summary (those a table compares, ``nbvtai.reporting.tables``, among them)."""
_INTEGERS = ("seed", "collisions")


def episodes_path(report_path: str | Path) -> Path:
    """The episodes' CSV beside a report's JSON."""
    return Path(report_path).with_suffix(EPISODES_SUFFIX)


def episode_columns(views: int, drones: int, optional: bool = False, placed: bool = False) -> list[str]:
    """The CSV's columns for a report of ``views`` views (T) flown by ``drones`` drones.

    :data:`EPISODE_COLUMNS`, then the coverage ratio after each view, ``cr_1`` ... ``cr_T``, then each view's
    pose of each drone, ``pose_V_D_x_m`` ... ``pose_V_D_yaw_rad`` (view V, drone D, both from 1), then, with
    ``optional``, :data:`OPTIONAL_COLUMNS`, and with ``placed``, :data:`PLACEMENT_COLUMNS`. An episode that
    ended before T views leaves the cells of the later views empty (its curve and poses as recorded); a report
    without poses (``drones`` 0) has no pose columns.
    """
    numbers = range(1, views + 1)
    poses = [f"pose_{v}_{d}_{field}" for v in numbers for d in range(1, drones + 1) for field in POSE_FIELDS]
    last = (*(OPTIONAL_COLUMNS if optional else ()), *(PLACEMENT_COLUMNS if placed else ()))
    return [*EPISODE_COLUMNS, *(f"cr_{v}" for v in numbers), *poses, *last]


def _cell(value: Any) -> str:
    """A number as the shortest decimal that reads back as the same value; empty for a missing or non-finite one."""
    if value is None:
        return ""
    if isinstance(value, bool | int | np.integer):
        return str(int(value))
    value = float(value)
    return repr(value) if math.isfinite(value) else ""


def _drones(report: dict[str, Any]) -> int:
    """The drones of the report's recorded poses (0 when its episodes record none)."""
    shapes = set()
    for e in report["episodes"]:
        poses = np.asarray(e["poses_m_rad"], np.float64)
        if poses.size == 0:
            shapes.add(0)
        elif poses.ndim != 3 or poses.shape[0] != len(e["coverage_curve"]) or poses.shape[2] != len(POSE_FIELDS):
            raise ValueError(
                f"episode {e['scene']} (seed {e['seed']}): poses_m_rad has shape {poses.shape}, not one "
                f"(drones, {len(POSE_FIELDS)}) pose set per view of its coverage curve ({len(e['coverage_curve'])})"
            )
        else:
            shapes.add(poses.shape[1])
    if len(shapes) > 1:
        raise ValueError(f"the report's episodes record poses of different drone counts ({sorted(shapes)})")
    return shapes.pop() if shapes else 0


def episodes_csv(report: dict[str, Any]) -> str:
    """The report's episodes as the text of its CSV (:func:`episode_columns`)."""
    views, drones = int(report["views"]), _drones(report)
    optional = any(e.get(key) is not None for e in report["episodes"] for key in OPTIONAL_COLUMNS)
    placed = any(e.get("placement") is not None for e in report["episodes"])
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(episode_columns(views, drones, optional, placed))
    for e in report["episodes"]:
        curve = list(e["coverage_curve"])
        if not 1 <= len(curve) <= views:
            raise ValueError(f"episode {e['scene']} (seed {e['seed']}): {len(curve)} coverage values for {views} views")
        poses = np.asarray(e["poses_m_rad"], np.float64).reshape(len(curve), -1).tolist() if drones else []
        row = [report["policy"], e["scene"], *(_cell(e[key]) for key in EPISODE_COLUMNS[2:])]
        row += [_cell(c) for c in curve] + [""] * (views - len(curve))
        for view in poses:
            row += [_cell(v) for v in view]
        row += [""] * (drones * len(POSE_FIELDS) * (views - len(poses)))
        if optional:
            row += [_cell(e.get(key)) for key in OPTIONAL_COLUMNS]
        if placed:
            row += [_cell(v) for v in (e.get("placement") or [None] * len(PLACEMENT_COLUMNS))]
        writer.writerow(row)
    return buffer.getvalue()


def write_report(report: dict[str, Any], out: str | Path) -> tuple[Path, Path]:
    """Write the report: its episodes as ``.csv.gz`` beside ``out``, then the rest as the JSON ``out``.

    Both are written atomically, the CSV first; the JSON records the CSV's row count and SHA-256, so a JSON is
    never read with a CSV that is not its own. Returns (JSON path, CSV path).
    """
    out = Path(out)
    text = episodes_csv(report).encode("utf-8")

    def write_csv(tmp: Path) -> None:
        # mtime 0 and no file name in the gzip header: the same episodes give the same bytes.
        with open(tmp, "wb") as handle, gzip.GzipFile("", "wb", 9, handle, mtime=0) as packed:
            packed.write(text)

    csv_path = write_atomically(episodes_path(out), write_csv)
    document = {key: value for key, value in report.items() if key != "episodes"}
    document |= {"num_episodes": len(report["episodes"]), "episodes_sha256": hashlib.sha256(text).hexdigest()}
    return write_json_atomically(out, _jsonable(document)), csv_path


def read_report(path: str | Path) -> dict[str, Any]:
    """Read a report written by :func:`write_report`: its JSON's entries, with ``episodes`` the list of its
    episodes (each as :class:`nbvtai.metrics.EpisodeMetrics` fields, ``coverage_curve`` and ``poses_m_rad`` as
    recorded), as :func:`nbvtai.workflows.evaluate.evaluate` returned it.

    Raises:
        ValueError: the file is missing, not JSON, not a report, of another :data:`REPORT_VERSION`, its summary
            lacks a metric of :data:`nbvtai.metrics.SUMMARY_FIELDS`, or its CSV is missing, cut short or not
            its own; the message names the file.
    """
    path = Path(path)
    try:
        report = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError as error:
        raise ValueError(f"{path}: no such report") from error
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not a JSON report ({error.msg} at line {error.lineno})") from error
    if not isinstance(report, dict) or not {"policy", "views", "summary"} <= set(report):
        raise ValueError(f"{path}: not an nbvtai evaluation report (no 'policy', 'views' or 'summary')")
    summary = report["summary"] if isinstance(report["summary"], dict) else {}
    missing = [metric for metric in SUMMARY_FIELDS if not isinstance(summary.get(metric), dict)]
    if missing:
        raise ValueError(f"{path}: the report's summary lacks {', '.join(missing)}")
    if report.get("report_version") != REPORT_VERSION:
        raise ValueError(
            f"{path}: report version {report.get('report_version')} is not {REPORT_VERSION}, the version this "
            "nbvtai reads; rerun nbv eval for a report of this version"
        )
    missing = [key for key in (*SETTINGS, "num_episodes", "episodes_sha256") if key not in report]
    if missing:
        raise ValueError(f"{path}: the report lacks {', '.join(missing)}")
    report["episodes"] = _read_episodes(episodes_path(path), report)
    del report["num_episodes"], report["episodes_sha256"]
    return report


def _read_episodes(path: Path, report: dict[str, Any]) -> list[dict[str, Any]]:
    """The episodes of ``path`` (the report's CSV), checked against the row count and hash its JSON records."""
    try:
        data = gzip.decompress(path.read_bytes())
    except FileNotFoundError as error:
        raise ValueError(f"{path}: no such file (its report's episodes)") from error
    except (OSError, EOFError) as error:
        raise ValueError(f"{path}: not a complete gzip file ({error})") from error
    if hashlib.sha256(data).hexdigest() != report["episodes_sha256"]:
        raise ValueError(f"{path}: not the CSV its report was written with (its SHA-256 differs from the report's)")
    rows = list(csv.reader(io.StringIO(data.decode("utf-8"))))
    views = int(report["views"])
    header, rows = (rows[0], rows[1:]) if rows else ([], [])
    placed = tuple(header[-len(PLACEMENT_COLUMNS) :]) == PLACEMENT_COLUMNS
    before = header[: len(header) - len(PLACEMENT_COLUMNS)] if placed else header
    optional = tuple(before[-len(OPTIONAL_COLUMNS) :]) == OPTIONAL_COLUMNS
    pose_cells = len(header) - len(episode_columns(views, 0, optional, placed))
    drones = pose_cells // (views * len(POSE_FIELDS)) if pose_cells > 0 else 0
    if header != episode_columns(views, drones, optional, placed):
        raise ValueError(f"{path}: its columns are not a report's of {views} views (see nbvtai.reporting.reports)")
    if len(rows) != report["num_episodes"]:
        raise ValueError(f"{path}: {len(rows)} episodes, but its report has {report['num_episodes']}")
    return [
        _episode(row, header, views, drones, optional, f"{path}, line {n}", placed)
        for n, row in enumerate(rows, start=2)
    ]


def _episode(
    row: list[str], header: list[str], views: int, drones: int, optional: bool, where: str, placed: bool = False
) -> dict[str, Any]:
    """One CSV row as an episode's dict (the key order of :class:`nbvtai.metrics.EpisodeMetrics`; each of
    :data:`OPTIONAL_COLUMNS` None where the CSV has not got it, the placement None where it is empty)."""
    if len(row) != len(header):
        raise ValueError(f"{where}: {len(row)} cells, not {len(header)}")
    try:
        cells = dict(zip(header, row))
        placement = [float(cells[key]) for key in PLACEMENT_COLUMNS] if placed and cells[PLACEMENT_COLUMNS[0]] else None
        number = {
            key: None if cells.get(key, "") == "" else (int if key in _INTEGERS else float)(cells[key])
            for key in (*EPISODE_COLUMNS[2:], *OPTIONAL_COLUMNS)
        }
        curve = [float(c) for c in row[len(EPISODE_COLUMNS) : len(EPISODE_COLUMNS) + views] if c != ""]
        per_view = drones * len(POSE_FIELDS)
        last = (len(OPTIONAL_COLUMNS) if optional else 0) + (len(PLACEMENT_COLUMNS) if placed else 0)
        pose_cells = row[len(EPISODE_COLUMNS) + views : len(row) - last]
        poses = [
            np.reshape([float(c) for c in pose_cells[v * per_view : (v + 1) * per_view]], (drones, -1)).tolist()
            for v in range(len(curve) if drones else 0)
        ]
    except ValueError as error:
        raise ValueError(f"{where}: not a number ({error})") from error
    if not curve or any(row[len(EPISODE_COLUMNS) + len(curve) : len(EPISODE_COLUMNS) + views]):
        raise ValueError(f"{where}: the coverage curve has a gap or no value")
    if any(pose_cells[len(curve) * per_view :]):
        raise ValueError(f"{where}: poses of views after the last coverage value")
    return {
        "auc": number["auc"], "final_coverage": number["final_coverage"], "chamfer_l1_m": number["chamfer_l1_m"],
        "chamfer_squared_m2": number["chamfer_squared_m2"], "path_length_m": number["path_length_m"],
        "collisions": number["collisions"], "num_views": views, "scene": cells["scene"], "seed": number["seed"],
        "coverage_curve": curve, "poses_m_rad": poses, **{key: number[key] for key in OPTIONAL_COLUMNS},
        "placement": placement,
    }  # fmt: skip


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
