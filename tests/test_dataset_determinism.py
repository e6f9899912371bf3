"""A recipe builds the same dataset on any machine: pinned content hashes, and the same hash on emulated hosts.

The recipe here is a tiny one with the default recipe's names and seeds: its first three test houses (their roofs
are convex hulls, many of whose faces have a corner opposite the first, where the sign of a zero decides the
triangles) and its first training object. The hashes pinned are those the committed reports' datasets were built
with: a change of the generators, the sampler or the distance field that changes them makes a recipe build another
dataset than the one the reports were made on.

Another host is emulated in a subprocess: ``NPY_DISABLE_CPU_FEATURES`` turns off numpy's dispatched SIMD loops
(AVX2, AVX-512: sin, cos, exp, sorts ...) and ``OPENBLAS_CORETYPE`` picks other BLAS kernels (those of an older
CPU: ``a @ b`` sums in another order there). Both must be set before numpy is imported.
"""

from __future__ import annotations

import json
import os
import platform
import subprocess
import sys
from pathlib import Path

import pytest

from nbvtai.data import Dataset, build_recipe

RECIPE = """\
name: pinned
procedural: {kind: houses, test: 3}
objects: {train: 1}
points: 2000
sampler: blue-noise
sdf_cell_m: 1.0
"""
"""Four scenes of datasets/default.yaml (its first three test houses and its first training object), few points."""
PINNED_SCENES = {
    "house_chalet_0000": {
        "mesh.npz": "0cd2499fbcda3d11ac45f98e5338d3d97b9c36f14dc5714ef7407316c7643c92",
        "gt_points.npy": "b342ae66d9a81d91ce67dc53217b48fbae48987a386a53b7bd90465880ffd0ad",
        "sdf.npz": "f5db1ad6a0f3e05ac90e695477852ee5f1344fba9a5fe70877b3115f1b58175e",
    },
    "house_chalet_0001": {
        "mesh.npz": "56700fdb792433bba18f35d69377583c01de2d5b2ac0c5c180477f738138712a",
        "gt_points.npy": "c16e0bcc0fe1cd8dd74663b3a5d278ed128d30ee009f42ef9913405e3a1e4fb7",
        "sdf.npz": "3018652d955f20efd135a8eb62197a6da62df6f604c55db2c0bbdac1e53416cd",
    },
    "house_manor_0000": {
        "mesh.npz": "6c7667c601bf5e7a96dc88eabaa4891d352f1b551a901d04d0535d04d243b87d",
        "gt_points.npy": "40f91471868434cd4ca93f799dca0131a65434e0335935a5ab3fc493a40828ad",
        "sdf.npz": "46d1f6a7453439db852d27ecf7094247ec31f2408d61822a2fcb86efac8309a3",
    },
    "object_tower_0000": {
        "mesh.npz": "b3fa61686d1b3293cd4c9a346af78f84683c9625533f8bf3b64d9efcacd0d103",
        "gt_points.npy": "354ba9dbc0d4d775a06546f249b8db40dbfc24ed7eab2365d50ceb6aa1c19f55",
        "sdf.npz": "897504e9188b5002d76551ee25711a730a4fd3093fa58c338fb04ef60b9910d5",
    },
}
"""The array hashes of each scene (nbvtai.data.array_file_sha256), as an AVX2 host with OpenBLAS's Haswell kernels
built them before the generators' products were made portable (nbvtai.geometry.procedural.portable)."""
PINNED_CONTENT = "e1ad9fd1c0130ae47a092144614a86f3a5727ce6f18d12e316a1f0a2ceac7560"
"""The dataset's content hash (Dataset.content_sha256), as a report records it."""
BUILD_AND_HASH = """
import json, sys
from nbvtai.data import Dataset, build_recipe
build_recipe(sys.argv[1], sys.argv[2], progress=False)
data = Dataset(sys.argv[2])
print(json.dumps({"content": data.content_sha256(), "scenes": {n: data.array_sha256(n) for n in data.scenes()}}))
"""


def _recipe(folder: Path) -> Path:
    path = folder / "pinned.yaml"
    path.write_text(RECIPE)
    return path


def _other_host_environment() -> dict[str, str]:
    """This process's environment with numpy's dispatched SIMD features off and OpenBLAS's oldest x86-64 kernels."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    dispatched = [feature for feature in __cpu_dispatch__ if __cpu_features__.get(feature)]
    return {**os.environ, "NPY_DISABLE_CPU_FEATURES": " ".join(dispatched), "OPENBLAS_CORETYPE": "Prescott"}


def test_the_recipe_builds_the_pinned_dataset(tmp_path):
    out = tmp_path / "dataset"
    report = build_recipe(_recipe(tmp_path), out, progress=False)
    assert report.count("done") == 4, report.failed
    data = Dataset(out)
    assert {name: data.array_sha256(name) for name in data.scenes()} == PINNED_SCENES
    assert data.content_sha256() == PINNED_CONTENT


@pytest.mark.skipif(platform.machine() not in ("x86_64", "AMD64"), reason="emulates another x86-64 host")
def test_the_recipe_builds_the_same_dataset_without_simd_dispatch_and_with_other_blas_kernels(tmp_path):
    root = Path(__file__).resolve().parents[1]
    env = _other_host_environment()
    args = [sys.executable, "-c", BUILD_AND_HASH, str(_recipe(tmp_path)), str(tmp_path / "dataset")]
    result = subprocess.run(args, capture_output=True, text=True, env=env, cwd=root, timeout=600)
    assert result.returncode == 0, result.stderr[-4000:]
    built = json.loads(result.stdout.strip().splitlines()[-1])
    assert built == {"content": PINNED_CONTENT, "scenes": PINNED_SCENES}
