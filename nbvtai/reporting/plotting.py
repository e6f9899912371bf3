"""Coverage plots of evaluation reports (``nbv plot-coverage``)."""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from nbvtai.files import write_atomically
from nbvtai.metrics import padded_curve
from nbvtai.reporting.tables import mixed_gt_error, report_setting


def save_figure(figure, out: str | Path, dpi: int = 110) -> Path:
    """Lay out, save atomically (never a half-written picture: :func:`nbvtai.files.write_atomically`), close.

    The format is the suffix of ``out`` (PNG without one).
    """
    import matplotlib.pyplot as plt

    figure.tight_layout()
    out = Path(out)
    # An explicit format: without one, savefig would append an extension to a suffix-less temporary name.
    image_format = out.suffix[1:].lower() or "png"
    try:
        write_atomically(out, lambda tmp: figure.savefig(tmp, dpi=dpi, format=image_format))
    finally:
        plt.close(figure)
    return out


def _camera(report: dict[str, Any]) -> str:
    """The depth resolution and coverage voxel a report was measured with, as a label."""
    depth, voxel = report.get("depth_resolution"), report.get("coverage_voxel_m")
    return f"depth {depth[0]}x{depth[1]}, coverage voxel {voxel} m" if depth and voxel else ""


def _curves(report: dict[str, Any]) -> tuple[list[str], np.ndarray]:
    """Scene names and the (episodes, T) CR curves of a report, short curves padded with their last value."""
    views = int(report["views"])
    names = [str(episode["scene"]) for episode in report["episodes"]]
    return names, np.asarray([padded_curve(episode["coverage_curve"], views) for episode in report["episodes"]])


def plot_coverage(
    reports: Sequence[dict[str, Any]],
    out: str | Path,
    per_scene: bool = False,
    title: str | None = None,
    mixed_gt: bool = False,
) -> Path:
    """Coverage ratio against views: per report the mean over scenes (and seeds) with a +-1 std band.

    The legend gives each policy's AUC and FCR. ``per_scene`` adds small multiples, one panel per scene.
    Reports scored against different ground truths (``nbv preprocess --gt``) are plotted together only with
    ``mixed_gt``, and then the legend names each one's. Written atomically as PNG (or any format matplotlib
    knows from the suffix).

    Raises:
        ValueError: no reports, or reports of different ground truths without ``mixed_gt``.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not reports:
        raise ValueError("plot_coverage needs at least one report")
    gt_error = mixed_gt_error(reports, [str(r["policy"]) for r in reports])
    if gt_error is not None and not mixed_gt:
        raise ValueError(gt_error)
    out = Path(out)
    scenes = sorted({str(e["scene"]) for r in reports for e in r["episodes"]})
    columns = min(6, max(1, len(scenes)))
    scene_rows = int(np.ceil(len(scenes) / columns)) if per_scene else 0
    figure = plt.figure(figsize=(max(8.0, 2.2 * columns), 5.0 + 2.0 * scene_rows))
    grid = figure.add_gridspec(1 + scene_rows, columns, height_ratios=[2.5] + [1.0] * scene_rows)
    main = figure.add_subplot(grid[0, :])
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    panels = [figure.add_subplot(grid[1 + s // columns, s % columns]) for s in range(len(scenes))] if per_scene else []
    # Coverage depends on the camera and the voxel (docs/design.md): reports measured with different ones say so.
    mixed = len({_camera(r) for r in reports}) > 1
    for k, report in enumerate(reports):
        names, curves = _curves(report)
        views = np.arange(1, curves.shape[1] + 1)
        mean, std = curves.mean(axis=0), curves.std(axis=0)
        summary = report["summary"]
        label = (
            f"{report['policy']}  AUC {100 * summary['auc']['mean']:.1f}%  "
            f"FCR {100 * summary['final_coverage']['mean']:.1f}%"
        )
        if mixed:
            label += f"  ({_camera(report)})"
        if gt_error is not None:
            label += f"  (GT {report_setting(report, 'gt')})"
        colour = colours[k % len(colours)]
        main.plot(views, 100 * mean, color=colour, label=label, linewidth=2)
        main.fill_between(
            views, 100 * np.clip(mean - std, 0, 1), 100 * np.clip(mean + std, 0, 1), color=colour, alpha=0.15
        )
        if per_scene:
            for axis, scene in zip(panels, scenes):
                rows = curves[[n == scene for n in names]]
                if len(rows):
                    axis.plot(views, 100 * rows.mean(axis=0), color=colour, linewidth=1)
                axis.set_title(scene, fontsize=7)
                axis.set_ylim(0, 100)
                axis.tick_params(labelsize=6)
    first = reports[0]
    dataset = Path(str(first.get("dataset", ""))).name
    detail = "cameras differ: see the legend" if mixed else _camera(first)
    if gt_error is not None:
        detail += ", ground truths differ: see the legend"
    elif report_setting(first, "gt") != "all":
        detail += f", GT {report_setting(first, 'gt')}"
    main.set_title(
        title or f"Coverage on {dataset} / {first.get('split', '')} ({first.get('num_scenes', '?')} scenes, {detail})"
    )
    main.set_xlabel("views")
    main.set_ylabel("coverage ratio (%)")
    main.set_ylim(0, 100)
    main.set_xlim(1, max(int(r["views"]) for r in reports))
    main.grid(True, alpha=0.3)
    main.legend(loc="lower right", fontsize=9)
    return save_figure(figure, out, dpi=120)


def plot_training(run_dir: str | Path, out: str | Path) -> Path:
    """Learning curves of a ``nbv train`` run: episode reward and final coverage of training episodes,
    and the AUC / FCR of the periodic evaluations (on the run's ``eval_split``), against env steps."""
    import csv

    import matplotlib
    import yaml

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter

    run = Path(run_dir)
    progress = run / "logs" / "progress.csv"
    if not progress.is_file():
        raise ValueError(f"{progress}: no training log (is {run} a run folder of nbv train?)")
    rows = []
    # Resumed runs leave their earlier segments as progress_<step>.csv.
    for segment in sorted(progress.parent.glob("progress_*.csv")) + [progress]:
        with open(segment) as handle:
            rows += list(csv.DictReader(handle))

    def column(name: str) -> tuple[np.ndarray, np.ndarray]:
        pairs = [(float(r["time/total_timesteps"]), float(r[name])) for r in rows if r.get(name) not in (None, "")]
        return (np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])) if pairs else (np.zeros(0),) * 2

    figure, (left, right) = plt.subplots(1, 2, figsize=(12, 4.2))
    for axis in (left, right):
        # Six-digit step counts overlap at a panel's width: label them in thousands.
        axis.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x / 1000:g}k" if x else "0"))
    steps, reward = column("rollout/ep_rew_mean")
    left.plot(steps, reward, color="tab:blue", label="episode return (mean of last 100)")
    left.set_xlabel("env steps")
    left.set_ylabel("return")
    twin = left.twinx()
    steps, coverage = column("nbv/episode_coverage_ratio")
    twin.plot(steps, 100 * coverage, color="tab:orange", label="final coverage of training episodes (%)")
    twin.set_ylabel("coverage (%)")
    left.legend(loc="upper left", fontsize=8)
    twin.legend(loc="lower right", fontsize=8)
    left.set_title("training")
    run_config = run / "config.yaml"
    split = (yaml.safe_load(run_config.read_text()) or {}).get("eval_split") if run_config.is_file() else None
    evals = run / "eval.csv"
    if evals.is_file():
        with open(evals) as handle:
            points = list(csv.DictReader(handle))
        x = [float(p["step"]) for p in points]
        right.plot(x, [100 * float(p["auc"]) for p in points], "o-", label="AUC")
        right.plot(x, [100 * float(p["final_coverage"]) for p in points], "s-", label="FCR")
        right.legend(loc="lower right")
    right.set_title(f"evaluation on the {split} split" if split else "periodic evaluation")
    right.set_xlabel("env steps")
    right.set_ylabel("%")
    right.set_ylim(0, 100)
    right.grid(True, alpha=0.3)
    return save_figure(figure, out, dpi=110)


def periodic_evaluations(run_dir: str | Path) -> dict[str, np.ndarray]:
    """The periodic evaluations of a ``nbv train`` run (its ``eval.csv``): ``step`` (env steps), ``auc`` and
    ``final_coverage`` (fractions) and ``minutes``, the wall time since the run started when each was written.

    A resumed run's clock starts again at every segment (``time_s`` falls): each segment's times are added to
    the previous segment's last one, so that the time between a segment's last evaluation and its stop, and
    the resume's start-up, are not counted.
    """
    import csv

    path = Path(run_dir) / "eval.csv"
    if not path.is_file():
        raise ValueError(f"{path}: no periodic evaluations (is {run_dir} a run folder of nbv train?)")
    with open(path) as handle:
        rows = list(csv.DictReader(handle))
    if not rows or "time_s" not in rows[0]:
        raise ValueError(f"{path}: no evaluation rows with a time_s column")
    seconds = np.array([float(row["time_s"]) for row in rows])
    offset, previous, stitched = 0.0, -np.inf, []
    for value in seconds:
        if value < previous:  # a new segment: its clock restarted
            offset = stitched[-1]
        stitched.append(offset + value)
        previous = value
    return {
        "step": np.array([int(float(row["step"])) for row in rows]),
        "auc": np.array([float(row["auc"]) for row in rows]),
        "final_coverage": np.array([float(row["final_coverage"]) for row in rows]),
        "minutes": np.array(stitched) / 60.0,
    }


def minutes_to_auc(run_dir: str | Path, auc_percent: float) -> float | None:
    """Wall minutes until a run's periodic evaluation first reached ``auc_percent`` % AUC; None if it never did."""
    evaluations = periodic_evaluations(run_dir)
    reached = np.flatnonzero(100.0 * evaluations["auc"] >= auc_percent)
    return float(evaluations["minutes"][reached[0]]) if reached.size else None


def plot_time_to_quality(
    runs: list[str | Path], out: str | Path, target_auc: float | None = None, labels: list[str] | None = None
) -> Path:
    """Periodic evaluations' AUC (%) of several ``nbv train`` runs against wall minutes, with an optional target.

    Runs on the same machine, in turn, compare: the x axis is their own clock (:func:`periodic_evaluations`).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = labels or [Path(run).name for run in runs]
    if len(labels) != len(runs):
        raise ValueError(f"labels: {len(labels)} for {len(runs)} runs")
    figure, axis = plt.subplots(figsize=(7.5, 4.5))
    for run, label in zip(runs, labels):
        evaluations = periodic_evaluations(run)
        axis.plot(evaluations["minutes"], 100 * evaluations["auc"], "o-", label=label)
    if target_auc is not None:
        axis.axhline(target_auc, color="gray", linestyle="--", linewidth=1, label=f"{target_auc:.2f} % AUC")
    axis.set_xlabel("wall time (minutes, periodic evaluations included)")
    axis.set_ylabel("AUC on the evaluation split (%)")
    axis.set_xlim(left=0)
    axis.grid(True, alpha=0.3)
    axis.legend(loc="lower right", fontsize=8)
    axis.set_title("Time to quality")
    return save_figure(figure, out, dpi=110)


def experiment_series(table: dict[str, Any], metric: str = "auc") -> dict[str, Any]:
    """What :func:`plot_experiment` draws from an experiment's table.json: the variants in the file's order and,
    per split, each variant's mean ``metric`` in percent (None where it has no report yet), and the paper's
    figure of each variant (``paper``; None where the paper has none). ``metric``: ``auc`` or ``final_coverage``."""
    from nbvtai.reporting.tables import is_table_data

    if metric not in ("auc", "final_coverage"):
        raise ValueError(f"metric must be auc or final_coverage, got {metric!r}")
    if not is_table_data(table) or not table["rows"]:
        raise ValueError("not an experiment table with rows (table.json of nbv experiment)")
    rows = table["rows"]
    paper_key = "auc" if metric == "auc" else "fcr"

    def percent(value: Any) -> float | None:
        return None if value is None else 100.0 * float(value)

    return {
        "variants": [row["variant"] for row in rows],
        "splits": {split: [percent(row[metric].get(split)) for row in rows] for split in table["splits"]},
        "paper": [percent((row.get("paper") or {}).get(paper_key)) for row in rows],
    }


def plot_experiment(table_path: str | Path, out: str | Path, metric: str = "auc") -> Path:
    """Each variant's mean AUC (or FCR) on every split of an experiment (its table.json), the paper's beside.

    The variants stand along the x axis in the experiment file's order, so a study of one setting reads as a
    curve of that setting (Table 2's training counts, for one).
    """
    import json

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    try:
        table = json.loads(Path(table_path).read_text(encoding="utf-8"))
        series = experiment_series(table, metric)
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as error:
        raise ValueError(f"{table_path}: {error}") from error
    x = np.arange(len(series["variants"]))
    figure, axis = plt.subplots(figsize=(max(6.0, 0.75 * len(x) + 2.0), 4.5))
    # float arrays: a missing figure (None) becomes NaN, a gap in its line.
    for split, values in series["splits"].items():
        axis.plot(x, np.array(values, dtype=float), "o-", label=f"nbvtai, {split}")
    if any(v is not None for v in series["paper"]):
        axis.plot(x, np.array(series["paper"], dtype=float), "kx--", label="paper")
    axis.set_xticks(x, series["variants"], rotation=30, ha="right")
    axis.set_ylabel(("AUC" if metric == "auc" else "FCR") + " (%)")
    axis.grid(True, alpha=0.3)
    axis.legend(fontsize=8, loc="best")
    budget = table.get("budget")
    name = table.get("experiment") or Path(table_path).parent.name
    title = name + (f", {budget:,} env steps per variant" if budget else "")
    if table.get("source"):
        title += "\n" + textwrap.fill(f"paper: {table['source']}", 64)
    axis.set_title(title, fontsize=10)
    return save_figure(figure, out, dpi=110)
