"""Procedural buildings in the spirit of Houses3K: wings, storeys, roofs, openings and add-ons, as a :class:`Mesh`.

A building is a union of convex parts (boxes and small convex hulls): wing cores, facade piers around
recessed windows and doors, roof slabs with overhanging eaves, gable and shed wall prisms, chimneys,
dormers, porches on columns, balconies with parapets, annexes. The union's surface is computed exactly
(:func:`union_surface`): every part's faces are clipped against every other part, so no face lies inside
the solid and touching faces (a pier against the core it sits on) vanish. That matters for coverage: a
ground-truth point on a hidden interior face could never be seen and would cap the coverage ratio.

Families (:data:`FAMILIES`) are distributions over the parts; the test split uses families that training
never sees (:data:`TEST_FAMILIES`), as Houses3K's test batch does. Everything is deterministic per seed.
Units are metres; the base lies on z = 0 and the footprint is centred at the origin.
"""

from __future__ import annotations

import hashlib
import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from nbvtai.geometry.mesh import Mesh

_EPS = 1e-6
"""Plane tolerance in metres: parts are built in float64 from the same numbers, so touching faces agree."""


# ----------------------------------------------------------------------------------------------------
# Convex parts and their exact union surface
# ----------------------------------------------------------------------------------------------------


@dataclass
class ConvexPart:
    """A convex solid: outward planes ``n . x <= c`` and its boundary as convex polygons with one albedo."""

    planes: np.ndarray
    """(P, 4) float64 rows (nx, ny, nz, c) with unit outward normals; inside is n . x <= c."""
    faces: list[np.ndarray]
    """Convex boundary polygons, each (k, 3) float64, counter-clockwise seen from outside."""
    albedo: float
    """Grayscale albedo in [0, 1] of every face."""
    lo: np.ndarray = field(init=False)
    hi: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        points = np.concatenate(self.faces)
        self.lo, self.hi = points.min(axis=0), points.max(axis=0)


def box_part(lo, hi, albedo: float) -> ConvexPart | None:
    """An axis-aligned box from corner ``lo`` to ``hi`` (metres); None when it has no volume."""
    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    if np.any(hi - lo <= 1e-4):
        return None
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    faces = [
        np.array([[x0, y0, z0], [x0, y1, z0], [x1, y1, z0], [x1, y0, z0]]),  # -z
        np.array([[x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]]),  # +z
        np.array([[x0, y0, z0], [x1, y0, z0], [x1, y0, z1], [x0, y0, z1]]),  # -y
        np.array([[x0, y1, z0], [x0, y1, z1], [x1, y1, z1], [x1, y1, z0]]),  # +y
        np.array([[x0, y0, z0], [x0, y0, z1], [x0, y1, z1], [x0, y1, z0]]),  # -x
        np.array([[x1, y0, z0], [x1, y1, z0], [x1, y1, z1], [x1, y0, z1]]),  # +x
    ]
    planes = np.array(
        [[0, 0, -1, -z0], [0, 0, 1, z1], [0, -1, 0, -y0], [0, 1, 0, y1], [-1, 0, 0, -x0], [1, 0, 0, x1]],
        dtype=np.float64,
    )
    return ConvexPart(planes, faces, albedo)


def hull_part(points, albedo: float) -> ConvexPart | None:
    """The convex hull of a few points (at most ~16; brute force over point triples), or None if flat."""
    points = np.unique(np.round(np.asarray(points, dtype=np.float64), 9), axis=0)
    if len(points) < 4:
        return None
    centroid = points.mean(axis=0)
    planes: list[np.ndarray] = []
    for i, j, k in itertools.combinations(range(len(points)), 3):
        normal = np.cross(points[j] - points[i], points[k] - points[i])
        length = np.linalg.norm(normal)
        if length < 1e-9:
            continue
        normal /= length
        c = normal @ points[i]
        if normal @ centroid > c:
            normal, c = -normal, -c
        if np.all(points @ normal - c <= 1e-7) and not any(
            np.allclose(p[:3], normal, atol=1e-7) and abs(p[3] - c) < 1e-7 for p in planes
        ):
            planes.append(np.append(normal, c))
    if len(planes) < 4:
        return None
    faces = []
    for plane in planes:
        normal, c = plane[:3], plane[3]
        on = points[np.abs(points @ normal - c) < 1e-7]
        centre = on.mean(axis=0)
        # Order the face's corners counter-clockwise about its outward normal.
        axis_u = on[0] - centre
        axis_u /= np.linalg.norm(axis_u)
        axis_v = np.cross(normal, axis_u)
        angles = np.arctan2((on - centre) @ axis_v, (on - centre) @ axis_u)
        faces.append(on[np.argsort(angles)])
    return ConvexPart(np.array(planes), faces, albedo)


def _clip(polygon: np.ndarray, normal: np.ndarray, c: float, keep_inside: bool) -> np.ndarray | None:
    """Sutherland-Hodgman: the part of a convex polygon with n . x <= c (or >= c); None when empty."""
    d = polygon @ normal - c
    if not keep_inside:
        d = -d
    if np.all(d <= _EPS):
        return polygon
    if np.all(d >= -_EPS):
        return None
    out = []
    n = len(polygon)
    for a in range(n):
        b = (a + 1) % n
        pa, pb, da, db = polygon[a], polygon[b], d[a], d[b]
        if da <= _EPS:
            out.append(pa)
        if (da < -_EPS and db > _EPS) or (da > _EPS and db < -_EPS):
            out.append(pa + (pb - pa) * (da / (da - db)))
    if len(out) < 3:
        return None
    return np.array(out)


def _subtract(polygon: np.ndarray, polygon_normal: np.ndarray, part: ConvexPart, part_is_earlier: bool):
    """Pieces of ``polygon`` outside ``part`` (disjoint convex polygons).

    A polygon lying in one of the part's face planes counts as inside that plane's half-space when the
    normals are opposite (two solids touch there: both faces are interior) or when they agree and the part
    came earlier (two flush faces: keep one copy only).
    """
    outside: list[np.ndarray] = []
    remaining: np.ndarray | None = polygon
    for plane in part.planes:
        normal, c = plane[:3], plane[3]
        d = remaining @ normal - c
        if np.all(np.abs(d) <= _EPS):
            agree = float(normal @ polygon_normal) > 0.0
            if (not agree) or part_is_earlier:
                continue
            outside.append(remaining)
            return outside
        piece = _clip(remaining, normal, c, keep_inside=False)
        if piece is not None:
            outside.append(piece)
        remaining = _clip(remaining, normal, c, keep_inside=True)
        if remaining is None:
            return outside
    return outside  # what is left of ``remaining`` lies inside the part and is dropped


def _area(polygon: np.ndarray) -> float:
    total = np.zeros(3)
    for a in range(1, len(polygon) - 1):
        total += np.cross(polygon[a] - polygon[0], polygon[a + 1] - polygon[0])
    return 0.5 * float(np.linalg.norm(total))


def union_surface(parts: list[ConvexPart]) -> tuple[np.ndarray, np.ndarray]:
    """The boundary of the union of convex parts as triangles.

    Returns:
        (T, 3, 3) float64 triangle corners (counter-clockwise seen from outside) and (T,) float32 albedo.
    """
    lows = np.array([p.lo for p in parts])
    highs = np.array([p.hi for p in parts])
    # Parts whose bounding boxes touch (within the tolerance) are the only ones that can clip each other.
    overlap = np.all((lows[:, None, :] <= highs[None, :, :] + 1e-5) & (lows[None, :, :] <= highs[:, None, :] + 1e-5), 2)
    triangles: list[np.ndarray] = []
    albedo: list[float] = []
    for k, part in enumerate(parts):
        others = [j for j in np.flatnonzero(overlap[k]) if j != k]
        for face in part.faces:
            normal = np.cross(face[1] - face[0], face[2] - face[0])
            normal /= np.linalg.norm(normal)
            face_lo, face_hi = face.min(axis=0), face.max(axis=0)
            pieces = [face]
            for j in others:
                other = parts[j]
                if np.any(face_lo > other.hi + 1e-5) or np.any(face_hi < other.lo - 1e-5):
                    continue
                pieces = [out for piece in pieces for out in _subtract(piece, normal, other, j < k)]
                if not pieces:
                    break
            for piece in pieces:
                if _area(piece) < 1e-8:
                    continue
                for a in range(1, len(piece) - 1):
                    triangles.append(np.stack([piece[0], piece[a], piece[a + 1]]))
                    albedo.append(part.albedo)
    if not triangles:
        return np.zeros((0, 3, 3)), np.zeros(0, dtype=np.float32)
    return np.array(triangles), np.array(albedo, dtype=np.float32)


# ----------------------------------------------------------------------------------------------------
# Families: distributions over footprints, storeys, roofs and add-ons
# ----------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Family:
    """A style of building: weights and ranges from which each building of the family is drawn."""

    name: str
    footprints: dict[str, float]
    """Footprint kind -> weight; kinds: rectangle, L, T, U, courtyard."""
    storeys: dict[int, float]
    """Storey count -> weight."""
    roofs: dict[str, float]
    """Roof kind -> weight; kinds: gable, hip, flat, shed, mansard."""
    wing_depth_m: tuple[float, float]
    """Depth (short side) of a wing in metres."""
    wing_length_m: tuple[float, float]
    """Length (long side) of the main wing in metres."""
    storey_height_m: tuple[float, float]
    """Height of one storey in metres."""
    pitch_deg: tuple[float, float]
    """Roof pitch in degrees (gable, hip, shed; mansard's upper slope)."""
    overhang_m: tuple[float, float]
    """Eave overhang in metres."""
    window_spacing_m: tuple[float, float]
    """Distance between window centres along a wall in metres."""
    window_size_m: tuple[float, float, float, float]
    """Window width range and height range in metres (w_lo, w_hi, h_lo, h_hi)."""
    p_chimney: float = 0.5
    p_dormer: float = 0.0
    p_porch: float = 0.3
    p_balcony: float = 0.0
    p_annex: float = 0.2
    p_parapet: float = 0.0
    """Probability of a parapet around a flat roof."""
    p_sill: float = 0.5
    """Probability that windows have protruding sills."""
    wall_albedo: tuple[float, float] = (0.55, 0.85)
    roof_albedo: tuple[float, float] = (0.15, 0.4)
    trim_albedo: tuple[float, float] = (0.85, 0.95)
    window_albedo: tuple[float, float] = (0.05, 0.2)
    door_albedo: tuple[float, float] = (0.2, 0.4)


FAMILIES: dict[str, Family] = {
    f.name: f
    for f in (
        Family(
            "cottage",
            footprints={"rectangle": 0.6, "L": 0.4},
            storeys={1: 0.8, 2: 0.2},
            roofs={"gable": 0.7, "hip": 0.3},
            wing_depth_m=(6.0, 8.0),
            wing_length_m=(8.0, 12.0),
            storey_height_m=(2.7, 3.0),
            pitch_deg=(35.0, 50.0),
            overhang_m=(0.3, 0.6),
            window_spacing_m=(2.2, 3.0),
            window_size_m=(0.8, 1.2, 1.0, 1.3),
            p_chimney=0.8,
            p_dormer=0.5,
            p_porch=0.5,
            p_annex=0.3,
        ),
        Family(
            "farmhouse",
            footprints={"rectangle": 0.4, "T": 0.4, "L": 0.2},
            storeys={2: 0.8, 1: 0.2},
            roofs={"gable": 0.8, "shed": 0.2},
            wing_depth_m=(7.0, 9.0),
            wing_length_m=(10.0, 15.0),
            storey_height_m=(2.8, 3.2),
            pitch_deg=(30.0, 45.0),
            overhang_m=(0.3, 0.5),
            window_spacing_m=(2.5, 3.2),
            window_size_m=(0.9, 1.2, 1.2, 1.5),
            p_chimney=0.7,
            p_porch=0.7,
            p_annex=0.5,
        ),
        Family(
            "villa",
            footprints={"L": 0.5, "T": 0.3, "rectangle": 0.2},
            storeys={2: 0.7, 3: 0.3},
            roofs={"hip": 0.8, "gable": 0.2},
            wing_depth_m=(7.0, 10.0),
            wing_length_m=(11.0, 16.0),
            storey_height_m=(3.0, 3.4),
            pitch_deg=(22.0, 32.0),
            overhang_m=(0.5, 0.9),
            window_spacing_m=(2.4, 3.2),
            window_size_m=(1.0, 1.4, 1.4, 1.8),
            p_chimney=0.5,
            p_porch=0.6,
            p_balcony=0.6,
            p_sill=0.8,
        ),
        Family(
            "townhouse",
            footprints={"rectangle": 0.8, "L": 0.2},
            storeys={3: 0.6, 2: 0.4},
            roofs={"mansard": 0.6, "gable": 0.4},
            wing_depth_m=(7.0, 9.0),
            wing_length_m=(8.0, 11.0),
            storey_height_m=(2.9, 3.3),
            pitch_deg=(20.0, 35.0),
            overhang_m=(0.15, 0.35),
            window_spacing_m=(1.8, 2.4),
            window_size_m=(0.8, 1.1, 1.5, 1.9),
            p_chimney=0.9,
            p_dormer=0.7,
            p_porch=0.2,
            p_balcony=0.3,
            p_annex=0.1,
            p_sill=0.9,
        ),
        Family(
            "modern",
            footprints={"rectangle": 0.3, "L": 0.4, "U": 0.3},
            storeys={1: 0.3, 2: 0.5, 3: 0.2},
            roofs={"flat": 0.8, "shed": 0.2},
            wing_depth_m=(6.0, 9.0),
            wing_length_m=(10.0, 16.0),
            storey_height_m=(3.0, 3.4),
            pitch_deg=(8.0, 15.0),
            overhang_m=(0.0, 0.8),
            window_spacing_m=(2.6, 4.0),
            window_size_m=(1.6, 2.6, 1.8, 2.3),
            p_chimney=0.0,
            p_porch=0.3,
            p_balcony=0.5,
            p_annex=0.5,
            p_parapet=0.6,
            p_sill=0.0,
            wall_albedo=(0.75, 0.95),
            roof_albedo=(0.3, 0.5),
            trim_albedo=(0.2, 0.35),
        ),
        Family(
            "workshop",
            footprints={"rectangle": 0.7, "L": 0.3},
            storeys={1: 0.6, 2: 0.4},
            roofs={"shed": 0.5, "gable": 0.5},
            wing_depth_m=(8.0, 11.0),
            wing_length_m=(12.0, 16.0),
            storey_height_m=(3.5, 4.2),
            pitch_deg=(12.0, 25.0),
            overhang_m=(0.2, 0.5),
            window_spacing_m=(3.0, 4.5),
            window_size_m=(1.2, 2.0, 0.8, 1.1),
            p_chimney=0.3,
            p_porch=0.4,
            p_annex=0.6,
            p_sill=0.2,
            wall_albedo=(0.35, 0.6),
        ),
        # Test families below: combinations that no training family makes.
        Family(
            "chalet",
            footprints={"rectangle": 0.6, "T": 0.4},
            storeys={2: 0.7, 3: 0.3},
            roofs={"gable": 1.0},
            wing_depth_m=(8.0, 10.0),
            wing_length_m=(9.0, 13.0),
            storey_height_m=(2.7, 3.0),
            pitch_deg=(20.0, 30.0),
            overhang_m=(1.0, 1.6),
            window_spacing_m=(2.0, 2.8),
            window_size_m=(1.0, 1.4, 1.2, 1.5),
            p_chimney=0.6,
            p_porch=0.5,
            p_balcony=0.9,
            p_annex=0.2,
            p_sill=0.5,
            wall_albedo=(0.35, 0.55),
            roof_albedo=(0.1, 0.25),
            trim_albedo=(0.8, 0.95),
        ),
        Family(
            "manor",
            footprints={"courtyard": 0.6, "U": 0.4},
            storeys={2: 0.6, 3: 0.4},
            roofs={"hip": 0.5, "mansard": 0.5},
            wing_depth_m=(6.0, 7.5),
            wing_length_m=(14.0, 20.0),
            storey_height_m=(3.0, 3.5),
            pitch_deg=(25.0, 40.0),
            overhang_m=(0.3, 0.6),
            window_spacing_m=(2.2, 3.0),
            window_size_m=(0.9, 1.2, 1.5, 1.9),
            p_chimney=0.8,
            p_dormer=0.5,
            p_porch=0.5,
            p_balcony=0.3,
            p_annex=0.0,
            p_sill=0.7,
        ),
    )
}
"""The named building families."""

TEST_FAMILIES: tuple[str, ...] = ("chalet", "manor")
"""Families held out for the test split (unseen in training)."""
TRAIN_FAMILIES: tuple[str, ...] = tuple(name for name in FAMILIES if name not in TEST_FAMILIES)
"""Families of the training split."""


# ----------------------------------------------------------------------------------------------------
# Building layout
# ----------------------------------------------------------------------------------------------------


@dataclass
class Wing:
    """A rectangular wing of the building: its outer footprint, storeys and roof."""

    lo: np.ndarray
    """(2,) min corner (x, y) of the outer wall faces in metres."""
    hi: np.ndarray
    """(2,) max corner (x, y) in metres."""
    storeys: int
    roof: str
    ridge_along_x: bool
    shed_high_positive: bool = True
    """Shed roofs: the high eave lies on the +v side (v: the axis across the ridge)."""
    door_side: str | None = None
    """'-x', '+x', '-y' or '+y': the wall with the front door (main wing only)."""
    annex: bool = False
    """A one-storey annex against the main wing's gable end."""

    @property
    def size(self) -> np.ndarray:
        return self.hi - self.lo


def _choice(rng: np.random.Generator, weights: dict) -> object:
    keys = list(weights)
    p = np.array([weights[k] for k in keys], dtype=np.float64)
    return keys[int(rng.choice(len(keys), p=p / p.sum()))]


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(bounds[0], bounds[1]))


def _layout(rng: np.random.Generator, family: Family) -> tuple[str, list[Wing]]:
    """Wings of the footprint; coordinates snapped to 5 cm so that touching faces coincide exactly."""

    def snap(v: float) -> float:
        return round(v * 20.0) / 20.0

    footprint = str(_choice(rng, family.footprints))
    storeys = int(_choice(rng, family.storeys))
    roof = str(_choice(rng, family.roofs))
    depth = snap(_uniform(rng, family.wing_depth_m))
    length = snap(max(_uniform(rng, family.wing_length_m), depth + 2.0))
    wings: list[Wing] = []
    main = Wing(np.array([0.0, 0.0]), np.array([length, depth]), storeys, roof, True, door_side="-y")
    wings.append(main)
    if footprint == "L":
        d2 = snap(rng.uniform(0.75, 1.0) * depth)
        l2 = snap(rng.uniform(1.6, 2.4) * depth)
        s2 = max(1, storeys - int(rng.integers(0, 2)))
        at_start = bool(rng.integers(0, 2))
        x0 = 0.0 if at_start else length - d2
        wings.append(Wing(np.array([x0, 0.0]), np.array([x0 + d2, l2]), s2, roof, False))
    elif footprint == "T":
        d2 = snap(rng.uniform(0.6, 0.9) * depth)
        l2 = snap(rng.uniform(0.8, 1.3) * depth)
        xc = snap(length / 2.0 + rng.uniform(-0.15, 0.15) * length)
        s2 = max(1, storeys - int(rng.integers(0, 2)))
        wings.append(Wing(np.array([xc - d2 / 2, depth - 0.5]), np.array([xc + d2 / 2, depth + l2]), s2, roof, False))
    elif footprint == "U":
        d2 = snap(rng.uniform(0.7, 0.95) * depth)
        l2 = snap(rng.uniform(1.4, 2.0) * depth)
        for x0 in (0.0, length - d2):
            wings.append(Wing(np.array([x0, 0.0]), np.array([x0 + d2, l2]), storeys, roof, False))
        main.door_side = "+y"  # the door faces the court between the arms
    elif footprint == "courtyard":
        length = max(length, 2.0 * depth + 5.0)
        main.hi = np.array([length, depth])
        far = snap(rng.uniform(0.85, 1.1) * length)
        far = max(far, 2.0 * depth + 5.0)
        wings.append(Wing(np.array([0.0, far - depth]), np.array([length, far]), storeys, roof, True))
        for x0 in (0.0, length - depth):
            wings.append(Wing(np.array([x0, 0.0]), np.array([x0 + depth, far]), storeys, roof, False))
    if rng.random() < family.p_annex:
        # A one-storey annex against a free gable end of the main wing, reaching 0.5 m into it.
        d3 = snap(rng.uniform(0.45, 0.7) * depth)
        l3 = snap(rng.uniform(3.0, 5.0))
        y0 = snap(rng.uniform(0.0, depth - d3))
        annex_roof = "shed" if rng.random() < 0.6 else "flat"
        side = int(rng.integers(0, 2))
        candidate = (
            Wing(np.array([-l3, y0]), np.array([0.5, y0 + d3]), 1, annex_roof, True, shed_high_positive=True)
            if side == 0
            else Wing(np.array([length - 0.5, y0]), np.array([length + l3, y0 + d3]), 1, annex_roof, True)
        )
        # Shed annexes slope away from the main wing: along x, so the ridge axis is y.
        candidate.ridge_along_x = False
        candidate.shed_high_positive = side == 0
        candidate.annex = True
        if not any(_rects_overlap(candidate, w) for w in wings[1:]):
            wings.append(candidate)
    return footprint, wings


def _rects_overlap(a: Wing, b: Wing) -> bool:
    return bool(np.all(a.lo < b.hi - 1e-6) and np.all(b.lo < a.hi - 1e-6))


# ----------------------------------------------------------------------------------------------------
# Parts of a wing
# ----------------------------------------------------------------------------------------------------


@dataclass
class Palette:
    """Albedo of the building's materials."""

    wall: float
    roof: float
    trim: float
    window: float
    door: float


@dataclass
class Style:
    """Per-building dimensions drawn once from the family."""

    storey_height: float
    pitch: float
    """Roof slope (rise over run)."""
    overhang: float
    recess: float
    """Depth of window and door recesses in metres (the facade's thickness in front of the core)."""
    window_spacing: float
    window_width: float
    window_height: float
    sill_height: float
    sills: bool
    parapet: bool
    palette: Palette


def _wall_frame(wing: Wing, side: str):
    """Axes of one wall: along-wall range (a, b), the outer plane coordinate and a mapper to 3D boxes.

    ``to_box(u0, u1, z0, z1, w0, w1)`` maps wall coordinates (u along the wall, w outward from the outer
    face, negative inside the wing; metres) to an axis-aligned box (lo, hi).
    """
    (x0, y0), (x1, y1) = wing.lo, wing.hi
    axis = 0 if side in ("-y", "+y") else 1  # the along-wall axis
    a, b = (x0, x1) if axis == 0 else (y0, y1)
    normal_axis = 1 - axis
    sign = 1.0 if side[0] == "+" else -1.0
    plane = (y1 if side == "+y" else y0) if axis == 0 else (x1 if side == "+x" else x0)

    def to_box(u0: float, u1: float, z0: float, z1: float, w0: float, w1: float):
        lo, hi = np.zeros(3), np.zeros(3)
        lo[axis], hi[axis] = u0, u1
        n0, n1 = plane + sign * w0, plane + sign * w1
        lo[normal_axis], hi[normal_axis] = min(n0, n1), max(n0, n1)
        lo[2], hi[2] = z0, z1
        return lo, hi

    def outside_point(u: float, z: float, w: float) -> np.ndarray:
        p = np.zeros(3)
        p[axis], p[normal_axis], p[2] = u, plane + sign * w, z
        return p

    return a, b, to_box, outside_point


def _roof_height(wing: Wing, style: Style) -> float:
    """Height of the roof's top above the wall top in metres (for clearance checks)."""
    width = float(min(wing.size) if wing.roof != "shed" else (wing.size[1] if wing.ridge_along_x else wing.size[0]))
    if wing.roof == "flat":
        return 1.2
    if wing.roof == "shed":
        return style.pitch * width + 0.4
    return style.pitch * width / 2.0 + 0.4


def _inside_other(point: np.ndarray, wings: list[Wing], me: int, style: Style, margin: float = 0.0) -> bool:
    for index, other in enumerate(wings):
        if index == me:
            continue
        top = other.storeys * style.storey_height + _roof_height(other, style)
        if np.all(point[:2] > other.lo - margin) and np.all(point[:2] < other.hi + margin) and point[2] < top + margin:
            return True
    return False


def _facade_parts(
    wing: Wing, index: int, wings: list[Wing], style: Style, rng: np.random.Generator, balcony_side: str | None
) -> tuple[list[ConvexPart], list[tuple[float, float]]]:
    """Core bands, facade piers around recessed openings, sills, door, balcony.

    Returns the parts and the z bands [(z0, z1)] whose core faces show through windows.
    """
    pal = style.palette
    h = style.storey_height
    height = wing.storeys * h
    r = style.recess
    parts: list[ConvexPart | None] = []
    openings_by_side: dict[str, list[tuple[float, float, float, float, str]]] = {}
    for side in ("-x", "+x", "-y", "+y"):
        a, b, to_box, outside_point = _wall_frame(wing, side)
        span = b - a
        margin = r + 0.4
        count = int((span - 2 * margin) // style.window_spacing)
        openings: list[tuple[float, float, float, float, str]] = []
        if count >= 1:
            pitch_u = (span - 2 * margin) / count
            centres = [a + margin + pitch_u * (i + 0.5) for i in range(count)]
            width = min(style.window_width, pitch_u - 0.5)
            door_at = len(centres) // 2 if side == wing.door_side else -1
            for i, uc in enumerate(centres):
                for storey in range(wing.storeys):
                    floor = storey * h
                    if i == door_at and storey == 0:
                        z0, z1 = 0.0, min(max(2.1, floor + style.sill_height + style.window_height), h - 0.3)
                        kind, w = "door", min(1.1, pitch_u - 0.5)
                    elif side == balcony_side and storey == wing.storeys - 1 and i == door_at_balcony(centres):
                        z0, z1, kind, w = floor + 0.05, floor + min(2.2, h - 0.3), "door", min(1.1, pitch_u - 0.5)
                    else:
                        z0 = floor + style.sill_height
                        z1 = min(z0 + style.window_height, floor + h - 0.3)
                        kind, w = "window", width
                    if w < 0.4 or z1 - z0 < 0.5:
                        continue
                    centre = outside_point(uc, 0.5 * (z0 + z1), 0.3)
                    if _inside_other(centre, wings, index, style, margin=w / 2 + 0.3):
                        continue
                    openings.append((uc - w / 2, uc + w / 2, z0, z1, kind))
        openings_by_side[side] = openings
    # Bands between every opening's sill and head, shared by all four walls so that the core stacks align.
    breaks = sorted({0.0, height} | {z for ops in openings_by_side.values() for o in ops for z in o[2:4]})
    bands = [(z0, z1) for z0, z1 in zip(breaks[:-1], breaks[1:]) if z1 - z0 > 1e-4]
    window_bands = []
    (x0, y0), (x1, y1) = wing.lo, wing.hi
    for z0, z1 in bands:
        shows_window = any(
            o[2] <= z0 + 1e-6 and o[3] >= z1 - 1e-6 and o[4] == "window"
            for ops in openings_by_side.values()
            for o in ops
        )
        albedo = pal.window if shows_window else pal.wall
        parts.append(box_part((x0 + r, y0 + r, z0), (x1 - r, y1 - r, z1), albedo))
        if shows_window:
            window_bands.append((z0, z1))
    for side, openings in openings_by_side.items():
        a, b, to_box, _ = _wall_frame(wing, side)
        for z0, z1 in bands:
            gaps = sorted((o[0], o[1]) for o in openings if o[2] <= z0 + 1e-6 and o[3] >= z1 - 1e-6)
            cursor = a
            for g0, g1 in gaps + [(b, b)]:
                if g0 - cursor > 1e-4:
                    parts.append(box_part(*to_box(cursor, g0, z0, z1, -r, 0.0), pal.wall))
                cursor = max(cursor, g1)
        for u0, u1, z0, z1, kind in openings:
            if kind == "door":
                parts.append(box_part(*to_box(u0, u1, z0, z1, -r, -r + 0.04), pal.door))
                # Frame around the door, standing proud of the facade.
                parts.append(box_part(*to_box(u0 - 0.12, u1 + 0.12, z1, z1 + 0.15, 0.0, 0.06), pal.trim))
            elif style.sills:
                parts.append(box_part(*to_box(u0 - 0.08, u1 + 0.08, z0 - 0.08, z0, -r, 0.08), pal.trim))
    return [p for p in parts if p is not None], window_bands


def door_at_balcony(centres: list[float]) -> int:
    """Index of the window column that opens onto a balcony (the middle one)."""
    return len(centres) // 2


def _balcony_parts(wing: Wing, side: str, style: Style, rng: np.random.Generator) -> list[ConvexPart]:
    """A slab with a solid parapet in front of the top storey's middle column, shading the wall below."""
    pal = style.palette
    a, b, to_box, _ = _wall_frame(wing, side)
    floor = (wing.storeys - 1) * style.storey_height
    half = float(rng.uniform(1.2, 2.0))
    uc = 0.5 * (a + b)
    depth = float(rng.uniform(1.0, 1.6))
    u0, u1 = max(a + 0.3, uc - half), min(b - 0.3, uc + half)
    parts = [
        box_part(*to_box(u0, u1, floor - 0.2, floor + 0.05, 0.0, depth), pal.trim),
        box_part(*to_box(u0, u1, floor + 0.05, floor + 1.0, depth - 0.08, depth), pal.trim),
        box_part(*to_box(u0, u0 + 0.08, floor + 0.05, floor + 1.0, 0.0, depth - 0.08), pal.trim),
        box_part(*to_box(u1 - 0.08, u1, floor + 0.05, floor + 1.0, 0.0, depth - 0.08), pal.trim),
    ]
    return [p for p in parts if p is not None]


def _porch_parts(wing: Wing, style: Style, rng: np.random.Generator) -> list[ConvexPart]:
    """A platform and a roof on columns in front of the door: its underside is seen only from low views."""
    pal = style.palette
    side = wing.door_side or "-y"
    a, b, to_box, _ = _wall_frame(wing, side)
    uc = 0.5 * (a + b)
    half = float(min(rng.uniform(1.5, 2.6), 0.5 * (b - a) - 0.3))
    depth = float(rng.uniform(1.6, 2.6))
    top = min(style.storey_height - 0.1, 2.8)
    step = float(rng.uniform(0.15, 0.3))
    parts = [
        box_part(*to_box(uc - half, uc + half, 0.0, step, 0.0, depth), pal.trim),
        box_part(*to_box(uc - half - 0.2, uc + half + 0.2, top, top + 0.2, 0.0, depth + 0.2), pal.roof),
    ]
    columns = 2 if half < 2.0 else 3
    for u in np.linspace(uc - half + 0.15, uc + half - 0.15, columns):
        parts.append(box_part(*to_box(u - 0.1, u + 0.1, step, top, depth - 0.25, depth - 0.05), pal.trim))
    return [p for p in parts if p is not None]


def _local_to_world(wing: Wing):
    """Map roof-local (u along the ridge, v across, z) to world coordinates."""

    def to_world(points) -> np.ndarray:
        points = np.asarray(points, dtype=np.float64)
        if wing.ridge_along_x:
            return points
        return points[:, [1, 0, 2]]

    (x0, y0), (x1, y1) = wing.lo, wing.hi
    if wing.ridge_along_x:
        return to_world, (x0, x1), (y0, y1)
    return to_world, (y0, y1), (x0, x1)


def _roof_parts(wing: Wing, style: Style, rng: np.random.Generator, family: Family) -> list[ConvexPart]:
    """Roof with overhanging eaves (and the wall prisms under gable and shed roofs), chimneys, dormers."""
    pal = style.palette
    to_world, (u0, u1), (v0, v1) = _local_to_world(wing)
    height = wing.storeys * style.storey_height
    s, o, t = style.pitch, style.overhang, 0.18
    vc, hw = 0.5 * (v0 + v1), 0.5 * (v1 - v0)
    rise = s * hw
    oe = min(o, 0.5)  # overhang at gable ends
    parts: list[ConvexPart | None] = []
    ridge_top = height + rise + t
    if wing.roof == "gable":
        parts.append(
            hull_part(
                to_world(
                    [[u0, v0, height], [u1, v0, height], [u0, v1, height], [u1, v1, height]]
                    + [[u0, vc, height + rise], [u1, vc, height + rise]]
                ),
                pal.wall,
            )
        )
        for v_eave, sign in ((v0, -1.0), (v1, 1.0)):
            ve = v_eave + sign * o
            ze = height - o * s
            bottom = [[u0 - oe, ve, ze], [u1 + oe, ve, ze], [u0 - oe, vc, height + rise], [u1 + oe, vc, height + rise]]
            top = [[p[0], p[1], p[2] + t] for p in bottom]
            parts.append(hull_part(to_world(bottom + top), pal.roof))
    elif wing.roof == "hip":
        ze = height - o * s
        inset = min(hw, 0.5 * (u1 - u0))
        ridge = [[u0 + inset, vc, height + rise + t], [u1 - inset, vc, height + rise + t]]
        eave = [[u0 - o, v0 - o, ze], [u1 + o, v0 - o, ze], [u0 - o, v1 + o, ze], [u1 + o, v1 + o, ze]]
        fascia = [[p[0], p[1], p[2] + t] for p in eave]
        parts.append(hull_part(to_world(eave + fascia + ridge), pal.roof))
    elif wing.roof == "mansard":
        steep = math.tan(math.radians(float(rng.uniform(65.0, 75.0))))
        lower = min(style.storey_height * 0.9, 2.6)
        inset = lower / steep
        ze = height - o * steep * 0.3
        rect = [[u0 - o, v0 - o], [u1 + o, v0 - o], [u0 - o, v1 + o], [u1 + o, v1 + o]]
        eave = [[p[0], p[1], ze] for p in rect] + [[p[0], p[1], height + 0.1] for p in rect]
        k0, k1 = u0 + inset, u1 - inset
        w0, w1 = v0 + inset, v1 - inset
        brk = [[k0, w0, height + lower], [k1, w0, height + lower], [k0, w1, height + lower], [k1, w1, height + lower]]
        top_rise = min(s, 0.35) * (w1 - w0) / 2.0
        top = [[k0 + 0.3, vc, height + lower + top_rise], [k1 - 0.3, vc, height + lower + top_rise]]
        parts.append(hull_part(to_world(eave + brk + top), pal.roof))
        ridge_top = height + lower + top_rise
        rise = lower
    elif wing.roof == "shed":
        width = v1 - v0
        shed_rise = s * width
        # z(v) of the wall top under the roof, rising towards the high side.
        if wing.shed_high_positive:
            z_at = lambda v: height + s * (v - v0)  # noqa: E731
        else:
            z_at = lambda v: height + s * (v1 - v)  # noqa: E731
        prism = [[u0, v0, height], [u1, v0, height], [u0, v1, height], [u1, v1, height]]
        high_v = v1 if wing.shed_high_positive else v0
        prism += [[u0, high_v, height + shed_rise], [u1, high_v, height + shed_rise]]
        parts.append(hull_part(to_world(prism), pal.wall))
        lo_v, hi_v = v0 - o, v1 + o
        bottom = [[u0 - oe, v, z_at(v)] for v in (lo_v, hi_v)] + [[u1 + oe, v, z_at(v)] for v in (lo_v, hi_v)]
        top = [[p[0], p[1], p[2] + t] for p in bottom]
        parts.append(hull_part(to_world(bottom + top), pal.roof))
        ridge_top = height + shed_rise + t
        rise = shed_rise
    else:  # flat
        parts.append(
            box_part(to_world([[u0 - o, v0 - o, height]])[0], to_world([[u1 + o, v1 + o, height + 0.25]])[0], pal.trim)
        )
        if style.parapet:
            rim = 0.2
            hp = float(rng.uniform(0.5, 0.9))
            for lo, hi in (
                ((u0 - o, v0 - o), (u1 + o, v0 - o + rim)),
                ((u0 - o, v1 + o - rim), (u1 + o, v1 + o)),
                ((u0 - o, v0 - o + rim), (u0 - o + rim, v1 + o - rim)),
                ((u1 + o - rim, v0 - o + rim), (u1 + o, v1 + o - rim)),
            ):
                corners = to_world([[lo[0], lo[1], height + 0.25], [hi[0], hi[1], height + 0.25 + hp]])
                parts.append(box_part(corners.min(axis=0), corners.max(axis=0), pal.trim))
        ridge_top = height + 0.25
        rise = 0.0
    if wing.roof in ("gable", "hip", "mansard") and rng.random() < family.p_chimney:
        side = float(rng.choice([-1.0, 1.0]))
        uc = 0.5 * (u0 + u1) + side * float(rng.uniform(0.2, 0.4)) * (u1 - u0)
        vcc = vc + float(rng.uniform(-0.3, 0.3)) * hw
        half = float(rng.uniform(0.3, 0.45))
        top = ridge_top + float(rng.uniform(0.6, 1.2))
        corners = to_world([[uc - half, vcc - half, height - 0.3], [uc + half, vcc + half, top]])
        parts.append(box_part(corners.min(axis=0), corners.max(axis=0), pal.wall))
        corners = to_world(
            [[uc - half - 0.08, vcc - half - 0.08, top], [uc + half + 0.08, vcc + half + 0.08, top + 0.12]]
        )
        parts.append(box_part(corners.min(axis=0), corners.max(axis=0), pal.trim))
    if wing.roof in ("gable", "mansard") and rng.random() < family.p_dormer and rise > 1.8:
        parts += _dormer_parts(
            wing, style, rng, height, rise, to_world, (u0, u1), (v0, v1), mansard=wing.roof == "mansard"
        )
    return [p for p in parts if p is not None]


def _dormer_parts(wing, style, rng, height, rise, to_world, u_range, v_range, mansard: bool) -> list[ConvexPart]:
    """Dormers on the front slope: a box with a small gable roof and a window, set back from the eave."""
    pal = style.palette
    u0, u1 = u_range
    v0, v1 = v_range
    vc = 0.5 * (v0 + v1)
    slope = rise / (vc - v0) if not mansard else rise / (0.5 * (v1 - v0))
    setback = float(rng.uniform(0.5, 1.0)) if not mansard else 0.25
    wall_h = float(rng.uniform(1.2, 1.5))
    top = height + slope * setback + wall_h
    if top + 0.4 > height + rise - 0.2:
        return []
    width = float(rng.uniform(1.3, 1.8))
    count = max(1, min(3, int((u1 - u0 - 2.0) // 3.5)))
    parts: list[ConvexPart | None] = []
    for uc in np.linspace(u0, u1, count + 2)[1:-1]:
        front = v0 + setback
        back = vc
        corners = to_world([[uc - width / 2, front, height], [uc + width / 2, back, top]])
        parts.append(box_part(corners.min(axis=0), corners.max(axis=0), pal.wall))
        corners = to_world(
            [[uc - width / 2 + 0.2, front - 0.03, top - wall_h + 0.35], [uc + width / 2 - 0.2, front, top - 0.2]]
        )
        parts.append(box_part(corners.min(axis=0), corners.max(axis=0), pal.window))
        roof = [
            [uc - width / 2 - 0.15, front - 0.2, top],
            [uc + width / 2 + 0.15, front - 0.2, top],
            [uc - width / 2 - 0.15, back, top],
            [uc + width / 2 + 0.15, back, top],
            [uc, front - 0.2, top + 0.5],
            [uc, back, top + 0.5],
        ]
        parts.append(hull_part(to_world(roof), pal.roof))
    return [p for p in parts if p is not None]


# ----------------------------------------------------------------------------------------------------
# Public API
# ----------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BuildingSpec:
    """What determines one procedural building: its name, family and seed."""

    name: str
    family: str
    seed: int

    @property
    def source(self) -> str:
        """The generator's description, stored as the mesh's source."""
        return f"procedural:houses/{self.family}/seed={self.seed}"


def _spec_seed(base_seed: int, family: str, index: int) -> int:
    """A 63-bit seed for building ``index`` of ``family``: stable across Python versions and processes."""
    digest = hashlib.sha256(f"{base_seed}:{family}:{index}".encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1


def house_specs(
    count: int, seed: int = 0, families: tuple[str, ...] | list[str] | None = None, prefix: str = "house"
) -> list[BuildingSpec]:
    """``count`` building specs spread round-robin over ``families`` (default: all), deterministic in ``seed``."""
    families = tuple(families) if families is not None else tuple(FAMILIES)
    unknown = [f for f in families if f not in FAMILIES]
    if unknown:
        raise ValueError(f"unknown building families {unknown}; known: {', '.join(FAMILIES)}")
    if not families:
        raise ValueError("families: at least one family is needed")
    specs = []
    for i in range(count):
        family = families[i % len(families)]
        index = i // len(families)
        specs.append(BuildingSpec(f"{prefix}_{family}_{index:04d}", family, _spec_seed(seed, family, index)))
    return specs


def generate_building(spec: BuildingSpec | int, family: str | None = None) -> Mesh:
    """Generate one building as a :class:`Mesh` (metres, base on z = 0, footprint centred at the origin).

    Args:
        spec: a :class:`BuildingSpec`, or an integer seed (then ``family`` picks the family, default the
            first training family).
        family: the family name when ``spec`` is a seed.

    Returns:
        A mesh whose ``info`` records the family, footprint, storeys, roof kind and the parts drawn.
    """
    if not isinstance(spec, BuildingSpec):
        name = family or TRAIN_FAMILIES[0]
        spec = BuildingSpec(f"house_{name}_seed{int(spec)}", name, int(spec))
    if spec.family not in FAMILIES:
        raise ValueError(f"unknown building family {spec.family!r}; known: {', '.join(FAMILIES)}")
    fam = FAMILIES[spec.family]
    rng = np.random.default_rng(spec.seed)
    footprint, wings = _layout(rng, fam)
    palette = Palette(
        wall=_uniform(rng, fam.wall_albedo),
        roof=_uniform(rng, fam.roof_albedo),
        trim=_uniform(rng, fam.trim_albedo),
        window=_uniform(rng, fam.window_albedo),
        door=_uniform(rng, fam.door_albedo),
    )
    style = Style(
        storey_height=round(_uniform(rng, fam.storey_height_m) * 20) / 20,
        pitch=math.tan(math.radians(_uniform(rng, fam.pitch_deg))),
        overhang=round(_uniform(rng, fam.overhang_m) * 20) / 20,
        recess=float(rng.choice([0.15, 0.2, 0.25])),
        window_spacing=_uniform(rng, fam.window_spacing_m),
        window_width=_uniform(rng, fam.window_size_m[:2]),
        window_height=_uniform(rng, fam.window_size_m[2:]),
        sill_height=0.9 if fam.window_size_m[3] < 2.0 else 0.3,
        sills=bool(rng.random() < fam.p_sill),
        parapet=bool(rng.random() < fam.p_parapet),
        palette=palette,
    )
    parts: list[ConvexPart] = []
    added: list[str] = []
    main = wings[0]
    balcony_side = None
    if main.storeys >= 2 and rng.random() < fam.p_balcony:
        balcony_side = "+y" if main.door_side == "-y" else "-y"
        if footprint in ("U", "courtyard"):
            balcony_side = "-y"
    for index, wing in enumerate(wings):
        facade, _ = _facade_parts(wing, index, wings, style, rng, balcony_side if index == 0 else None)
        parts += facade
        parts += _roof_parts(wing, style, rng, fam)
    if balcony_side is not None:
        parts += _balcony_parts(main, balcony_side, style, rng)
        added.append("balcony")
    if rng.random() < fam.p_porch:
        parts += _porch_parts(main, style, rng)
        added.append("porch")
    if wings[-1].annex:
        added.append("annex")
    triangles, albedo = union_surface(parts)
    corners = triangles.reshape(-1, 3)
    # Centre the footprint at the origin; round so that shared corners become one vertex exactly.
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    corners = corners - np.array([(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, lo[2]])
    vertices, inverse = np.unique(np.round(corners, 6), axis=0, return_inverse=True)
    mesh = Mesh(
        vertices=vertices.astype(np.float32),
        triangles=inverse.reshape(-1, 3).astype(np.int32),
        albedo=albedo,
        name=spec.name,
        source=spec.source,
        info={
            "family": spec.family,
            "seed": spec.seed,
            "footprint": footprint,
            "storeys": int(main.storeys),
            "roof": main.roof,
            "wings": len(wings),
            "parts": len(parts),
            "extras": added,
        },
    )
    return mesh
