"""Arithmetic precision of the policies' feature extractors (``PolicyConfig.extractor_precision``).

The extractors hold nearly all of a policy's arithmetic (the convolutions and the wide linear layers after
them). 'bfloat16' runs them under torch's autocast: their matrix products and convolutions compute in
bfloat16 while the weights, their gradients and the optimiser stay float32, and the features leave as
float32, so the policy and value heads, the action distribution and PPO's losses stay in float32. On a CPU
with AVX-512 BF16 a dense bfloat16 matrix product runs about 5 times faster than float32 and a GenNBV
minibatch's forward and backward pass about 1.7 times (``benchmarks/train_step.py`` prints both rates).
"""

from __future__ import annotations

import contextlib
import typing

import torch

from nbvtai.config import PolicyConfig

EXTRACTOR_PRECISIONS: tuple[str, ...] = typing.get_args(typing.get_type_hints(PolicyConfig)["extractor_precision"])
"""The choices of ``PolicyConfig.extractor_precision``."""


def check_precision(precision: str) -> str:
    """``precision`` if it is one of :data:`EXTRACTOR_PRECISIONS`; a ``ValueError`` naming the choices if not."""
    if precision not in EXTRACTOR_PRECISIONS:
        raise ValueError(f"extractor precision must be one of {', '.join(EXTRACTOR_PRECISIONS)}, got {precision!r}")
    return precision


def extractor_autocast(precision: str, device: torch.device) -> contextlib.AbstractContextManager:
    """The context an extractor's forward pass runs in: bfloat16 autocast on ``device``, or nothing."""
    if precision == "bfloat16":
        return torch.autocast(device_type=device.type, dtype=torch.bfloat16)
    return contextlib.nullcontext()
