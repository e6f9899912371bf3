"""The one place where Taichi is initialised (and where torch's OpenMP threads are told to sleep when idle, and
glibc to keep the memory of large tensors for reuse).

``ti.init`` may run only once per process: a second call destroys every Taichi field that exists,
so every scene bank, grid and buffer would silently become garbage. :func:`init` therefore
initialises once, treats a repeated call with the same arch as a no-op, and refuses a different one.
Every class that owns Taichi fields calls :func:`ensure_initialized` in its constructor instead of
``ti.init``.
"""

from __future__ import annotations

import ctypes
import os
import sys

# Training alternates Taichi kernels and torch operators on the same cores. torch's OpenMP threads
# (libgomp) spin after every operator by default, taking the cores from whichever process or thread
# runs next; on a 2-core machine that made each batch-16 policy step about 10 times slower than with
# sleeping threads. libgomp reads the policy once, when torch loads it, so it is set here, before any
# module of nbvtai imports torch; a value the user exported wins.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

MMAP_THRESHOLD_BYTES = 256 * 2**20
"""Allocations up to this size come from glibc's heap and are reused (its default: over 128 KiB, mapped afresh)."""
TRIM_THRESHOLD_BYTES = 2**30
"""Free memory at the heap's top that glibc keeps for reuse before it returns it to the system."""


def _keep_freed_memory_for_reuse() -> None:
    """Let glibc reuse the memory of torch's large tensors instead of mapping it afresh for each.

    Every PPO minibatch allocates tensors of tens of MB (a batch of 256 occupancy-grid observations is 33 MB)
    and frees them again. With glibc's defaults each such block is a fresh mapping (or heap the next trim
    returns to the system), so every allocation page-faults all its pages in again: the extractor's forward
    and backward pass took about a third longer on a 2-core CPU than with the memory kept
    (results/benchmarks/cpu-2core.txt). The arithmetic is unchanged. Only on glibc (Linux); a threshold the
    user set in glibc's own variables (MALLOC_MMAP_THRESHOLD_, MALLOC_TRIM_THRESHOLD_) wins.
    """
    if not sys.platform.startswith("linux") or any(
        name in os.environ for name in ("MALLOC_MMAP_THRESHOLD_", "MALLOC_TRIM_THRESHOLD_")
    ):
        return
    try:
        mallopt = ctypes.CDLL(None).mallopt  # the process's C library
    except (OSError, AttributeError):  # not glibc (musl has no mallopt)
        return
    mallopt(_M_MMAP_THRESHOLD, MMAP_THRESHOLD_BYTES)
    mallopt(_M_TRIM_THRESHOLD, TRIM_THRESHOLD_BYTES)


_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3  # glibc's malloc.h
_keep_freed_memory_for_reuse()

import taichi as ti  # noqa: E402

ARCH_CHOICES = ("auto", "cpu", "cuda", "vulkan")
ARCH_ENV_VAR = "NBVTAI_ARCH"
FAST_COMPILE_ENV_VAR = "NBVTAI_FAST_COMPILE"
"""Set to 1: Taichi skips its own IR optimisation passes (``advanced_optimization=False``). Kernels compile
in about half the time and run slower; for short jobs with many small simulators (the test suite sets it,
so that its subprocesses and Ray workers inherit it), not for training or benchmarks."""

_ARCHS = {"cpu": ti.cpu, "cuda": ti.cuda, "vulkan": ti.vulkan}
_state: dict[str, object] = {"arch": None}


class BackendError(RuntimeError):
    """Raised when Taichi would be initialised twice with different arches, or an arch is unknown."""


def _supported(name: str) -> bool:
    if name == "cpu":
        return True
    from taichi.lang.misc import is_arch_supported

    try:
        return bool(is_arch_supported(_ARCHS[name]))
    except Exception:  # a broken driver reads as "not supported", never as a crash
        return False


def resolve_arch(arch: str = "auto") -> str:
    """Return the concrete arch that :func:`init` would choose for ``arch``, without initialising.

    ``auto`` is replaced by ``$NBVTAI_ARCH`` when that is set; otherwise it tries CUDA, then Vulkan,
    then falls back to the CPU.
    """
    arch = arch.lower()
    if arch == "auto":
        arch = os.environ.get(ARCH_ENV_VAR, "auto").strip().lower() or "auto"
    if arch not in ARCH_CHOICES:
        source = f" (from ${ARCH_ENV_VAR})" if os.environ.get(ARCH_ENV_VAR) else ""
        raise BackendError(f"unknown Taichi arch {arch!r}{source}; choose one of {', '.join(ARCH_CHOICES)}")
    if arch != "auto":
        return arch
    for candidate in ("cuda", "vulkan"):
        if _supported(candidate):
            return candidate
    return "cpu"


def init(
    arch: str = "auto",
    offline_cache_path: str | None = None,
    debug: bool = False,
    verbose: bool = False,
    cpu_threads: int | None = None,
) -> str:
    """Initialise Taichi once for this process and return the arch in use (``"cpu"``, ``"cuda"``...).

    Args:
        arch: ``"auto"``, ``"cpu"``, ``"cuda"`` or ``"vulkan"``. ``$NBVTAI_ARCH`` overrides ``"auto"``.
        offline_cache_path: folder for Taichi's offline kernel cache (default: Taichi's own, in the
            home folder); compiled kernels are reused across processes from there.
        debug: Taichi's debug mode (bounds checks in kernels; slow).
        verbose: print which arch was chosen.
        cpu_threads: threads of Taichi's CPU kernels (``cpu_max_num_threads``; default: one per core of the
            machine). A process given some of the machine's cores (a Ray actor's CPUs) passes their count.

    A second call that resolves to the arch already in use returns at once; one that resolves to a
    different arch raises :class:`BackendError`, because re-initialising would destroy every field.
    """
    wanted = resolve_arch(arch)
    current = _state["arch"]
    if current is not None:
        if wanted != current:
            raise BackendError(
                f"Taichi is already initialised on {current!r} in this process; cannot switch to {wanted!r} "
                "(re-initialising destroys every Taichi field). Choose the arch before creating any scene."
            )
        return str(current)
    kwargs: dict[str, object] = {"offline_cache": True, "debug": debug, "log_level": ti.WARN}
    if os.environ.get(FAST_COMPILE_ENV_VAR, "").strip() == "1":
        kwargs["advanced_optimization"] = False
        _short_source_positions()
    if offline_cache_path is not None:
        kwargs["offline_cache_file_path"] = str(offline_cache_path)
    if cpu_threads is not None:
        if cpu_threads < 1:
            raise BackendError(f"cpu_threads must be at least 1, got {cpu_threads}")
        kwargs["cpu_max_num_threads"] = int(cpu_threads)
    if wanted != "cpu" and not _supported(wanted):
        raise BackendError(f"Taichi arch {wanted!r} is not available on this machine")
    ti.init(arch=_ARCHS[wanted], **kwargs)
    _state["arch"] = wanted
    if verbose or arch == "auto":
        print(f"nbvtai: Taichi runs on {wanted}", file=sys.stderr)
    return wanted


def _short_source_positions() -> None:
    """With fast compiles, Taichi's kernel source positions keep file, line and function, not the source diagram.

    For every AST node of a kernel it materialises, Taichi draws a caret diagram of the node's source lines
    (through ``textwrap``) for its error messages. That is about half the Python-side work of preparing a new
    env's kernels (1.4 of 2.7 s at the test suite's sizes, profiled), and each env pays it again, since its
    kernels take its own fields as template arguments. A compile error still names the file and the line.
    """
    from taichi.lang.ast import ast_transformer_utils

    context = getattr(ast_transformer_utils, "ASTTransformerContext", None)
    if context is None or not hasattr(context, "get_pos_info"):  # another Taichi: keep its own
        return

    def get_pos_info(self, node) -> str:
        return f'File "{self.file}", line {node.lineno + self.lineno_offset}, in {self.func.func.__name__}:\n'

    context.get_pos_info = get_pos_info


def ensure_initialized() -> str:
    """Initialise with ``auto`` unless :func:`init` already ran; return the arch in use."""
    if _state["arch"] is None:
        return init("auto")
    return str(_state["arch"])


def current_arch() -> str | None:
    """The arch Taichi was initialised with by :func:`init`, or None before that."""
    return None if _state["arch"] is None else str(_state["arch"])


def host_description() -> str:
    """The machine in one line, for benchmark headers: CPU model (``/proc/cpuinfo`` where there is one), the
    cores this process may use, and the widest vector instruction set torch's CPU kernels dispatch to
    (AVX2, AVX512, ...), which sets their float32 and, with AVX-512 BF16 or AMX, their bfloat16 speed."""
    import platform

    import torch

    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as cpuinfo:
            names = [line.split(":", 1)[1].strip() for line in cpuinfo if line.startswith("model name")]
        model = names[0] if names else model
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return f"{model}, {cores} cores, torch CPU kernels {torch.backends.cpu.get_cpu_capability()}"
