"""Arithmetic precision of the policies' feature extractors (``PolicyConfig.extractor_precision``).

The extractors hold nearly all of a policy's arithmetic (the convolutions and the wide linear layers after
them). 'bfloat16' runs them under torch's autocast: their matrix products and convolutions compute in
bfloat16 while the weights, their gradients and the optimiser stay float32, and the features leave as
float32, so the policy and value heads, the action distribution and PPO's losses stay in float32. On a CPU
with AVX-512 BF16 a dense bfloat16 matrix product runs about 5 times faster than float32 and a GenNBV
minibatch's forward and backward pass about 1.7 times (``benchmarks/train_step.py`` prints both rates). A
CPU without it (AVX2 only) emulates bfloat16 at a small fraction of its float32 rate, a GenNBV minibatch
about 15 times slower: there :func:`extractor_autocast` warns.
"""

from __future__ import annotations

import contextlib
import functools
import typing
import warnings

import torch

from nbvtai.config import PolicyConfig

EXTRACTOR_PRECISIONS: tuple[str, ...] = typing.get_args(typing.get_type_hints(PolicyConfig)["extractor_precision"])
"""The choices of ``PolicyConfig.extractor_precision``."""


def check_precision(precision: str) -> str:
    """``precision`` if it is one of :data:`EXTRACTOR_PRECISIONS`; a ``ValueError`` naming the choices if not."""
    if precision not in EXTRACTOR_PRECISIONS:
        raise ValueError(f"extractor precision must be one of {', '.join(EXTRACTOR_PRECISIONS)}, got {precision!r}")
    return precision


@functools.cache
def native_bfloat16(device_type: str) -> bool:
    """Whether ``device_type`` ('cpu', 'cuda', ...) computes bfloat16 products in hardware: on a CPU, oneDNN's
    own test (AVX-512 BF16 or AMX), on CUDA a card of compute capability 8.0 or more; other devices are
    taken at their word."""
    if device_type == "cpu":
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    if device_type == "cuda":
        return torch.cuda.is_bf16_supported(including_emulation=False)
    return True


def extractor_autocast(precision: str, device: torch.device) -> contextlib.AbstractContextManager:
    """The context an extractor's forward pass runs in: bfloat16 autocast on ``device``, or nothing.

    Warns (once per caller, Python's default) when ``device`` would only emulate bfloat16."""
    if precision != "bfloat16":
        return contextlib.nullcontext()
    if not native_bfloat16(device.type):
        warnings.warn(
            f"policy.extractor_precision is bfloat16, but this {device.type} has no native bfloat16 arithmetic "
            "(a CPU needs AVX-512 BF16 or AMX): the extractor runs emulated, many times slower than in float32; "
            "set policy.extractor_precision: float32 to train, or evaluate on a machine that has it",
            stacklevel=3,
        )
    return torch.autocast(device_type=device.type, dtype=torch.bfloat16)
