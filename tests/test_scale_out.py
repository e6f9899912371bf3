"""Preprocessing and evaluation on a Ray cluster (workflows.scale_out): the outputs of a local run, faults survived.

One local cluster of two CPUs serves the whole test session (the ``ray_cluster`` fixture of conftest.py).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from cli.main import app
from nbvtai.data import ARRAY_FILES, Dataset, PreprocessParams, array_file_sha256, procedural_jobs, run_jobs
from nbvtai.reporting.reports import read_report

PARAMS = PreprocessParams(points=1000, sampler="blue-noise", sdf_cell_m=1.0)
"""Six tiny scenes: a thousand GT points, a 1 m distance field."""
JOBS = procedural_jobs(4, 1, seed=0, val=1)
VOLATILE_META = ("timings_s", "arrays")
"""What meta.json records of how a scene was written (seconds taken; file sizes and mtimes beside the hashes)."""


@pytest.fixture(scope="module")
def built(ray_cluster, tmp_path_factory):
    """The six scenes preprocessed locally and on Ray."""
    from nbvtai.workflows.scale_out import RayScenes

    local, on_ray = tmp_path_factory.mktemp("local"), tmp_path_factory.mktemp("ray")
    assert run_jobs(JOBS, local, PARAMS, progress=False).count("done") == len(JOBS)
    report = run_jobs(JOBS, on_ray, PARAMS, progress=False, scenes=RayScenes())
    assert report.count("done") == len(JOBS), report.failed
    return local, on_ray


def _meta(path: Path) -> dict:
    meta = json.loads(path.read_text())
    for key in VOLATILE_META:
        meta.pop(key)
    return meta


def _same_scenes(local: Path, other: Path) -> None:
    """The two folders hold the same scenes: array contents, gt_points.npy's bytes, meta and manifest."""
    for job in JOBS:
        a, b = local / job.name, other / job.name
        assert sorted(p.name for p in b.iterdir()) == sorted(p.name for p in a.iterdir())
        assert (a / "gt_points.npy").read_bytes() == (b / "gt_points.npy").read_bytes()
        for name in ARRAY_FILES:  # an .npz's zip members carry their write time: compare the arrays
            assert array_file_sha256(a / name) == array_file_sha256(b / name), (job.name, name)
        assert _meta(a / "meta.json") == _meta(b / "meta.json")
        recorded = json.loads((b / "meta.json").read_text())["arrays"]
        assert {n: r["sha256"] for n, r in recorded.items()} == {n: array_file_sha256(b / n) for n in ARRAY_FILES}
    manifests = [json.loads((d / "manifest.json").read_text()) for d in (local, other)]
    for manifest in manifests:
        manifest.pop("seconds")
    assert manifests[0] == manifests[1]
    assert Dataset(local).content_sha256() == Dataset(other).content_sha256()


def test_preprocessing_on_ray_writes_the_local_dataset(built):
    _same_scenes(*built)


def test_a_restarted_ray_run_rebuilds_only_what_is_missing(built, tmp_path):
    import shutil

    from nbvtai.workflows.scale_out import RayScenes

    _, on_ray = built
    copy = tmp_path / "copy"
    shutil.copytree(on_ray, copy)
    (copy / "manifest.json").unlink()  # the driver died before its end
    shutil.rmtree(copy / JOBS[2].name)
    before = {j.name: (copy / j.name / "meta.json").read_bytes() for j in JOBS if j != JOBS[2]}
    report = run_jobs(JOBS, copy, PARAMS, progress=False, scenes=RayScenes())
    assert (report.count("done"), report.count("skipped")) == (1, len(JOBS) - 1)
    assert {name: (copy / name / "meta.json").read_bytes() for name in before} == before
    _same_scenes(built[0], copy)


def _ray_task_pids(name: str) -> list[int]:
    """Processes whose title is ``ray::NAME`` (Ray retitles a worker while it runs a task)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if (entry / "cmdline").read_bytes().startswith(f"ray::{name}".encode()):
                    pids.append(int(entry.name))
            except OSError:
                pass
    return pids


def _kill_one_while_running(name: str, seconds: float = 300.0) -> tuple[threading.Thread, list[int]]:
    """A started thread that sends SIGKILL to the first process seen running ``ray::NAME`` (within ``seconds``),
    and the list it appends that process's id to."""
    killed: list[int] = []

    def kill_one() -> None:
        deadline = time.time() + seconds
        while not killed and time.time() < deadline:
            pids = _ray_task_pids(name)
            if pids:
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])
            time.sleep(0.05)

    killer = threading.Thread(target=kill_one, daemon=True)
    killer.start()
    return killer, killed


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds Ray's worker processes in /proc")
def test_a_worker_killed_mid_run_is_retried_and_every_scene_is_written_once(ray_cluster, tmp_path):
    from nbvtai.workflows.scale_out import RayScenes

    params = PreprocessParams(points=3000, sampler="poisson", sdf_cell_m=0.5)  # seconds a scene
    killer, killed = _kill_one_while_running("preprocess_scene")
    report = run_jobs(JOBS, tmp_path, params, progress=False, scenes=RayScenes())
    killer.join()
    assert killed, "no worker was seen running a scene"
    names = [r.name for r in report.results]
    assert sorted(names) == sorted(j.name for j in JOBS)  # each once
    assert report.count("done") == len(JOBS), report.failed
    data = Dataset(tmp_path)
    assert sorted(data.scenes()) == sorted(names)
    for name in names:
        assert data.gt_points(name).shape == (3000, 3)
        assert data.load_mesh(name).num_triangles > 0
        assert not list((tmp_path / name).glob(".*tmp*"))
    # the retried scene is the scene any run builds: its arrays hash as meta.json records them
    for name in names:
        recorded = json.loads((tmp_path / name / "meta.json").read_text())["arrays"]
        assert all(recorded[n]["sha256"] == array_file_sha256(tmp_path / name / n) for n in ARRAY_FILES)


def test_a_scene_whose_worker_dies_on_every_retry_is_listed_as_failed_and_the_others_are_built(
    ray_cluster, tmp_path, monkeypatch
):
    """One scene's task kills its worker each time it runs (as a crash in a mesh reader would): Ray runs it
    :data:`TASK_RETRIES` more times, then the manifest lists it as failed; a garbage mesh file fails for its own
    reason; the other scenes are built as a local run builds them."""
    from nbvtai.data import file_jobs
    from nbvtai.workflows import scale_out

    doomed, attempts = JOBS[1].name, tmp_path / "attempts"
    attempts.mkdir()
    build = scale_out.preprocess_scene

    def dies_on_the_doomed_scene(job, params):  # a closure: Ray ships it to the workers by value
        if job.name == doomed:
            (attempts / str(os.getpid())).touch()
            os._exit(1)
        return build(job, params)

    monkeypatch.setattr(scale_out, "preprocess_scene", dies_on_the_doomed_scene)
    garbage = tmp_path / "inputs" / "garbage.obj"
    garbage.parent.mkdir()
    garbage.write_text("this is not a mesh\n")
    jobs = [*JOBS[:3], *file_jobs([garbage], split="train=1.0")]
    out = tmp_path / "dataset"
    report = run_jobs(jobs, out, PARAMS, progress=False, scenes=scale_out.RayScenes())
    assert len(list(attempts.iterdir())) == scale_out.TASK_RETRIES + 1  # a fresh worker process each time
    failed = {f["name"]: f["reason"] for f in json.loads((out / "manifest.json").read_text())["failed"]}
    assert sorted(failed) == sorted([doomed, "garbage"])
    assert failed[doomed] == f"{JOBS[1].source}: the Ray task failed (WorkerCrashedError, 3 retries)"
    assert failed["garbage"].startswith(str(garbage))
    assert report.count("done") == 2 and sorted(Dataset(out).scenes()) == sorted([JOBS[0].name, JOBS[2].name])
    assert not (out / doomed).exists() and not (out / "garbage").exists()  # nothing partial
    local = tmp_path / "local"
    run_jobs([JOBS[0], JOBS[2]], local, PARAMS, progress=False)
    for name in (JOBS[0].name, JOBS[2].name):
        assert Dataset(out).array_sha256(name) == Dataset(local).array_sha256(name)


def _eval(dataset: Path, config: Path, out: Path, *ray: str, policy=("--policy", "random-hemisphere")) -> dict:
    args = ["eval", *policy, "--dataset", str(dataset), "--split", "train", "--views", "5"]
    args += ["--seeds", "0,1", "--num-envs", "2", "--config", str(config), "--out", str(out), *ray]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    report = read_report(out)
    report.pop("wall_time_s")
    report.pop("provenance")  # the command line is the process's own
    return report


EVAL_CONFIG = "camera: {depth_width: 32, depth_height: 32, gray_size: 16}\ncoverage: {voxel_size_m: 0.4}\n"
"""The evaluation env of the tiny scenes: a 32 x 32 depth camera, 0.4 m coverage voxels."""
SHIPPED_POLICY = Path(__file__).resolve().parents[1] / "nbvtai" / "policies" / "pretrained" / "gennbv_cpu.safetensors"


@pytest.fixture(scope="module")
def eval_config(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("eval-config") / "eval.yaml"
    path.write_text(EVAL_CONFIG)
    return path


@pytest.fixture(scope="module")
def local_report(built, eval_config, tmp_path_factory) -> tuple[dict, Path]:
    """random-hemisphere's report on the Ray-built dataset's train split (4 scenes x 2 seeds), run locally, and
    its path."""
    out = tmp_path_factory.mktemp("local-eval") / "local.json"
    return _eval(built[1], eval_config, out), out


def test_evaluation_on_ray_actors_gives_the_local_report(built, eval_config, local_report, tmp_path):
    """4 scenes x 2 seeds in batches of 2: four batches shared by two actors, joined into the local report."""
    local, local_path = local_report
    on_ray = _eval(built[1], eval_config, tmp_path / "ray.json", "--ray", "auto", "--ray-workers", "2")
    assert not (tmp_path / "ray.batches").exists()  # the journal of finished batches goes once the report is written
    assert len(local["episodes"]) == 8 and len({e["auc"] for e in local["episodes"]}) > 1
    # json.dumps: NaN (an empty reconstruction) equals itself there
    assert json.dumps(on_ray, sort_keys=True) == json.dumps(local, sort_keys=True)
    assert (tmp_path / "ray.csv.gz").read_bytes() == local_path.with_name("local.csv.gz").read_bytes()


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="finds Ray's actor processes in /proc")
def test_an_actor_killed_mid_batch_has_its_batch_redone_and_gives_the_local_report(
    built, eval_config, local_report, tmp_path
):
    """SIGKILL to an actor while it runs a batch: Ray starts the actor again and reruns the batch there."""
    killer, killed = _kill_one_while_running("EvaluationWorker.run")
    on_ray = _eval(built[1], eval_config, tmp_path / "ray.json", "--ray", "auto", "--ray-workers", "2")
    killer.join()
    assert killed, "no actor was seen running a batch"
    assert json.dumps(on_ray, sort_keys=True) == json.dumps(local_report[0], sort_keys=True)


@pytest.mark.slow  # the policy's envs on two fresh actors and locally: about 22 s
def test_a_shipped_policy_on_ray_actors_gives_the_local_report(built, eval_config, tmp_path):
    """The shipped GenNBV policy (a safetensors checkpoint with its training config beside it) on two actors."""
    policy = ("--checkpoint", str(SHIPPED_POLICY))
    local = _eval(built[1], eval_config, tmp_path / "local.json", policy=policy)
    on_ray = _eval(built[1], eval_config, tmp_path / "ray.json", "--ray", "auto", "--ray-workers", "2", policy=policy)
    assert local["policy"] == "gennbv_cpu" and len(local["episodes"]) == 8
    assert json.dumps(on_ray, sort_keys=True) == json.dumps(local, sort_keys=True)


@pytest.mark.slow  # two Ray evaluations; a local one resumes from the same journal in test_interrupts.py
def test_a_restarted_ray_evaluation_runs_only_its_missing_batches(built, tmp_path):
    from dataclasses import asdict, replace

    from nbvtai.config import EnvConfig, merge
    from nbvtai.workflows.evaluate import EvalSpec, plan_evaluation
    from nbvtai.workflows.journal import JournalError
    from nbvtai.workflows.scale_out import RayBatches

    _, dataset = built
    config = merge(EnvConfig(), {"camera": {"depth_width": 32, "depth_height": 32, "gray_size": 16}})
    spec = EvalSpec(
        policy="random-hemisphere", dataset=dataset, split="train", views=4, seeds=(0, 1), config=config, num_envs=2
    )
    plan = plan_evaluation(spec)
    journal = tmp_path / "r.batches"
    episodes, facts = RayBatches(2, journal=journal)(plan, plan.batches, None)
    files = sorted(journal.glob("batch_*.json"))
    assert len(plan.batches) == len(files) == 4 and (journal / "plan.json").is_file()
    # A driver stopped after three batches: one batch missing, and a kept one marked to show it is not rerun.
    files[-1].unlink()
    kept = json.loads(files[0].read_text())
    kept["episodes"][0]["auc"] = -1.0
    files[0].write_text(json.dumps(kept))
    counted = []
    again, facts_again = RayBatches(2, journal=journal)(plan, plan.batches, counted.append)
    assert sum(counted) == len(episodes) and again[0].auc == -1.0
    assert [asdict(e) for e in again[1:]] == [asdict(e) for e in episodes[1:]] and facts_again == facts
    # The journal of another evaluation (here: other views) is refused, not mixed in.
    other = plan_evaluation(replace(spec, views=5))
    with pytest.raises(JournalError, match="r.batches: holds the batches of another evaluation"):
        RayBatches(2, journal=journal)(other, other.batches, None)


def test_a_cpu_worker_runs_taichi_and_torch_on_the_cpus_ray_gives_it(ray_cluster):
    """One CPU of the cluster's two: Taichi's kernels and torch get one thread, not one per core of the node."""

    def threads() -> tuple[int | None, int, int]:
        import taichi as ti
        import torch

        from nbvtai import backend
        from nbvtai.workflows.scale_out import use_assigned_cpus

        cpus = use_assigned_cpus()
        backend.init("cpu", cpu_threads=cpus)  # as an evaluation actor does
        return cpus, torch.get_num_threads(), ti.lang.impl.current_cfg().cpu_max_num_threads

    # max_calls=1: the worker ends with the task, so no later task finds its Taichi runtime.
    task = ray_cluster.remote(num_cpus=1, max_calls=1)(threads)
    assert ray_cluster.get(task.remote()) == (1, 1, 1)


def test_cli_preprocess_on_ray_is_resumable(ray_cluster, tmp_path):
    args = ["preprocess", "--procedural", "houses", "--count", "2", "--out", str(tmp_path / "d"), "--points", "500"]
    args += ["--sampler", "blue-noise", "--sdf-cell", "1.0", "--no-progress", "--ray", "auto"]
    first = CliRunner().invoke(app, args)
    assert first.exit_code == 0, first.output
    assert len(Dataset(tmp_path / "d").scenes()) == 2
    again = CliRunner().invoke(app, args)
    assert again.exit_code == 0 and "2 │" in again.output  # two skipped


def test_a_cluster_that_does_not_answer_is_a_one_line_error(built, tmp_path):
    root = Path(__file__).resolve().parents[1]
    args = [sys.executable, "-m", "cli.main", "eval", "--policy", "random", "--dataset", str(built[1])]
    args += ["--out", str(tmp_path / "r.json"), "--ray", f"127.0.0.1:{_free_port()}"]
    result = subprocess.run(args, capture_output=True, text=True, cwd=root, timeout=120)
    assert result.returncode == 2, result.stderr
    assert result.stderr.startswith("error: no Ray cluster at '127.0.0.1:") and "ray start --head" in result.stderr


def test_without_the_flag_ray_is_never_imported(tmp_path):
    code = (
        "import sys; from typer.testing import CliRunner; from cli.main import app; import nbvtai.workflows.scale_out; "
        "r = CliRunner().invoke(app, ['preprocess', '--procedural', 'houses', '--count', '1', "
        f"'--out', {str(tmp_path)!r}, '--points', '300', '--sampler', 'blue-noise', '--sdf-cell', '1.0', "
        "'--no-progress']); "
        "assert r.exit_code == 0, r.output; assert 'ray' not in sys.modules, 'ray was imported'"
    )
    root = str(Path(__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")]))}
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=root)
    assert result.returncode == 0, result.stderr
    assert np.load(next(tmp_path.glob("*/gt_points.npy"))).shape == (300, 3)


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_port(port: int, seconds: float) -> None:
    import socket

    deadline = time.time() + seconds
    while time.time() < deadline:
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.5)
    raise TimeoutError(f"nothing listens on 127.0.0.1:{port} after {seconds} s")


TWO_NODE_CHILD = """
import json, sys, time
from pathlib import Path
sys.path.insert(0, {tests!r})
import ray
import test_scale_out as t
from nbvtai.data import run_jobs
from nbvtai.workflows.scale_out import RayScenes, connect

connect({address!r})
deadline = time.time() + 120
while sum(n["Alive"] for n in ray.nodes()) < 2 and time.time() < deadline:
    time.sleep(0.5)
nodes = sum(n["Alive"] for n in ray.nodes())
report = run_jobs(t.JOBS, {out!r}, t.PARAMS, progress=False, scenes=RayScenes())
on_ray = t._eval(Path({out!r}), Path({config!r}), Path({report_path!r}), "--ray", {address!r}, "--ray-workers", "2")
print("outcome:", json.dumps({{"nodes": nodes, "done": report.count("done")}}))
"""


@pytest.mark.slow
def test_a_two_node_cluster_gives_the_local_outputs(built, tmp_path):
    """A head and a second node (`ray start`, one CPU each, both on 127.0.0.1): the same dataset and report."""
    root = Path(__file__).resolve().parents[1]
    ray_cli = str(Path(sys.executable).parent / "ray")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(root), os.environ.get("PYTHONPATH")]))}
    port = _free_port()
    address = f"127.0.0.1:{port}"
    common = ["--num-cpus", "1", "--block", "--disable-usage-stats"]
    nodes = [
        subprocess.Popen(
            [ray_cli, "start", "--head", "--node-ip-address", "127.0.0.1", "--port", str(port)]
            + ["--include-dashboard", "false", *common],
            env=env,
        )
    ]
    try:
        _wait_for_port(port, 120)
        nodes.append(
            subprocess.Popen(
                [ray_cli, "start", "--address", address, "--node-ip-address", "127.0.0.1", *common], env=env
            )
        )
        config = tmp_path / "eval.yaml"
        config.write_text("camera: {depth_width: 32, depth_height: 32, gray_size: 16}\ncoverage: {voxel_size_m: 0.4}\n")
        out, report_path = tmp_path / "dataset", tmp_path / "ray.json"
        code = TWO_NODE_CHILD.format(
            tests=str(root / "tests"), address=address, out=str(out), config=str(config), report_path=str(report_path)
        )
        child = subprocess.run(
            [sys.executable, "-c", code], env=env, cwd=root, capture_output=True, text=True, timeout=900
        )
        assert child.returncode == 0, child.stderr[-4000:]
        (line,) = [line for line in child.stdout.splitlines() if line.startswith("outcome:")]  # Ray's logs beside it
        outcome = json.loads(line.removeprefix("outcome:"))
        print("two-node run:", outcome)
        assert outcome == {"nodes": 2, "done": len(JOBS)}
    finally:
        for node in reversed(nodes):  # `ray start --block` stops its node's processes when terminated
            node.terminate()
            node.wait(timeout=60)
        # `ray start --head` recorded the head for `ray.init("auto")` on this machine; it is gone now
        recorded = Path(tempfile.gettempdir()) / "ray" / "ray_current_cluster"
        if recorded.is_file() and recorded.read_text().strip().endswith(f":{port}"):
            recorded.unlink()
    _same_scenes(built[0], out)
    local = _eval(out, config, tmp_path / "local.json")
    on_ray = read_report(report_path)
    on_ray.pop("wall_time_s")
    on_ray.pop("provenance")
    assert json.dumps(on_ray, sort_keys=True) == json.dumps(local, sort_keys=True)


@pytest.mark.slow  # two training runs, each in a fresh Ray worker process (about 2 minutes on 2 busy cores)
def test_an_experiment_on_ray_runs_each_variant_as_a_task_and_a_rerun_skips_them(
    ray_cluster, nbv_dataset, tmp_path, tiny_train_config
):
    from test_experiment import _digests, _study_args

    out = tmp_path / "study"
    args = [*_study_args(tmp_path, nbv_dataset, out, tiny_train_config), "--only", "ratio_5,ratio_40", "--ray", "auto"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "variant 2/2 finished" in result.output
    table = json.loads((out / "table.json").read_text())
    assert sorted(row["variant"] for row in table["rows"]) == ["ratio_40", "ratio_5"]
    for row in table["rows"]:
        report = read_report(out / "variants" / row["variant"] / "eval_test.json")
        assert report["policy"] == row["variant"] and len(report["episodes"]) == 2
        assert row["auc"]["test"] == pytest.approx(report["summary"]["auc"]["mean"]) and row["steps"] == 64
    before = _digests(out / "variants")
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert result.output.count("training finished before") == 2 and result.output.count("evaluated before") == 2
    assert _digests(out / "variants") == before
