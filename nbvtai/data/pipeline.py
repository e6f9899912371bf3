"""The preprocessing pipeline (``nbv preprocess``): scenes in parallel processes, then the manifest.

Layout of a dataset folder ``DIR``::

    DIR/manifest.json            format version, parameters, scenes with their split, splits, failed inputs
    DIR/<scene>/mesh.npz         cleaned, rescaled mesh (Mesh.save: vertices, triangles, albedo; colours, UVs
                                 and texture images when it has them)
    DIR/<scene>/gt_points.npy    (N, 3) float32 ground-truth surface points, metres (under ``gt: visible``
                                 only those a pose sees: N may be less than ``points``)
    DIR/<scene>/sdf.npz          distance (X, Y, Z) float16 metres at cell centres origin + (i + 0.5) * cell_m
    DIR/<scene>/meta.json        source, input hash, content hashes, scale, counts, parameters, timings

``meta.json``'s ``counts.gt_voxels`` is the coverage denominator: the ground-truth points' voxels at
``voxel_m`` on the coverage tracker's lattice (:data:`nbvtai.geometry.cells.DEFAULT_COVERAGE_ORIGIN_M`).
A rerun skips complete scenes and redoes the rest (see :mod:`nbvtai.data.scene`).
"""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from nbvtai.data.inputs import SceneJob, file_jobs, procedural_jobs
from nbvtai.data.params import (
    FORMAT_VERSION,
    GT_KINDS,
    DatasetError,
    PreprocessError,
    PreprocessParams,
    read_json,
)
from nbvtai.data.scene import SceneResult, disk_full_error, meta_matches, process_scene
from nbvtai.data.splits import DEFAULT_SPLIT, parse_split
from nbvtai.files import write_json_atomically
from nbvtai.geometry.sampling import SAMPLERS

_DEFAULT = PreprocessParams()


@dataclass
class PreprocessReport:
    """What a preprocessing run did."""

    out_dir: Path
    results: list[SceneResult] = field(default_factory=list)
    seconds: float = 0.0

    def count(self, status: str) -> int:
        """Number of scenes with this status ('done', 'skipped' or 'failed')."""
        return sum(r.status == status for r in self.results)

    @property
    def failed(self) -> list[SceneResult]:
        """The failed scenes, with their reasons."""
        return [r for r in self.results if r.status == "failed"]

    @property
    def warnings(self) -> list[str]:
        """What loading the inputs of the scenes built left out, one line each naming the file."""
        return [warning for r in self.results for warning in r.warnings]


SceneRunner = Callable[[Sequence[SceneJob], Path, PreprocessParams], Iterator[SceneResult]]
"""Runs scene jobs into a dataset folder and yields each result as its scene is complete on disk, in any order;
closing the iterator stops the work still running. :func:`local_scenes` runs them on this machine,
``nbvtai.workflows.scale_out.RayScenes`` on a Ray cluster."""


def _process_packed(args: tuple[SceneJob, str, PreprocessParams]) -> SceneResult:
    return process_scene(*args)


def local_scenes(workers: int = 1) -> SceneRunner:
    """A :data:`SceneRunner` over ``workers`` spawned processes (in this process when 1)."""

    def run(jobs: Sequence[SceneJob], out: Path, params: PreprocessParams) -> Iterator[SceneResult]:
        args = [(job, str(out), params) for job in jobs]
        if workers <= 1 or len(jobs) <= 1:
            yield from (_process_packed(a) for a in args)
            return
        pool = multiprocessing.get_context("spawn").Pool(min(workers, len(jobs)))
        finished = False
        try:
            yield from pool.imap_unordered(_process_packed, args)
            finished = True
        finally:
            if finished:
                pool.close()
            else:  # closed early (strict): stop the scenes still running
                pool.terminate()
            pool.join()

    return run


def run_jobs(
    jobs: Sequence[SceneJob],
    out_dir: str | Path,
    params: PreprocessParams,
    workers: int = 1,
    strict: bool = False,
    progress: bool = True,
    extra_manifest: dict[str, Any] | None = None,
    scenes: SceneRunner | None = None,
) -> PreprocessReport:
    """Preprocess ``jobs`` into ``out_dir`` (in ``workers`` spawned processes) and write the manifest.

    ``scenes`` runs the jobs elsewhere instead (a Ray cluster: ``nbvtai.workflows.scale_out.RayScenes``); the manifest,
    the progress bar and the report are the same.

    Raises:
        PreprocessError: every job failed, or one failed while ``strict`` (the manifest is written first).
        DiskFullError: a file could not be written for want of space (``nbvtai.data.scene.disk_full_error``); the
            scene being written is removed, the scenes complete before stay, and the manifest is not rewritten.
    """
    if params.sampler not in SAMPLERS:
        raise ValueError(f"sampler must be one of {', '.join(SAMPLERS)}, got {params.sampler!r}")
    if params.gt not in GT_KINDS:
        raise ValueError(f"gt must be one of {', '.join(GT_KINDS)}, got {params.gt!r}")
    if params.visibility_rays < 1:
        raise ValueError(f"visibility_rays must be at least 1, got {params.visibility_rays}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = [j.name for j in jobs]
    if len(set(names)) != len(names):
        raise DatasetError(f"{out}: two inputs map to the same scene name")
    report = PreprocessReport(out)
    start = time.perf_counter()
    stop_reason: str | None = None

    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = (
        TextColumn("[bold]preprocess"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("scenes"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        TextColumn("{task.fields[last]}"),
    )
    with Progress(*columns, disable=not progress, transient=False) as bar:
        task = bar.add_task("scenes", total=len(jobs), last="")
        results = (scenes or local_scenes(workers))(jobs, out, params)
        try:
            for result in results:
                report.results.append(result)
                bar.update(task, advance=1, last=f"{result.name}: {result.status}")
                if strict and result.status == "failed":
                    stop_reason = result.reason
                    break
        finally:
            results.close()
    report.seconds = time.perf_counter() - start
    try:
        write_manifest(out, jobs, report, params, extra_manifest or {})
    except OSError as error:
        full = disk_full_error(out / "manifest.json", error)
        if full is None:
            raise
        raise full from error
    if stop_reason is not None:
        raise PreprocessError(f"stopped at the first failure (strict): {stop_reason}")
    if jobs and report.count("failed") == len(jobs):
        raise PreprocessError(f"every input failed; first reason: {report.failed[0].reason}")
    return report


def write_manifest(
    out: Path, jobs: Sequence[SceneJob], report: PreprocessReport, params: PreprocessParams, extra: dict[str, Any]
) -> dict[str, Any]:
    """Write ``out/manifest.json``: the complete scenes of ``jobs`` by split, and the failed ones with reasons."""
    by_name = {r.name: r for r in report.results}
    scenes: dict[str, dict[str, Any]] = {}
    failed = []
    for job in jobs:
        result = by_name.get(job.name)
        if result is not None and result.status == "failed":
            failed.append({"name": job.name, "source": job.source, "reason": result.reason})
            continue
        meta = read_json(out / job.name / "meta.json")
        if isinstance(meta, dict) and meta_matches(meta, params):
            scenes[job.name] = {
                "split": job.split,
                "source": job.source,
                "triangles": meta["counts"]["triangles"],
                "gt_voxels": meta["counts"]["gt_voxels"],
            }
    splits: dict[str, list[str]] = {}
    for name, entry in scenes.items():
        splits.setdefault(entry["split"], []).append(name)
    manifest = {
        "format_version": FORMAT_VERSION,
        "parameters": params.to_dict(),
        "scenes": scenes,
        "splits": {k: sorted(v) for k, v in sorted(splits.items())},
        "failed": failed,
        "seconds": round(report.seconds, 2),
        **extra,
    }
    write_json_atomically(out / "manifest.json", manifest)
    return manifest


def preprocess(
    inputs: Sequence[str | Path],
    out_dir: str | Path,
    up_axis: str = _DEFAULT.up_axis,
    size: tuple[float, float, float] = _DEFAULT.size_m,
    points: int = _DEFAULT.points,
    voxel: float = _DEFAULT.voxel_m,
    sdf_cell: float = _DEFAULT.sdf_cell_m,
    split: str | None = DEFAULT_SPLIT,
    seed: int = _DEFAULT.seed,
    workers: int = 1,
    strict: bool = False,
    sampler: str = _DEFAULT.sampler,
    gt: str = _DEFAULT.gt,
    visibility_rays: int = _DEFAULT.visibility_rays,
    progress: bool = True,
    procedural_count: int = 0,
    scenes: SceneRunner | None = None,
    procedural_kind: str = "houses",
) -> PreprocessReport:
    """Preprocess mesh files (and/or procedural houses or objects) into a dataset folder.

    Every default is :class:`PreprocessParams`'s (the split's is :data:`DEFAULT_SPLIT`).

    Args:
        inputs: mesh files, folders (searched recursively) or globs.
        out_dir: the dataset folder.
        up_axis: the files' up axis ('x', 'y' or 'z').
        size: target box (x, y, z extent) in metres.
        points: ground-truth points per scene.
        voxel: ground-truth voxel edge in metres.
        sdf_cell: distance-field cell edge in metres.
        split: fractions such as ``"train=0.7,val=0.1,test=0.2"`` (hash of name and seed); ``train/``,
            ``val/`` and ``test/`` folders on a file's path take precedence. Procedural scenes: the test
            share of the count is drawn from the unseen test families (categories), the val share from
            the training ones.
        seed: seed of the split, the sampler and the generator.
        workers: parallel processes.
        strict: stop at the first failure.
        sampler: 'poisson' or 'blue-noise'.
        gt: the ground truth, 'all' (every sampled point) or 'visible' (only those a pose of the workspace sees).
        visibility_rays: directions tried from each point by the visibility test of ``gt='visible'``.
        progress: show a progress bar.
        procedural_count: number of procedural houses (objects, shapes) to add.
        scenes: where the scenes run (default: ``workers`` local processes; see :func:`run_jobs`).
        procedural_kind: 'houses', 'objects' or 'shapes' (see :func:`procedural_jobs`; shapes are for training
            only, the split's test share goes to train).
    """
    params = PreprocessParams(
        up_axis=up_axis,
        size_m=tuple(float(v) for v in size),  # type: ignore[arg-type]
        points=int(points),
        voxel_m=float(voxel),
        sdf_cell_m=float(sdf_cell),
        sampler=sampler,
        seed=int(seed),
        gt=gt,
        visibility_rays=int(visibility_rays),
    )
    jobs = file_jobs(inputs, split, seed) if inputs else []
    if procedural_count:
        fractions = parse_split(split or DEFAULT_SPLIT)
        test = int(round(procedural_count * fractions.get("test", 0.0)))
        if procedural_kind == "shapes":  # training only: the test share goes to train
            test = 0
        val = min(int(round(procedural_count * fractions.get("val", 0.0))), procedural_count - test)
        jobs += procedural_jobs(procedural_count - test - val, test, seed, val, procedural_kind)
    if not jobs:
        raise DatasetError("no inputs: name mesh files, folders or globs, or ask for procedural houses or objects")
    return run_jobs(jobs, out_dir, params, workers=workers, strict=strict, progress=progress, scenes=scenes)
