"""``nbv preprocess``: mesh files, procedural scenes or a recipe -> a dataset folder (see nbvtai.data)."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.markup import escape
from rich.table import Table

from nbvtai.data.params import PreprocessParams
from nbvtai.data.splits import DEFAULT_SPLIT
from nbvtai.workflows.scale_out import ADDRESS_HELP

from .app import EXIT_FAILED, app, console, fail

_DEFAULT = PreprocessParams()
"""Every option's default is the library's (nbvtai.data.PreprocessParams)."""


def _size(text: str) -> tuple[float, float, float]:
    try:
        parts = [float(v) for v in text.replace("x", ",").split(",") if v.strip()]
    except ValueError:
        parts = []
    if len(parts) != 3 or min(parts) <= 0:
        raise fail(f"--size expects X,Y,Z in metres, got {text!r}")
    return parts[0], parts[1], parts[2]


def _printable(text: str) -> str:
    """``text`` with the bytes of a file name that is not UTF-8 (surrogate escapes) written as ``\\xNN``: the
    console cannot encode them, and the name must still be recognisable."""
    return text.encode("utf-8", "backslashreplace").decode("utf-8")


def _summary(report) -> None:
    table = Table(title=_printable(f"preprocess: {report.out_dir}"))
    for column in ("done", "skipped", "failed", "time"):
        table.add_column(column, justify="right")
    table.add_row(
        str(report.count("done")), str(report.count("skipped")), str(report.count("failed")), f"{report.seconds:.1f} s"
    )
    console.print(table)
    for warning in report.warnings:  # one line each, never wrapped, printed as it is (paths may hold brackets)
        console.print(f"[yellow]warning:[/yellow] {escape(_printable(warning))}", soft_wrap=True, highlight=False)
    if report.failed:
        failed = Table(title="failed inputs", show_lines=False)
        failed.add_column("scene")
        failed.add_column("reason")
        for result in report.failed:
            failed.add_row(result.name, _printable(result.reason))
        console.print(failed)


@app.command()
def preprocess(
    inputs: list[str] = typer.Argument(None, help="Mesh files (OBJ, PLY, STL, OFF, GLB/GLTF), folders or globs."),
    out: Path = typer.Option(..., "--out", "-o", help="Dataset folder to write (created if missing)."),
    recipe: Path | None = typer.Option(None, help="Build the dataset a recipe describes (e.g. datasets/default.yaml)."),
    root: Path | None = typer.Option(
        None, help="With --recipe: the folder of your download of the recipe's dataset (datasets/houses3k.yaml)."
    ),
    procedural: str | None = typer.Option(
        None,
        help="Add procedural scenes: 'houses', 'objects' (towers, arches, shelving, blobs, rings, ...), or 'shapes' "
        "(random unions and differences of primitives, for training only: train and val, the test share to train).",
    ),
    count: int = typer.Option(
        0, help="Number of procedural scenes (the --split test share from unseen families/categories, val from seen)."
    ),
    up_axis: str = typer.Option(_DEFAULT.up_axis, help="Up axis of the input files: z, y or x."),
    size: str = typer.Option(
        ",".join(f"{v:g}" for v in _DEFAULT.size_m), help="Target box X,Y,Z in metres; meshes are scaled to fit it."
    ),
    points: int = typer.Option(_DEFAULT.points, help="Ground-truth points per scene."),
    voxel: float = typer.Option(_DEFAULT.voxel_m, help="Ground-truth voxel size in metres."),
    sdf_cell: float = typer.Option(_DEFAULT.sdf_cell_m, help="Distance-field cell size in metres."),
    sampler: str = typer.Option(_DEFAULT.sampler, help="GT sampler: poisson (Open3D, the paper's) or blue-noise."),
    gt: str = typer.Option(
        _DEFAULT.gt,
        help="Ground truth: all (the paper's: every sampled surface point) or visible (only the points seen from a "
        f"pose: rays cast from each point in {_DEFAULT.visibility_rays} directions, a point kept when one reaches "
        "the workspace outside the building's bounding box, grown by the drone radius, unblocked; see "
        "nbvtai.geometry.visibility).",
    ),
    split: str = typer.Option(DEFAULT_SPLIT, help="Split fractions by name hash; train/, val/ and test/ folders win."),
    seed: int = typer.Option(_DEFAULT.seed, help="Seed of the split, the sampler and the generator."),
    workers: int = typer.Option(1, help="Scenes processed in parallel processes."),
    strict: bool = typer.Option(False, help="Stop at the first bad mesh."),
    preview: Path | None = typer.Option(None, help="Also write a thumbnail grid PNG of the dataset's scenes."),
    progress: bool = typer.Option(True, help="Show a progress bar."),
    ray: str | None = typer.Option(None, "--ray", help=ADDRESS_HELP + " One task per scene; --workers is ignored."),
) -> None:
    """Preprocess meshes into a dataset: rescale, GT points and voxels, distance field, splits, manifest."""
    from nbvtai import data

    if up_axis not in ("x", "y", "z"):
        raise fail(f"--up-axis must be x, y or z, got {up_axis!r}")
    if procedural not in (None, *data.PROCEDURAL_KINDS):
        raise fail(f"--procedural must be {' or '.join(map(repr, data.PROCEDURAL_KINDS))}, got {procedural!r}")
    if procedural and count <= 0:
        raise fail(f"--procedural {procedural} needs --count N (N > 0)")
    if root is not None and recipe is None:
        raise fail("--root goes with --recipe: it is the download folder of the files a recipe names")
    try:
        scenes = None
        if ray is not None:
            from nbvtai.workflows.scale_out import RayScenes, connect

            connect(ray)
            scenes = RayScenes()
        if recipe is not None:
            report = data.build_recipe(
                recipe, out, workers=workers, strict=strict, progress=progress, root=root, scenes=scenes
            )
        else:
            report = data.preprocess(
                inputs or [],
                out,
                up_axis=up_axis,
                size=_size(size),
                points=points,
                voxel=voxel,
                sdf_cell=sdf_cell,
                split=split,
                seed=seed,
                workers=workers,
                strict=strict,
                sampler=sampler,
                gt=gt,
                progress=progress,
                procedural_count=count if procedural else 0,
                scenes=scenes,
                procedural_kind=procedural or "houses",
            )
    except data.PreprocessError as error:
        raise fail(_printable(str(error)), EXIT_FAILED) from error
    except (data.DatasetError, ValueError) as error:
        raise fail(_printable(str(error))) from error
    _summary(report)
    if preview is not None:
        from nbvtai.reporting.preview import write_preview

        path = write_preview(out, preview)
        console.print(f"preview: {path}")
