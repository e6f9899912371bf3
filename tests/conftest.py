"""Shared fixtures: Taichi on the CPU, initialised once per test session."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

# The tests run on the CPU whatever the machine has, so that CI (no GPU) and a workstation agree.
os.environ.setdefault("NBVTAI_ARCH", "cpu")
# Most of the suite's time is compiling kernels for many small simulators: compile fast, run slower
# (nbvtai.backend.FAST_COMPILE_ENV_VAR). Subprocesses and Ray workers the tests start inherit it.
os.environ.setdefault("NBVTAI_FAST_COMPILE", "1")


@pytest.fixture(scope="session", autouse=True)
def taichi_cpu() -> str:
    """Initialise Taichi on the CPU once, with the offline kernel cache in a temporary folder.

    The folder is stable across runs (under the system's temporary directory), so a second run of
    the suite reuses compiled kernels instead of paying the compile cost again.
    """
    from nbvtai import backend

    cache = Path(os.environ.get("NBVTAI_TEST_TI_CACHE", Path(tempfile.gettempdir()) / "nbvtai-test-ti-cache"))
    # Under pytest-xdist (`make test` runs two workers) each worker process keeps its own cache, so that
    # no two processes write one cache file at the same time.
    cache = cache / os.environ.get("PYTEST_XDIST_WORKER", "main")
    cache.mkdir(parents=True, exist_ok=True)
    # Workers of pytest-xdist share the machine's cores: each takes its share for torch's operators, which
    # otherwise run as many threads as there are cores in every worker (the radiance field's fits ran 3 x
    # slower so).
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    if workers > 1:
        import torch

        torch.set_num_threads(max(1, (os.cpu_count() or 1) // workers))
    return backend.init("cpu", offline_cache_path=str(cache))


@pytest.fixture(scope="session")
def nbv_dataset(tmp_path_factory, worker_id) -> Path:
    """A tiny procedural dataset (3 train + 2 val + 2 test houses, few GT points) built once per test session.

    Under pytest-xdist the workers share it: the first to take the lock builds it in the run's own temporary
    folder (the parent of every worker's), the others wait and read it. No test writes into it.
    """
    from filelock import FileLock

    from nbvtai.data import PreprocessParams, procedural_jobs, run_jobs

    base = tmp_path_factory.getbasetemp()
    out = (base.parent if worker_id != "master" else base) / "nbv-dataset-shared"
    with FileLock(f"{out}.lock"):
        if not (out / "manifest.json").is_file():  # the manifest is written last: a complete dataset
            params = PreprocessParams(points=4000, sampler="blue-noise", seed=0)
            report = run_jobs(procedural_jobs(3, 2, seed=0, val=2), out, params, workers=1, progress=False)
            assert not report.failed, report.failed
    return out


@pytest.fixture(scope="session", autouse=True)
def snode_tree_budget(taichi_cpu):
    """Fail loudly if the suite comes near Taichi's limit of 512 SNode trees per process (it crashes there).

    An env holds 6 trees (scene bank, renderer, grid, coverage, collision, interior), and Taichi frees none
    of them while the process lives. Two workers ended the suite with up to 459; `make test` runs three, and
    the bound leaves room below the crash."""
    yield
    import taichi as ti

    trees = ti.lang.impl.get_runtime().prog.get_snode_tree_size()
    assert trees < SNODE_TREE_BOUND, (
        f"{trees} Taichi SNode trees in one process: group fields with nbvtai.sim.fields.FieldGroup, or share envs"
    )


SNODE_TREE_BOUND = 450
"""Most SNode trees a test process may end with: Taichi crashes at 512."""


RAY_TEST_CPUS = 2
"""CPUs of the tests' Ray cluster: the machine's two cores, enough for two actors or scene tasks at once."""


@pytest.fixture(scope="session")
def ray_cluster(tmp_path_factory):
    """One local Ray cluster for the whole test session (Ray's start costs seconds on two busy cores); the ``ray``
    module, connected.

    Alone, the session starts it in this process (``ray.init``) and stops it at its end. Under pytest-xdist the
    workers share one: the first to need it starts a head (``ray start --head --block``) and writes its address
    and process id to a file in the run's shared temporary folder, under a file lock; the others join it, and the
    last to finish stops it (a terminated ``ray start --block`` stops its node's processes).
    """
    import json
    import signal
    import subprocess
    import sys
    import time

    ray = pytest.importorskip("ray")
    if os.environ.get("PYTEST_XDIST_WORKER") is None:
        ray.init(address="local", num_cpus=RAY_TEST_CPUS, include_dashboard=False)
        yield ray
        ray.shutdown()
        return

    from filelock import FileLock  # a dependency of Ray's

    shared = tmp_path_factory.getbasetemp().parent  # one folder for all workers of this run
    record, lock = shared / "ray-cluster.json", FileLock(str(shared / "ray-cluster.lock"))
    with lock:
        if record.is_file():
            cluster = json.loads(record.read_text())
        else:
            port = _free_port()
            head = subprocess.Popen(
                [str(Path(sys.executable).parent / "ray"), "start", "--head", "--block", "--node-ip-address",
                 "127.0.0.1", "--port", str(port), "--num-cpus", str(RAY_TEST_CPUS), "--include-dashboard", "false",
                 "--disable-usage-stats"],
                start_new_session=True,  # not in the worker's process group: it outlives the worker that started it
                stdout=subprocess.DEVNULL,
            )  # fmt: skip
            cluster = {"address": f"127.0.0.1:{port}", "pid": head.pid, "users": 0}
            _wait_for_head(cluster["address"], head)
        cluster["users"] += 1
        record.write_text(json.dumps(cluster))
    ray.init(address=cluster["address"])
    yield ray
    ray.shutdown()
    with lock:
        cluster = json.loads(record.read_text())
        cluster["users"] -= 1
        if cluster["users"] > 0:
            record.write_text(json.dumps(cluster))
            return
        record.unlink()
        os.kill(cluster["pid"], signal.SIGTERM)
        deadline = time.time() + 60
        while time.time() < deadline and _process_alive(cluster["pid"]):
            time.sleep(0.2)
        # `ray start --head` recorded the head for `ray.init("auto")` on this machine; it is gone now
        current = Path(tempfile.gettempdir()) / "ray" / "ray_current_cluster"
        if current.is_file() and current.read_text().strip().endswith(cluster["address"].split(":")[1]):
            current.unlink()


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_head(address: str, head, seconds: float = 120.0) -> None:
    """Wait until the Ray head at ``address`` accepts connections; raise if it ends or takes over ``seconds``."""
    import socket
    import time

    host, port = address.split(":")
    deadline = time.time() + seconds
    while time.time() < deadline:
        if head.poll() is not None:
            raise RuntimeError(f"ray start --head ended with status {head.returncode}")
        with socket.socket() as s:
            if s.connect_ex((host, int(port))) == 0:
                return
        time.sleep(0.5)
    raise TimeoutError(f"the Ray head at {address} does not answer after {seconds} s")


def _process_alive(pid: int) -> bool:
    """Whether ``pid`` is running (a zombie, ended but not yet reaped by its parent, counts as ended)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


TINY_TRAIN_CONFIG = {
    "num_envs": 2,
    "total_timesteps": 128,
    "checkpoint_every": 64,
    "eval_every": 64,
    "eval_views": 4,
    "device": "cpu",
    "env": {
        "arch": "cpu",
        "camera": {"depth_width": 32, "depth_height": 32, "gray_size": 16},
        "coverage": {"voxel_size_m": 0.4},
        "episode": {"max_steps": 8, "gray_history": 2},
    },
    "ppo": {"n_steps": 32, "batch_size": 32, "n_epochs": 1},
    "policy": {"embed_dim": 32, "head_layers": [32]},
}
"""A training config small enough for a test: 2 envs, 32 x 32 depth, 8-view episodes, a 32-wide network."""


@pytest.fixture(scope="session")
def tiny_train_config():
    """``make(dataset, **overrides)``: a fresh copy of :data:`TINY_TRAIN_CONFIG` on ``dataset``, with top-level
    keys replaced by ``overrides``."""
    import copy

    def make(dataset, **overrides) -> dict:
        return {"dataset": str(dataset), **copy.deepcopy(TINY_TRAIN_CONFIG), **overrides}

    return make


@pytest.fixture(scope="session")
def small_config(tmp_path_factory) -> Path:
    """An evaluation env config whose camera (48 x 48 depth) and coverage voxel (0.4 m) suit the tiny scenes."""
    path = tmp_path_factory.mktemp("cfg") / "eval.yaml"
    path.write_text("camera: {depth_width: 48, depth_height: 48, gray_size: 16}\ncoverage: {voxel_size_m: 0.4}\n")
    return path


@pytest.fixture(scope="session")
def uniform_report_of(nbv_dataset, small_config, tmp_path_factory):
    """``make(views)``: the report path of ``nbv eval --policy uniform-hemisphere`` on the tiny dataset's test
    split at ``views`` views with :func:`small_config`, run through the CLI once per ``views``."""
    from typer.testing import CliRunner

    from cli.main import app

    made: dict[int, Path] = {}

    def make(views: int) -> Path:
        if views not in made:
            out = tmp_path_factory.mktemp("eval") / "uniform.json"
            args = ["eval", "--policy", "uniform-hemisphere", "--dataset", str(nbv_dataset), "--views", str(views),
                    "--out", str(out), "--config", str(small_config)]  # fmt: skip
            result = CliRunner().invoke(app, args)
            assert result.exit_code == 0, result.output
            made[views] = out
        return made[views]

    return make


PROCEDURAL_CLI_ARGS = [
    "--count", "3", "--points", "1000", "--sampler", "blue-noise", "--sdf-cell", "1.0", "--no-progress",
]  # fmt: skip
"""``nbv preprocess`` options of a quick procedural build: 3 scenes, 1000 GT points, 1 m distance-field cells."""


@pytest.fixture(scope="session")
def procedural_cli():
    """``build(kind, out)``: ``nbv preprocess --procedural KIND`` with :data:`PROCEDURAL_CLI_ARGS` through the
    CLI into ``out``; asserts it succeeded and returns the CLI's result (a rerun is another call)."""
    from typer.testing import CliRunner

    from cli.main import app

    def build(kind: str, out: Path):
        args = ["preprocess", "--procedural", kind, "--out", str(out), *PROCEDURAL_CLI_ARGS]
        result = CliRunner().invoke(app, args)
        assert result.exit_code == 0, result.output
        return result

    return build


@pytest.fixture(scope="session")
def back_face_hits():
    """``hits(mesh, min_found)``: the share of rays from far outside (towards random points of the mesh's box)
    that first hit a triangle from behind, which a closed, outward-wound surface without exposed interior
    faces never shows; asserts that at least ``min_found`` of the rays hit something (Open3D's ray casting)."""
    import numpy as np
    import open3d as o3d

    def hits(mesh, min_found: float = 0.2) -> float:
        corners = mesh.triangle_vertices().astype(np.float64)
        normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        scene = o3d.t.geometry.RaycastingScene()
        scene.add_triangles(o3d.core.Tensor(mesh.vertices), o3d.core.Tensor(mesh.triangles.astype(np.uint32)))
        rng = np.random.default_rng(0)
        lo, hi = mesh.bounds()
        direction = rng.normal(size=(20000, 3))
        direction /= np.linalg.norm(direction, axis=1, keepdims=True)
        origin = -direction * 40.0
        rays = rng.uniform(lo, hi, size=(20000, 3)) - origin
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        hit = scene.cast_rays(o3d.core.Tensor(np.hstack([origin, rays]).astype(np.float32)))
        found = np.isfinite(hit["t_hit"].numpy())
        assert found.mean() > min_found
        face = hit["primitive_ids"].numpy()[found]
        return float(np.mean(np.einsum("ij,ij->i", normals[face], rays[found]) > 0))

    return hits
