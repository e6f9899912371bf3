"""The visible ground truth (``nbv preprocess --gt visible``): the surface points some drone pose can see.

Real meshes carry surfaces no camera can see (interior faces, parts inside parts). Their ground-truth
points cap the coverage ratio of every policy, so that AUC and FCR measure the mesh more than the policy.
:func:`seen_from_poses` keeps the points that at least one pose sees; the rest are hidden.

The test is ray-cast from the points, with Open3D's RaycastingScene on the CPU (no Taichi in preprocessing):

- The poses: every position of the action workspace (:class:`nbvtai.config.ActionConfig`'s default
  bounds, x, y in [-12, 12] m, z up to 12 m, and at least the drone radius above the ground) that lies
  outside the building's bounding box grown by the drone radius (:class:`nbvtai.config.CollisionConfig`,
  0.3 m). Every such position is free and collision-free, whatever the mesh. For the default building box
  (15 x 15 x 8 m) that grown box lies inside the paper preset's smaller bounds too (x, y in [-8, 8] m,
  z in [0.1, 10.1] m), so both presets keep the same points. Positions inside the bounding box but
  outside the building (a courtyard, under the eaves) are not poses here; a line of sight through such a
  position that leaves the box beyond it still counts.
- A point is seen when one of ``rays`` directions from it (a Fibonacci sphere, turned by a random rotation
  of its own, so that no direction is missed by every point alike) reaches the grown box's surface at a
  pose, i.e. inside the workspace and no lower than the drone radius, without meeting the mesh on the way
  (the box is added to Open3D's scene, so one ray cast says which it meets first).
  The segment is occluded by any triangle, front or back face, so a point behind a wall (on its inner
  side, or on a part inside another) is hidden, and the ground (z = 0) is never crossed, because a
  segment that descends to a pose ends above it. The camera may point anywhere within the pitch range,
  so line of sight is all that matters; its depth range (1 mm to 50 m) spans the workspace (36 m across
  at most) and the drone's clearance, so it limits nothing.
- Density: 1024 directions (:data:`VISIBILITY_RAYS`) leave no direction farther than 4.8 degrees from
  one of them. A point is therefore kept whenever the directions it can be seen along contain a cone of
  that half-angle: an opening (a window, a gap between two wings) at least 0.17 times as wide as its
  distance from the point, e.g. 0.17 m wide at 1 m, 1.7 m wide at 10 m. Narrower lines of sight (a slot
  between two parts, seen along its length) are looked for next: for a point still hidden, 64 directions
  in a cone of twice that half-angle about its farthest-reaching ray (the one that got farthest above the
  drone's lowest height before it hit the mesh), then about the farthest of those, three times. A pixel of
  the 200 x 200 evaluation camera spans 0.45 degrees, so a line of sight narrower than the cones can still
  show a camera a point that the test drops: on procedural houses (100,000 points) a grid of poses 0.5 m
  apart over the same region sees up to 0.014 % of all points that the test drops (14 of the chalet's 157).
- Tolerance: each ray starts :data:`SELF_HIT_FRACTION` of the point spacing away from its point, so
  that the point's own face does not block it; that is far below the thickness of any wall whose two
  sides the points resolve.

Cost: a point that is seen stops after its first few directions (they are tried in rounds of growing
size); a hidden point tries all of them and the cones. ``benchmarks/visibility.py`` prints the figures:
one house of each procedural family, 100,000 points, kept 99.84 to 100 %, in 0.5 to 2.6 s, less than
sampling the points takes (2.2 to 3.1 s in the same run, on 2 cores shared with other jobs); a hidden point
costs 0.7 ms there (Open3D's casting of its 1024 rays alone 0.3 ms; the rest is numpy), up to 3 ms on
busier cores, so a mesh with half of its 100,000 points hidden takes half a minute to two minutes.
"""

from __future__ import annotations

import numpy as np

from nbvtai.config import ActionConfig, CollisionConfig
from nbvtai.geometry.mesh import Mesh
from nbvtai.geometry.sampling import WORKSPACE_HI_M, raycasting_scene, triangle_areas

VISIBILITY_RAYS = 1024
"""Directions tried from each ground-truth point (the default of ``PreprocessParams.visibility_rays``)."""
CLEARANCE_M = CollisionConfig.drone_radius_m
"""How far a pose keeps from the building and the ground: the drone's radius in metres."""
POSE_LO_M = (ActionConfig.x_m[0], ActionConfig.y_m[0], max(ActionConfig.z_m[0], CLEARANCE_M))
"""Low corner of the poses in metres (the default action bounds, at least the drone radius above the ground)."""
POSE_HI_M = WORKSPACE_HI_M
"""High corner of the poses in metres (the default action bounds)."""
SELF_HIT_FRACTION = 0.01
"""Where a ray starts from its point, as a fraction of the point spacing sqrt(area / points)."""
_FIRST_ROUND = 4
"""Directions per point in the first round; each later round doubles it."""
_REFINE_RAYS = 64
"""Directions per point in each cone searched about a hidden point's farthest-reaching ray."""
_REFINE_STEPS = 3
"""Cones searched in turn about a hidden point's farthest-reaching ray (a hill climb towards an opening)."""
_RAYS_PER_CAST = 1 << 21
"""Rays handed to Open3D at once (bounds the memory of a round: a few hundred MB)."""


def fibonacci_directions(count: int) -> np.ndarray:
    """(count, 3) float64 unit vectors spread evenly over the sphere (a Fibonacci spiral)."""
    if count < 1:
        raise ValueError(f"the visibility test needs at least one direction, got {count}")
    i = np.arange(count) + 0.5
    z = 1.0 - 2.0 * i / count
    azimuth = np.pi * (1.0 + np.sqrt(5.0)) * i
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(azimuth), r * np.sin(azimuth), z], axis=1)


def covering_radius(count: int) -> float:
    """The largest angle (radians) between any direction and the nearest of :func:`fibonacci_directions`'s
    ``count``: about 2.7 / sqrt(count), measured (4.8 degrees for 1024)."""
    return 2.7 / np.sqrt(count)


def fibonacci_cap(count: int, half_angle: float) -> np.ndarray:
    """(count, 3) float64 unit vectors spread evenly over the cap within ``half_angle`` (radians) of +z."""
    i = np.arange(count) + 0.5
    z = 1.0 - (1.0 - np.cos(half_angle)) * i / count
    azimuth = np.pi * (1.0 + np.sqrt(5.0)) * i
    r = np.sqrt(np.maximum(0.0, 1.0 - z * z))
    return np.stack([r * np.cos(azimuth), r * np.sin(azimuth), z], axis=1)


def frames_about(axes: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(n, 3, 3) float64 orthonormal frames whose rows are (u, v, axis), turned at random about each axis (n, 3),
    so that ``cap @ frames`` carries directions about +z to directions about each axis."""
    axis = np.asarray(axes, np.float64)
    axis = axis / np.linalg.norm(axis, axis=1, keepdims=True)
    u = np.cross(axis, rng.normal(size=axis.shape))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return np.stack([u, np.cross(axis, u), axis], axis=1)


def random_rotations(count: int, rng: np.random.Generator) -> np.ndarray:
    """(count, 3, 3) float64 rotation matrices, uniform over the rotations (from random unit quaternions)."""
    q = rng.normal(size=(count, 4))
    w, x, y, z = (q / np.linalg.norm(q, axis=1, keepdims=True)).T
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=1),
        ],
        axis=1,
    )


def box_surface(lo_m, hi_m) -> tuple[np.ndarray, np.ndarray]:
    """The surface of the axis-aligned box between the corners ``lo_m`` and ``hi_m`` (metres): (8, 3) float32
    vertices and (12, 3) uint32 triangles."""
    lo, hi = np.asarray(lo_m, np.float32), np.asarray(hi_m, np.float32)
    vertices = np.array([[(lo, hi)[(c >> a) & 1][a] for a in range(3)] for c in range(8)], np.float32)
    # Corner c has bit a set where its coordinate a is the high one; two triangles per face.
    quads = [(0, 2, 6, 4), (1, 5, 7, 3), (0, 4, 5, 1), (2, 3, 7, 6), (0, 1, 3, 2), (4, 6, 7, 5)]
    triangles = np.array([t for a, b, c, e in quads for t in ((a, b, c), (a, c, e))], np.uint32)
    return vertices, triangles


def seen_from_poses(
    mesh: Mesh,
    points: np.ndarray,
    rays: int = VISIBILITY_RAYS,
    seed: int = 0,
    pose_lo_m: tuple[float, float, float] = POSE_LO_M,
    pose_hi_m: tuple[float, float, float] = POSE_HI_M,
    clearance_m: float = CLEARANCE_M,
) -> np.ndarray:
    """(N,) bool: which of the points (N, 3) metres, sampled on ``mesh``, a pose sees (see the module docstring).

    Args:
        mesh: the scene's whole mesh (every triangle blocks a line of sight, ground faces included).
        points: the ground-truth points on its surface, metres.
        rays: directions tried from each point.
        seed: seed of the points' random rotations.
        pose_lo_m, pose_hi_m: the corners of the workspace the poses lie in, metres.
        clearance_m: how far the poses keep from the building's bounding box, metres.
    """
    import open3d as o3d

    points = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    seen = np.zeros(len(points), dtype=bool)
    if len(points) == 0:
        return seen

    scene = raycasting_scene(mesh)
    bounds = mesh.bounds()
    # The grown box joins the scene: a ray whose first hit is the box has reached a pose unblocked.
    box_vertices, box_triangles = box_surface(bounds[0] - clearance_m, bounds[1] + clearance_m)
    box_id = scene.add_triangles(o3d.core.Tensor(box_vertices), o3d.core.Tensor(box_triangles))
    pose_lo, pose_hi = np.float32(pose_lo_m) - 1e-4, np.float32(pose_hi_m) + 1e-4  # float32 rounding at the faces
    offset_m = np.float32(SELF_HIT_FRACTION * np.sqrt(float(triangle_areas(mesh).sum()) / len(points)))
    rng = np.random.default_rng(seed)

    def probe(todo: np.ndarray, frames: np.ndarray, local: np.ndarray):
        """Cast from each point ``todo[n]`` the directions ``local @ frames[n]`` ((k, 3) unit vectors turned by
        the point's (3, 3) frame), a chunk of points at a time. Returns, per point of ``todo``: whether a ray
        reached a pose, and the reach (metres) and direction of its farthest-reaching ray."""
        found = np.zeros(len(todo), dtype=bool)
        longest_m = np.zeros(len(todo), dtype=np.float32)
        longest = np.zeros((len(todo), 3), dtype=np.float32)
        step = max(1, _RAYS_PER_CAST // len(local))
        for first in range(0, len(todo), step):
            rows = slice(first, first + step)
            chunk = todo[rows]
            # Each ray is (origin, direction), built in place: the arrays are large and their last axis short.
            rays = np.empty((len(chunk), len(local), 6), np.float32)
            d = rays[..., 3:]
            np.matmul(local, frames[rows], out=d)
            np.multiply(d, offset_m, out=rays[..., :3])
            rays[..., :3] += points[chunk][:, None, :]
            hits = scene.cast_rays(o3d.core.Tensor(rays.reshape(-1, 6)))
            t_hit = hits["t_hit"].numpy().reshape(rays.shape[:2])
            on_box = hits["geometry_ids"].numpy().reshape(t_hit.shape) == box_id
            # The box encloses every point, so every ray hits something; where a ray meets the box first, the
            # hit is a pose when it lies in the workspace and no lower than the drone's clearance.
            n, k = np.nonzero(on_box)
            pose = rays[n, k, :3] + t_hit[n, k, None] * rays[n, k, 3:]
            at_pose = np.all((pose >= pose_lo) & (pose <= pose_hi), axis=1)
            found[rows] = np.bincount(n[at_pose], minlength=len(chunk)) > 0
            # A ray's reach: how far it gets before a hit or before it sinks below the poses (a ray down to
            # the ground under the building is long, but leads to no pose); none for a ray that hits a face
            # from behind, which ran inside the solid (for outward-facing triangles; the choice of the cones
            # searched alone rests on it).
            dz = rays[..., 5]
            with np.errstate(divide="ignore", invalid="ignore"):
                to_floor = np.where(dz < 0, (pose_lo[2] - rays[..., 2]) / dz, np.inf)
            normals = hits["primitive_normals"].numpy().reshape(d.shape)
            inside = ~on_box & (np.einsum("nkj,nkj->nk", normals, d) > 0)
            reach = np.where(inside, 0.0, np.minimum(t_hit, to_floor))
            best = reach.argmax(axis=1)
            longest_m[rows] = reach[np.arange(len(best)), best]
            longest[rows] = d[np.arange(len(best)), best]
        return found, longest_m, longest

    # Float32 throughout: the arrays of a round are large, and Open3D casts in float32 anyway.
    directions = fibonacci_directions(rays)[rng.permutation(rays)].astype(np.float32)  # every prefix spread out
    rotations = random_rotations(len(points), rng).astype(np.float32)
    todo = np.arange(len(points))
    longest_m, longest = np.full(len(todo), -1.0, np.float32), np.zeros((len(todo), 3), np.float32)
    start, size = 0, _FIRST_ROUND
    while len(todo) and start < rays:
        batch = directions[start : start + size]
        found, round_m, round_longest = probe(todo, rotations[todo].mT, batch)
        longer = round_m > longest_m
        longest_m[longer], longest[longer] = round_m[longer], round_longest[longer]
        seen[todo[found]] = True
        todo, longest_m, longest = todo[~found], longest_m[~found], longest[~found]
        start += size
        size *= 2
    # A point seen only through a narrow opening (a slot between two parts) has its farthest-reaching ray
    # pointing near the opening: search a cone about it (as wide as the gaps between the directions), then
    # one about the farthest-reaching ray of that cone, and so on.
    cap = fibonacci_cap(_REFINE_RAYS, 2.0 * covering_radius(rays)).astype(np.float32)
    for _ in range(_REFINE_STEPS):
        if not len(todo):
            break
        found, _, longest = probe(todo, frames_about(longest, rng).astype(np.float32), cap)
        seen[todo[found]] = True
        todo, longest = todo[~found], longest[~found]
    return seen
