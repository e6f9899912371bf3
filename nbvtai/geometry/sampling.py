"""Ground truth of a scene, host side: surface points, their voxels, and an unsigned distance field.

- Points: Poisson-disk samples of the visible surface with Open3D (Yuksel 2015 sample elimination, the
  supplement's method), or a faster blue-noise sampler (uniform oversampling thinned on a voxel grid)
  that ``benchmarks/sampler.py`` checks against it.
- Visible surface: triangles resting on the ground (all corners at z = 0) and facing down can be seen by
  no camera above the ground; they are left out before sampling, so that coverage can reach 100 %.
- Voxels: unique integer keys ``floor((p - origin) / voxel_size)`` on the coverage lattice of
  :mod:`nbvtai.geometry.cells`, so that their count is the coverage tracker's denominator.
- Distance field: unsigned distance to the mesh at the cell centres ``origin + (index + 0.5) * cell``,
  as :class:`nbvtai.sim.collision.CollisionChecker` reads it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nbvtai.config import ActionConfig
from nbvtai.geometry.cells import DEFAULT_COVERAGE_ORIGIN_M, voxel_cells
from nbvtai.geometry.mesh import Mesh

SAMPLERS = ("poisson", "blue-noise")
"""Names of the ground-truth point samplers."""
WORKSPACE_LO_M = (ActionConfig.x_m[0], ActionConfig.y_m[0], 0.0)
"""Low corner of the action workspace in metres (ActionConfig's default bounds; z from the ground)."""
WORKSPACE_HI_M = (ActionConfig.x_m[1], ActionConfig.y_m[1], ActionConfig.z_m[1])
"""High corner of the action workspace in metres (ActionConfig's default bounds)."""


def triangle_areas(mesh: Mesh) -> np.ndarray:
    """(T,) float64 triangle areas in square metres."""
    corners = mesh.triangle_vertices().astype(np.float64)
    return 0.5 * np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)


def ground_face_mask(mesh: Mesh, tolerance_m: float = 1e-4) -> np.ndarray:
    """(T,) bool: triangles lying on the ground plane (every corner within ``tolerance_m`` of z = 0) and facing down.

    No camera above the ground sees them; counting them in the ground truth would cap the coverage ratio.
    """
    corners = mesh.triangle_vertices().astype(np.float64)
    normal_z = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])[:, 2]
    on_ground = np.all(np.abs(corners[:, :, 2]) <= tolerance_m, axis=1)
    return on_ground & (normal_z < 0.0)


def visible_surface(mesh: Mesh) -> tuple[Mesh, float]:
    """The mesh without its ground faces, and the fraction of the surface area left out (0 to 1)."""
    ground = ground_face_mask(mesh)
    areas = triangle_areas(mesh)
    total = float(areas.sum())
    left_out = float(areas[ground].sum() / total) if total > 0 else 0.0
    keep = ~ground
    visible = Mesh(
        vertices=mesh.vertices,
        triangles=mesh.triangles[keep],
        albedo=mesh.albedo[keep],
        name=mesh.name,
        source=mesh.source,
        info=dict(mesh.info),
    )
    return visible, left_out


def sample_uniform(mesh: Mesh, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` points uniformly distributed over the surface area, (count, 3) float64 metres."""
    areas = triangle_areas(mesh)
    if areas.sum() <= 0:
        raise ValueError(f"{mesh.name}: zero surface area, nothing to sample")
    face = rng.choice(len(areas), size=count, p=areas / areas.sum())
    corners = mesh.triangle_vertices().astype(np.float64)[face]
    # Uniform barycentric coordinates by reflecting the unit square's upper triangle (Turk 1990).
    r1, r2 = rng.random(count), rng.random(count)
    flip = r1 + r2 > 1.0
    r1[flip], r2[flip] = 1.0 - r1[flip], 1.0 - r2[flip]
    return corners[:, 0] + r1[:, None] * (corners[:, 1] - corners[:, 0]) + r2[:, None] * (corners[:, 2] - corners[:, 0])


def sample_poisson_disk(mesh: Mesh, count: int, seed: int = 0, init_factor: float = 5.0) -> np.ndarray:
    """Poisson-disk points with Open3D (Yuksel 2015 sample elimination), (count, 3) float32 metres.

    The initial uniform samples are drawn here with a seeded numpy Generator and handed to Open3D, so the
    result depends on ``seed`` only (Open3D's own sampler would use its global random state).
    """
    import open3d as o3d

    initial = sample_uniform(mesh, int(round(count * init_factor)), np.random.default_rng(seed))
    cloud = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(initial))
    # Open3D wants normals on the initial cloud only when it copies them; a mesh without normals is fine.
    points = mesh.to_open3d().sample_points_poisson_disk(count, pcl=cloud)
    return np.asarray(points.points, dtype=np.float32)


def sample_blue_noise(mesh: Mesh, count: int, seed: int = 0, oversample: float = 4.0) -> np.ndarray:
    """Fast blue-noise points: uniform oversampling thinned to one point per cell of a grid, (count, 3) float32.

    The cell size is searched so that just at least ``count`` cells are occupied; one random point per
    cell is kept, and the surplus is dropped at random. Points then keep a minimum spacing of roughly a
    cell, like Poisson-disk samples, at a small fraction of the cost of sample elimination.
    """
    rng = np.random.default_rng(seed)
    candidates = sample_uniform(mesh, int(round(count * oversample)), rng)
    candidates = candidates[rng.permutation(len(candidates))]
    area = float(triangle_areas(mesh).sum())
    # The thinning grid is rotated and shifted at random, so that its cells do not line up with the
    # coverage voxels (an aligned grid would put one point in nearly every voxel it touches).
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rotated = candidates @ q
    rotated -= rotated.min(axis=0)

    def thin(cell: float) -> np.ndarray:
        keys = np.floor(rotated / cell).astype(np.int64)
        span = keys.max(axis=0) + 1
        flat = (keys[:, 0] * span[1] + keys[:, 1]) * span[2] + keys[:, 2]
        _, first = np.unique(flat, return_index=True)
        return first

    # A plane cuts about 1.5 cells per cell-area on average, so sqrt(1.5 A / n) is a good first guess.
    lo, hi = 0.25 * np.sqrt(area / count), 3.0 * np.sqrt(area / count)
    best = thin(lo)
    for _ in range(14):
        mid = 0.5 * (lo + hi)
        kept = thin(mid)
        if len(kept) >= count:
            lo, best = mid, kept
        else:
            hi = mid
    if len(best) < count:  # too few candidates for this many points: top up with the remaining ones
        rest = np.setdiff1d(np.arange(len(candidates)), best)
        best = np.concatenate([best, rest[: count - len(best)]])
    chosen = rng.choice(best, size=count, replace=False)
    return candidates[np.sort(chosen)].astype(np.float32)


def sample_points(mesh: Mesh, count: int, sampler: str = "poisson", seed: int = 0) -> np.ndarray:
    """Ground-truth points of ``mesh`` with the named sampler ('poisson' or 'blue-noise'), (count, 3) float32."""
    if sampler == "poisson":
        return sample_poisson_disk(mesh, count, seed=seed)
    if sampler == "blue-noise":
        return sample_blue_noise(mesh, count, seed=seed)
    raise ValueError(f"sampler must be one of {', '.join(SAMPLERS)}, got {sampler!r}")


def voxelize(points: np.ndarray, voxel_size_m: float, origin_m=DEFAULT_COVERAGE_ORIGIN_M) -> np.ndarray:
    """Unique voxel keys of points: ``floor((p - origin) / voxel_size)``, (K, 3) int32, sorted lexicographically.

    The cells are :func:`nbvtai.geometry.cells.voxel_cells`'s, on the coverage lattice by default, so K
    equals the ground-truth voxel count of :class:`nbvtai.sim.coverage.CoverageTracker` at this voxel size.
    """
    if voxel_size_m <= 0:
        raise ValueError(f"voxel_size_m must be positive, got {voxel_size_m}")
    return np.unique(voxel_cells(points, origin_m, voxel_size_m), axis=0).astype(np.int32)


def raycasting_scene(mesh: Mesh):
    """An Open3D ``RaycastingScene`` (CPU ray casting and distance queries) holding the mesh's triangles."""
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(
        o3d.core.Tensor(np.ascontiguousarray(mesh.vertices, dtype=np.float32)),
        o3d.core.Tensor(np.ascontiguousarray(mesh.triangles, dtype=np.uint32)),
    )
    return scene


@dataclass
class DistanceField:
    """Unsigned distance to the mesh in metres, sampled at cell centres ``origin + (index + 0.5) * cell_m``."""

    values: np.ndarray
    """(X, Y, Z) distances in metres (float32 in memory; stored as float16)."""
    origin: np.ndarray
    """(3,) float32 low corner of the grid in metres."""
    cell_m: float
    """Edge of a cell in metres."""


def distance_field_grid(
    cell_m: float = 0.25,
    margin_m: float = 1.0,
    lo_m: tuple[float, float, float] = WORKSPACE_LO_M,
    hi_m: tuple[float, float, float] = WORKSPACE_HI_M,
) -> tuple[np.ndarray, tuple[int, int, int]]:
    """Origin and shape of a distance-field grid over the workspace plus ``margin_m`` on every side."""
    lo = np.asarray(lo_m, dtype=np.float64) - margin_m
    hi = np.asarray(hi_m, dtype=np.float64) + margin_m
    shape = tuple(int(n) for n in np.ceil((hi - lo) / cell_m - 1e-9))
    return lo.astype(np.float32), shape  # type: ignore[return-value]


def distance_field(
    mesh: Mesh,
    cell_m: float = 0.25,
    margin_m: float = 1.0,
    lo_m: tuple[float, float, float] = WORKSPACE_LO_M,
    hi_m: tuple[float, float, float] = WORKSPACE_HI_M,
) -> DistanceField:
    """Unsigned distance field of ``mesh`` over the workspace with Open3D's RaycastingScene.

    Args:
        mesh: the scene's mesh (metres).
        cell_m: cell edge in metres (CollisionConfig.sdf_cell_m).
        margin_m: extra space around the workspace on every side, metres.
        lo_m, hi_m: the workspace corners in metres (the action bounds).
    """
    import open3d as o3d

    origin, shape = distance_field_grid(cell_m, margin_m, lo_m, hi_m)
    scene = raycasting_scene(mesh)
    axes = [origin[i] + (np.arange(shape[i], dtype=np.float32) + 0.5) * cell_m for i in range(3)]
    centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3).astype(np.float32)
    values = scene.compute_distance(o3d.core.Tensor(centres)).numpy().reshape(shape)
    return DistanceField(values=values.astype(np.float32), origin=origin, cell_m=float(cell_m))


def point_triangle_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """(N,) float64 exact distance from points (N, 3) to triangles (a, b, c), each (N, 3) (Ericson 2004, 5.1.5)."""
    p, a, b, c = (np.asarray(x, dtype=np.float64) for x in (points, a, b, c))
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v, w = vb / denom, vc / denom
        closest = a + ab * v[:, None] + ac * w[:, None]  # inside the face region
        t_ab = np.clip(d1 / (d1 - d3), 0, 1)
        on_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        closest = np.where(on_ab[:, None], a + ab * t_ab[:, None], closest)
        t_ac = np.clip(d2 / (d2 - d6), 0, 1)
        on_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        closest = np.where(on_ac[:, None], a + ac * t_ac[:, None], closest)
        t_bc = np.clip((d4 - d3) / ((d4 - d3) + (d5 - d6)), 0, 1)
        on_bc = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
        closest = np.where(on_bc[:, None], b + (c - b) * t_bc[:, None], closest)
    closest = np.where(((d1 <= 0) & (d2 <= 0))[:, None], a, closest)
    closest = np.where(((d3 >= 0) & (d4 <= d3))[:, None], b, closest)
    closest = np.where(((d6 >= 0) & (d5 <= d6))[:, None], c, closest)
    return np.linalg.norm(p - closest, axis=1)


def surface_distance(mesh: Mesh, points: np.ndarray, recheck_above_m: float = 1e-5) -> np.ndarray:
    """(N,) float64 unsigned distance in metres from each point to the mesh surface.

    Open3D computes the distance in float32 and can name the wrong closest triangle on long thin
    triangles (errors of a few millimetres); every point farther than ``recheck_above_m`` is therefore
    measured again exactly, in float64, against all triangles.
    """
    import open3d as o3d

    scene = raycasting_scene(mesh)
    points = np.asarray(points, dtype=np.float32).reshape(-1, 3)
    distance = scene.compute_distance(o3d.core.Tensor(points)).numpy().astype(np.float64)
    corners = mesh.triangle_vertices().astype(np.float64)
    for index in np.flatnonzero(distance > recheck_above_m):
        query = np.broadcast_to(points[index].astype(np.float64), (len(corners), 3))
        distance[index] = point_triangle_distance(query, corners[:, 0], corners[:, 1], corners[:, 2]).min()
    return distance
