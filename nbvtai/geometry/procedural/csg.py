"""Convex parts and the exact surface of their union (constructive solid geometry for procedural buildings).

A building is a union of convex parts (boxes and small convex hulls). :func:`union_surface` computes the
union's boundary exactly: every part's faces are clipped against every other part (Sutherland-Hodgman),
so no face lies inside the solid and touching faces (a pier against the core it sits on) vanish. That
matters for coverage: a ground-truth point on a hidden interior face could never be seen and would cap
the coverage ratio.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field

import numpy as np

from nbvtai.geometry.procedural.portable import arctan2, dot, dot_in_order, norm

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
        length = norm(normal)
        if length < 1e-9:
            continue
        normal /= length
        c = float(dot(normal, points[i]))
        if dot(normal, centroid) > c:
            normal, c = -normal, -c
        if np.all(dot_in_order(points, normal) - c <= 1e-7) and not any(
            np.allclose(p[:3], normal, atol=1e-7) and abs(p[3] - c) < 1e-7 for p in planes
        ):
            planes.append(np.append(normal, c))
    if len(planes) < 4:
        return None
    faces = []
    for plane in planes:
        normal, c = plane[:3], plane[3]
        on = points[np.abs(dot_in_order(points, normal) - c) < 1e-7]
        centre = on.mean(axis=0)
        # Order the face's corners counter-clockwise about its outward normal.
        axis_u = on[0] - centre
        axis_u /= norm(axis_u)
        axis_v = np.cross(normal, axis_u)
        # As numpy's BLAS gave them where the datasets were built: a corner opposite the first has a sine that is
        # zero in exact arithmetic, and its rounding's sign (pi or -pi) decides which corner comes first.
        angles = arctan2(dot(on - centre, axis_v), dot(on - centre, axis_u))
        faces.append(on[np.argsort(angles)])
    return ConvexPart(np.array(planes), faces, albedo)


def loft_part(bottom, top, albedo: float) -> ConvexPart:
    """The convex solid between two polygons with corresponding corners: a prism, a frustum, a torus segment.

    ``bottom`` and ``top`` are (k, 3) corners of convex planar polygons in the same rotational order; the
    side faces join corner i and i + 1 of both and must be planar (true for parallel similar polygons, and
    for two polygons that are mirror images across a plane, as the sections of a torus segment are). The
    winding of every face is set outward from the solid's centroid, so the corners' order may be either.
    """
    bottom, top = np.asarray(bottom, dtype=np.float64), np.asarray(top, dtype=np.float64)
    k = len(bottom)
    faces = [bottom, top] + [np.array([bottom[i], bottom[(i + 1) % k], top[(i + 1) % k], top[i]]) for i in range(k)]
    centroid = np.concatenate([bottom, top]).mean(axis=0)
    planes, oriented = [], []
    for face in faces:
        centre = face.mean(axis=0)
        normal = np.sum(np.cross(face - centre, np.roll(face, -1, axis=0) - centre), axis=0)
        normal /= norm(normal)
        if dot(normal, centre - centroid) < 0.0:
            face, normal = face[::-1], -normal
        planes.append(np.append(normal, dot(normal, centre)))
        oriented.append(face)
    return ConvexPart(np.array(planes), oriented, albedo)


Corner = tuple[float, float, float]
"""A polygon's corner as Python floats: the clipping loops below run on them, since numpy's per-call cost on
polygons of a few corners was most of a house's build time. Python floats round as numpy's float64 does, and
every expression here is the numpy one's, term for term (``dot_in_order``'s order among them), so the
triangles are the same to the bit (tests/test_dataset_determinism.py)."""


def _distances(polygon: list[Corner], plane: list[float]) -> list[float]:
    """``n . x - c`` of each corner, summed as :func:`dot_in_order` sums (onto +0.0)."""
    nx, ny, nz, c = plane
    return [((x * nx + y * ny) + z * nz) + 0.0 - c for x, y, z in polygon]


def _clip_corners(polygon: list[Corner], d: list[float]) -> list[Corner] | None:
    """Sutherland-Hodgman on corners with signed distances ``d``: the part with d <= 0; None when empty."""
    if max(d) <= _EPS:
        return polygon
    if min(d) >= -_EPS:
        return None
    out: list[Corner] = []
    n = len(polygon)
    for a in range(n):
        b = (a + 1) % n
        pa, pb, da, db = polygon[a], polygon[b], d[a], d[b]
        if da <= _EPS:
            out.append(pa)
        if (da < -_EPS and db > _EPS) or (da > _EPS and db < -_EPS):
            t = da / (da - db)
            out.append((pa[0] + (pb[0] - pa[0]) * t, pa[1] + (pb[1] - pa[1]) * t, pa[2] + (pb[2] - pa[2]) * t))
    if len(out) < 3:
        return None
    return out


def _clip(polygon: np.ndarray, normal: np.ndarray, c: float, keep_inside: bool) -> np.ndarray | None:
    """Sutherland-Hodgman: the part of a convex polygon (k, 3) with n . x <= c (or >= c); None when empty."""
    corners = [tuple(corner) for corner in np.asarray(polygon, dtype=np.float64).tolist()]
    d = _distances(corners, [*np.asarray(normal, dtype=np.float64).tolist(), float(c)])
    out = _clip_corners(corners, d if keep_inside else [-x for x in d])
    return None if out is None else np.array(out)


def _subtract(polygon: list[Corner], polygon_normal: list[float], planes: list[list[float]], part_is_earlier: bool):
    """Pieces of ``polygon`` outside the part bounded by ``planes`` (disjoint convex polygons).

    A polygon lying in one of the part's face planes counts as inside that plane's half-space when the
    normals are opposite (two solids touch there: both faces are interior) or when they agree and the part
    came earlier (two flush faces: keep one copy only).
    """
    outside: list[list[Corner]] = []
    remaining: list[Corner] | None = polygon
    for plane in planes:
        d = _distances(remaining, plane)
        if max(abs(x) for x in d) <= _EPS:
            # dot's ddot order: (a0 * b0 + a1 * b1) + a2 * b2
            agree = (plane[0] * polygon_normal[0] + plane[1] * polygon_normal[1]) + plane[2] * polygon_normal[2] > 0.0
            if (not agree) or part_is_earlier:
                continue
            outside.append(remaining)
            return outside
        piece = _clip_corners(remaining, [-x for x in d])
        if piece is not None:
            outside.append(piece)
        remaining = _clip_corners(remaining, d)
        if remaining is None:
            return outside
    return outside  # what is left of ``remaining`` lies inside the part and is dropped


def _area(polygon: np.ndarray) -> float:
    total = np.zeros(3)
    for a in range(1, len(polygon) - 1):
        total += np.cross(polygon[a] - polygon[0], polygon[a + 1] - polygon[0])
    return 0.5 * norm(total)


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
    planes = [part.planes.tolist() for part in parts]
    for k, part in enumerate(parts):
        others = [j for j in np.flatnonzero(overlap[k]) if j != k]
        for face in part.faces:
            normal = np.cross(face[1] - face[0], face[2] - face[0])
            normal /= norm(normal)
            face_lo, face_hi = face.min(axis=0), face.max(axis=0)
            pieces = [[tuple(corner) for corner in face.tolist()]]
            normal_floats = normal.tolist()
            for j in others:
                other = parts[j]
                if np.any(face_lo > other.hi + 1e-5) or np.any(face_hi < other.lo - 1e-5):
                    continue
                pieces = [out for piece in pieces for out in _subtract(piece, normal_floats, planes[j], j < k)]
                if not pieces:
                    break
            for piece in map(np.array, pieces):
                if _area(piece) < 1e-8:
                    continue
                for a in range(1, len(piece) - 1):
                    triangles.append(np.stack([piece[0], piece[a], piece[a + 1]]))
                    albedo.append(part.albedo)
    if not triangles:
        return np.zeros((0, 3, 3)), np.zeros(0, dtype=np.float32)
    return np.array(triangles), np.array(albedo, dtype=np.float32)
