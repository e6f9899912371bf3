"""Env-steps per second of the SB3 VecEnv under random actions, with a breakdown per simulator stage.

Cases: (a) N = 16 envs at 128 x 128 depth (CPU-sized), (b) N = 4 at 400 x 400 (the paper's camera).
An env-step is one drone's view (SB3 counts N x A of them per ``step``). The reference measured in the
same run is Open3D's RaycastingScene (Embree) casting the same camera rays of the same poses: the
sensor simulation alone, without any mapping or coverage, on one scene. The breakdown lists the core's
stages (render; coverage+occupancy, one pass over the depth pixels; observation; collision), the core's
other host work, and the SB3 adapter's own share of ``VecEnv.step``.

Run: ``.venv/bin/python benchmarks/env_step.py [--dataset data/default] [--steps 40] [--arch cpu]
[--action-kind orbit] [--cases a]`` (the orbit action checks 12 legs of its arc per move for collisions).
(without a dataset folder a tiny procedural one is built in a temporary folder first).
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from pathlib import Path

import numpy as np


def rss_mb() -> float:
    """Resident memory of this process now, MB."""
    with open("/proc/self/statm") as handle:
        return int(handle.read().split()[1]) * resource.getpagesize() / 1e6


def ensure_dataset(path: str | None) -> Path:
    if path and Path(path, "manifest.json").is_file():
        return Path(path)
    from nbvtai.data import PreprocessParams, procedural_jobs, run_jobs

    out = Path(tempfile.mkdtemp(prefix="nbv-bench-"))
    print(f"building a tiny dataset in {out}")
    run_jobs(procedural_jobs(16, 4, seed=0), out, PreprocessParams(points=20000, sampler="blue-noise"), progress=False)
    return out


def per_env_bytes(core) -> int:
    """Bytes of the state each env adds: occupancy fields, coverage bits, rendered frame and observations."""
    x, y, z = core.config.occupancy.shape
    cam, ep = core.config.camera, core.config.episode
    occupancy = x * y * z * (4 + 4 + 4)  # log-odds and the two ray counters
    coverage = 4 * core.coverage._words_per_env + 16
    frame = core.num_drones * (cam.depth_width * cam.depth_height * (4 + 1 + 4) + cam.gray_size**2)
    observation = x * y * z * 4 * 4 + core.num_drones * (
        ep.gray_history * cam.gray_size**2 + core.max_steps * 5 * 4 * 2
    )
    return occupancy + coverage + frame + observation


def open3d_reference(env, poses: np.ndarray, repeats: int) -> float:
    """Embree rays/s on the first env's scene for the same views (rays generated on the host beforehand)."""
    import open3d as o3d

    from nbvtai.geometry.camera import pixel_directions

    mesh = env.dataset.load_mesh(env.scene_names[int(env.scene_ids[0])])
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(mesh.vertices), o3d.core.Tensor(mesh.triangles.astype(np.uint32)))
    cam = env.config.camera
    directions = pixel_directions(poses, cam.depth_width, cam.depth_height, cam.fov_deg)
    origins = np.broadcast_to(poses[..., None, None, :3], directions.shape)
    rays = o3d.core.Tensor(np.concatenate([origins, directions], -1).reshape(-1, 6).astype(np.float32))
    scene.cast_rays(rays)
    start = time.perf_counter()
    for _ in range(repeats):
        scene.cast_rays(rays)
    return repeats * rays.shape[0] / (time.perf_counter() - start)


def time_core_calls(core) -> list[float]:
    """Wrap the core's ``step`` and ``reset`` so that the seconds spent in them add up in the returned list.

    The rest of a ``VecEnv.step`` is the SB3 adapter's own work (flattening observations, infos).
    """
    total = [0.0]

    def timed(method):
        def call(*args, **kwargs):
            start = time.perf_counter()
            try:
                return method(*args, **kwargs)
            finally:
                total[0] += time.perf_counter() - start

        return call

    core.step, core.reset = timed(core.step), timed(core.reset)
    return total


def run_case(dataset: Path, num_envs: int, depth: int, steps: int, action_kind: str = "continuous") -> float:
    from nbvtai.envs import NBVVecEnv

    before = rss_mb()
    vec = NBVVecEnv(dataset, "train", num_envs=num_envs, seed=0, depth_size=depth, action_kind=action_kind)
    core = vec.core
    built = rss_mb()
    rng = np.random.default_rng(0)
    vec.reset()
    for _ in range(3):  # compile and warm up
        vec.step(rng.uniform(-1, 1, (vec.num_envs, 5)).astype(np.float32))
    core_seconds = time_core_calls(core)
    core.stage_seconds.clear()
    start = time.perf_counter()
    for _ in range(steps):
        vec.step(rng.uniform(-1, 1, (vec.num_envs, 5)).astype(np.float32))
    wall = time.perf_counter() - start
    adapter = wall - core_seconds[0]
    env_steps = steps * vec.num_envs
    rate = env_steps / wall
    rays_per_step = num_envs * depth * depth
    reference = open3d_reference(core, core.poses, repeats=3)
    print(f"\n(N = {num_envs}, {depth} x {depth} depth, {action_kind} actions): {rate:,.0f} env-steps/s "
          f"({wall / steps * 1e3:.1f} ms/step)")  # fmt: skip
    print(f"  nbvtai sensor + mapping + coverage: {rays_per_step * steps / wall / 1e6:.2f} M rays/s of whole steps")
    print(f"  reference, Open3D Embree rays only: {reference / 1e6:.2f} M rays/s "
          f"-> {reference / rays_per_step * num_envs:,.0f} env-steps/s if rendering were all")  # fmt: skip
    other = wall - sum(core.stage_seconds.values()) - adapter
    rows = sorted(core.stage_seconds.items(), key=lambda kv: -kv[1])
    rows += [("other", other, "  (actions, rewards, infos)"), ("SB3 adapter", adapter, "  (flattening, infos)")]
    for stage, seconds, *note in rows:
        print(f"  {stage:18s} {seconds / steps * 1e3:8.2f} ms/step  {100 * seconds / wall:5.1f} %{''.join(note)}")
    print(f"  memory: {built - before:.0f} MB resident for the env (scene bank {core.scene_bank.nbytes / 1e6:.1f} MB, "
          f"distance fields {core.collision.nbytes / 1e6:.1f} MB for {len(core.scene_names)} scenes)")  # fmt: skip
    print(f"  per-env state: {per_env_bytes(core) / 1e6:.2f} MB (grid, coverage bits, frame and observation buffers)")
    del vec, core
    return built - before


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", default="data/default")
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--arch", default="cpu")
    parser.add_argument("--action-kind", default="continuous", choices=["continuous", "multidiscrete", "orbit"])
    parser.add_argument("--cases", default="abc", help="which cases to run: a, b, c (c only off the CPU)")
    args = parser.parse_args()
    from nbvtai import backend

    print(f"Taichi arch: {backend.init(args.arch)}; host: {backend.host_description()}")
    dataset = ensure_dataset(args.dataset)
    if "a" in args.cases:
        run_case(dataset, 16, 128, args.steps, args.action_kind)
    if "b" in args.cases:
        run_case(dataset, 4, 400, max(5, args.steps // 2), args.action_kind)
    if "c" in args.cases and args.arch != "cpu":
        run_case(dataset, 256, 400, max(5, args.steps // 4), args.action_kind)


if __name__ == "__main__":
    main()
