"""Rays integrated per second by OccupancyGrid, next to a numpy reference; coverage points per second.

Also the env's fused pass (``CoverageTracker.update(..., occupancy=grid)``) beside the two separate calls.

Synthetic but realistic frames: a 15 x 15 x 8 m box building on the ground, cameras on a ring at 12 m
looking at it, depth from an analytic ray-box test. The grid bounds are the building's box plus 0.5 m,
as in GenNBV. "Rays" are the integrated rays (building hits); pixels per second are printed too.

The numpy reference is a plain Amanatides & Woo walk per ray (the same rule as the kernel), timed on a
subsample and scaled per ray; vectorising a DDA across rays in numpy does not pay, because every ray
takes a different number of steps.

Run: ``.venv/bin/python benchmarks/occupancy.py [--arch cpu|cuda|auto]``
"""

from __future__ import annotations

import argparse
import time

import numpy as np

BUILDING = np.array([[-7.5, -7.5, 0.0], [7.5, 7.5, 8.0]])
GRID_BOUNDS = np.array([[-8.0, -8.0, 0.0], [8.0, 8.0, 8.5]])


def ring_poses(rng: np.random.Generator, n: int, a: int) -> np.ndarray:
    from nbvtai.geometry.camera import look_at_pose

    angle = rng.uniform(0.0, 2.0 * np.pi, (n, a))
    position = np.stack([12.0 * np.cos(angle), 12.0 * np.sin(angle), rng.uniform(2.0, 10.0, (n, a))], axis=-1)
    return look_at_pose(position, np.array([0.0, 0.0, 4.0])).astype(np.float32)


def box_frame(poses: np.ndarray, size: int, fov_deg: float = 90.0) -> dict:
    """Depth and hit kind of the box building and the ground seen from ``poses`` (N, A, 5)."""
    from nbvtai.geometry.camera import pixel_directions
    from nbvtai.sim.frame import HIT_BUILDING, HIT_GROUND, HIT_SKY

    d = pixel_directions(poses, size, size, fov_deg)
    o = poses[..., None, None, :3].astype(np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        ta, tb = (BUILDING[0] - o) / d, (BUILDING[1] - o) / d
        t_ground = -o[..., 2] / d[..., 2]
    t0 = np.nanmax(np.minimum(ta, tb), axis=-1)
    t1 = np.nanmin(np.maximum(ta, tb), axis=-1)
    box = (t0 <= t1) & (t0 > 0)
    ground = ~box & (t_ground > 0)
    depth = np.where(box, t0, np.where(ground, t_ground, 0.0)).astype(np.float32)
    kind = np.where(box, HIT_BUILDING, np.where(ground, HIT_GROUND, HIT_SKY)).astype(np.uint8)
    return {"depth": depth, "hit_kind": kind, "fov_deg": fov_deg}


def reference_walk_counts(origins: np.ndarray, ends: np.ndarray, shape: tuple[int, int, int]) -> np.ndarray:
    """Per-voxel (free, occupied) ray counts of segments in grid units, one numpy A&W walk per ray."""
    counts = np.zeros((2, *shape), dtype=np.int32)
    size = np.asarray(shape, dtype=np.float64)
    upper = np.asarray(shape) - 1
    for go, ge in zip(origins, ends):
        d = ge - go
        with np.errstate(divide="ignore"):
            inv = np.where(d != 0, 1.0 / d, np.inf)
            ta, tb = -go * inv, (size - go) * inv
        t0 = max(0.0, np.nanmax(np.minimum(ta, tb)))
        t1 = min(1.0, np.nanmin(np.maximum(ta, tb)))
        inside = bool(np.all(ge >= 0) and np.all(ge <= size))
        if not inside and t0 > t1:
            continue
        v = np.clip(np.floor(go + t0 * d).astype(int), 0, upper)
        end = np.clip(np.floor(ge if inside else go + t1 * d).astype(int), 0, upper)
        step = np.sign(end - v)
        tmax = np.where(step != 0, (v + (step > 0) - go) * inv, np.inf)
        tdelta = np.abs(inv)
        for _ in range(int(np.abs(end - v).sum())):
            counts[(0, *v)] += 1
            k = int(np.argmin(np.where(v != end, tmax, np.inf)))
            v[k] += step[k]
            tmax[k] += tdelta[k]
        counts[(1 if inside else 0, *v)] += 1
    return counts


def time_best(fn, repeats: int) -> float:
    fn()  # warm-up: compiles (or loads from the offline cache) and touches the buffers
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arch", default="cpu", help="Taichi arch: cpu, cuda, vulkan or auto")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--reference-rays", type=int, default=2000, help="rays the numpy reference walks")
    args = parser.parse_args()

    from nbvtai import backend

    arch = backend.init(args.arch)
    import taichi as ti

    from nbvtai.sim import CoverageTracker, OccupancyGrid
    from nbvtai.sim.frame import HIT_BUILDING

    rng = np.random.default_rng(0)
    print(f"arch: {arch}")
    print(f"{'case':<28}{'grid':>6}{'nbvtai Mrays/s':>16}{'Mpixels/s':>11}{'numpy Mrays/s':>15}{'speed-up':>10}")
    for n, size in ((16, 128), (4, 400)):
        poses = ring_poses(rng, n, 1)
        frame = box_frame(poses, size)
        building = frame["hit_kind"] == HIT_BUILDING
        rays = int(building.sum())
        # Reference input: the same rays in grid units (float64), a random subsample.
        from nbvtai.geometry.camera import backproject

        ends = backproject(frame["depth"], poses, frame["fov_deg"])[building]
        origins = np.broadcast_to(poses[:, :, None, None, :3], (*building.shape, 3))[building].astype(np.float64)
        pick = rng.choice(rays, size=min(args.reference_rays, rays), replace=False)
        for side in (20, 128):
            shape = (side, side, side)
            grid = OccupancyGrid(n, shape, bounds=GRID_BOUNDS)

            def integrate(grid=grid, frame=frame, poses=poses) -> None:
                grid.integrate(frame, poses)
                ti.sync()

            seconds = time_best(integrate, args.repeats)
            scale = np.asarray(shape) / (GRID_BOUNDS[1] - GRID_BOUNDS[0])
            go, ge = (origins[pick] - GRID_BOUNDS[0]) * scale, (ends[pick] - GRID_BOUNDS[0]) * scale
            start = time.perf_counter()
            reference_walk_counts(go, ge, shape)
            reference_rate = pick.size / (time.perf_counter() - start)
            rate, pixel_rate = rays / seconds, n * size * size / seconds
            print(
                f"{f'{n} envs x {size}x{size}':<28}{side:>5}^3{rate / 1e6:>16.1f}{pixel_rate / 1e6:>11.1f}"
                f"{reference_rate / 1e6:>15.3f}{rate / reference_rate:>9.0f}x"
            )

    # Coverage: GT points on the building's walls and roof, 0.1 m voxels, 16 envs x 128 x 128 and 4 x 400 x 400.
    faces = []
    for axis in range(3):
        for side in (0, 1) if axis < 2 else (1,):
            points = rng.uniform(BUILDING[0], BUILDING[1], (30000, 3))
            points[:, axis] = BUILDING[side, axis]
            faces.append(points)
    gt = np.concatenate(faces)
    for n, size in ((16, 128), (4, 400)):
        poses = ring_poses(rng, n, 1)
        frame = box_frame(poses, size)
        tracker = CoverageTracker([gt], voxel_size=0.1, num_envs=n)
        tracker.reset(np.arange(n), np.zeros(n, dtype=int))

        def update(tracker=tracker, frame=frame, poses=poses) -> None:
            tracker.update(frame, poses)

        seconds = time_best(update, args.repeats)
        points = int((frame["hit_kind"] == HIT_BUILDING).sum())
        print(
            f"coverage {n} envs x {size}x{size}: {points / seconds / 1e6:.1f} M building points/s "
            f"({n * size * size / seconds / 1e6:.1f} M pixels/s), CR {tracker.ratio().mean():.3f}"
        )
        # The env's step: coverage and the 20^3 grids of the same frame, one pass against two calls.
        grid = OccupancyGrid(n, (20, 20, 20), bounds=GRID_BOUNDS)

        def separate(tracker=tracker, grid=grid, frame=frame, poses=poses) -> None:
            tracker.update(frame, poses)
            grid.integrate(frame, poses)

        def fused(tracker=tracker, grid=grid, frame=frame, poses=poses) -> None:
            tracker.update(frame, poses, occupancy=grid)

        separate_s, fused_s = time_best(separate, args.repeats), time_best(fused, args.repeats)
        print(
            f"  coverage + occupancy 20^3: {fused_s * 1e3:.2f} ms in one pass (update(..., occupancy=grid)), "
            f"{separate_s * 1e3:.2f} ms as update then integrate"
        )


if __name__ == "__main__":
    main()
