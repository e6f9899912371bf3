"""The accelerator's results against the CPU's, and the accelerator's speed (``benchmarks/gpu.sh`` runs it).

Taichi is initialised once per process, so each arch runs in its own process and writes its results to an
``.npz`` of plain arrays (read back with ``allow_pickle=False``); a third step compares two such files.

    python benchmarks/gpu_check.py results --arch cpu --out cpu.npz     # depth, occupancy, coverage
    python benchmarks/gpu_check.py results --arch cuda --out cuda.npz
    python benchmarks/gpu_check.py compare cpu.npz cuda.npz             # exits 1 when a tolerance is exceeded
    python benchmarks/gpu_check.py raycast --arch cuda                  # M rays/s, Embree beside it
    python benchmarks/gpu_check.py env --arch cuda --envs 256 --depth 400   # env-steps/s

The scene of ``results`` is one procedural house (built here, no dataset needed), seen by a ring of views
of 4 envs; every env integrates its views into its occupancy grid and coverage, one step after another.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

RESULT_KEYS = ("depth", "hit_kind", "triangle_id", "log_odds", "states", "coverage_ratio", "observed")
"""Arrays of a results file, besides the arch and the views' poses."""


@dataclass(frozen=True)
class Tolerances:
    """What two backends may differ by. Float arithmetic differs between them (fused multiply-adds,
    reciprocal and square-root precision), so a ray that grazes an edge can hit another triangle, or
    miss, and a depth can differ in its last bits; the rest must agree."""

    depth_rel: float = 1e-4
    """Depth of a pixel both runs hit the same kind of surface: |a - b| <= depth_rel x depth + 1e-5 m."""
    pixel_fraction: float = 1e-3
    """Pixels whose hit kind differs, or whose depth is out of tolerance, as a fraction of all pixels."""
    triangle_fraction: float = 5e-3
    """Building pixels whose triangle id differs (a ray on a shared edge may pick either face)."""
    log_odds_abs: float = 0.25
    """Largest log-odds difference of one voxel (one more or fewer ray ending in it: l_occ = 0.2)."""
    voxel_fraction: float = 2e-3
    """Voxels whose occupancy state differs, as a fraction of all voxels."""
    coverage_abs: float = 2e-3
    """Largest difference of a coverage ratio (any env, any step)."""
    observed_fraction: float = 2e-3
    """Observed ground-truth voxels that only one run observed, as a fraction of those either observed."""


def _scene(seed: int = 3):
    from nbvtai.geometry.procedural import generate_building
    from nbvtai.geometry.sampling import sample_points

    mesh = generate_building(seed)
    points = sample_points(mesh, 30000, "blue-noise", seed=0).astype(np.float32)
    return mesh, points


def _ring_poses(envs: int, views: int) -> np.ndarray:
    """(views, envs, 1, 5) poses: env e flies a ring of ``views`` at its own height and radius."""
    from nbvtai.geometry.camera import look_at_pose

    poses = np.zeros((views, envs, 1, 5), np.float32)
    for e in range(envs):
        angle = np.linspace(0, 2 * np.pi, views, endpoint=False) + 0.4 * e
        radius, height = 10.0 + 1.5 * e, 2.0 + 2.5 * e
        positions = np.stack([radius * np.cos(angle), radius * np.sin(angle), np.full(views, height)], axis=1)
        poses[:, e, 0] = look_at_pose(positions, np.array([0.0, 0.0, 3.0]))
    return poses


def compute_results(arch: str, envs: int = 4, views: int = 8, side: int = 160) -> dict[str, np.ndarray]:
    """Depth, hit kind and triangle ids of every view, the occupancy grids and the coverage after each step."""
    from nbvtai import backend

    used = backend.init(arch)
    from nbvtai.sim import CoverageTracker, OccupancyGrid, Renderer, SceneBank

    mesh, points = _scene()
    bank = SceneBank([mesh])
    renderer = Renderer(bank, width=side, height=side, fov_deg=90.0, gray_size=0)
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    bounds = np.array([[lo[0] - 0.5, lo[1] - 0.5, 0.0], [hi[0] + 0.5, hi[1] + 0.5, hi[2] + 0.5]], np.float32)
    grid = OccupancyGrid(envs, (20, 20, 20), np.broadcast_to(bounds, (envs, 2, 3)))
    coverage = CoverageTracker([points], voxel_size=0.1, num_envs=envs)
    scene_ids = np.zeros(envs, np.int32)
    coverage.reset(np.arange(envs), scene_ids)
    poses = _ring_poses(envs, views)
    frames = {key: [] for key in ("depth", "hit_kind", "triangle_id")}
    ratios = []
    for step in range(views):
        frame = renderer.render(poses[step], scene_ids)
        grid.integrate(frame, poses[step])
        coverage.update(frame, poses[step], scene_ids)
        ratios.append(coverage.ratio())
        for key in frames:
            frames[key].append(np.asarray(frame[key]))
    results = {key: np.stack(value) for key, value in frames.items()}
    results.update(
        log_odds=grid.log_odds(),
        states=grid.states(),
        coverage_ratio=np.stack(ratios).astype(np.float64),
        # The observed ground-truth voxels of every env, one bit each (the tracker keeps 32 to a word).
        observed=np.unpackbits(np.ascontiguousarray(coverage.state()["observed"]).view(np.uint8)).astype(bool),
        poses=poses,
        arch=np.array(used),
    )
    return results


def compare(a: dict[str, np.ndarray], b: dict[str, np.ndarray], tol: Tolerances = Tolerances()) -> list[str]:
    """Print the largest errors and the mismatch counts of two results; return the failures (empty: they agree)."""
    failures: list[str] = []
    names = f"{a['arch']} vs {b['arch']}"
    for key in RESULT_KEYS:
        if a[key].shape != b[key].shape:
            failures.append(f"{key}: shapes differ, {a[key].shape} vs {b[key].shape}")
    if failures:
        return failures

    def check(label: str, value: float, limit: float, detail: str) -> None:
        ok = value <= limit
        print(f"  {label:34s} {detail:44s} limit {limit:g}  {'ok' if ok else 'FAILED'}")
        if not ok:
            failures.append(f"{label}: {detail} exceeds {limit:g}")

    print(f"comparing {names}")
    pixels = a["depth"].size
    same_kind = a["hit_kind"] == b["hit_kind"]
    depth_error = np.abs(a["depth"].astype(np.float64) - b["depth"])
    depth_ok = depth_error <= tol.depth_rel * np.maximum(a["depth"], b["depth"]) + 1e-5
    bad_pixels = int(np.count_nonzero(~same_kind | (same_kind & ~depth_ok)))
    max_depth = float(depth_error[same_kind].max()) if same_kind.any() else 0.0
    print(f"  depth: max error {max_depth:.3g} m where the hit kinds agree")
    check("depth: hit kind or depth differs", bad_pixels / pixels, tol.pixel_fraction,
          f"{bad_pixels} of {pixels} pixels ({100 * bad_pixels / pixels:.4f} %)")  # fmt: skip
    building = same_kind & (a["hit_kind"] == 2)
    other_triangle = int(np.count_nonzero(building & (a["triangle_id"] != b["triangle_id"])))
    count = max(int(np.count_nonzero(building)), 1)
    check("depth: triangle id differs", other_triangle / count, tol.triangle_fraction,
          f"{other_triangle} of {count} building pixels")  # fmt: skip
    log_error = float(np.abs(a["log_odds"].astype(np.float64) - b["log_odds"]).max())
    check("occupancy: max log-odds error", log_error, tol.log_odds_abs, f"{log_error:.4g}")
    voxels = a["states"].size
    other_state = int(np.count_nonzero(a["states"] != b["states"]))
    check("occupancy: state differs", other_state / voxels, tol.voxel_fraction, f"{other_state} of {voxels} voxels")
    ratio_error = float(np.abs(a["coverage_ratio"] - b["coverage_ratio"]).max())
    check("coverage: max ratio error", ratio_error, tol.coverage_abs, f"{ratio_error:.3g}")
    either = int(np.count_nonzero(a["observed"] | b["observed"]))
    only_one = int(np.count_nonzero(a["observed"] != b["observed"]))
    check("coverage: observed by one run only", only_one / max(either, 1), tol.observed_fraction,
          f"{only_one} of {either} observed voxels")  # fmt: skip
    return failures


def load_results(path: str | Path) -> dict[str, np.ndarray]:
    """A results file, read without pickle; a missing array is a ValueError naming it."""
    with np.load(path, allow_pickle=False) as data:
        missing = [key for key in (*RESULT_KEYS, "arch") if key not in data]
        if missing:
            raise ValueError(f"{path}: not a gpu_check results file (no {', '.join(missing)})")
        return {key: data[key] for key in data.files}


def save_results(path: str | Path, results: dict[str, np.ndarray]) -> None:
    from nbvtai.files import write_atomically

    def write(tmp: Path) -> None:
        with open(tmp, "wb") as handle:
            np.savez_compressed(handle, **results)

    write_atomically(Path(path), write)


def raycast_speed(arch: str, cameras: int, side: int, repeats: int) -> None:
    """M rays/s of ``Renderer.render`` (depth, hit kind, triangle id) on ``cameras`` views, Embree beside it."""
    import open3d as o3d

    from nbvtai import backend

    used = backend.init(arch)
    from nbvtai.geometry.camera import pixel_directions
    from nbvtai.sim import Renderer, SceneBank

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from raycast import _best_of_in_turn, ring_poses  # benchmarks/raycast.py: views 10-14 m from the centre

    mesh, _ = _scene()
    renderer = Renderer(SceneBank([mesh]), width=side, height=side, fov_deg=90.0, gray_size=0)
    poses = ring_poses(cameras).astype(np.float32)
    ids = np.zeros(1, np.int32)
    renderer.render(poses[None], ids)  # compile and allocate

    def best(function) -> float:
        return _best_of_in_turn({"f": function}, repeats)["f"]

    rays = cameras * side * side
    ours = rays / best(lambda: renderer.render(poses[None], ids))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices), o3d.core.Tensor(mesh.triangles.astype(np.uint32)))
    directions = pixel_directions(poses, side, side, 90.0).reshape(-1, 3)
    origins = np.broadcast_to(poses[:, None, None, :3], (cameras, side, side, 3)).reshape(-1, 3)
    tensor = o3d.core.Tensor(np.concatenate([origins, directions], axis=1).astype(np.float32))
    scene.cast_rays(tensor)
    theirs = rays / best(lambda: scene.cast_rays(tensor))
    print(f"ray casting, {cameras} x {side}^2 views of a {mesh.num_triangles}-triangle house:")
    print(f"  nbvtai on {used:5s} {ours / 1e6:10.1f} M rays/s   target >= 1000 M rays/s  "
          f"{'met' if ours >= 1e9 else 'NOT met'}")  # fmt: skip
    print(f"  Embree on the host CPU {theirs / 1e6:7.1f} M rays/s   ({ours / theirs:.1f}x)")


def env_speed(arch: str, envs: int, depth: int, steps: int, dataset: str | None) -> None:
    """Env-steps/s of the batched env with the paper's settings (continuous action, 0.1 m coverage voxels)."""
    from nbvtai import backend

    used = backend.init(arch)
    from nbvtai.envs.core import BatchedNBVEnv

    folder = Path(dataset) if dataset else _tiny_dataset()
    start = time.perf_counter()
    core = BatchedNBVEnv(folder, "train", num_envs=envs, seed=0, depth_size=depth)
    built = time.perf_counter() - start
    rng = np.random.default_rng(0)
    shape = (envs, core.num_drones, 5)
    core.reset(seed=0)
    for _ in range(3):  # compile and allocate
        core.step(rng.uniform(-1, 1, shape).astype(np.float32))
    start = time.perf_counter()
    for _ in range(steps):
        core.step(rng.uniform(-1, 1, shape).astype(np.float32))
    wall = time.perf_counter() - start
    rate = steps * envs * core.num_drones / wall
    scenes = len(core.scene_names)
    print(f"env steps, {envs} envs x {depth}^2 depth on {used} ({scenes} scenes, env built in {built:.0f} s):")
    print(f"  {rate:10,.0f} env-steps/s ({1e3 * wall / steps:.1f} ms per batched step)   target >= 5,000  "
          f"{'met' if rate >= 5000 else 'NOT met'}   (GenNBV: about 380 on a V100)")  # fmt: skip
    sys.stdout.flush()


def _tiny_dataset() -> Path:
    """16 procedural training houses (and 2 test houses) in a temporary folder: the device machine has no data."""
    from nbvtai.data import PreprocessParams, procedural_jobs, run_jobs

    out = Path(tempfile.mkdtemp(prefix="nbv-gpu-check-"))
    start = time.perf_counter()
    workers = min(8, os.cpu_count() or 1)
    params = PreprocessParams(points=20000, sampler="blue-noise")
    run_jobs(procedural_jobs(16, 2, seed=0), out, params, workers=workers, progress=False)
    print(f"built 18 procedural scenes in {out} ({time.perf_counter() - start:.0f} s)")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    results = commands.add_parser("results", help="depth, occupancy and coverage of a small scene, to an .npz")
    results.add_argument("--arch", required=True)
    results.add_argument("--out", required=True)
    results.add_argument("--side", type=int, default=160, help="depth image side in pixels")
    check = commands.add_parser("compare", help="compare two results files; exit 1 when they disagree")
    check.add_argument("reference")
    check.add_argument("other")
    rays = commands.add_parser("raycast", help="M rays/s, Embree on the host beside it")
    rays.add_argument("--arch", required=True)
    rays.add_argument("--cameras", type=int, default=256)
    rays.add_argument("--side", type=int, default=128)
    rays.add_argument("--repeats", type=int, default=5)
    env = commands.add_parser("env", help="env-steps/s of the batched env")
    env.add_argument("--arch", required=True)
    env.add_argument("--envs", type=int, default=256)
    env.add_argument("--depth", type=int, default=400)
    env.add_argument("--steps", type=int, default=20)
    env.add_argument("--dataset", default=None, help="dataset folder (default: build 18 scenes)")
    args = parser.parse_args(argv)
    if args.command == "results":
        save_results(args.out, compute_results(args.arch, side=args.side))
        print(f"wrote {args.out}")
    elif args.command == "compare":
        failures = compare(load_results(args.reference), load_results(args.other))
        if failures:
            print("MISMATCH: " + "; ".join(failures), file=sys.stderr)
            return 1
        print("results agree within the tolerances")
    elif args.command == "raycast":
        raycast_speed(args.arch, args.cameras, args.side, args.repeats)
    else:
        env_speed(args.arch, args.envs, args.depth, args.steps, args.dataset)
    return 0


if __name__ == "__main__":
    sys.exit(main())
