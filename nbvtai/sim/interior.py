"""Whether points lie inside a building, for collision checks of a pose alone (teleports, random starts).

Host code around the renderer's ray casting: the rays are cast on the device, the face normals that say
from which side a ray met its first triangle are kept on the host with the meshes.
"""

from collections.abc import Sequence

import numpy as np

from nbvtai.geometry.mesh import Mesh
from nbvtai.sim.raycast import Renderer


def _turned_axes() -> np.ndarray:
    """(6, 3) unit directions: +-x, +-y, +-z turned by a fixed rotation (about 11, 17 and 23 degrees about
    z, y and x), so that no ray runs along the axis-aligned walls, floors and roofs most buildings have."""
    rotation = np.eye(3)
    for axis, degrees in ((2, 11.0), (1, 17.0), (0, 23.0)):
        c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
        i, j = [k for k in range(3) if k != axis]
        turn = np.eye(3)
        turn[i, i], turn[i, j], turn[j, i], turn[j, j] = c, -s, s, c
        rotation = turn @ rotation
    axes = np.concatenate([np.eye(3), -np.eye(3)])
    return (axes @ rotation.T).astype(np.float32)


INSIDE_RAY_DIRECTIONS = _turned_axes()
"""Directions of the rays :class:`BuildingInterior` casts from every point."""


class BuildingInterior:
    """Whether points lie inside a scene's building, for checks that test a pose and not the path to it.

    The distance field is unsigned, so a point deep inside a house (metres from every wall) reads as
    clear; a path check never needs the sign, since a path has to cross a wall to get in. Here a point is
    inside when most of the rays :data:`INSIDE_RAY_DIRECTIONS` cast from it first hit a building triangle
    from behind (the ray runs along the face's normal). The preprocessed meshes face outwards: on the 306
    houses of data/default, of 183,600 random points around and inside them, every point inside by
    Open3D's parity test saw all six rays hit a back face first, and every point outside none. The
    majority keeps the answer for an open floor (the downward ray of a house without one meets nothing)
    and for a stray inward-facing triangle.

    Args:
        renderer: the env's renderer over the scene bank of ``meshes`` (it casts the rays, ground left out).
        meshes: the scenes' meshes, in the bank's order (their face normals are kept on the host).
    """

    def __init__(self, renderer: Renderer, meshes: Sequence[Mesh]):
        self.renderer = renderer
        normals = []
        for mesh in meshes:
            corners = mesh.triangle_vertices().astype(np.float64)
            normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
            length = np.linalg.norm(normal, axis=1, keepdims=True)
            # A degenerate triangle has no side: its zero normal faces neither way.
            normals.append(np.divide(normal, length, out=np.zeros_like(normal), where=length > 0))
        counts = np.array([len(n) for n in normals], np.int64)
        self._offset = np.concatenate([[0], np.cumsum(counts)[:-1]])
        self._normals = np.concatenate(normals).astype(np.float32)

    def contains(self, positions: np.ndarray, scene_ids: np.ndarray) -> np.ndarray:
        """(N, A) bool: whether each position of ``positions`` (N, A, 3) metres is inside the building of its
        env's scene ``scene_ids`` (N,)."""
        positions = np.asarray(positions, np.float32)
        n, a = positions.shape[:2]
        rays = len(INSIDE_RAY_DIRECTIONS)
        origins = np.repeat(positions.reshape(-1, 3), rays, axis=0)
        directions = np.tile(INSIDE_RAY_DIRECTIONS, (n * a, 1))
        scenes = np.repeat(np.asarray(scene_ids, np.int64), a * rays)
        hits = self.renderer.render_rays(origins, directions, scenes, ground=False)
        triangle = hits["triangle_id"].astype(np.int64)
        hit = triangle >= 0
        normals = np.zeros_like(directions)
        normals[hit] = self._normals[self._offset[scenes[hit]] + triangle[hit]]
        from_behind = hit & ((normals * directions).sum(axis=1) > 0.0)
        return from_behind.reshape(n, a, rays).sum(axis=-1) * 2 > rays
