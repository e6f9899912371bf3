"""benchmarks/gpu_check.py: two CPU runs agree, and a planted mismatch of each kind makes the comparison fail."""

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent


def _gpu_check():
    spec = importlib.util.spec_from_file_location("gpu_check", ROOT / "benchmarks" / "gpu_check.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


gpu_check = _gpu_check()


@pytest.fixture(scope="module")
def result_files(tmp_path_factory):
    """The same small scene computed twice on the CPU, written to two files as gpu.sh does."""
    folder = tmp_path_factory.mktemp("gpu-check")
    paths = []
    for name in ("reference", "other"):
        path = folder / f"{name}.npz"
        gpu_check.save_results(path, gpu_check.compute_results("cpu", envs=2, views=3, side=32))
        paths.append(path)
    return paths


def test_two_cpu_runs_agree_exactly(result_files, capsys):
    a, b = (gpu_check.load_results(path) for path in result_files)
    assert gpu_check.compare(a, b) == []
    assert gpu_check.main(["compare", *map(str, result_files)]) == 0
    printed = capsys.readouterr().out
    assert "0 of 6144 pixels" in printed and "agree" in printed
    # The scene is seen: building pixels, occupied voxels and coverage, or the comparison would be empty.
    assert np.count_nonzero(a["hit_kind"] == 2) > 500
    assert np.count_nonzero(a["states"] == 1) > 0
    assert 0.005 < a["coverage_ratio"][-1].min() <= a["coverage_ratio"][-1].max() < 1


def _planted(results, key, change):
    changed = {name: value.copy() for name, value in results.items()}
    change(changed[key])
    return changed


def _every(step):
    def change(values):
        flat = values.reshape(-1)
        flat[::step] = flat[::step] + 1

    return change


@pytest.mark.parametrize(
    "key, change, failure",
    [
        ("depth", _every(50), "depth: hit kind or depth differs"),  # 2 % of the pixels 1 m off
        ("hit_kind", _every(50), "depth: hit kind or depth differs"),
        ("triangle_id", _every(20), "depth: triangle id differs"),
        ("log_odds", lambda v: v.reshape(-1).__setitem__(7, v.reshape(-1)[7] + 0.5), "occupancy: max log-odds error"),
        ("states", _every(100), "occupancy: state differs"),
        ("coverage_ratio", lambda v: v.__setitem__((-1, 0), v[-1, 0] + 0.01), "coverage: max ratio error"),
        ("observed", lambda v: v.__setitem__(slice(0, 200), ~v[:200]), "coverage: observed by one run only"),
    ],
    ids=lambda value: value if isinstance(value, str) and " " not in value else None,
)
def test_a_planted_mismatch_fails(result_files, tmp_path, key, change, failure):
    reference = gpu_check.load_results(result_files[0])
    planted = _planted(reference, key, change)
    failures = gpu_check.compare(reference, planted)
    assert len(failures) == 1 and failures[0].startswith(failure), failures
    # Through the command line, as gpu.sh calls it: exit code 1.
    path = tmp_path / "planted.npz"
    gpu_check.save_results(path, planted)
    assert gpu_check.main(["compare", str(result_files[0]), str(path)]) == 1


def test_differences_within_the_tolerances_pass(result_files):
    reference = gpu_check.load_results(result_files[0])
    # Last-bit depth differences and one edge pixel that another backend sees as sky.
    nudged = _planted(reference, "depth", lambda v: np.multiply(v, 1 + 2e-7, out=v))
    nudged["hit_kind"].reshape(-1)[0] = 0 if nudged["hit_kind"].reshape(-1)[0] else 2
    assert gpu_check.compare(reference, nudged) == []


def test_results_files_are_read_without_pickle(tmp_path):
    with open(tmp_path / "objects.npz", "wb") as handle:
        np.savez(handle, **{key: np.array([None]) for key in (*gpu_check.RESULT_KEYS, "arch")})
    with pytest.raises(ValueError, match="pickle"):
        gpu_check.load_results(tmp_path / "objects.npz")["depth"]
    np.savez(tmp_path / "partial.npz", depth=np.zeros(3))
    with pytest.raises(ValueError, match="no hit_kind"):
        gpu_check.load_results(tmp_path / "partial.npz")


@pytest.mark.slow
def test_gpu_script_runs_end_to_end_on_the_cpu(nbv_dataset, tmp_path):
    """``NBVTAI_ARCH=cpu benchmarks/gpu.sh`` at tiny sizes: every step runs and prints its figure."""
    env = dict(os.environ, NBVTAI_ARCH="cpu", PYTHON=sys.executable, NBVTAI_GPU_OUT=str(tmp_path),
               NBVTAI_GPU_SIDE="32", NBVTAI_GPU_RAY_VIEWS="2", NBVTAI_GPU_ENVS="2", NBVTAI_GPU_DEPTH="32",
               NBVTAI_GPU_STEPS="2", NBVTAI_GPU_DATASET=str(nbv_dataset))  # fmt: skip
    run = subprocess.run(["bash", str(ROOT / "benchmarks" / "gpu.sh")], env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stdout + run.stderr
    for line in ("results agree within the tolerances", "M rays/s", "env-steps/s", "peak GPU memory: not measured"):
        assert line in run.stdout, run.stdout
    assert (tmp_path / "reference_cpu.npz").is_file() and (tmp_path / "run_cpu.npz").is_file()
