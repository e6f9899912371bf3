"""A triangle soup made into a conforming closed mesh, and its topology (components, genus, orientation).

:func:`~nbvtai.geometry.procedural.csg.union_surface` returns the exact boundary of a union, but as separate
convex pieces: where one part's face was clipped against another part, a neighbouring triangle has a
corner in the middle of this triangle's edge (a T-junction). The surface is closed as a point set, yet an
edge count sees holes there. :func:`conforming_mesh` welds equal corners and splits every edge at the
corners that lie on it, so that each edge is shared by exactly two triangles; only then are the Euler
characteristic V - E + F = 2 - 2g (per closed component) and the genus g defined.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

WELD_DECIMALS = 6
"""Corners equal to 1e-6 m are one vertex: parts are built in float64 from the same numbers."""
ON_EDGE_M = 2e-6
"""A vertex this close to the inside of an edge lies on it (a T-junction to split): welding moves a corner
by at most 0.9e-6 m, so a corner on an edge stays within 2e-6 m of it. Tighter than the parts' plane
tolerance on purpose: near the sharp corner of a sliver triangle, a corner can lie within 1e-5 m of two
of its edges."""


def conforming_mesh(corners: np.ndarray, albedo: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weld the corners of a triangle soup and split its T-junctions.

    Args:
        corners: (T, 3, 3) float64 triangle corners, counter-clockwise seen from outside.
        albedo: (T,) albedo per triangle.

    Returns:
        (V, 3) float64 vertices, (T', 3) int64 triangles with the same winding, (T',) float32 albedo. A
        triangle with corners on one of its edges becomes a fan from its opposite corner; one with corners
        on several edges a fan from its centroid (a new vertex), so that no new triangle is degenerate.
    """
    from scipy.spatial import cKDTree

    vertices, inverse = np.unique(np.round(corners.reshape(-1, 3), WELD_DECIMALS), axis=0, return_inverse=True)
    faces = inverse.reshape(-1, 3).astype(np.int64)
    albedo = np.asarray(albedo, dtype=np.float32)
    start, end = faces.reshape(-1), np.roll(faces, -1, axis=1).reshape(-1)  # edge e = 3 t + i: corner i -> i+1
    p, q = vertices[start], vertices[end]
    half = 0.5 * np.linalg.norm(q - p, axis=1)
    candidates = cKDTree(vertices).query_ball_point(0.5 * (p + q), half + ON_EDGE_M)
    counts = np.fromiter((len(c) for c in candidates), dtype=np.int64, count=len(candidates))
    if counts.sum() == 0:
        return vertices, faces, albedo
    edge = np.repeat(np.arange(len(candidates)), counts)
    vertex = np.concatenate([np.asarray(c, dtype=np.int64) for c in candidates if len(c)])
    direction = q[edge] - p[edge]
    offset = vertices[vertex] - p[edge]
    t = np.einsum("ij,ij->i", offset, direction) / np.einsum("ij,ij->i", direction, direction)
    distance = np.linalg.norm(offset - t[:, None] * direction, axis=1)
    on = (distance < ON_EDGE_M) & (t > 0.0) & (t < 1.0) & (vertex != start[edge]) & (vertex != end[edge])
    edge, vertex, t, distance = edge[on], vertex[on], t[on], distance[on]
    if len(edge) == 0:
        return vertices, faces, albedo
    # A corner splits at most one edge of a triangle: the one it lies closest to.
    closest = np.lexsort((distance, vertex, edge // 3))
    first = np.ones(len(closest), dtype=bool)
    first[1:] = (np.diff((edge // 3)[closest]) != 0) | (np.diff(vertex[closest]) != 0)
    keep = closest[first]
    edge, vertex, t = edge[keep], vertex[keep], t[keep]
    order = np.lexsort((t, edge))
    edge, vertex = edge[order], vertex[order]
    split = np.zeros(len(faces), dtype=bool)
    split[edge // 3] = True
    inner: dict[int, list[int]] = {}
    for e, v in zip(edge.tolist(), vertex.tolist()):
        inner.setdefault(e, []).append(v)
    new_vertices = [vertices]
    next_index = len(vertices)
    out_faces, out_albedo = [faces[~split]], [albedo[~split]]
    extra_faces: list[tuple[int, int, int]] = []
    extra_albedo: list[float] = []
    for tri in np.flatnonzero(split).tolist():
        split_edges = [i for i in range(3) if 3 * tri + i in inner]
        if len(split_edges) == 1:
            # Fan from the corner opposite the split edge: every new triangle has area.
            i = split_edges[0]
            a, b, c = faces[tri, i], faces[tri, (i + 1) % 3], faces[tri, (i + 2) % 3]
            chain = [a, *inner[3 * tri + i], b]
            extra_faces += [(c, chain[k], chain[k + 1]) for k in range(len(chain) - 1)]
        else:
            loop: list[int] = []
            for i in range(3):
                loop.append(int(faces[tri, i]))
                loop += inner.get(3 * tri + i, [])
            new_vertices.append(vertices[faces[tri]].mean(axis=0, keepdims=True))
            centre = next_index
            next_index += 1
            extra_faces += [(centre, loop[k], loop[(k + 1) % len(loop)]) for k in range(len(loop))]
        extra_albedo += [float(albedo[tri])] * (len(extra_faces) - len(extra_albedo))
    out_faces.append(np.array(extra_faces, dtype=np.int64).reshape(-1, 3))
    out_albedo.append(np.array(extra_albedo, dtype=np.float32))
    return np.concatenate(new_vertices), np.concatenate(out_faces), np.concatenate(out_albedo)


@dataclass(frozen=True)
class Topology:
    """Topology of a triangle mesh: whether it bounds solids, and the genus of each closed component."""

    closed: bool
    """Every edge is shared by exactly two triangles that traverse it in opposite directions (closed and
    consistently wound)."""
    components: int
    """Connected components (through shared edges)."""
    genus: tuple[int, ...]
    """Genus of each component, from V - E + F = 2 - 2g (meaningful when ``closed``)."""
    volume_m3: tuple[float, ...]
    """Signed volume of each component: positive when its triangles face outward."""

    @property
    def outward(self) -> bool:
        """Closed, and every component encloses positive volume (its triangles face outward)."""
        return self.closed and all(v > 0.0 for v in self.volume_m3)


def mesh_topology(vertices: np.ndarray, faces: np.ndarray) -> Topology:
    """Closedness, components, genus and signed volumes of a triangle mesh (vertices need not all be used)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    faces = np.asarray(faces, dtype=np.int64)
    n = len(vertices)
    directed = np.stack([faces, np.roll(faces, -1, axis=1)], axis=2).reshape(-1, 2)
    key = directed[:, 0] * n + directed[:, 1]
    reverse = directed[:, 1] * n + directed[:, 0]
    closed = len(np.unique(key)) == len(key) and bool(np.all(np.isin(reverse, key)))
    graph = coo_matrix((np.ones(len(directed)), (directed[:, 0], directed[:, 1])), shape=(n, n))
    _, label = connected_components(graph, directed=False)
    used = np.unique(faces)
    components = np.unique(label[used])
    face_label = label[faces[:, 0]]
    undirected = np.unique(np.sort(directed, axis=1), axis=0)
    edge_label = label[undirected[:, 0]]
    corners = np.asarray(vertices, dtype=np.float64)[faces]
    signed = np.einsum("ij,ij->i", corners[:, 0], np.cross(corners[:, 1], corners[:, 2])) / 6.0
    genus, volume = [], []
    for c in components:
        euler = int(np.sum(label[used] == c)) - int(np.sum(edge_label == c)) + int(np.sum(face_label == c))
        genus.append((2 - euler) // 2)
        volume.append(float(signed[face_label == c].sum()))
    return Topology(closed, len(components), tuple(genus), tuple(volume))
