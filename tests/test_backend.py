import pytest

from nbvtai import backend


def test_backend_init_is_idempotent(taichi_cpu):
    assert taichi_cpu == "cpu"
    assert backend.init("cpu") == "cpu"
    assert backend.ensure_initialized() == "cpu"
    assert backend.current_arch() == "cpu"


def test_backend_conflicting_arch_raises(taichi_cpu):
    with pytest.raises(backend.BackendError, match="already initialised on 'cpu'.*'cuda'"):
        backend.init("cuda")


def test_backend_env_var_overrides_auto(monkeypatch, taichi_cpu):
    monkeypatch.setenv("NBVTAI_ARCH", "vulkan")
    assert backend.resolve_arch("auto") == "vulkan"
    # An explicit arch is not overridden.
    assert backend.resolve_arch("cpu") == "cpu"
    with pytest.raises(backend.BackendError, match="'vulkan'"):
        backend.init("auto")
    monkeypatch.setenv("NBVTAI_ARCH", "cpu")
    assert backend.init("auto") == "cpu"


def test_backend_unknown_arch_names_the_variable(monkeypatch):
    monkeypatch.setenv("NBVTAI_ARCH", "tpu")
    with pytest.raises(backend.BackendError, match="'tpu'.*NBVTAI_ARCH"):
        backend.resolve_arch("auto")


def test_fast_compile_turns_off_taichis_optimisation_passes_only_when_asked():
    import os
    import subprocess
    import sys

    probe = (
        "from nbvtai import backend; backend.init('cpu'); import taichi as ti; "
        "print(ti.lang.impl.current_cfg().advanced_optimization)"
    )
    for value, expected in (("1", "False"), ("0", "True")):
        env = {**os.environ, "NBVTAI_FAST_COMPILE": value}
        result = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, check=True)
        assert result.stdout.strip().splitlines()[-1] == expected
