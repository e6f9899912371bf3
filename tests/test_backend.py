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
