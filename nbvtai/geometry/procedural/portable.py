"""Products and trigonometry that give the same bits on every host, for the generators whose outputs a dataset's
hash covers.

numpy hands ``a @ b`` to its BLAS, whose kernel is picked for the CPU at run time (OpenBLAS: Haswell, SkylakeX,
...), and the kernels sum in other orders, some with fused multiply-adds: the products differ in their last bits
from one host to another. A last-bit difference is harmless in a vertex (the generators round them), but not where
it decides something: the sign of a value that is zero in exact arithmetic says which corner of a hull's face
comes first (``arctan2`` of it is pi or -pi), so one host's house was triangulated otherwise than another's and a
recipe built another dataset (other triangles, other ground-truth points).

Here each product is computed as OpenBLAS's Haswell kernels compute it (the hosts the datasets of the committed
reports were built on: numpy's wheels ship OpenBLAS), in the same order with the same fused multiply-adds, but by
operations every CPU rounds alike: IEEE 754 multiplies and adds, and a fused multiply-add emulated exactly
(:func:`fused_multiply_add`). So every host builds the datasets of those reports. tests/test_dataset_determinism.py
pins recipe scenes' hashes and builds them with other BLAS kernels and without numpy's SIMD dispatch.

- ``matrix @ vector`` (dgemv, two rows or more): ``fma(a2, b2, fma(a0, b0, a1 * b1))`` for three columns,
  ``fma(a0, b0, a1 * b1)`` for two; other widths (not the Haswell kernel's order) sum in the order 1, 0, 2, 3 ...
- ``vector @ vector`` (ddot) and a single row: ``(a0 * b0 + a1 * b1) + a2 * b2``, no fused multiply-add;
- ``matrix @ matrix`` (dgemm): ``fma(a2, b2, fma(a1, b1, a0 * b0))``, in the order of the summed axis; one column
  is a ``matrix @ vector``, one row a ``vector @ vector`` per column.

A sum that is zero is +0.0, never -0.0: the kernels sum onto +0.0. Where a product is only compared with a
tolerance or rounded away, :func:`dot_in_order` is the cheaper choice (the planes of clipping, of which a house
needs tens of thousands). numpy's float64 ``sin``, ``cos`` and ``arctan2`` are Intel's SVML on an AVX-512 host and
the C library's elsewhere: :func:`sin`, :func:`cos` and :func:`arctan2` are the C library's on every host.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

_SPLIT = 134217729.0
"""2**27 + 1: Veltkamp's constant, which splits a double into two halves of 26 bits whose products are exact."""


def _two_product(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(p, e)`` with ``p = fl(a * b)`` and ``p + e == a * b`` exactly (Dekker 1971; no overflow assumed)."""
    p = a * b
    a_big = _SPLIT * a
    a_high = a_big - (a_big - a)
    a_low = a - a_high
    b_big = _SPLIT * b
    b_high = b_big - (b_big - b)
    b_low = b - b_high
    e = ((a_high * b_high - p) + a_high * b_low + a_low * b_high) + a_low * b_low
    return p, e


def _two_sum(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(s, t)`` with ``s = fl(a + b)`` and ``s + t == a + b`` exactly (Knuth's TwoSum)."""
    s = a + b
    b_virtual = s - a
    t = (a - (s - b_virtual)) + (b - b_virtual)
    return s, t


def _exact_fused_multiply_add(a: float, b: float, c: float) -> float:
    """``a * b + c`` rounded once, by rational arithmetic, with the sign IEEE 754 gives an exact zero."""
    exact = Fraction(a) * Fraction(b) + Fraction(c)
    if exact == 0:
        product_negative = math.copysign(1.0, a) * math.copysign(1.0, b) < 0
        both_negative_zero = (a == 0.0 or b == 0.0) and c == 0.0 and product_negative and math.copysign(1.0, c) < 0
        return -0.0 if both_negative_zero else 0.0
    return float(exact)


def fused_multiply_add(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """``a * b + c`` with a single rounding, as a CPU's FMA instruction gives it, float64, elementwise.

    Error-free transformations give the exact sum as ``r + q + (a smaller error)`` with ``r`` its rounding but for
    the last step; where ``q`` is plainly under or over half an ulp of ``r``, ``r`` or its neighbour is the answer,
    and where ``r`` is zero the sum is a double already. The rest (a tie, a subnormal) is computed exactly with
    fractions: a few elements of a few arrays.
    """
    a, b, c = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64) for x in (a, b, c)))
    p, e = _two_product(a, b)
    s, t = _two_sum(p, c)
    u, w = _two_sum(t, e)
    r, d = _two_sum(s, u)  # a * b + c == r + d + w exactly
    q = d + w
    magnitude = np.abs(r)
    towards_zero = np.signbit(q) != np.signbit(r)
    # Half an ulp on q's side of r: below a power of two the ulp is half as large.
    half = np.where(towards_zero, np.spacing(np.nextafter(magnitude, 0.0)), np.spacing(magnitude)) / 2.0
    result = np.where(np.abs(q) < half, r, np.nextafter(r, np.where(towards_zero, 0.0, 2.0 * r)))
    # r == 0: s + u cancelled exactly (d == 0), so the sum is w, a double; an exact zero is -0.0 only when the
    # product is a zero and c a zero, both negative (IEEE 754, rounding to nearest).
    negative_zero = ((a == 0.0) | (b == 0.0)) & (c == 0.0) & (np.signbit(a) != np.signbit(b)) & np.signbit(c)
    result = np.where(r == 0.0, np.where(w != 0.0, w, np.where(negative_zero, -0.0, 0.0)), result)
    undecided = (r != 0.0) & ((np.abs(q) == half) | (magnitude < 1e-290) | ~np.isfinite(r))
    if np.any(undecided):
        result = np.array(result, dtype=np.float64)
        for index in zip(*np.nonzero(undecided)):
            result[index] = _exact_fused_multiply_add(float(a[index]), float(b[index]), float(c[index]))
    return result


def _gemv_order(columns: int) -> list[int]:
    return [1, 0, *range(2, columns)] if columns >= 2 else [0]


def dot_in_order(matrix: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """``matrix @ vector`` summed in order with no fused multiply-add, ``(a0 * b0 + a1 * b1) + a2 * b2``: the same
    bits on every host, and a few multiplies and adds (:func:`dot` costs some fifty operations per fused
    multiply-add). OpenBLAS's ddot sums so; its dgemv may differ in the last bit, so this is for values compared
    with a tolerance or rounded away (the planes of clipping)."""
    matrix, vector = np.asarray(matrix, dtype=np.float64), np.asarray(vector, dtype=np.float64)
    total = matrix[..., 0] * vector[0]
    for i in range(1, vector.shape[0]):
        total = total + matrix[..., i] * vector[i]
    return total + 0.0  # the kernels sum onto +0.0: a zero result is never -0.0


def dot(matrix: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """``matrix @ vector`` for ``matrix`` (n, k) or (k,) and ``vector`` (k,), as OpenBLAS's Haswell dgemv and ddot
    give it (module docstring)."""
    matrix, vector = np.asarray(matrix, dtype=np.float64), np.asarray(vector, dtype=np.float64)
    if matrix.ndim == 1 or matrix.shape[0] == 1:  # ddot
        return dot_in_order(matrix, vector)
    first, *rest = _gemv_order(vector.shape[0])
    total = matrix[:, first] * vector[first]
    for i in rest:
        total = fused_multiply_add(matrix[:, i], vector[i], total)
    return total + 0.0


def matmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a @ b`` for ``a`` (n, k) and ``b`` (k, m), as OpenBLAS's Haswell dgemm gives it (module docstring)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if b.shape[1] == 1:  # numpy calls dgemv for one column
        return dot(a, b[:, 0])[:, None]
    if a.shape[0] == 1:  # and for one row, whose kernel multiplies and adds in order
        total = a[:, 0, None] * b[0]
        for i in range(1, b.shape[0]):
            total = total + a[:, i, None] * b[i]
        return total + 0.0
    total = a[:, 0, None] * b[0]
    for i in range(1, b.shape[0]):
        total = fused_multiply_add(a[:, i, None], b[i], total)
    return total + 0.0


def norm(vector: np.ndarray) -> float:
    """The Euclidean length of one vector, ``sqrt(v @ v)`` as ``np.linalg.norm`` computes it."""
    return math.sqrt(float(dot(vector, vector)))


_sin = np.frompyfunc(math.sin, 1, 1)
_cos = np.frompyfunc(math.cos, 1, 1)
_atan2 = np.frompyfunc(math.atan2, 2, 1)


def sin(angle: np.ndarray) -> np.ndarray:
    """Elementwise sine (radians) by the C library, float64: numpy's is Intel's SVML on an AVX-512 host."""
    return np.asarray(_sin(np.asarray(angle, dtype=np.float64)), dtype=np.float64)


def cos(angle: np.ndarray) -> np.ndarray:
    """Elementwise cosine (radians) by the C library, float64 (see :func:`sin`)."""
    return np.asarray(_cos(np.asarray(angle, dtype=np.float64)), dtype=np.float64)


def arctan2(y: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Elementwise ``atan2(y, x)`` in radians by the C library, float64 (see :func:`sin`)."""
    return np.asarray(_atan2(np.asarray(y, dtype=np.float64), np.asarray(x, dtype=np.float64)), dtype=np.float64)
