"""Procedural objects that are not houses: towers, arches, shelving, blobs, boxes, vehicles, terraces, rings,
canopies and shells, each a category of distinct geometry, deterministic per seed.

Every object is a closed, outward-wound surface with no hidden interior faces (the ground-truth points are
sampled on every triangle): either a union of convex parts through the exact
:func:`~nbvtai.geometry.procedural.csg.union_surface` (parts that touch or overlap are unioned, so no face
lies inside the solid), or one closed star-shaped surface (a noise-displaced sphere). Objects are built in
a local frame, turned by a random yaw, and lie in the building box (:data:`BUILDING_SIZE_M`) with the
footprint centred at the origin and the base on z = 0; sizes vary, and not every object fills the box.
The mesh's ``info`` records the category, seed, variant, genus, components and bounding box.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from nbvtai.geometry.mesh import BUILDING_SIZE_M, Mesh
from nbvtai.geometry.procedural.csg import ConvexPart, box_part, hull_part, loft_part, union_surface
from nbvtai.geometry.procedural.portable import cos, dot, matmul, sin
from nbvtai.geometry.procedural.topology import Topology, conforming_mesh, mesh_topology

OBJECT_GENERATOR_VERSION = 1
"""Version of the object generator; part of an :class:`ObjectSpec` (and so of an object scene's input hash)."""

_HALF_FOOTPRINT_M = 0.5 * min(BUILDING_SIZE_M[:2])
"""Radius in metres that an object's footprint stays within about its centre, so that every yaw fits the box."""
_HEIGHT_M = BUILDING_SIZE_M[2]


@dataclass(frozen=True)
class ObjectSpec:
    """What determines one procedural object: its name, category, seed and the generator's version."""

    name: str
    category: str
    seed: int
    generator: int = OBJECT_GENERATOR_VERSION
    kind: ClassVar[str] = "objects"
    """The generator in :attr:`source` (not a field: it is the class's)."""

    @property
    def source(self) -> str:
        """The generator's description, stored as the mesh's source."""
        return f"procedural:{self.kind}/{self.category}/seed={self.seed}"


@dataclass
class Shape:
    """What a category's builder returns, in the local frame: convex parts, or one closed surface."""

    variant: str
    parts: list[ConvexPart] = field(default_factory=list)
    surface: tuple[np.ndarray, np.ndarray] | None = None
    """(T, 3, 3) triangle corners (outward) and (T,) albedo of a closed surface, instead of parts."""


# ----------------------------------------------------------------------------------------------------
# Shared pieces
# ----------------------------------------------------------------------------------------------------


def _palette(rng: np.random.Generator, n: int) -> list[float]:
    """``n`` albedos at least 0.12 apart, so that the grayscale views show the parts apart."""
    levels = np.linspace(0.15, 0.9, max(n, 5))
    return [float(v) for v in rng.permutation(levels)[:n] + rng.uniform(-0.03, 0.03, n)]


def _polygon(k: int, radius_x: float, radius_y: float | None = None, phase: float = 0.0) -> np.ndarray:
    """(k, 2) corners of a regular k-gon (or one stretched to an ellipse), counter-clockwise."""
    angle = phase + 2.0 * np.pi * np.arange(k) / k
    return np.stack([radius_x * cos(angle), (radius_y or radius_x) * sin(angle)], axis=1)


def _prism(polygon: np.ndarray, z0: float, z1: float, albedo: float, centre=(0.0, 0.0)) -> ConvexPart:
    """A vertical prism over a convex (k, 2) polygon from z0 to z1 (metres)."""
    xy = polygon + np.asarray(centre)
    return loft_part(np.column_stack([xy, np.full(len(xy), z0)]), np.column_stack([xy, np.full(len(xy), z1)]), albedo)


def _cylinder(centre, axis: int, radius: float, length: float, albedo: float, k: int = 12) -> ConvexPart:
    """A k-sided cylinder about ``centre`` along axis 0 (x), 1 (y) or 2 (z), ``length`` metres long, a flat
    side at its lowest point (a wheel stands on a face)."""
    ring = _polygon(k, radius, phase=np.pi / k - np.pi / 2.0)
    others = [a for a in range(3) if a != axis]
    ends = []
    for s in (-0.5, 0.5):
        points = np.zeros((k, 3))
        points[:, axis] = s * length
        points[:, others[0]], points[:, others[1]] = ring[:, 0], ring[:, 1]
        ends.append(points + np.asarray(centre, dtype=np.float64))
    return loft_part(ends[0], ends[1], albedo)


def _box(centre, size, albedo: float, yaw: float = 0.0) -> ConvexPart:
    """A box of ``size`` (x, y, z) metres with its base centred at ``centre``, turned by ``yaw`` about z."""
    cx, cy, z0 = centre
    sx, sy, sz = size
    corners = np.array([[-sx, -sy], [sx, -sy], [sx, sy], [-sx, sy]]) * 0.5
    c, s = math.cos(yaw), math.sin(yaw)
    turned = matmul(corners, np.array([[c, s], [-s, c]]))
    return _prism(turned, z0, z0 + sz, albedo, (cx, cy))


# ----------------------------------------------------------------------------------------------------
# Categories
# ----------------------------------------------------------------------------------------------------


def _tower(rng: np.random.Generator) -> Shape:
    """Towers and chimneys: a tall, thin stack of tiers (square or octagonal), ledges, a plinth and a cap."""
    k = int(rng.choice([4, 8]))
    phase = np.pi / k
    half_width = float(rng.uniform(0.6, 1.6))
    height = float(rng.uniform(5.5, 7.6))
    tiers = int(rng.integers(1, 5))
    wall, ledge, cap = _palette(rng, 3)
    parts: list[ConvexPart | None] = []
    z = 0.0
    if rng.random() < 0.6:
        plinth = float(rng.uniform(0.4, 1.2))
        parts.append(_prism(_polygon(k, half_width * 1.25 / math.cos(phase), phase=phase), 0.0, plinth, ledge))
        z = plinth
    cap_kind = str(rng.choice(["pyramid", "lip"]))
    body_top = height - (float(rng.uniform(0.8, 1.6)) if cap_kind == "pyramid" else 0.0)
    tier_height = (body_top - z) / tiers
    radius = half_width / math.cos(phase)
    taper = float(rng.uniform(0.0, 0.15))
    for i in range(tiers):
        bottom, top = radius, radius * (1.0 - taper)
        z1 = z + tier_height
        lower = np.column_stack([_polygon(k, bottom, phase=phase), np.full(k, z)])
        upper = np.column_stack([_polygon(k, top, phase=phase), np.full(k, z1)])
        parts.append(loft_part(lower, upper, wall))
        if i < tiers - 1:
            band = min(0.3, 0.3 * tier_height)
            parts.append(_prism(_polygon(k, top * 1.12, phase=phase), z1 - band, z1, ledge))
        radius = top * float(rng.uniform(0.75, 0.95)) if i < tiers - 1 else top
        z = z1
    if cap_kind == "pyramid":
        base = np.column_stack([_polygon(k, radius * 1.1, phase=phase), np.full(k, body_top)])
        parts.append(hull_part(np.vstack([base, [[0.0, 0.0, height]]]), cap))
    else:  # a chimney's lip
        parts.append(_prism(_polygon(k, radius * 1.2, phase=phase), body_top - 0.35, body_top, cap))
    return Shape(f"{k}-sided/{tiers} tiers/{cap_kind}", [p for p in parts if p is not None])


def _arch(rng: np.random.Generator) -> Shape:
    """Bridges and arches: a deck on piers over a footing; every span is a through-hole, round or square."""
    spans = int(rng.integers(1, 5))
    pier = float(rng.uniform(0.6, 1.4))
    depth = float(rng.uniform(1.5, 4.0))
    span = float(rng.uniform(2.0, 5.0))
    length = spans * span + (spans + 1) * pier
    limit = math.sqrt((2 * _HALF_FOOTPRINT_M) ** 2 - (depth + 0.4) ** 2) - 0.6  # the deck's diagonal fits
    if length > limit:
        span = (limit - (spans + 1) * pier) / spans
        length = spans * span + (spans + 1) * pier
    footing = float(rng.uniform(0.2, 0.5))
    opening = float(rng.uniform(max(2.5, 0.5 * span + 0.8), 5.5))
    deck = float(rng.uniform(0.5, 1.0))
    rounded = bool(rng.random() < 0.6)
    stone, deck_albedo, foot = _palette(rng, 3)
    x0, top = -0.5 * length, footing + opening
    parts: list[ConvexPart | None] = [
        box_part((x0, -0.5 * depth, 0.0), (-x0, 0.5 * depth, footing), foot),
        box_part((x0 - 0.3, -0.5 * depth - 0.2, top), (-x0 + 0.3, 0.5 * depth + 0.2, top + deck), deck_albedo),
    ]
    if rng.random() < 0.5:  # parapets along the deck's edges
        rail = float(rng.uniform(0.5, 1.0))
        for y in (-0.5 * depth - 0.2, 0.5 * depth):
            parts.append(box_part((x0 - 0.3, y, top + deck), (-x0 + 0.3, y + 0.2, top + deck + rail), stone))
    for i in range(spans + 1):
        left = x0 + i * (span + pier)
        parts.append(box_part((left, -0.5 * depth, footing), (left + pier, 0.5 * depth, top), stone))
    if rounded:
        # The spandrels above a round arch, as vertical strips whose bottoms follow the arc (each convex).
        crown = 0.15
        spring = top - crown - 0.5 * span
        strips = 8
        for i in range(spans):
            left = x0 + pier + i * (span + pier)
            xs = left + span * np.arange(strips + 1) / strips
            zs = spring + np.sqrt(np.maximum(0.0, (0.5 * span) ** 2 - (xs - left - 0.5 * span) ** 2))
            for j in range(strips):
                quad = [[xs[j], zs[j]], [xs[j + 1], zs[j + 1]], [xs[j + 1], top], [xs[j], top]]
                front = np.array([[x, -0.5 * depth, z] for x, z in quad])
                back = front + np.array([0.0, depth, 0.0])
                parts.append(loft_part(front, back, stone))
    return Shape(f"{spans} spans/{'round' if rounded else 'square'}", [p for p in parts if p is not None])


def _shelving(rng: np.random.Generator) -> Shape:
    """Open frames and shelving: posts through shelves (or beams), lattices whose inside is seen only from
    within the bounding box."""
    bays_x, bays_y = int(rng.integers(1, 5)), int(rng.integers(1, 3))
    bay_x, bay_y = float(rng.uniform(1.0, 3.0)), float(rng.uniform(0.8, 2.5))
    length, width = bays_x * bay_x, bays_y * bay_y
    shrink = min(1.0, (2 * _HALF_FOOTPRINT_M - 0.5) / math.hypot(length, width))
    bay_x, bay_y, length, width = bay_x * shrink, bay_y * shrink, length * shrink, width * shrink
    height = float(rng.uniform(2.0, 7.0))
    frame = bool(rng.random() < 0.4)
    levels = int(rng.integers(2, 4 if frame else 6))  # a frame's beams cost more parts than a shelf does
    post = float(rng.uniform(0.1, 0.3))
    thickness = float(rng.uniform(0.08, 0.2))
    post_albedo, shelf_albedo, panel_albedo = _palette(rng, 3)
    x0, y0 = -0.5 * length, -0.5 * width
    parts: list[ConvexPart | None] = []
    for i in range(bays_x + 1):
        for j in range(bays_y + 1):
            x, y = x0 + i * bay_x, y0 + j * bay_y
            parts.append(box_part((x - post / 2, y - post / 2, 0.0), (x + post / 2, y + post / 2, height), post_albedo))
    bottom = float(rng.uniform(0.1, 0.4))
    heights = np.linspace(bottom, height - thickness, levels)
    for z in heights:
        if frame:  # beams between the posts, along x and along y, through them
            beam = 0.8 * post
            for j in range(bays_y + 1):
                y = y0 + j * bay_y
                parts.append(
                    box_part((x0 - post / 2, y - beam / 2, z), (-x0 + post / 2, y + beam / 2, z + beam), shelf_albedo)
                )
            for i in range(bays_x + 1):
                x = x0 + i * bay_x
                parts.append(
                    box_part(
                        (x - beam / 2, y0 - post / 2, z + beam),
                        (x + beam / 2, -y0 + post / 2, z + 2 * beam),
                        shelf_albedo,
                    )
                )
        else:
            parts.append(
                box_part(
                    (x0 - post / 2, y0 - post / 2, z), (-x0 + post / 2, -y0 + post / 2, z + thickness), shelf_albedo
                )
            )
    back = not frame and rng.random() < 0.5
    if back:  # a back panel between the back posts: the shelves become deep pockets
        parts.append(
            box_part(
                (x0 - post / 2, -y0 - post / 4, bottom),
                (-x0 + post / 2, -y0 + post / 4, height - thickness),
                panel_albedo,
            )
        )
    kind = "frame" if frame else ("shelving with a back" if back else "shelving")
    return Shape(f"{kind}/{bays_x}x{bays_y} bays/{levels} levels", [p for p in parts if p is not None])


def _blob(rng: np.random.Generator) -> Shape:
    """Blobby organic shapes: a sphere displaced along its radii by smooth noise (star-shaped, so one closed
    surface without self-intersections), stretched, with patches of albedo."""
    rings, segments = 32, 64
    theta = np.pi * np.arange(1, rings) / rings
    phi = 2.0 * np.pi * np.arange(segments) / segments
    t, p = np.meshgrid(theta, phi, indexing="ij")
    directions = np.stack([sin(t) * cos(p), sin(t) * sin(p), cos(t)], axis=-1).reshape(-1, 3)
    directions = np.vstack([directions, [[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]]])

    def noise(count: int, amplitude: float) -> np.ndarray:
        axes = rng.normal(size=(count, 3))
        axes /= np.linalg.norm(axes, axis=1, keepdims=True)
        frequency = rng.uniform(1.5, 4.0, count)
        weight = rng.dirichlet(np.ones(count)) * amplitude
        shift = rng.uniform(0.0, 2.0 * np.pi, count)
        return dot(cos(matmul(directions, axes.T) * frequency + shift), weight)

    radius = 1.0 + noise(6, float(rng.uniform(0.15, 0.45)))  # in [0.55, 1.45]: strictly positive
    size = np.array([rng.uniform(1.5, 4.5), rng.uniform(1.5, 4.5), rng.uniform(1.2, 2.7)])
    points = directions * radius[:, None] * size
    north, south = len(points) - 2, len(points) - 1
    grid = np.arange((rings - 1) * segments).reshape(rings - 1, segments)
    right = np.roll(grid, -1, axis=1)
    quads_a = np.stack([grid[:-1], grid[1:], right[1:]], axis=-1).reshape(-1, 3)
    quads_b = np.stack([grid[:-1], right[1:], right[:-1]], axis=-1).reshape(-1, 3)
    caps_n = np.stack([np.full(segments, north), grid[0], right[0]], axis=-1)
    caps_s = np.stack([np.full(segments, south), right[-1], grid[-1]], axis=-1)
    faces = np.vstack([quads_a, quads_b, caps_n, caps_s])
    corners = points[faces]
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    if np.einsum("ij,ij->i", normal, corners.mean(axis=1)).sum() < 0:  # wind outward
        faces = faces[:, ::-1]
    shades = _palette(rng, 3)
    patch = noise(4, 1.0)[faces].mean(axis=1)
    albedo = np.choose(np.digitize(patch, np.quantile(patch, [0.4, 0.75])), shades).astype(np.float32)
    return Shape("blob", surface=(points[faces], albedo))


def _boxes(rng: np.random.Generator) -> Shape:
    """Stacked and scattered boxes: several parts, some on others, some apart, occluding each other."""
    count = int(rng.integers(3, 10))
    shades = _palette(rng, 4)
    placed: list[tuple[np.ndarray, float, float]] = []  # (centre xy, half diagonal, top) of each box
    stacked = 0
    parts: list[ConvexPart] = []
    for _ in range(50 * count):
        if len(parts) == count:
            break
        size = np.array([rng.uniform(0.8, 4.0), rng.uniform(0.8, 4.0), rng.uniform(0.6, 3.0)])
        yaw = float(rng.uniform(0.0, 0.5 * np.pi))
        if placed and rng.random() < 0.45:
            below = placed[int(rng.integers(len(placed)))]
            centre = below[0] + rng.uniform(-0.4, 0.4, 2) * below[1]
            z0 = below[2]
        else:
            centre = rng.uniform(-4.5, 4.5, 2)
            z0 = 0.0
        half = 0.5 * float(np.hypot(size[0], size[1]))
        if np.hypot(*centre) + half > _HALF_FOOTPRINT_M or z0 + size[2] > _HEIGHT_M:
            continue
        parts.append(_box((centre[0], centre[1], z0), size, shades[len(parts) % len(shades)], yaw))
        placed.append((centre, half, z0 + size[2]))
        stacked += z0 > 0.0
    return Shape(f"{len(parts)} boxes/{stacked} stacked", parts)


def _vehicle(rng: np.random.Generator) -> Shape:
    """Vehicles and machines: a chassis on cylinder wheels with overhangs, and a body of boxes and cylinders."""
    kind = str(rng.choice(["truck", "tanker", "tank", "crane"]))
    length = float(rng.uniform(5.0, 12.5))
    width = float(rng.uniform(2.0, 3.5))
    wheel = float(rng.uniform(0.4, 0.9))
    axles = int(rng.integers(2, 5))
    tyre, chassis_albedo, body, detail = _palette(rng, 4)
    floor = 1.3 * wheel
    chassis_top = floor + float(rng.uniform(0.3, 0.7))
    half = 0.5 * length
    overhang = float(rng.uniform(0.5, 1.8))
    parts: list[ConvexPart | None] = [
        box_part((-half, -0.5 * width, floor), (half, 0.5 * width, chassis_top), chassis_albedo)
    ]
    tread = float(rng.uniform(0.3, 0.6))
    for x in np.linspace(-half + overhang + wheel, half - overhang - wheel, axles):
        for side in (-1.0, 1.0):
            y = side * (0.5 * width - 0.2 * tread)
            parts.append(_cylinder((x, y, wheel), 1, wheel, tread, tyre))
    cab = float(rng.uniform(1.5, 2.6))
    cab_height = float(rng.uniform(1.5, 2.4))
    if kind in ("truck", "tanker", "crane"):
        parts.append(
            box_part(
                (half - cab, -0.5 * width + 0.05, chassis_top),
                (half - 0.05, 0.5 * width - 0.05, chassis_top + cab_height),
                body,
            )
        )
        parts.append(
            box_part(
                (half - 0.1, -0.4 * width, chassis_top + 0.5 * cab_height),
                (half + 0.02, 0.4 * width, chassis_top + 0.9 * cab_height),
                detail,
            )
        )
    rear = half - cab - 0.3
    if kind == "truck":
        cargo = float(rng.uniform(1.8, 3.2))
        parts.append(
            box_part(
                (-half - float(rng.uniform(0.0, 0.8)), -0.5 * width - 0.1, chassis_top),
                (rear, 0.5 * width + 0.1, chassis_top + cargo),
                detail,
            )
        )
    elif kind == "tanker":
        radius = 0.5 * width * float(rng.uniform(0.8, 1.0))
        tank_length = rear + half - 0.2
        parts.append(
            _cylinder(
                (0.5 * (rear - half + 0.2), 0.0, chassis_top + 0.9 * radius), 0, radius, tank_length, detail, k=16
            )
        )
    elif kind == "tank":
        hull = float(rng.uniform(0.8, 1.4))
        parts.append(
            box_part((-half + 0.2, -0.5 * width, chassis_top), (half - 0.2, 0.5 * width, chassis_top + hull), body)
        )
        turret = 0.35 * min(width, length)
        top = chassis_top + hull
        parts.append(_prism(_polygon(8, turret, phase=np.pi / 8), top, top + 0.9, detail))
        barrel = min(float(rng.uniform(0.5, 0.9)) * length, half + 1.5 - 0.5 * turret)  # overhangs the front
        parts.append(_cylinder((0.5 * barrel + 0.5 * turret, 0.0, top + 0.45), 0, 0.15, barrel, detail, k=8))
    else:  # crane: a boom rising from the back over the cab
        boom = float(rng.uniform(0.5, 0.9)) * length
        rise = float(rng.uniform(0.3, 0.6))
        x_start, z_start = -half + 1.0, chassis_top
        x_end, z_end = x_start + boom * math.cos(rise), min(z_start + boom * math.sin(rise), _HEIGHT_M - 0.5)
        x_end = min(x_end, half + 1.5)
        b = 0.25
        base = [
            [x_start - 0.6, -0.4, z_start],
            [x_start + 0.6, -0.4, z_start],
            [x_start - 0.6, 0.4, z_start],
            [x_start + 0.6, 0.4, z_start],
        ]
        tip = [[x_end, -b, z_end], [x_end, b, z_end], [x_end, -b, z_end + 2 * b], [x_end, b, z_end + 2 * b]]
        parts.append(hull_part(base + tip, detail))
        parts.append(box_part((x_start - 0.9, -0.6, chassis_top), (x_start + 0.9, 0.6, chassis_top + 1.2), body))
    return Shape(f"{kind}/{axles} axles", [p for p in parts if p is not None])


def _terrace(rng: np.random.Generator) -> Shape:
    """Terraced and stepped blocks: ziggurats, staircases and stepped hillsides."""
    kind = str(rng.choice(["ziggurat", "stairs", "hillside"]))
    steps = int(rng.integers(2, 7))
    shades = _palette(rng, 2)
    parts: list[ConvexPart | None] = []
    height = float(rng.uniform(2.0, 7.5))
    rise = height / steps
    if kind == "ziggurat":
        hx, hy = float(rng.uniform(3.0, 6.5)), float(rng.uniform(3.0, 6.5))
        scale = min(1.0, _HALF_FOOTPRINT_M / math.hypot(hx, hy))
        hx, hy = hx * scale, hy * scale
        step_x = min(0.45 * hx / steps, float(rng.uniform(0.3, 1.2)))
        step_y = min(0.45 * hy / steps, float(rng.uniform(0.3, 1.2)))
        for i in range(steps):
            parts.append(
                box_part(
                    (-hx + i * step_x, -hy + i * step_y, i * rise),
                    (hx - i * step_x, hy - i * step_y, (i + 1) * rise),
                    shades[i % 2],
                )
            )
    else:
        length, width = float(rng.uniform(5.0, 13.0)), float(rng.uniform(2.0, 8.0))
        scale = min(1.0, (2 * _HALF_FOOTPRINT_M) / math.hypot(length, width))
        length, width = length * scale, width * scale
        edges = np.sort(rng.uniform(0.1, 0.9, steps - 1)) if kind == "hillside" else np.arange(1, steps) / steps
        starts = np.concatenate([[0.0], edges]) * length - 0.5 * length
        for i, x in enumerate(starts):
            parts.append(box_part((x, -0.5 * width, 0.0), (0.5 * length, 0.5 * width, (i + 1) * rise), shades[i % 2]))
    return Shape(f"{kind}/{steps} steps", [p for p in parts if p is not None])


def _torus_segments(major: float, section: np.ndarray, segments: int, albedo: tuple[float, float]) -> list[ConvexPart]:
    """A ring of convex segments about the z axis: ``section`` (k, 2) is (radial, axial) offsets in metres;
    eight stripes of the two ``albedo`` values in turn, so that a grayscale view shows the ring turn."""
    angles = 2.0 * np.pi * np.arange(segments) / segments
    sections = [
        np.stack([(major + section[:, 0]) * math.cos(a), (major + section[:, 0]) * math.sin(a), section[:, 1]], axis=1)
        for a in angles
    ]
    stripe = max(1, segments // 8)
    return [loft_part(sections[i], sections[(i + 1) % segments], albedo[(i // stripe) % 2]) for i in range(segments)]


def _ring(rng: np.random.Generator) -> Shape:
    """Tori and rings: a ring of convex segments, lying flat, standing on a plinth, or two crossed."""
    kind = str(rng.choice(["flat", "upright", "crossed"]))
    k = int(rng.choice([4, 6, 8]))
    minor = float(rng.uniform(0.25, 0.8))
    section = _polygon(k, minor, minor * float(rng.uniform(0.6, 1.4)), phase=np.pi / k)
    ring_a, ring_b, plinth_albedo, second = _palette(rng, 4)
    segments = 16 if kind == "crossed" else 24  # two crossed rings of 24 segments take seconds to union
    if kind == "flat":
        major = float(rng.uniform(1.5, _HALF_FOOTPRINT_M - minor - 0.3))
        parts = _torus_segments(major, section, segments, (ring_a, ring_b))
        return Shape(f"flat/{k}-gon section", [_shifted(p, (0.0, 0.0, minor)) for p in parts])
    plinth = float(rng.uniform(0.4, 1.0))
    major = float(rng.uniform(1.5, 0.5 * (_HEIGHT_M - plinth) - 2.0 * minor))
    centre_z = plinth + major + 0.2 * minor  # the ring's bottom sinks into the plinth
    parts = [
        _permuted(p, (2, 0, 1), (0.0, 0.0, centre_z))
        for p in _torus_segments(major, section, segments, (ring_a, ring_b))
    ]
    if kind == "crossed":
        parts += [
            _permuted(p, (1, 2, 0), (0.0, 0.0, centre_z))
            for p in _torus_segments(major * 0.97, section, segments, (second, ring_b))
        ]
    foot = float(rng.uniform(1.0, 2.0))
    parts.append(box_part((-foot, -foot, 0.0), (foot, foot, plinth), plinth_albedo))
    return Shape(f"{kind}/{k}-gon section", parts)


def _shifted(part: ConvexPart, offset) -> ConvexPart:
    """``part`` moved by ``offset`` metres."""
    offset = np.asarray(offset, dtype=np.float64)
    planes = part.planes.copy()
    planes[:, 3] += dot(planes[:, :3], offset)
    return ConvexPart(planes, [f + offset for f in part.faces], part.albedo)


def _permuted(part: ConvexPart, axes: tuple[int, int, int], offset) -> ConvexPart:
    """``part`` with its coordinates permuted (exact: new axis i is old axis ``axes[i]``; an even permutation,
    so a rotation that keeps the winding), then moved by ``offset``."""
    order = list(axes)
    planes = np.column_stack([part.planes[:, order], part.planes[:, 3]])
    return _shifted(ConvexPart(planes, [f[:, order] for f in part.faces], part.albedo), offset)


def _canopy(rng: np.random.Generator) -> Shape:
    """Canopies, tables and mushrooms: a wide top on a thin stem or legs; its underside is large and high."""
    k = int(rng.choice([4, 8, 12]))
    radius = float(rng.uniform(3.0, _HALF_FOOTPRINT_M - 0.2))
    height = float(rng.uniform(2.5, 6.0))  # with the cap's rim and slab, at most 8 m
    thickness = float(rng.uniform(0.2, 0.8))
    top_albedo, under, stem = _palette(rng, 3)
    phase = np.pi / k
    parts: list[ConvexPart | None] = []
    if rng.random() < 0.5:  # a flat slab
        parts.append(_prism(_polygon(k, radius, phase=phase), height, height + thickness, top_albedo))
    else:  # a cap whose underside slopes up to the rim
        rim = float(rng.uniform(0.4, 1.2))
        lower = np.column_stack([_polygon(k, 0.35 * radius, phase=phase), np.full(k, height)])
        upper = np.column_stack([_polygon(k, radius, phase=phase), np.full(k, height + rim)])
        parts.append(loft_part(lower, upper, under))
        parts.append(_prism(_polygon(k, radius, phase=phase), height + rim, height + rim + thickness, top_albedo))
    legs = int(rng.choice([1, 3, 4]))
    stem_radius = float(rng.uniform(0.2, 0.7))
    if legs == 1:
        parts.append(_prism(_polygon(8, stem_radius, phase=np.pi / 8), 0.0, height + 0.1, stem))
    else:
        spread = 0.3 * radius
        for a in 2.0 * np.pi * np.arange(legs) / legs:
            parts.append(
                _prism(
                    _polygon(8, 0.6 * stem_radius, phase=np.pi / 8),
                    0.0,
                    height + 0.1,
                    stem,
                    (spread * math.cos(a), spread * math.sin(a)),
                )
            )
    return Shape(f"{k}-gon/{legs} legs", [p for p in parts if p is not None])


def _shell(rng: np.random.Generator) -> Shape:
    """Shells: a hollow room with one opening (a side open like a hangar, the top open like a vat, or a
    door), whose inside is seen only through that opening."""
    kind = str(rng.choice(["hangar", "vat", "hut"]))
    length, width = float(rng.uniform(4.0, 12.0)), float(rng.uniform(3.0, 9.0))
    scale = min(1.0, (2 * _HALF_FOOTPRINT_M - 0.3) / math.hypot(length, width))
    length, width = length * scale, width * scale
    height = float(rng.uniform(2.5, 7.0))
    wall = min(float(rng.uniform(0.15, 0.4)), 0.06 * min(length, width))
    outer, inner_roof, trim = _palette(rng, 3)
    x0, x1, y0, y1 = -0.5 * length, 0.5 * length, -0.5 * width, 0.5 * width
    parts: list[ConvexPart | None] = [
        box_part((x0, y0, 0.0), (x0 + wall, y1, height), outer),  # -x wall
        box_part((x1 - wall, y0, 0.0), (x1, y1, height), outer),  # +x wall
        box_part((x0 + wall, y1 - wall, 0.0), (x1 - wall, y1, height), outer),  # +y wall
    ]
    if kind != "vat":
        parts.append(box_part((x0, y0, height), (x1, y1, height + wall), inner_roof))
    if kind == "hut":  # the -y wall with one door
        door = min(float(rng.uniform(1.0, 2.5)), length - 2 * wall - 0.6)
        door_height = min(float(rng.uniform(1.8, 2.6)), height - 0.4)
        centre = float(rng.uniform(x0 + wall + 0.3 + door / 2, x1 - wall - 0.3 - door / 2))
        parts += [
            box_part((x0 + wall, y0, 0.0), (centre - door / 2, y0 + wall, height), outer),
            box_part((centre + door / 2, y0, 0.0), (x1 - wall, y0 + wall, height), outer),
            box_part((centre - door / 2, y0, door_height), (centre + door / 2, y0 + wall, height), trim),
        ]
    elif kind == "vat":  # on a floor slab: a cup, whose inside is seen only from above
        parts.append(box_part((x0 + wall, y0, 0.0), (x1 - wall, y0 + wall, height), outer))
        parts.append(box_part((x0 + wall, y0 + wall, 0.0), (x1 - wall, y1 - wall, 0.2), trim))
        parts.append(box_part((x0 - 0.1, y0 - 0.1, height), (x1 + 0.1, y1 + 0.1, height + 0.2), trim))  # a rim
        parts = [p for p in parts if p is not None]
        # The rim overlaps the walls' tops but must leave the opening: cut it into four bars.
        parts = parts[:-1] + [
            box_part((x0 - 0.1, y0 - 0.1, height), (x1 + 0.1, y0 + wall, height + 0.2), trim),
            box_part((x0 - 0.1, y1 - wall, height), (x1 + 0.1, y1 + 0.1, height + 0.2), trim),
            box_part((x0 - 0.1, y0 + wall, height), (x0 + wall, y1 - wall, height + 0.2), trim),
            box_part((x1 - wall, y0 + wall, height), (x1 + 0.1, y1 - wall, height + 0.2), trim),
        ]
    return Shape(kind, [p for p in parts if p is not None])


@dataclass(frozen=True)
class Category:
    """A category of objects: its builder (a seeded generator -> a :class:`Shape` in the local frame)."""

    name: str
    build: Callable[[np.random.Generator], Shape]
    summary: str


CATEGORIES: dict[str, Category] = {
    c.name: c
    for c in (
        Category("tower", _tower, "towers and chimneys: tall and thin"),
        Category("arch", _arch, "bridges and arches: through-holes between piers, a deck and a footing"),
        Category("shelving", _shelving, "open frames and shelving: lattices, surfaces seen only from inside"),
        Category("blob", _blob, "blobby organic shapes: noise-displaced spheres, curved, genus 0"),
        Category("boxes", _boxes, "stacked and scattered boxes: several parts occluding each other"),
        Category("vehicle", _vehicle, "vehicles and machines: boxes and cylinders with overhangs"),
        Category("terrace", _terrace, "terraced and stepped blocks"),
        # Test categories below. Each is unlike every training category in one respect a policy must handle:
        # - ring: curved surfaces around a through-hole (training holes are rectilinear, its curved blobs
        #   have none), so the inner face of the ring is seen only through the hole;
        # - canopy: a large underside high above the ground, wider than what holds it up (training
        #   undersides are small or lie over openings), seen only from below the rim, never from the top;
        # - shell: a cavity with a single opening, inside walls as large as the outside, seen only from
        #   the narrow cone of directions through that opening (training's concavities are open on
        #   several sides).
        Category("ring", _ring, "tori and rings: curved, around through-holes"),
        Category("canopy", _canopy, "canopies and mushrooms: a wide high top over a thin support"),
        Category("shell", _shell, "shells: a hollow room seen inside only through one opening"),
    )
}
"""The object categories."""

TEST_CATEGORIES: tuple[str, ...] = ("ring", "canopy", "shell")
"""Categories held out for the objects' test split (unseen in training)."""
TRAIN_CATEGORIES: tuple[str, ...] = tuple(name for name in CATEGORIES if name not in TEST_CATEGORIES)
"""Categories of the training (and validation) objects."""


@dataclass
class Placement:
    """A generated surface turned by a random yaw, its footprint centred at the origin and its base on z = 0,
    shrunk into the building box where it is larger (a guard: the builders keep within the box, so ``shrink``
    is 1 for their sizes): ``placed = (local @ turn - shift) * shrink``."""

    vertices: np.ndarray
    """(V, 3) the placed vertices, metres."""
    turn: np.ndarray
    """(3, 3) the yaw as a rotation of row vectors."""
    shift: np.ndarray
    """(3,) metres subtracted after the turn."""
    shrink: float
    yaw: float
    """Radians."""

    @classmethod
    def drawn(cls, vertices: np.ndarray, rng: np.random.Generator) -> Placement:
        """``vertices`` (local frame) placed with a yaw drawn from ``rng``."""
        yaw = float(rng.uniform(-np.pi, np.pi))
        c, s = math.cos(yaw), math.sin(yaw)
        turn = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        vertices = matmul(vertices, turn)
        lo, hi = vertices.min(axis=0), vertices.max(axis=0)
        shift = np.array([0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2]])
        shrink = float(min(1.0, *(np.asarray(BUILDING_SIZE_M) / (hi - lo))))
        vertices = vertices - shift
        if shrink < 1.0:
            vertices = vertices * shrink
        return cls(vertices, turn, shift, shrink, yaw)

    def mesh(
        self, spec: ObjectSpec, faces: np.ndarray, albedo: np.ndarray, topology: Topology, info: dict[str, Any],
        **more: Any,
    ) -> Mesh:
        """The procedural mesh of ``spec`` (its name and source): ``info`` first, then the surface's genus,
        components and bounds and the yaw, then ``more``."""
        lo, hi = self.vertices.min(axis=0), self.vertices.max(axis=0)
        return Mesh(
            vertices=self.vertices.astype(np.float32),
            triangles=faces.astype(np.int32),
            albedo=np.asarray(albedo, dtype=np.float32),
            name=spec.name,
            source=spec.source,
            info={
                **info,
                "genus": int(sum(topology.genus)),
                "components": topology.components,
                "bounds_m": [[round(float(v), 4) for v in lo], [round(float(v), 4) for v in hi]],
                "yaw_deg": round(math.degrees(self.yaw), 3),
                **more,
            },
        )


def generate_object(spec: ObjectSpec) -> Mesh:
    """Generate one object as a :class:`Mesh` (metres, base on z = 0, footprint centred at the origin).

    Raises:
        ValueError: the category is unknown, or (a generator bug) the surface is not closed and outward.
    """
    if spec.category not in CATEGORIES:
        raise ValueError(f"unknown object category {spec.category!r}; known: {', '.join(CATEGORIES)}")
    rng = np.random.default_rng(spec.seed)
    shape = CATEGORIES[spec.category].build(rng)
    corners, albedo = shape.surface if shape.surface is not None else union_surface(shape.parts)
    vertices, faces, albedo = conforming_mesh(corners, albedo)
    placement = Placement.drawn(vertices, rng)
    topology = mesh_topology(placement.vertices, faces)
    if not topology.outward:
        raise ValueError(f"{spec.source}: the generator made a surface that is not closed and outward")
    return placement.mesh(
        spec, faces, albedo, topology, {"category": spec.category, "seed": spec.seed, "variant": shape.variant},
        parts=len(shape.parts),
    )
