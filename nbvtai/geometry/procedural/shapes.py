"""Random shapes for training only: unions and differences of primitives, deterministic per seed.

Houses come in families and objects in categories; a policy trained on them alone meets few kinds of
geometry. This generator draws arbitrary shapes instead, for the train and val splits (never a test
category: a shape has no family to hold out). A shape is one to three separate clusters side by side
along the local x axis (several disconnected parts), each cluster a motif drawn per seed:

- ``block``: a random union of boxes (some turned), vertical and lying cylinders, wedges and frusta,
  stacked or merged, minus random cutters (notches and grooves);
- ``hollow``: a box minus an inner box (a cavity) minus a box or round cutter through one wall or the
  roof (the opening the cavity is seen through);
- ``pierced``: a block with a through-hole (square or round) along y or z, or a gate (posts and a lintel);
- ``cantilever``: a slab on a support, reaching beyond it by a metre or more (an overhang), often thin;
- ``fin``: thin plates and rods, on a plinth or on the ground.

Proportions, sizes (every cluster keeps within the 15 x 15 x 8 m building box, whatever the yaw) and
albedos are drawn per seed. A difference is exact: ``A - B`` is the union of the convex pieces of ``A``
outside one face plane of ``B`` and inside the earlier ones (:func:`difference`), so the surface comes
from :func:`~nbvtai.geometry.procedural.csg.union_surface` as every other procedural mesh's does: closed,
outward-wound, no hidden interior face. The mesh's ``info`` records the features the seed drew and, for
each, a probe (a point and a direction in the world frame) that shows it: a ray along a hole's axis, the
centre of an opening, the ground (or a sill) under an overhang, the middle of a thin part.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from nbvtai.geometry.mesh import BUILDING_SIZE_M, Mesh
from nbvtai.geometry.procedural.csg import _EPS, ConvexPart, _area, _clip, box_part, loft_part, union_surface
from nbvtai.geometry.procedural.objects import (
    _HALF_FOOTPRINT_M,
    ObjectSpec,
    Placement,
    Shape,
    _box,
    _cylinder,
    _palette,
    _polygon,
    _prism,
)
from nbvtai.geometry.procedural.portable import dot, matmul, norm
from nbvtai.geometry.procedural.topology import conforming_mesh, mesh_topology

SHAPE_GENERATOR_VERSION = 1
"""Version of the shape generator; part of a :class:`ShapeSpec` (and so of a shape scene's input hash)."""
SHAPE_CATEGORY = "random"
"""The category of every random shape (scene names ``shape_random_<index>``)."""

FEATURES = ("cavity", "hole", "opening", "overhang", "parts", "thin")
"""What a shape may have: a cavity reached through an opening, a hole through, an overhang (a face looking
down at least :data:`OVERHANG_M` above what lies below), several disconnected parts, a part at most
:data:`THIN_M` thick."""
THIN_M = 0.3
"""A thin part is at most this thick (metres)."""
OVERHANG_M = 1.0
"""An overhang's underside is at least this high above what lies below it, the ground or a part (metres)."""
GRID_M = 0.05
"""Box corners lie on this grid (metres), so that faces meant to meet meet exactly and no sliver forms."""
_ATTEMPTS = 8
"""Draws a seed may take before its surface closes (see :func:`generate_shape`)."""
_SPAN_M = 100.0
"""Half-size of the square a face plane starts from before it is clipped to a polytope's face (metres)."""


@dataclass(frozen=True)
class ShapeSpec(ObjectSpec):
    """What determines one random shape: its name, its category (always :data:`SHAPE_CATEGORY`: the random
    shapes are one family, for training only), its seed and the generator's version."""

    generator: int = SHAPE_GENERATOR_VERSION
    kind: ClassVar[str] = "shapes"


@dataclass
class _Cluster(Shape):
    """A motif's parts in the local frame (``variant`` names the motif), and the probes of its features."""

    probes: list[dict] = field(default_factory=list)


def _q(value: float) -> float:
    """``value`` on the grid :data:`GRID_M`."""
    return round(value / GRID_M) * GRID_M


def _probe(feature: str, point, direction, aperture_m: float = 0.0) -> dict:
    """A feature's probe: a point (metres) and a unit direction; ``aperture_m`` an opening's half-size."""
    return {"feature": feature, "point_m": [float(v) for v in point], "direction": [float(v) for v in direction],
            "aperture_m": float(aperture_m)}  # fmt: skip


# ----------------------------------------------------------------------------------------------------
# Exact differences of convex parts
# ----------------------------------------------------------------------------------------------------


def polytope(planes: np.ndarray, albedo: float) -> ConvexPart | None:
    """The convex solid ``n . x <= c`` of all (P, 4) ``planes``, or None when it has no volume.

    Each plane's face is a large square on the plane clipped by every other plane (Sutherland-Hodgman);
    planes that bound nothing, and repeats, drop out.
    """
    unique: list[np.ndarray] = []
    for plane in np.asarray(planes, dtype=np.float64):
        if not any(np.allclose(plane, other, atol=1e-9) for other in unique):
            unique.append(plane)
    kept, faces = [], []
    for i, plane in enumerate(unique):
        normal, c = plane[:3], plane[3]
        u = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
        u /= norm(u)
        v = np.cross(normal, u)  # u x v = normal: the square's corners run counter-clockwise seen from outside
        face: np.ndarray | None = normal * c + _SPAN_M * np.array([u + v, v - u, -u - v, u - v])
        for j, other in enumerate(unique):
            if j != i and face is not None:
                face = _clip(face, other[:3], other[3], keep_inside=True)
        if face is not None and _area(face) > 1e-9:  # a plane that touches an edge or a corner bounds nothing
            kept.append(plane)
            faces.append(face)
    if len(faces) < 4:
        return None
    # Divergence theorem: volume = sum over faces of (area x distance of the plane from the origin) / 3.
    volume = 0.0
    for plane, face in zip(kept, faces):
        cross = np.cross(face[1:-1] - face[0], face[2:] - face[0]).sum(axis=0)
        volume += 0.5 * float(dot(cross, plane[:3])) * plane[3] / 3.0
    if volume < 1e-6:
        return None
    return ConvexPart(np.array(kept), faces, albedo)


def difference(part: ConvexPart, cutter: ConvexPart) -> list[ConvexPart]:
    """``part`` minus ``cutter`` as disjoint convex pieces: for each face plane i of the cutter, the piece of
    ``part`` outside plane i and inside planes 0 .. i-1. The pieces touch only along cutter planes, faces
    that :func:`union_surface` removes again."""
    if np.any(part.lo >= cutter.hi - _EPS) or np.any(part.hi <= cutter.lo + _EPS):
        return [part]
    corners = np.concatenate(part.faces)
    signed = matmul(corners, cutter.planes[:, :3].T) - cutter.planes[:, 3]  # (corners, cutter planes)
    if np.any(np.all(signed >= -_EPS, axis=0)):  # wholly outside one of the cutter's planes: they do not meet
        return [part]
    pieces: list[ConvexPart] = []
    for i, plane in enumerate(cutter.planes):
        if np.all(signed[:, i] <= _EPS):  # wholly inside plane i: no piece outside it
            continue
        # Earlier planes that the whole part lies inside bound nothing more: leave them out (fewer clips).
        earlier = [j for j in range(i) if not np.all(signed[:, j] <= _EPS)]
        bounds = np.vstack([part.planes, -plane[None, :], cutter.planes[earlier]])
        piece = polytope(bounds, part.albedo)
        if piece is not None:
            pieces.append(piece)
    return pieces


def _cut(parts: list[ConvexPart], cutter: ConvexPart) -> list[ConvexPart]:
    return [piece for part in parts for piece in difference(part, cutter)]


# ----------------------------------------------------------------------------------------------------
# Primitives, each inside an axis-aligned box (lo, hi), and the radius about the box's centre column
# within which its base is solid (so that a part placed there overlaps it)
# ----------------------------------------------------------------------------------------------------


def _primitive(rng: np.random.Generator, kind: str, lo, hi, albedo: float) -> tuple[ConvexPart, float]:
    """A primitive filling the box ``lo``-``hi`` (metres) and its core radius (metres)."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    if kind == "box":
        if rng.random() < 0.4:  # turned about z, shrunk to stay inside the box
            yaw = float(rng.uniform(0.1, 0.5 * np.pi - 0.1))
            c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
            a = min(half[0], half[1]) / (c + s)
            return _box((centre[0], centre[1], lo[2]), (2 * a, 2 * a, hi[2] - lo[2]), albedo, yaw), a
        return box_part(lo, hi, albedo), float(min(half[0], half[1]))
    k = int(rng.choice([6, 8, 12]))
    if kind == "cylinder":
        radius = float(min(half[0], half[1]))
        return _prism(_polygon(k, radius, phase=np.pi / k), lo[2], hi[2], albedo, centre[:2]), radius * math.cos(
            np.pi / k
        )
    if kind == "frustum":
        radius = float(min(half[0], half[1]))
        bottom = np.column_stack([_polygon(k, radius, phase=np.pi / k) + centre[:2], np.full(k, lo[2])])
        top = np.column_stack(
            [_polygon(k, radius * float(rng.uniform(0.3, 0.9)), phase=np.pi / k) + centre[:2], np.full(k, hi[2])]
        )
        return loft_part(bottom, top, albedo), radius * math.cos(np.pi / k)
    if kind == "lying":  # a cylinder on its side along x or y, a flat side down
        axis = int(rng.integers(2))
        radius = float(min(half[1 - axis], half[2]) / math.cos(np.pi / k))
        radius = min(radius, float(half[1 - axis]), float(half[2]))
        length = float(hi[axis] - lo[axis])
        bottom_z = lo[2] + radius * math.cos(np.pi / k)
        part = _cylinder((centre[0], centre[1], bottom_z), axis, radius, length, albedo, k=k)
        return part, radius * math.sin(np.pi / k)
    # A wedge: a right triangle in (x or y, z) swept along the other axis; its slope falls to a random side.
    axis = int(rng.integers(2))
    sweep = 1 - axis
    rise = int(rng.choice([-1, 1]))
    corners = []
    for a, z in ((lo[axis], lo[2]), (hi[axis], lo[2]), (lo[axis] if rise > 0 else hi[axis], hi[2])):
        point = np.zeros(3)
        point[axis], point[2], point[sweep] = a, z, lo[sweep]
        corners.append(point)
    bottom = np.array(corners)
    top = bottom.copy()
    top[:, sweep] = hi[sweep]
    return loft_part(bottom, top, albedo), float(min(half[0], half[1]))


# ----------------------------------------------------------------------------------------------------
# Motifs, each in a slot x0..x1, |y| <= half_width, 0 <= z <= height (metres)
# ----------------------------------------------------------------------------------------------------


def _block(rng, x0, x1, half_width, height, shades) -> _Cluster:
    """A random union of primitives, stacked on boxes or merged about a shared column, minus cutters."""
    length = x1 - x0
    size = np.array([_q(rng.uniform(0.6, 1.0) * length), _q(rng.uniform(0.5, 1.0) * 2 * half_width)])
    size = np.maximum(size, 2 * GRID_M)
    centre = np.array([_q(0.5 * (x0 + x1)), 0.0])
    top = _q(rng.uniform(0.3, 1.0) * height)
    parts: list[ConvexPart] = []
    # (centre xy, core radius, top, flat-topped, on the ground) of every part: a new part stands on a box's
    # top or, on the ground, merges with a grounded part about a column through both their bases.
    placed: list[tuple[np.ndarray, float, float, bool, bool]] = []
    part, core = _primitive(rng, "box", (*(centre - size / 2), 0.0), (*(centre + size / 2), top), shades[0])
    parts.append(part)
    placed.append((centre, core, top, True, True))
    kinds = ("box", "cylinder", "frustum", "lying", "wedge")
    for _ in range(int(rng.integers(1, 4))):
        anchor, anchor_core, anchor_top, flat, _ = placed[int(rng.integers(len(placed)))]
        on = flat and anchor_top + 0.5 <= height and rng.random() < 0.6
        if not on:
            grounded = [p for p in placed if p[4]]
            anchor, anchor_core, anchor_top, flat, _ = grounded[int(rng.integers(len(grounded)))]
        angle = float(rng.uniform(0.0, 2.0 * np.pi))
        at = anchor + float(rng.uniform(0.0, 0.8)) * anchor_core * np.array([math.cos(angle), math.sin(angle)])
        z0 = anchor_top if on else 0.0
        z1 = z0 + _q(rng.uniform(0.3, 1.0) * (height - z0)) if on else _q(rng.uniform(0.3, 1.0) * height)
        if z1 - z0 < 0.2:
            continue
        # Keep the part in the slot: its half-size is at most the room left about its centre.
        room = np.array([min(at[0] - x0, x1 - at[0]), half_width - abs(at[1])])
        want = np.array([rng.uniform(0.3, 0.8) * length, rng.uniform(0.3, 1.0) * half_width])
        half = np.minimum(room, want)
        if np.any(half < 0.15):
            continue
        kind = str(rng.choice(kinds))
        part, core = _primitive(rng, kind, (*(at - half), z0), (*(at + half), z1), shades[len(parts) % len(shades)])
        parts.append(part)
        placed.append((at, core, z1, kind == "box", not on))
    lo = np.min([p.lo for p in parts], axis=0)
    hi = np.max([p.hi for p in parts], axis=0)
    for _ in range(int(rng.choice([0, 1, 2], p=[0.35, 0.45, 0.2]))):
        # A notch or groove: a cutter about a random point on the cluster's top or one of its sides.
        extent = hi - lo
        point = rng.uniform(lo, hi)
        side = int(rng.integers(3))
        point[side] = hi[side] if side == 2 or rng.random() < 0.5 else lo[side]
        half = rng.uniform(0.1, 0.35, 3) * extent
        # A box: six planes cut a part into at most six pieces (a round cutter into one per side).
        cutter = box_part(point - half, point + half, 0.0)
        if cutter is not None:
            parts = _cut(parts, cutter)
    return _Cluster("block", parts)


def _hollow(rng, x0, x1, half_width, height, shades) -> _Cluster:
    """A box with a cavity inside, seen through one opening in a side wall or the roof."""
    width = _q(rng.uniform(0.6, 1.0) * 2 * half_width)
    top = _q(rng.uniform(max(2.0, 0.5 * height), height))
    lo, hi = np.array([x0, -0.5 * width, 0.0]), np.array([x1, 0.5 * width, top])
    wall = _q(rng.uniform(0.15, min(0.45, 0.15 * min(x1 - x0, width, top))))
    inner_lo, inner_hi = lo + wall, hi - wall
    parts = [box_part(lo, hi, shades[0])]
    parts = _cut(parts, box_part(inner_lo, inner_hi, 0.0))
    side = str(rng.choice(["-y", "+y", "+z"]))
    axis = 2 if side == "+z" else 1
    sign = -1.0 if side == "-y" else 1.0
    across = [a for a in range(3) if a != axis]
    inner_size = inner_hi - inner_lo
    half = np.array([0.5 * _q(rng.uniform(0.35, 0.7) * inner_size[a]) for a in across])
    centre = np.zeros(3)
    for h, a in zip(half, across):
        centre[a] = rng.uniform(inner_lo[a] + h, inner_hi[a] - h)
    outer_face = hi[axis] if sign > 0 else lo[axis]
    # The cutter reaches 0.3 m out of the wall and 0.1 m into the cavity: no face of it is flush with a wall's.
    depth = 0.5 * wall + 0.2
    centre[axis] = outer_face - sign * (0.5 * wall - 0.1)
    if rng.random() < 0.5:
        extent = np.zeros(3)
        extent[across], extent[axis] = half, depth
        cutter, aperture = box_part(centre - extent, centre + extent, 0.0), float(min(half))
    else:
        k = 12
        radius = float(min(half))
        if axis == 2:
            cutter = _prism(_polygon(k, radius), centre[2] - depth, centre[2] + depth, 0.0, centre[:2])
        else:
            cutter = _cylinder(centre, axis, radius, 2 * depth, 0.0, k=k)
        aperture = radius * math.cos(np.pi / k)
    parts = _cut(parts, cutter)
    point = centre.copy()
    point[axis] = outer_face
    direction = np.zeros(3)
    direction[axis] = -sign
    probes = [_probe("opening", point, direction, aperture), _probe("cavity", point, direction)]
    return _Cluster("hollow", parts, probes=probes)


def _pierced(rng, x0, x1, half_width, height, shades) -> _Cluster:
    """A block with a through-hole (square or round, along y or z), or a gate: two posts under a lintel."""
    width = _q(rng.uniform(0.5, 1.0) * 2 * half_width)
    top = _q(rng.uniform(max(1.2, 0.4 * height), height))
    if rng.random() < 0.3:
        # A gate: posts on a sill under a lintel. The gap is a hole through (the sill closes it below: a gap down
        # to the ground is no hole in the surface), the lintel's underside an overhang.
        post = _q(rng.uniform(0.15, 0.3) * (x1 - x0))
        inset = _q(rng.uniform(0.0, 0.3))  # the lintel's ends overhang the posts
        lintel = _q(rng.uniform(0.2, 0.4) * top)
        under = top - lintel
        sill = _q(rng.uniform(0.1, 0.3))
        parts = [
            box_part((x0 + inset, -0.5 * width, 0.0), (x1 - inset, 0.5 * width, sill), shades[0]),
            box_part((x0 + inset, -0.5 * width, 0.0), (x0 + inset + post, 0.5 * width, under), shades[0]),
            box_part((x1 - inset - post, -0.5 * width, 0.0), (x1 - inset, 0.5 * width, under), shades[0]),
            box_part((x0, -0.5 * width, under), (x1, 0.5 * width, top), shades[1]),
        ]
        middle = 0.5 * (x0 + x1)
        probes = [_probe("hole", (middle, 0.0, 0.5 * (sill + under)), (0.0, 1.0, 0.0))]
        if under - sill >= OVERHANG_M + 0.1:
            probes.append(_probe("overhang", (middle, 0.0, sill), (0.0, 0.0, 1.0)))
        return _Cluster("gate", [p for p in parts if p is not None], probes=probes)
    lo, hi = np.array([x0, -0.5 * width, 0.0]), np.array([x1, 0.5 * width, top])
    parts = [box_part(lo, hi, shades[0])]
    axis = int(rng.choice([1, 2]))
    across = [a for a in range(3) if a != axis]
    size = hi - lo
    half = np.array([rng.uniform(0.15, max(0.16, 0.35 * size[a])) for a in across])
    half = np.minimum(half, [0.5 * size[a] - 0.2 for a in across])
    centre = 0.5 * (lo + hi)
    for h, a in zip(half, across):
        centre[a] = rng.uniform(lo[a] + 0.2 + h, hi[a] - 0.2 - h)
    length = size[axis] + 1.0  # through, with 0.5 m to spare on either side
    if rng.random() < 0.5:
        extent = np.zeros(3)
        extent[across], extent[axis] = half, 0.5 * length
        cutter = box_part(centre - extent, centre + extent, 0.0)
    else:
        radius = float(min(half))
        if axis == 2:
            cutter = _prism(_polygon(12, radius), -0.5, top + 0.5, 0.0, centre[:2])
        else:
            cutter = _cylinder(centre, axis, radius, length, 0.0, k=12)
    parts = _cut(parts, cutter)
    direction = np.zeros(3)
    direction[axis] = 1.0
    return _Cluster("pierced", parts, probes=[_probe("hole", centre, direction)])


def _cantilever(rng, x0, x1, half_width, height, shades) -> _Cluster:
    """A slab on a support that it overhangs by a metre or more along x; thin in about half the seeds."""
    length = x1 - x0
    width = _q(rng.uniform(0.5, 1.0) * 2 * half_width)
    thin = bool(rng.random() < 0.5)
    thickness = _q(rng.uniform(0.1, THIN_M - 0.05) if thin else rng.uniform(0.35, 0.8))
    support_top = _q(rng.uniform(OVERHANG_M + 0.2, max(OVERHANG_M + 0.25, height - thickness)))
    support = _q(rng.uniform(0.2, 0.5) * min(length - 1.2, width) + 0.3)
    at = _q(rng.uniform(x0, x1 - 1.2 - support)) if rng.random() < 0.5 else x0  # the free end is +x
    lo = np.array([at, -0.5 * support, 0.0])
    hi = np.array([at + support, 0.5 * support, support_top])
    kind = str(rng.choice(["box", "cylinder"]))
    post, _ = _primitive(rng, kind, lo, hi, shades[0])
    slab = box_part((x0, -0.5 * width, support_top), (x1, 0.5 * width, support_top + thickness), shades[1])
    free = 0.5 * (hi[0] + x1)
    probes = [_probe("overhang", (free, 0.0, 0.0), (0.0, 0.0, 1.0))]
    if thin:
        probes.append(_probe("thin", (free, 0.0, support_top + 0.5 * thickness), (0.0, 0.0, 1.0)))
    return _Cluster("cantilever", [post, slab], probes=probes)


def _fin(rng, x0, x1, half_width, height, shades) -> _Cluster:
    """Thin plates (walls along x) or rods, standing on a plinth or on the ground."""
    plinth = _q(rng.uniform(0.2, 0.6)) if rng.random() < 0.5 else 0.0
    parts: list[ConvexPart] = []
    if plinth:
        parts.append(box_part((x0, -half_width, 0.0), (x1, half_width, plinth), shades[0]))
    rods = bool(rng.random() < 0.3)
    count = int(rng.integers(1, 4))
    ys = np.linspace(-half_width + 0.3, half_width - 0.3, count) if count > 1 else np.zeros(1)
    probes = []
    for i, y in enumerate(ys):
        thickness = _q(rng.uniform(0.1, THIN_M - 0.05))
        top = _q(rng.uniform(max(plinth + 0.6, 0.4 * height), height))
        if rods:
            x = _q(rng.uniform(x0 + 0.3, x1 - 0.3))
            lo, hi = (x - 0.5 * thickness, y - 0.5 * thickness, 0.0), (x + 0.5 * thickness, y + 0.5 * thickness, top)
        else:
            lo, hi = (_q(x0 + 0.1), y - 0.5 * thickness, 0.0), (_q(x1 - 0.1), y + 0.5 * thickness, top)
        part = box_part(lo, hi, shades[1 + i % 2])
        parts.append(part)
        if i == 0:
            middle = 0.5 * (np.asarray(lo) + np.asarray(hi))
            middle[2] = 0.5 * (plinth + top)
            probes.append(_probe("thin", middle, (0.0, 1.0, 0.0)))
    return _Cluster("rods" if rods else "fins", parts, probes=probes)


_MOTIFS = {"block": _block, "hollow": _hollow, "pierced": _pierced, "cantilever": _cantilever, "fin": _fin}
_MOTIF_WEIGHTS = np.array([0.3, 0.2, 0.2, 0.15, 0.15])


def _clusters(rng: np.random.Generator) -> list[_Cluster]:
    """One to three motifs in slots along x, 0.5 to 2 m apart, the whole footprint within the building box
    at any yaw (half its diagonal at most :data:`_HALF_FOOTPRINT_M`)."""
    count = int(rng.choice([1, 2, 3], p=[0.35, 0.4, 0.25]))
    total = float(rng.uniform(2.5 + 2.5 * count, 13.0))
    width = float(rng.uniform(2.5, min(10.0, math.sqrt((2 * _HALF_FOOTPRINT_M - 0.4) ** 2 - total**2))))
    gaps = rng.uniform(0.5, 2.0, count - 1)
    lengths = 1.8 + rng.dirichlet(np.ones(count)) * (total - gaps.sum() - 1.8 * count)
    clusters = []
    x = -0.5 * total
    shades = _palette(rng, 4)
    for i in range(count):
        name = str(rng.choice(list(_MOTIFS), p=_MOTIF_WEIGHTS / _MOTIF_WEIGHTS.sum()))
        height = _q(rng.uniform(2.2 if name == "hollow" else 1.5, BUILDING_SIZE_M[2]))
        half_width = _q(0.5 * width * rng.uniform(0.7, 1.0))
        x0, x1 = _q(x), _q(x + lengths[i])
        clusters.append(_MOTIFS[name](rng, x0, x1, half_width, height, list(rng.permutation(shades))))
        x += lengths[i] + (gaps[i] if i < count - 1 else 0.0)
    return clusters


def generate_shape(spec: ShapeSpec) -> Mesh:
    """Generate one random shape as a :class:`Mesh` (metres, base on z = 0, footprint centred at the origin).

    The mesh's ``info`` holds ``seed``, ``variant`` (the motifs), ``features`` (of :data:`FEATURES`),
    ``probes`` (per feature a point in metres and a unit direction in the world frame; an opening's also
    its half-size ``aperture_m``), ``genus``, ``components``, ``bounds_m``, ``parts`` (convex pieces) and
    ``draws`` (see below).

    Where primitives meet at nearly the same place, float rounding can leave a sliver that does not close
    (2 seeds of 800); the seed's generator then draws the next shape, so the result is still
    a function of the seed alone.

    Raises:
        ValueError: (a generator bug) no draw of :data:`_ATTEMPTS` made a closed, outward surface.
    """
    rng = np.random.default_rng(spec.seed)
    draws = 0
    while True:
        draws += 1
        clusters = _clusters(rng)
        parts = [p for cluster in clusters for p in cluster.parts]
        corners, albedo = union_surface(parts)
        vertices, faces, albedo = conforming_mesh(corners, albedo)
        topology = mesh_topology(vertices, faces)
        if topology.outward:
            break
        if draws == _ATTEMPTS:
            raise ValueError(f"{spec.source}: the generator made a surface that is not closed and outward")
    placed = Placement.drawn(vertices, rng)
    probes = []
    for cluster in clusters:
        for probe in cluster.probes:
            point = (matmul(np.asarray([probe["point_m"]]), placed.turn)[0] - placed.shift) * placed.shrink
            direction = matmul(np.asarray([probe["direction"]]), placed.turn)[0]
            probes.append({**probe, "point_m": [round(float(v), 6) for v in point],
                           "direction": [round(float(v), 9) for v in direction],
                           "aperture_m": probe["aperture_m"] * placed.shrink})  # fmt: skip
    features = {p["feature"] for p in probes} | ({"parts"} if len(clusters) > 1 else set())
    variant = "+".join(cluster.variant for cluster in clusters)
    head = {"seed": spec.seed, "variant": variant, "features": sorted(features), "probes": probes}
    return placed.mesh(spec, faces, albedo, topology, head, parts=len(parts), draws=draws)


def random_shape(seed: int) -> Mesh:
    """The random shape of ``seed`` (:func:`generate_shape`), named ``shape_random_seed<seed>``."""
    return generate_shape(ShapeSpec(f"shape_random_seed{int(seed)}", SHAPE_CATEGORY, int(seed)))
