"""Splits: fractions such as ``"train=0.7,val=0.1,test=0.2"`` and the split of a scene drawn from a hash of its name."""

from __future__ import annotations

import hashlib

DEFAULT_SPLIT = "train=0.7,val=0.1,test=0.2"
"""Split fractions of mesh files outside ``train/``, ``val/`` or ``test/`` folders, and of procedural houses.

The order matters: :func:`hash_split` walks the fractions cumulatively, so with val between train and test
a file is in test exactly when it was under the earlier ``"train=0.8,test=0.2"``; val takes an eighth of
the former training files.
"""


def parse_split(text: str) -> dict[str, float]:
    """Parse ``"train=0.7,val=0.1,test=0.2"`` into fractions that sum to 1 (in the order given)."""
    fractions: dict[str, float] = {}
    for item in text.split(","):
        if not item.strip():
            continue
        name, _, value = item.partition("=")
        try:
            fractions[name.strip()] = float(value)
        except ValueError as error:
            raise ValueError(f"split {text!r}: {item!r} is not NAME=FRACTION") from error
    total = sum(fractions.values())
    if not fractions or total <= 0 or any(v < 0 for v in fractions.values()):
        raise ValueError(f"split {text!r}: fractions must be non-negative and sum to more than 0")
    return {k: v / total for k, v in fractions.items()}


def hash_split(name: str, fractions: dict[str, float], seed: int = 0) -> str:
    """The split of a scene, deterministic in its name and the seed (not in the order of the inputs)."""
    digest = hashlib.sha256(f"{seed}:{name}".encode()).digest()
    u = int.from_bytes(digest[:8], "little") / 2.0**64
    cumulative = 0.0
    for split, fraction in fractions.items():
        cumulative += fraction
        if u < cumulative:
            return split
    return list(fractions)[-1]
