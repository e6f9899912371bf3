"""Procedural textures of the houses' materials (brick, siding, roof tiles, window glass) and planar UVs in metres.

The images are small and deterministic (:data:`TEXTURE_SIZE_PX` square, one image per
:data:`TEXTURE_REPEAT_M` of surface, repeated), so that walls and roofs carry edges in the grayscale
views instead of flat albedo. A textured triangle's colour is its palette albedo (gray) times the texel
(docs/design.md, "Colour"); the images' mean luma is about 0.8, so a textured house reads a little
darker than its palette alone. Trim and doors stay untextured.
"""

from __future__ import annotations

import numpy as np

from nbvtai.geometry.mesh import NO_TEXTURE, Mesh

HOUSE_TEXTURE_VERSION = 1
"""Version of the houses' textures and UVs; part of a :class:`BuildingSpec` (and so of a house scene's input hash)."""
TEXTURE_SIZE_PX = 64
"""Side of every material image in pixels."""
TEXTURE_REPEAT_M = 2.0
"""Metres of surface one image covers along each axis before it repeats (32 pixels a metre). Lookups are
nearest-texel without mipmaps, so lines much thinner than a view's pixel footprint alias; the patterns
keep their lines at least 2 pixels (6 cm) wide."""
WALL_KINDS = ("brick", "siding")
"""The wall textures a house draws from (one per house)."""


def _rows_cols() -> tuple[np.ndarray, np.ndarray]:
    return np.meshgrid(np.arange(TEXTURE_SIZE_PX), np.arange(TEXTURE_SIZE_PX), indexing="ij")


def _image(rgb: np.ndarray) -> np.ndarray:
    return np.clip(np.round(rgb), 0, 255).astype(np.uint8)


def brick() -> np.ndarray:
    """Running-bond brick: 8 courses of 25 cm, bricks 50 cm long offset half a brick, light mortar 2 pixels wide."""
    rows, cols = _rows_cols()
    course = rows // 8
    shifted = cols + 8 * (course % 2)
    brick_id = course * 4 + (shifted // 16) % 4
    # Each brick a slightly different shade (a fixed draw, the same image for every house).
    shade = np.random.default_rng(1).uniform(0.85, 1.1, size=32)[brick_id]
    rgb = np.stack([235 * shade, 150 * shade, 120 * shade], axis=-1)
    mortar = (rows % 8 >= 6) | (shifted % 16 >= 14)
    rgb[mortar] = (245, 240, 230)
    return _image(rgb)


def siding() -> np.ndarray:
    """Horizontal boards 50 cm tall, lit from above, with a 2-pixel shadow line under each board."""
    rows, _ = _rows_cols()
    within = rows % 16
    level = 250 - 3.0 * within
    rgb = np.stack([level, level, level * 0.96], axis=-1)
    rgb[within >= 14] = (140, 140, 135)
    return _image(rgb)


def roof_tiles() -> np.ndarray:
    """Tile rows 50 cm tall, tiles 50 cm wide staggered half a tile, dark 2-pixel gaps and a shade down each tile."""
    rows, cols = _rows_cols()
    row = rows // 16
    shifted = cols + 8 * (row % 2)
    within = rows % 16
    level = 1.05 - 0.02 * within
    rgb = np.stack([235 * level, 190 * level, 170 * level], axis=-1)
    gap = (within >= 14) | (shifted % 16 < 2)
    rgb[gap] = (70, 60, 55)
    return _image(rgb)


def window_glass() -> np.ndarray:
    """Bluish glass with two diagonal reflection bands."""
    rows, cols = _rows_cols()
    diagonal = (rows + cols) % TEXTURE_SIZE_PX
    band = ((diagonal >= 10) & (diagonal < 18)) | ((diagonal >= 26) & (diagonal < 30))
    rgb = np.stack([np.full(rows.shape, 170.0), np.full(rows.shape, 200.0), np.full(rows.shape, 235.0)], axis=-1)
    rgb[band] = (235, 245, 255)
    return _image(rgb)


def planar_uv(corners: np.ndarray, repeat_m: float = TEXTURE_REPEAT_M) -> np.ndarray:
    """(T, 3, 2) float32 UVs of triangles (T, 3, 3) in metres: one image per ``repeat_m`` in the face's plane.

    u runs along the face's horizontal direction z x n, v up the face (n x u: up a wall or a roof slope);
    a flat face (|n_z| close to 1) takes u along +x. Faces of one plane share the frame, so their UVs join.
    """
    corners = np.asarray(corners, dtype=np.float64)
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-30)
    along = np.cross(np.array([0.0, 0.0, 1.0]), normal)
    flat = np.linalg.norm(along, axis=1) < 1e-3
    along[flat] = (1.0, 0.0, 0.0)
    along /= np.linalg.norm(along, axis=1, keepdims=True)
    up = np.cross(normal, along)
    uv = np.stack([np.einsum("tkc,tc->tk", corners, along), np.einsum("tkc,tc->tk", corners, up)], axis=-1)
    return (uv / repeat_m).astype(np.float32)


def texture_house(mesh: Mesh, materials: np.ndarray, wall_kind: str) -> Mesh:
    """``mesh`` with textures by material: ``materials`` (T,) names each triangle's palette entry.

    Walls get ``wall_kind`` (one of :data:`WALL_KINDS`), roofs tiles, windows glass; the textures are
    in that order (index 0 is the wall's). The base colour is the gray albedo.
    """
    images = {"brick": brick, "siding": siding}
    if wall_kind not in images:
        raise ValueError(f"wall_kind: expected one of {WALL_KINDS}, got {wall_kind!r}")
    textures = [images[wall_kind](), roof_tiles(), window_glass()]
    texture_index = np.full(mesh.num_triangles, NO_TEXTURE, dtype=np.int32)
    for index, material in enumerate(("wall", "roof", "window")):
        texture_index[materials == material] = index
    mesh.color = np.repeat(np.asarray(mesh.albedo, dtype=np.float32)[:, None], 3, axis=1)
    mesh.uv = planar_uv(mesh.triangle_vertices())
    mesh.texture_index = texture_index
    mesh.textures = textures
    return mesh
