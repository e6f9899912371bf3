"""How the simulator's cost grows: env-steps/s and memory against the envs, the triangles, the depth and the voxels.

Each axis varies one setting of the batched env and keeps the others at case (a) of benchmarks/env_step.py
(16 envs, 128 x 128 depth, the default grid and coverage voxel, scenes of the dataset's train split):

- ``envs``: the number of envs in the batch (``--envs``, 1 to 256);
- ``triangles``: the triangles of the scene (``--triangles``, 1k to 2M): a UV sphere at building size, made
  with Open3D and preprocessed into a one-scene dataset (kept in ``--work``, so a rerun reuses it); every env
  flies around it;
- ``depth``: the side of the square depth image (``--depths``, 64 to 400 pixels);
- ``grid``: the side of the cubic occupancy grid (``--grids``, voxels per axis);
- ``coverage``: the coverage voxel (``--coverage-voxels``, metres), which sets the coverage bits per env.

Each point runs in a fresh process, so that its resident memory is its own: the figure is the process's peak
RSS (``ru_maxrss``) after building the env and stepping it, and its growth over the same process before the
env (Taichi, torch and the dataset's index loaded). Env-steps/s is the rate of ``--steps`` ``VecEnv.step``
calls at least, and ``--seconds`` at least (short runs of small batches read noisy), under random actions after
three warm-up steps (an env-step is one view, as SB3 counts); the render share is the core's render stage. The
reference, measured in the same process, is Open3D's RaycastingScene (Embree) casting the same camera rays of the
last step's poses on the first env's scene: its milliseconds per step, and the env-steps/s that rendering alone
at Embree's rate would allow.

Run: ``.venv/bin/python benchmarks/scaling.py [--dataset data/default] [--axes envs,triangles,depth,grid,coverage]
[--steps 8] [--seconds 5] [--out results/benchmarks/scaling.json] [--plot docs/images/scaling.png]``; ``--plot``
with an existing ``--out`` record and ``--axes ''`` redraws the figure without measuring.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from env_step import ensure_dataset, open3d_reference, rss_mb  # noqa: E402

AXES = ("envs", "triangles", "depth", "grid", "coverage")
BASE_POINT = {"num_envs": 16, "depth": 128}
"""The settings an axis does not vary: benchmarks/env_step.py's case (a)."""
AXIS_LABELS = {
    "envs": "envs in the batch",
    "triangles": "triangles per scene",
    "depth": "depth image side (pixels)",
    "grid": "occupancy grid side (voxels)",
    "coverage": "coverage voxel (m)",
}


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far (ru_maxrss, KiB on Linux), MB."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024 / 1e6


def measure_point(point: dict, steps: int, min_seconds: float = 0.0) -> dict:
    """Build the env of ``point`` (dataset, num_envs, depth, and optional grid side and coverage voxel), step it
    ``steps`` times and for ``min_seconds`` at least, and return its rates, its render share, its memory and
    Embree's time for the same rays."""
    from nbvtai.envs import NBVVecEnv

    overrides: dict = {"depth_size": int(point["depth"])}
    if point.get("grid"):
        overrides["grid_shape"] = (int(point["grid"]),) * 3
    if point.get("coverage_voxel_m"):
        overrides["voxel_size_m"] = float(point["coverage_voxel_m"])
    before = rss_mb()
    vec = NBVVecEnv(point["dataset"], "train", num_envs=int(point["num_envs"]), seed=0, **overrides)
    core = vec.core
    rng = np.random.default_rng(0)
    vec.reset()
    for _ in range(3):  # compile and warm up
        vec.step(rng.uniform(-1, 1, (vec.num_envs, 5)).astype(np.float32))
    core.stage_seconds.clear()
    start = time.perf_counter()
    done = 0
    while done < steps or time.perf_counter() - start < min_seconds:
        vec.step(rng.uniform(-1, 1, (vec.num_envs, 5)).astype(np.float32))
        done += 1
    wall = time.perf_counter() - start
    steps = done
    rays_per_step = core.num_envs * core.num_drones * point["depth"] ** 2
    embree_rays_per_s = open3d_reference(core, core.poses, repeats=2)
    render_s = core.stage_seconds.get("render", 0.0)
    return {
        **{k: v for k, v in point.items() if k != "dataset"},
        "steps": steps,
        "env_steps_per_s": steps * vec.num_envs / wall,
        "ms_per_step": 1e3 * wall / steps,
        "render_share": render_s / wall,
        "render_ms_per_step": 1e3 * render_s / steps,
        "embree_ms_per_step": 1e3 * rays_per_step / embree_rays_per_s,
        "embree_env_steps_per_s": embree_rays_per_s / point["depth"] ** 2,
        "rss_growth_mb": rss_mb() - before,
        "peak_rss_mb": peak_rss_mb(),
        "scene_bank_mb": core.scene_bank.nbytes / 1e6,
        "mean_triangles": float(core.scene_bank.num_triangles[core.scene_ids].mean()),
        "env_grid_shape": list(core.config.occupancy.shape),
        "env_coverage_voxel_m": float(core.config.coverage.voxel_size_m),
    }


def sphere_dataset(triangles: int, work: Path) -> tuple[Path, int]:
    """A one-scene dataset (train split) of a UV sphere of about ``triangles`` triangles at building size, in
    ``work``; built once (a rerun finds its manifest). Returns the folder and the mesh's triangle count."""
    import open3d as o3d

    from nbvtai.data import PreprocessParams, run_jobs
    from nbvtai.data.inputs import SceneJob

    resolution = max(3, round(math.sqrt(triangles / 4)))
    out = work / f"sphere_{resolution}"
    mesh_path = work / f"sphere_{resolution}.ply"
    if not mesh_path.is_file():
        sphere = o3d.geometry.TriangleMesh.create_sphere(1.0, resolution=resolution)
        # Building size: 12 x 12 x 8 m, on the ground.
        vertices = np.asarray(sphere.vertices) * np.array([6.0, 6.0, 4.0]) + np.array([0.0, 0.0, 4.0])
        sphere.vertices = o3d.utility.Vector3dVector(vertices)
        partial = mesh_path.with_suffix(".partial.ply")
        o3d.io.write_triangle_mesh(str(partial), sphere)
        os.replace(partial, mesh_path)
    count = len(o3d.io.read_triangle_mesh(str(mesh_path)).triangles)
    if not (out / "manifest.json").is_file():
        job = SceneJob(f"sphere_{resolution}", "train", path=str(mesh_path))
        report = run_jobs([job], out, PreprocessParams(points=20000, sampler="blue-noise"), progress=False)
        if report.failed:
            raise SystemExit(f"{mesh_path}: preprocessing failed: {report.failed}")
    return out, count


def axis_points(args: argparse.Namespace, dataset: Path, work: Path) -> list[tuple[str, float, dict]]:
    """(axis, value, point) of every measurement the arguments ask for."""
    base = {"dataset": str(dataset), **BASE_POINT}
    if args.base_depth:
        base["depth"] = args.base_depth
    if args.base_envs:
        base["num_envs"] = args.base_envs
    points: list[tuple[str, float, dict]] = []
    for axis in [a for a in args.axes.split(",") if a]:
        if axis not in AXES:
            raise SystemExit(f"--axes: unknown axis {axis!r}; choose from {', '.join(AXES)}")
        if axis == "envs":
            points += [(axis, n, {**base, "num_envs": n}) for n in _ints(args.envs)]
        elif axis == "depth":
            points += [(axis, d, {**base, "depth": d}) for d in _ints(args.depths)]
        elif axis == "grid":
            points += [(axis, g, {**base, "grid": g}) for g in _ints(args.grids)]
        elif axis == "coverage":
            points += [(axis, v, {**base, "coverage_voxel_m": v}) for v in _floats(args.coverage_voxels)]
        else:
            for wanted in _ints(args.triangles):
                folder, count = sphere_dataset(wanted, work)
                points.append((axis, count, {**base, "dataset": str(folder)}))
    return points


def _ints(text: str) -> list[int]:
    return [int(x) for x in text.split(",") if x]


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x]


def run_point(point: dict, steps: int, min_seconds: float, arch: str) -> dict:
    """Measure ``point`` in a fresh process (its memory its own); the child prints one JSON line."""
    command = [sys.executable, __file__, "--point", json.dumps(point), "--steps", str(steps), "--arch", arch]
    command += ["--seconds", str(min_seconds)]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        raise SystemExit(f"the point {point} failed:\n{result.stderr[-3000:]}")
    return json.loads(result.stdout.strip().splitlines()[-1])


def print_row(axis: str, value: float, row: dict) -> None:
    shown = f"{int(value):,}" if float(value).is_integer() else f"{value:g}"
    print(
        f"  {axis:9s} {shown:>10s}  {row['env_steps_per_s']:9.1f} env-steps/s  {row['ms_per_step']:8.1f} ms/step  "
        f"render {100 * row['render_share']:4.1f} % ({row['render_ms_per_step']:.1f} ms; Embree "
        f"{row['embree_ms_per_step']:.1f} ms, {row['embree_env_steps_per_s']:,.0f} env-steps/s if rendering were all)  "
        f"peak RSS {row['peak_rss_mb']:,.0f} MB (env +{row['rss_growth_mb']:,.0f} MB, scene bank "
        f"{row['scene_bank_mb']:.1f} MB)",
        flush=True,
    )


def plot(record: dict, path: Path) -> None:
    """One panel per axis: env-steps/s (nbvtai, and Embree's render-only bound) and peak memory against it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    axes_done = [a for a in AXES if any(r["axis"] == a for r in record["rows"])]
    columns = min(3, len(axes_done))
    rows_of_panels = math.ceil(len(axes_done) / columns)
    figure, panels = plt.subplots(
        rows_of_panels, columns, figsize=(4.6 * columns, 3.6 * rows_of_panels), squeeze=False
    )
    for panel in panels.flat[len(axes_done) :]:
        panel.axis("off")
    for panel, axis in zip(panels.flat, axes_done):
        rows = sorted((r for r in record["rows"] if r["axis"] == axis), key=lambda r: r["value"])
        x = [r["value"] for r in rows]
        panel.plot(x, [r["env_steps_per_s"] for r in rows], "o-", label="nbvtai env-steps/s")
        panel.plot(x, [r["embree_env_steps_per_s"] for r in rows], "s--", label="Embree, rendering alone")
        panel.set_yscale("log")
        if axis in ("envs", "triangles"):
            panel.set_xscale("log")
        panel.set_xlabel(AXIS_LABELS[axis])
        panel.set_ylabel("env-steps/s")
        memory = panel.twinx()
        memory.plot(x, [r["peak_rss_mb"] / 1e3 for r in rows], "^:", color="tab:gray", label="peak RSS")
        memory.set_ylabel("peak RSS (GB)", color="tab:gray")
        memory.set_ylim(bottom=0)
        panel.grid(True, alpha=0.3)
        if panel is panels.flat[0]:
            lines = panel.get_lines() + memory.get_lines()
            panel.legend(lines, [line.get_label() for line in lines], fontsize=8, loc="lower left")
    figure.suptitle(f"How cost grows ({record['host']}; others at 16 envs, 128 x 128 depth)", fontsize=10)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_suffix(".partial.png")
    figure.savefig(partial, dpi=110)
    os.replace(partial, path)
    print(f"wrote {path}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", default="data/default", help="scenes of the axes other than triangles")
    parser.add_argument("--axes", default=",".join(AXES), help=f"comma-separated, of {', '.join(AXES)}")
    parser.add_argument("--envs", default="1,4,16,64,256")
    parser.add_argument("--triangles", default="1000,10000,100000,1000000,2000000")
    parser.add_argument("--depths", default="64,128,200,400")
    parser.add_argument("--grids", default="20,40,80")
    parser.add_argument("--coverage-voxels", default="0.1,0.2,0.4")
    parser.add_argument("--base-envs", type=int, default=0, help="envs of the other axes (default 16)")
    parser.add_argument("--base-depth", type=int, default=0, help="depth side of the other axes (default 128)")
    parser.add_argument("--steps", type=int, default=8, help="timed VecEnv steps per point, at least")
    parser.add_argument("--seconds", type=float, default=5.0, help="timed seconds per point, at least")
    parser.add_argument("--work", default="", help="folder of the triangle axis's meshes and datasets (kept)")
    parser.add_argument("--out", default="", help="write the figures as JSON here")
    parser.add_argument("--plot", default="", help="draw the figure (PNG) from --out's record")
    parser.add_argument("--arch", default="cpu")
    parser.add_argument("--point", default="", help=argparse.SUPPRESS)  # a child process: measure one point
    args = parser.parse_args()
    from nbvtai import backend

    backend.init(args.arch)
    if args.point:
        print(json.dumps(measure_point(json.loads(args.point), args.steps, args.seconds)))
        return
    host = backend.host_description()
    print(f"Taichi arch: {args.arch}; host: {host}")
    rows: list[dict] = []
    if args.axes:
        dataset = ensure_dataset(args.dataset) if any(a != "triangles" for a in args.axes.split(",") if a) else None
        work = Path(args.work) if args.work else Path(tempfile.gettempdir()) / "nbv-scaling-meshes"
        work.mkdir(parents=True, exist_ok=True)
        for axis, value, point in axis_points(args, dataset, work):
            row = {"axis": axis, "value": value, **run_point(point, args.steps, args.seconds, args.arch)}
            print_row(axis, value, row)
            rows.append(row)
    if args.out and rows:
        record = {"host": host, "arch": args.arch, "min_steps": args.steps, "min_seconds": args.seconds, "rows": rows}
        from nbvtai.files import write_json_atomically

        out = write_json_atomically(args.out, record)
        print(f"wrote {out}")
    if args.plot:
        if not args.out or not Path(args.out).is_file():
            raise SystemExit("--plot draws --out's record: give --out (an existing record, or one this run writes)")
        plot(json.loads(Path(args.out).read_text()), Path(args.plot))


if __name__ == "__main__":
    main()
