"""Taichi fields allocated together, in one SNode tree per owner.

Taichi gives each field created after the first kernel launch an SNode tree of its own, and a process
can hold at most 512 trees (``kMaxNumSnodeTreesLlvm``); beyond that it crashes. An environment owns
about 25 fields, so a process that builds a few dozen environments (a test suite, a notebook, an
evaluation sweep) would hit the limit. A :class:`FieldGroup` places all of an owner's fields in one
tree with ``ti.FieldsBuilder``.
"""

import taichi as ti


class FieldGroup:
    """Declare fields with :meth:`scalar` / :meth:`vector`, then :meth:`finalize` once before using them."""

    def __init__(self) -> None:
        self._builder = ti.FieldsBuilder()
        self._tree = None
        self.nbytes = 0
        """Bytes of the fields declared so far."""

    def _place(self, field, shape, item_bytes: int) -> None:
        if self._tree is not None:
            raise RuntimeError("FieldGroup is finalized: declare every field before finalize()")
        shape = (int(shape),) if isinstance(shape, int) else tuple(int(s) for s in shape)
        # Taichi cannot place a field of zero extent; one unused element keeps the layout uniform.
        shape = tuple(max(1, s) for s in shape)
        count = 1
        for s in shape:
            count *= s
        self.nbytes += count * item_bytes
        if shape:
            self._builder.dense(ti.axes(*range(len(shape))), shape).place(field)
        else:
            self._builder.place(field)

    def scalar(self, dtype, shape):
        """A scalar field of ``shape`` (an int, a tuple, or () for a 0-D field)."""
        field = ti.field(dtype)
        self._place(field, shape, _bytes(dtype))
        return field

    def vector(self, n: int, dtype, shape):
        """A field of ``n``-vectors of ``shape``."""
        field = ti.Vector.field(n, dtype)
        self._place(field, shape, n * _bytes(dtype))
        return field

    def finalize(self) -> None:
        """Materialise the tree; the fields can be read, written and used in kernels from now on."""
        if self._tree is None:
            self._tree = self._builder.finalize()


def _bytes(dtype) -> int:
    for kind, size in (
        (ti.f64, 8),
        (ti.i64, 8),
        (ti.u64, 8),
        (ti.f16, 2),
        (ti.i16, 2),
        (ti.u16, 2),
        (ti.i8, 1),
        (ti.u8, 1),
    ):
        if dtype == kind:
            return size
    return 4
