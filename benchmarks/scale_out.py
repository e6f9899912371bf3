"""Preprocessing scenes per second and evaluation episodes per second on Ray, beside the local run, in one process.

Preprocessing: ``--scenes`` procedural houses (the test families) built by ``run_jobs`` in this process (the
local reference), then on a local Ray cluster (``ray.init(num_cpus=2)``) with one scene task at a time
(1 worker) and two (2 workers); every run writes a fresh folder and its dataset's content hash is checked
against the local one. Evaluation: ``uniform-hemisphere`` on the first ``--eval-scenes`` scenes of the
dataset's test split (``configs/eval_cpu.yaml``, T = 30), locally and on 1 and 2 Ray actors; the reports
are checked equal. Ray's figures include its start-up costs that a run pays once (an actor's Taichi
kernels compile in its own process), the local ones the same costs in this process.

Then projections, from the per-scene costs measured here: preprocessing Objaverse's 800k objects and
evaluating 10,000 scenes on a 100-node cluster (the assumptions are printed with them).

    .venv/bin/python benchmarks/scale_out.py --dataset data/default [--scenes 6] [--points 20000]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("NBVTAI_ARCH", "cpu")

OBJAVERSE_OBJECTS = 800_000
EVAL_SCENES = 10_000
NODES = 100
CORES_PER_NODE = 16
"""The projected cluster: 100 nodes of 16 CPU cores, one scene task or one evaluation actor per core."""


def _preprocess(jobs, params, scenes=None) -> tuple[float, str]:
    from nbvtai.data import Dataset, run_jobs

    with tempfile.TemporaryDirectory(prefix="nbvtai-bench-") as out:
        start = time.perf_counter()
        report = run_jobs(jobs, out, params, progress=False, scenes=scenes)
        seconds = time.perf_counter() - start
        assert report.count("done") == len(jobs), report.failed
        return seconds, Dataset(out).content_sha256()


def _driver_write_seconds(jobs, params) -> tuple[float, int]:
    """Seconds and bytes for the driver to write one scene built elsewhere (what RayScenes does per scene)."""
    from nbvtai.data.params import SCENE_FILES
    from nbvtai.workflows.scale_out import preprocess_scene, write_scene_files

    _, files = preprocess_scene(jobs[0], params)
    with tempfile.TemporaryDirectory(prefix="nbvtai-bench-") as out:
        start = time.perf_counter()
        for k in range(5):
            write_scene_files(Path(out) / f"scene{k}", files)
        return (time.perf_counter() - start) / 5, sum(len(files[name]) for name in SCENE_FILES)


def _evaluate(dataset: str, scenes: list[str], config: str, num_envs: int, runner=None) -> tuple[float, dict]:
    from nbvtai.workflows.evaluate import evaluate

    start = time.perf_counter()
    report = evaluate(
        "uniform-hemisphere", dataset, "test", 30, config=config, num_envs=num_envs, scenes=scenes, runner=runner
    )
    seconds = time.perf_counter() - start
    report.pop("wall_time_s")
    return seconds, report


def _duration(seconds: float) -> str:
    if seconds < 3600:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h ({seconds / 86400:.2f} days)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dataset", default="data/default", help="a dataset with a test split (nbv preprocess)")
    parser.add_argument("--scenes", type=int, default=6, help="procedural houses to preprocess per run")
    parser.add_argument("--points", type=int, default=20_000, help="GT points per scene (Poisson-disk)")
    parser.add_argument("--eval-scenes", type=int, default=8, help="test scenes to evaluate per run")
    parser.add_argument("--num-envs", type=int, default=4, help="scenes per evaluation batch")
    args = parser.parse_args()

    import ray

    from nbvtai.data import PreprocessParams, procedural_jobs
    from nbvtai.data.dataset import Dataset
    from nbvtai.workflows.scale_out import RayBatches, RayScenes

    root = Path(__file__).resolve().parents[1]
    config = str(root / "configs" / "eval_cpu.yaml")
    params = PreprocessParams(points=args.points, sampler="poisson")
    jobs = procedural_jobs(0, args.scenes, seed=0)
    ray.init(address="local", num_cpus=2, include_dashboard=False, log_to_driver=False)

    print(f"preprocessing {args.scenes} procedural houses ({args.points} Poisson GT points, {params.sdf_cell_m} m SDF)")
    local_s, local_hash = _preprocess(jobs, params)
    print(f"  local, this process   {args.scenes / local_s:6.3f} scenes/s  ({local_s / args.scenes:6.2f} s a scene)")
    rates = {}
    for workers in (1, 2):
        seconds, content = _preprocess(jobs, params, RayScenes(in_flight=workers))
        rates[workers] = args.scenes / seconds
        same = "same dataset" if content == local_hash else "DIFFERENT DATASET"
        print(
            f"  Ray, {workers} worker{'s' if workers > 1 else ' '}        {rates[workers]:6.3f} scenes/s  "
            f"({seconds / args.scenes:6.2f} s a scene; x{rates[workers] * local_s / args.scenes:.2f} of local; {same})"
        )
    write_s, scene_bytes = _driver_write_seconds(jobs, params)
    print(f"  driver: {1000 * write_s:.1f} ms to write one scene of {scene_bytes / 1e6:.2f} MB")

    names = Dataset(args.dataset).scenes("test")[: args.eval_scenes]
    print(f"\nevaluating uniform-hemisphere on {len(names)} test scenes, T = 30, {config}, batches of {args.num_envs}")
    local_eval_s, local_report = _evaluate(args.dataset, names, config, args.num_envs)
    episodes = len(local_report["episodes"])
    print(f"  local, this process   {episodes / local_eval_s:6.3f} episodes/s ({local_eval_s:6.1f} s)")
    eval_rates, eval_seconds = {}, {}
    for workers in (1, 2):
        seconds, report = _evaluate(args.dataset, names, config, args.num_envs, RayBatches(workers))
        eval_rates[workers], eval_seconds[workers] = episodes / seconds, seconds
        same = json.dumps(report, sort_keys=True) == json.dumps(local_report, sort_keys=True)
        print(
            f"  Ray, {workers} actor{'s' if workers > 1 else ' '}         {eval_rates[workers]:6.3f} episodes/s "
            f"({seconds:6.1f} s; x{eval_rates[workers] * local_eval_s / episodes:.2f} of local; "
            f"{'same report' if same else 'DIFFERENT REPORT'})"
        )
    ray.shutdown()

    cores = NODES * CORES_PER_NODE
    scene_s = local_s / args.scenes
    compute = OBJAVERSE_OBJECTS * scene_s / cores
    driver = OBJAVERSE_OBJECTS * write_s
    print(f"\nprojection: Objaverse's {OBJAVERSE_OBJECTS:,} objects on {NODES} nodes x {CORES_PER_NODE} cores")
    print(
        f"  assumes: {scene_s:.2f} s a scene as measured here (procedural houses at {args.points} points; the "
        "issue's figure for a real mesh at 100k points is about 10 s), one task per core, linear scaling, "
        "inputs on a shared filesystem, the driver writing every scene as measured here"
    )
    print(f"  compute-bound: {_duration(compute)}; driver-bound (one driver writes every scene): {_duration(driver)}")
    print(f"  projected wall time: {_duration(max(compute, driver))}")
    print(f"  at 10 s a scene: {_duration(max(OBJAVERSE_OBJECTS * 10.0 / cores, driver))}")
    episode_s = local_eval_s / episodes
    evaluation = EVAL_SCENES * episode_s / (NODES * CORES_PER_NODE / 2)
    start_s = max(0.0, eval_seconds[1] - local_eval_s)  # what one actor took beyond the local run: its start
    print(f"projection: evaluating {EVAL_SCENES:,} scenes (one seed, T = 30) on {NODES} nodes x {CORES_PER_NODE} cores")
    print(
        f"  assumes: {episode_s:.2f} s an episode as measured locally on this 2-core machine (one process using "
        "both cores), so one actor per 2 cores at that rate, batches spread evenly, plus one actor start (kernel "
        "compilation, as included above)"
    )
    print(f"  projected wall time: {_duration(evaluation)} + the actors' start ({start_s:.0f} s here beyond local)")


if __name__ == "__main__":
    main()
