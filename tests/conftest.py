"""Shared fixtures: Taichi on the CPU, initialised once per test session."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

# The tests run on the CPU whatever the machine has, so that CI (no GPU) and a workstation agree.
os.environ.setdefault("NBVTAI_ARCH", "cpu")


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
    return backend.init("cpu", offline_cache_path=str(cache))


@pytest.fixture(scope="session")
def nbv_dataset(tmp_path_factory) -> Path:
    """A tiny procedural dataset (3 train + 2 val + 2 test houses, few GT points) built once per test session."""
    from nbvtai.data import PreprocessParams, procedural_jobs, run_jobs

    out = tmp_path_factory.mktemp("nbv-dataset")
    params = PreprocessParams(points=4000, sampler="blue-noise", seed=0)
    report = run_jobs(procedural_jobs(3, 2, seed=0, val=2), out, params, workers=1, progress=False)
    assert not report.failed, report.failed
    return out


@pytest.fixture(scope="session", autouse=True)
def snode_tree_budget(taichi_cpu):
    """Fail loudly if the suite comes near Taichi's limit of 512 SNode trees per process (it crashes there)."""
    yield
    import taichi as ti

    trees = ti.lang.impl.get_runtime().prog.get_snode_tree_size()
    assert trees < 400, f"{trees} Taichi SNode trees in one process: group fields with nbvtai.sim.fields.FieldGroup"
