"""Host-side triangle meshes: loading (Open3D), cleaning, up-axis conversion and rescaling.

A :class:`Mesh` is plain numpy: float32 vertices in metres, int32 triangles, and a per-triangle
grayscale albedo in [0, 1] that the renderer shades. Everything else in nbvtai (BVH, scene bank,
Poisson sampling) starts from it.

Colour (docs/design.md, "Colour"): a mesh may also carry a per-triangle base colour RGB and, for
UV-textured files (OBJ + MTL, GLB/GLTF), per-corner texture coordinates with a texture index per
triangle and the texture images. A triangle's colour is its base colour times its texel (1 without a
texture); its gray is the Rec. 709 luma of that colour (:data:`LUMA_WEIGHTS`). The grayscale albedo
of an untextured triangle is that luma, so a mesh without colours is the case R = G = B = albedo.
"""

from __future__ import annotations

import dataclasses
import hashlib
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from nbvtai.files import write_npz_atomically

MESH_SUFFIXES = (".obj", ".ply", ".stl", ".off", ".glb", ".gltf", ".npz")
DEFAULT_ALBEDO = 0.7
"""Albedo of meshes without colours (a light grey)."""
LUMA_WEIGHTS = (0.2126, 0.7152, 0.0722)
"""Gray from linear RGB: the Rec. 709 (ITU-R BT.709) luma weights of R, G and B, the one definition."""
NO_TEXTURE = -1
"""``Mesh.texture_index`` of a triangle without a texture."""
BUILDING_SIZE_M = (15.0, 15.0, 8.0)
"""Target box of the supplement's rescaling (x, y, z extent in metres)."""
MAX_TRIANGLES = 10_000_000
"""The most triangles :func:`load_mesh` takes from a file. Preprocessing a mesh peaks at under
:data:`PEAK_BYTES_PER_TRIANGLE` bytes of memory per triangle, so this bounds a scene at about 6 GB; a larger file
is refused, before it is read where its header gives the count (binary STL, PLY)."""
PEAK_BYTES_PER_TRIANGLE = 600
"""Peak resident memory of one scene of ``nbv preprocess`` per triangle of its mesh file, bytes, rounded up: a
height field as binary PLY with the default parameters peaked at 0.50 GB for 1 M triangles and 2.0 GB for 5 M
(the interpreter and its libraries included; the mesh's arrays, Open3D's copy, the cleaning's sorts, the Poisson-disk
sampler and the distance field's BVH)."""


class MeshError(ValueError):
    """A mesh file that cannot be used; the message is one line naming the file and the reason."""


@dataclass
class Mesh:
    """A triangle mesh in metres with a grayscale albedo per triangle."""

    vertices: np.ndarray
    """(V, 3) float32 vertex positions in metres."""
    triangles: np.ndarray
    """(T, 3) int32 vertex indices, counter-clockwise seen from outside where the source says so."""
    albedo: np.ndarray
    """(T,) float32 grayscale albedo in [0, 1]."""
    name: str = ""
    """Scene name (the file stem by default)."""
    source: str = ""
    """Path of the file the mesh came from, or a description of its generator."""
    info: dict = field(default_factory=dict)
    """What loading and normalising did: dropped faces, up axis, scale factor, offset."""
    color: np.ndarray | None = None
    """(T, 3) float32 base colour RGB in [0, 1] per triangle; None: gray, R = G = B = ``albedo``."""
    uv: np.ndarray | None = None
    """(T, 3, 2) float32 texture coordinates of every triangle's corners, or None without textures.
    OpenGL convention, as Open3D reads OBJ and glTF alike: (0, 0) is the image's bottom-left corner, v
    points up the image; the image repeats outside [0, 1]."""
    texture_index: np.ndarray | None = None
    """(T,) int32 index into ``textures`` per triangle, :data:`NO_TEXTURE` for none; None without textures."""
    textures: list[np.ndarray] = field(default_factory=list)
    """Texture images, each (H, W, 3) uint8 RGB with row 0 the top of the image."""

    @property
    def num_triangles(self) -> int:
        return int(self.triangles.shape[0])

    @property
    def is_textured(self) -> bool:
        """Whether some triangle samples a texture."""
        return self.texture_index is not None and bool(np.any(self.texture_index != NO_TEXTURE))

    def base_rgb(self) -> np.ndarray:
        """(T, 3) float32 base colour of every triangle in [0, 1] (the albedo in all three channels when gray)."""
        if self.color is not None:
            return np.asarray(self.color, dtype=np.float32)
        return np.repeat(np.asarray(self.albedo, dtype=np.float32).reshape(-1, 1), 3, axis=1)

    def _colour_arrays(self) -> dict[str, np.ndarray]:
        """The optional colour arrays as mesh.npz stores them; empty for a gray, untextured mesh.

        The images are stored flat, one after the other (``texture_texels``), with their (H, W) in
        ``texture_shapes``: an npz holds no ragged list without pickle.
        """
        arrays: dict[str, np.ndarray] = {}
        if self.color is not None:
            arrays["color"] = np.asarray(self.color, dtype=np.float32)
        if self.texture_index is not None and self.uv is not None:
            arrays["uv"] = np.asarray(self.uv, dtype=np.float32)
            arrays["texture_index"] = np.asarray(self.texture_index, dtype=np.int32)
            arrays["texture_shapes"] = np.array([t.shape[:2] for t in self.textures], dtype=np.int32).reshape(-1, 2)
            arrays["texture_texels"] = (
                np.concatenate([np.asarray(t, dtype=np.uint8).reshape(-1) for t in self.textures])
                if self.textures
                else np.zeros(0, dtype=np.uint8)
            )
        return arrays

    def bounds(self) -> np.ndarray:
        """(2, 3) float64: the min and max corner of the vertices that triangles use, metres."""
        used = self.vertices[np.unique(self.triangles)] if self.num_triangles else self.vertices
        return np.stack([used.min(axis=0), used.max(axis=0)]).astype(np.float64)

    def triangle_vertices(self) -> np.ndarray:
        """(T, 3, 3) float32 corner positions of every triangle."""
        return self.vertices[self.triangles]

    def content_hash(self) -> str:
        """SHA-256 of vertices, triangles, albedo and the colour arrays: equal meshes give equal hashes.

        A gray, untextured mesh hashes its first three arrays alone, as before colours existed.
        """
        digest = hashlib.sha256()
        for array in (self.vertices, self.triangles, self.albedo):
            digest.update(np.ascontiguousarray(array).tobytes())
        for name, array in self._colour_arrays().items():
            digest.update(name.encode())
            digest.update(np.ascontiguousarray(array).tobytes())
        return digest.hexdigest()

    def to_open3d(self):
        """An ``open3d.geometry.TriangleMesh`` with the same vertices and triangles (float64)."""
        import open3d as o3d

        mesh = o3d.geometry.TriangleMesh(
            o3d.utility.Vector3dVector(self.vertices.astype(np.float64)),
            o3d.utility.Vector3iVector(self.triangles.astype(np.int32)),
        )
        return mesh

    def save(self, path: str | Path) -> None:
        """Write the compact binary form (``.npz``) atomically (:func:`nbvtai.files.write_npz_atomically`)."""
        arrays = {
            "vertices": self.vertices.astype(np.float32),
            "triangles": self.triangles.astype(np.int32),
            "albedo": self.albedo.astype(np.float32),
            "name": np.array(self.name),
            "source": np.array(self.source),
            **self._colour_arrays(),
        }
        write_npz_atomically(path, arrays)


def clean(mesh: Mesh) -> Mesh:
    """Drop faces with non-finite vertices, repeated or out-of-range indices, zero area, and duplicates.

    Unused vertices are removed and the indices compacted; per-triangle colours, UVs and texture
    indices follow the triangles kept. ``mesh.info`` counts what was dropped.
    """
    vertices = np.asarray(mesh.vertices, dtype=np.float32)
    triangles = np.asarray(mesh.triangles, dtype=np.int64).reshape(-1, 3)
    albedo = np.asarray(mesh.albedo, dtype=np.float32).reshape(-1)
    if albedo.shape[0] != triangles.shape[0]:
        albedo = np.full(triangles.shape[0], DEFAULT_ALBEDO, dtype=np.float32)
    total = triangles.shape[0]
    kept = np.arange(total)  # original index of every triangle still in
    keep = np.all((triangles >= 0) & (triangles < len(vertices)), axis=1)
    triangles, kept = triangles[keep], kept[keep]
    finite_vertex = np.all(np.isfinite(vertices), axis=1)
    keep = finite_vertex[triangles].all(axis=1)
    dropped_nonfinite = int((~keep).sum())
    triangles, kept = triangles[keep], kept[keep]
    corners = vertices[triangles].astype(np.float64)
    area2 = np.linalg.norm(np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1)
    t0, t1, t2 = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    repeated = (t0 == t1) | (t1 == t2) | (t0 == t2)
    keep = ~repeated & (area2 > 1e-12)
    dropped_degenerate = int((~keep).sum())
    triangles, kept = triangles[keep], kept[keep]
    # Duplicates: the same three vertex positions in any order (OBJ exports often repeat faces).
    if len(triangles):
        _, canonical = np.unique(vertices, axis=0, return_inverse=True)
        keys = np.sort(canonical.reshape(-1)[triangles], axis=1)
        _, first = np.unique(keys, axis=0, return_index=True)
        first = np.sort(first)
    else:
        first = np.zeros(0, dtype=np.int64)
    dropped_duplicate = int(len(triangles) - len(first))
    triangles, kept = triangles[first], kept[first]
    used, inverse = np.unique(triangles, return_inverse=True)
    info = dict(mesh.info)
    info.update(
        triangles_in=int(total),
        dropped_nonfinite=dropped_nonfinite,
        dropped_degenerate=dropped_degenerate,
        dropped_duplicate=dropped_duplicate,
    )
    textured = mesh.texture_index is not None and mesh.uv is not None
    return Mesh(
        vertices=vertices[used],
        triangles=inverse.reshape(-1, 3).astype(np.int32),
        albedo=np.clip(albedo[kept], 0.0, 1.0),
        name=mesh.name,
        source=mesh.source,
        info=info,
        color=None if mesh.color is None else np.clip(np.asarray(mesh.color, np.float32)[kept], 0.0, 1.0),
        uv=np.asarray(mesh.uv, np.float32)[kept] if textured else None,
        texture_index=np.asarray(mesh.texture_index, np.int32)[kept] if textured else None,
        textures=list(mesh.textures) if textured else [],
    )


def convert_up_axis(vertices: np.ndarray, up_axis: str) -> np.ndarray:
    """Rotate vertices so that ``up_axis`` ('x', 'y' or 'z') becomes +z (a rotation: handedness is kept).

    y-up maps (x, y, z) to (x, -z, y); x-up maps (x, y, z) to (y, z, x).
    """
    v = np.asarray(vertices)
    if up_axis == "z":
        return v.copy()
    if up_axis == "y":
        return np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1)
    if up_axis == "x":
        return np.stack([v[:, 1], v[:, 2], v[:, 0]], axis=1)
    raise ValueError(f"up_axis must be 'x', 'y' or 'z', got {up_axis!r}")


def normalize(mesh: Mesh, up_axis: str = "z", size: tuple[float, float, float] = BUILDING_SIZE_M) -> Mesh:
    """Up axis to +z, then scale uniformly to fit ``size`` (metres) and touch it; footprint centred, base at z = 0.

    Raises:
        MeshError: the mesh has zero extent (all vertices in one point) or no triangles.
    """
    if mesh.num_triangles == 0:
        raise MeshError(f"{mesh.source or mesh.name}: no triangles left after cleaning")
    vertices = convert_up_axis(mesh.vertices.astype(np.float64), up_axis)
    used = vertices[np.unique(mesh.triangles)]
    lo, hi = used.min(axis=0), used.max(axis=0)
    extent = hi - lo
    target = np.asarray(size, dtype=np.float64)
    if not np.all(np.isfinite(extent)) or extent.max() <= 0.0:
        raise MeshError(f"{mesh.source or mesh.name}: zero extent (all vertices coincide)")
    with np.errstate(divide="ignore"):
        ratios = np.where(extent > 0.0, target / np.maximum(extent, 1e-300), np.inf)
    scale = float(ratios.min())
    offset = -np.array([(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, lo[2]]) * scale
    out = vertices * scale + offset
    info = dict(mesh.info)
    info.update(up_axis=up_axis, scale=scale, offset_m=offset.tolist(), size_m=list(map(float, size)))
    return dataclasses.replace(
        mesh, vertices=out.astype(np.float32), triangles=mesh.triangles.copy(), albedo=mesh.albedo.copy(), info=info
    )


_normalize = normalize  # load_mesh's flag of the same name shadows the function


def luma(rgb: np.ndarray) -> np.ndarray:
    """Gray of RGB values (last axis R, G, B; a fourth channel is ignored), float32: :data:`LUMA_WEIGHTS`."""
    rgb = np.asarray(rgb, dtype=np.float64)[..., :3]
    red, green, blue = LUMA_WEIGHTS
    return (red * rgb[..., 0] + green * rgb[..., 1] + blue * rgb[..., 2]).astype(np.float32)


def _texture_image(image) -> np.ndarray:
    """An Open3D image as (H, W, 3) uint8 RGB: gray replicated, alpha dropped, 16 bits scaled to 8."""
    pixels = np.asarray(image)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    pixels = pixels[:, :, :3] if pixels.shape[2] >= 3 else np.repeat(pixels[:, :, :1], 3, axis=2)
    if pixels.dtype == np.uint16:
        pixels = pixels // 257
    elif pixels.dtype != np.uint8:
        pixels = np.clip(np.round(pixels.astype(np.float64) * 255.0), 0, 255)
    return np.ascontiguousarray(pixels, dtype=np.uint8)


def _from_open3d_mesh(o3d_mesh, base_rgb: np.ndarray | None, texture: np.ndarray | None) -> dict:
    """One Open3D sub-mesh as per-triangle arrays; ``base_rgb`` its material colour, ``texture`` its image.

    Vertex colours win over the material colour. A textured triangle's base colour is the material's
    (white by default: the texture alone); an untextured one without colours gets :data:`DEFAULT_ALBEDO`.
    """
    vertices = np.asarray(o3d_mesh.vertices, dtype=np.float64)
    triangles = np.asarray(o3d_mesh.triangles, dtype=np.int64).reshape(-1, 3)
    uvs = np.asarray(o3d_mesh.triangle_uvs, dtype=np.float32)
    textured = texture is not None and len(triangles) > 0 and uvs.shape == (3 * len(triangles), 2)
    if o3d_mesh.has_vertex_colors() and len(o3d_mesh.vertex_colors) == len(vertices):
        vertex_rgb = np.asarray(o3d_mesh.vertex_colors, dtype=np.float64)
        # The gray of each vertex, then the triangle's mean: the albedo as before colours were kept.
        albedo = luma(vertex_rgb)[triangles].mean(axis=1) if len(triangles) else np.zeros(0, np.float32)
        color = vertex_rgb[triangles].mean(axis=1) if len(triangles) else np.zeros((0, 3))
    else:
        if base_rgb is None:
            base_rgb = np.ones(3) if textured else np.full(3, DEFAULT_ALBEDO)
        gray = DEFAULT_ALBEDO if np.all(base_rgb == DEFAULT_ALBEDO) else luma(base_rgb)
        albedo = np.full(len(triangles), gray, dtype=np.float32)
        color = np.tile(np.asarray(base_rgb, dtype=np.float64), (len(triangles), 1))
    part = {
        "vertices": vertices,
        "triangles": triangles,
        "albedo": albedo.astype(np.float32),
        "color": color.astype(np.float32),
        "uv": None,
        "texture": None,
    }
    if textured:
        part["uv"] = uvs.reshape(-1, 3, 2)
        part["texture"] = texture
        # The gray albedo of a textured triangle: its base colour times the image's mean colour.
        part["albedo"] = luma(color * (texture.reshape(-1, 3).mean(axis=0) / 255.0)).astype(np.float32)
    return part


def _read_file(path: Path) -> Mesh:
    import open3d as o3d

    suffix = path.suffix.lower()
    parts: list[dict] = []
    if suffix in (".glb", ".gltf", ".obj"):
        # The model reader keeps sub-meshes apart with their materials, so base colours and texture
        # images survive; its UVs follow the OpenGL convention for OBJ and glTF alike (v up).
        model = o3d.io.read_triangle_model(str(path), print_progress=False)
        for info in model.meshes:
            base, texture = None, None
            if 0 <= info.material_idx < len(model.materials):
                material = model.materials[info.material_idx]
                color = np.asarray(material.base_color, dtype=np.float64)
                if material.albedo_img is not None and np.asarray(material.albedo_img).size:
                    texture = _texture_image(material.albedo_img)
                    base = color[:3] if color.shape[0] >= 3 else None
                elif color.shape[0] >= 3 and not np.allclose(color[:3], 1.0):
                    base = color[:3]
            parts.append(_from_open3d_mesh(info.mesh, base, texture))
    if not parts or sum(len(p["triangles"]) for p in parts) == 0:
        o3d_mesh = o3d.io.read_triangle_mesh(str(path), enable_post_processing=False)
        parts = [_from_open3d_mesh(o3d_mesh, None, None)]
    offset, textures = 0, []
    texture_index, uv = [], []
    for part in parts:
        part["triangles"] = part["triangles"] + offset
        offset += len(part["vertices"])
        count = len(part["triangles"])
        if part["texture"] is None:
            texture_index.append(np.full(count, NO_TEXTURE, dtype=np.int32))
            uv.append(np.zeros((count, 3, 2), dtype=np.float32))
        else:
            texture_index.append(np.full(count, len(textures), dtype=np.int32))
            uv.append(part["uv"])
            textures.append(part["texture"])

    def joined(key):
        return np.concatenate([part[key] for part in parts])

    return Mesh(
        joined("vertices"),
        joined("triangles"),
        joined("albedo"),
        color=joined("color"),
        uv=np.concatenate(uv) if textures else None,
        texture_index=np.concatenate(texture_index) if textures else None,
        textures=textures,
    )


def _read_npz(path: Path) -> Mesh:
    """nbvtai's mesh.npz (:meth:`Mesh.save`); the colour arrays are optional (files written before them lack them)."""
    with np.load(path, allow_pickle=False) as data:
        mesh = Mesh(data["vertices"], data["triangles"], data["albedo"])
        if "color" in data:
            mesh.color = data["color"]
        if "texture_index" in data:
            mesh.uv, mesh.texture_index = data["uv"], data["texture_index"]
            texels, start = data["texture_texels"], 0
            for height, width in data["texture_shapes"]:
                size = int(height) * int(width) * 3
                mesh.textures.append(texels[start : start + size].reshape(int(height), int(width), 3))
                start += size
    return mesh


_GLB_MAGIC = b"glTF"
_STL_HEADER_BYTES, _STL_TRIANGLE_BYTES = 84, 50
"""A binary STL: an 80-byte header and a uint32 triangle count, then 50 bytes per triangle."""
_PLY_HEADER_LIMIT = 1 << 16
"""Bytes searched for a PLY's ``end_header`` (its header is text before the data)."""


def _check_triangle_count(path: Path, count: int, max_triangles: int, declared: bool) -> None:
    """Refuse a mesh of more than ``max_triangles`` triangles (``declared``: as its header says, before reading)."""
    if count > max_triangles:
        peak_gb = max_triangles * PEAK_BYTES_PER_TRIANGLE / 1e9
        raise MeshError(
            f"{path}: {count:,} triangles{' (its header)' if declared else ''}, more than the {max_triangles:,} "
            f"a mesh may have (MAX_TRIANGLES, about {peak_gb:.1f} GB of memory to preprocess); simplify it first"
        )


def _declared_triangles(path: Path) -> int:
    """The triangle count a binary STL's or a PLY's header gives (a PLY's faces: polygons give more), else 0."""
    suffix = path.suffix.lower()
    if suffix == ".ply":
        return _ply_counts(path).get("face", 0)
    if suffix == ".stl":
        with open(path, "rb") as handle:
            head = handle.read(_STL_HEADER_BYTES)
        if not head.lstrip().startswith(b"solid") and len(head) == _STL_HEADER_BYTES:
            return int.from_bytes(head[80:84], "little")
    return 0


def _check_not_truncated(path: Path, size: int) -> None:
    """Refuse an empty file, and a binary STL or GLB shorter than its own header says it is (``size`` in bytes).

    Their readers fail on such a file without saying why (or, for STL, read what is there).
    """
    if size == 0:
        raise MeshError(f"{path}: empty file")
    suffix = path.suffix.lower()
    with open(path, "rb") as handle:
        head = handle.read(_STL_HEADER_BYTES)
    if suffix == ".stl" and not head.lstrip().startswith(b"solid"):  # binary; an ASCII STL starts with 'solid'
        if size < _STL_HEADER_BYTES:
            raise MeshError(
                f"{path}: truncated binary STL ({size} bytes, shorter than its {_STL_HEADER_BYTES}-byte header)"
            )
        count = int.from_bytes(head[80:84], "little")
        expected = _STL_HEADER_BYTES + _STL_TRIANGLE_BYTES * count
        if size < expected:
            raise MeshError(
                f"{path}: truncated binary STL (its header gives {count} triangles, {expected} bytes; "
                f"the file has {size})"
            )
    if suffix == ".glb" and head[:4] == _GLB_MAGIC and len(head) >= 12:
        expected = int.from_bytes(head[8:12], "little")
        if size < expected:
            raise MeshError(f"{path}: truncated GLB (its header gives {expected} bytes; the file has {size})")


def _ply_counts(path: Path) -> dict[str, int]:
    """The element counts a PLY header declares (``{'vertex': V, 'face': F, ...}``); empty when it has none."""
    with open(path, "rb") as handle:
        head = handle.read(_PLY_HEADER_LIMIT)
    header = head.split(b"end_header", 1)[0].decode("ascii", errors="replace")
    counts = {}
    for line in header.splitlines():
        words = line.split()
        if len(words) == 3 and words[0] == "element" and words[2].isdigit():
            counts[words[1]] = int(words[2])
    return counts


def _check_ply_complete(path: Path, read: Mesh) -> None:
    """Refuse a PLY whose reader got fewer vertices or faces than its header declares (a truncated file: the
    reader keeps what it read and only prints a warning). Polygons become several triangles, never fewer."""
    counts = _ply_counts(path)
    vertices, faces = counts.get("vertex", 0), counts.get("face", 0)
    if len(read.vertices) < vertices or read.num_triangles < faces:
        raise MeshError(
            f"{path}: truncated PLY (its header gives {vertices} vertices and {faces} faces; "
            f"{len(read.vertices)} and {read.num_triangles} could be read)"
        )


def _check_face_indices(path: Path, read: Mesh) -> None:
    """Refuse a file whose faces use vertices it does not have: the file is broken, and its other faces are
    not to be trusted either (an OBJ reader refuses the whole file for one such face)."""
    triangles = np.asarray(read.triangles, dtype=np.int64).reshape(-1, 3)
    bad = np.flatnonzero(np.any((triangles < 0) | (triangles >= len(read.vertices)), axis=1))
    if len(bad):
        face = triangles[bad[0]]
        index = int(face[(face < 0) | (face >= len(read.vertices))][0])
        raise MeshError(
            f"{path}: {len(bad)} faces use vertices it does not have (face {int(bad[0]) + 1} uses vertex "
            f"{index + 1}, the file has {len(read.vertices)})"
        )


def _obj_index_error(path: Path) -> str | None:
    """The first face line of an OBJ whose vertex index is out of range, as 'line L: ...'; None when every face's
    indices are in range (OBJ indices start at 1 and refer to the vertices defined before; negative: from the last)."""
    vertices = 0
    with open(path, "rb") as handle:
        for number, line in enumerate(handle, start=1):
            if line.startswith(b"v "):
                vertices += 1
            elif line.startswith(b"f ") or line.startswith(b"f\t"):
                for corner in line.split()[1:]:
                    text = corner.split(b"/")[0]
                    try:
                        index = int(text)
                    except ValueError:
                        return f"line {number}: face corner {corner.decode(errors='replace')!r} is not a vertex index"
                    if index == 0 or index > vertices or -index > vertices:
                        return f"line {number}: face index {index} out of range ({vertices} vertices defined before it)"
    return None


_OBJ_MTLLIB = re.compile(rb"^mtllib[ \t]+(.+?)[ \t]*\r?$", re.M)
_MTL_ALBEDO_MAP = re.compile(rb"^[ \t]*map_Kd[ \t]+(.+?)[ \t]*\r?$", re.M)


def _obj_material_problems(path: Path) -> list[str]:
    """What an OBJ's materials lack, as one-line warnings: a material library (MTL) or a colour texture
    (``map_Kd``) that is missing or not a file; the mesh then loads without those colours.

    Raises:
        MeshError: a material library that is a directory (the OBJ reader fails on it, without saying why).
    """
    problems = []
    for match in _OBJ_MTLLIB.finditer(path.read_bytes()):
        name = match.group(1).decode(errors="replace")
        library = path.parent / name
        if library.is_dir():
            raise MeshError(f"{path}: its material library {name!r} is a directory, not a file")
        if not library.is_file():
            problems.append(f"{path}: material library {name!r} not found; loaded without its colours")
            continue
        for texture_match in _MTL_ALBEDO_MAP.finditer(library.read_bytes()):
            texture = texture_match.group(1).split()[-1].decode(errors="replace")  # options such as -s come first
            image = library.parent / texture
            if not image.is_file():
                what = "is a directory, not an image" if image.is_dir() else "not found"
                problems.append(f"{path}: texture {texture!r} of {name!r} {what}; loaded without it")
    return problems


FAR_FROM_ORIGIN = 1e6
"""Coordinates from which a mesh whose triangles all collapsed is said to be too far from the origin: float32 (the
readers' and nbvtai's precision) steps by 1/16 there, and by 64 at 1e9."""


def _all_degenerate_reason(path: Path, read: Mesh) -> str:
    """Why cleaning left no triangle; for a model far from the origin, that float32 rounding collapsed them."""
    vertices = np.asarray(read.vertices, dtype=np.float64)
    finite = vertices[np.all(np.isfinite(vertices), axis=1)]
    magnitude = float(np.abs(finite).max()) if finite.size else 0.0
    if magnitude >= FAR_FROM_ORIGIN:
        step = float(np.spacing(np.float32(magnitude)))
        return (
            f"{path}: no triangles left after cleaning (all were degenerate: coordinates reach {magnitude:.3g}, where "
            f"float32 steps by {step:g}; move the model near the origin)"
        )
    return f"{path}: no triangles left after cleaning (all were degenerate or non-finite)"


def load_mesh(
    path: str | Path,
    up_axis: str = "z",
    normalize: bool = True,
    size: tuple[float, float, float] = BUILDING_SIZE_M,
    max_triangles: int = MAX_TRIANGLES,
) -> Mesh:
    """Load a mesh file (OBJ, PLY, STL, OFF, GLB/GLTF, or nbvtai's ``.npz``), clean it, and normalise it.

    Args:
        path: the mesh file.
        up_axis: the file's up axis, 'x', 'y' or 'z'; converted to +z.
        normalize: rescale to fit ``size`` as :func:`normalize` does; False keeps the file's frame.
        size: target box (x, y, z extent) in metres.
        max_triangles: the most triangles the file may have (default :data:`MAX_TRIANGLES`, the memory bound).

    What loading left out is said in ``mesh.info["warnings"]``, one line each naming the file: triangles
    dropped for a NaN or infinite vertex (also counted in ``info["dropped_nonfinite"]``), an OBJ's
    material library or texture that is missing (the mesh loads without those colours).

    Raises:
        MeshError: missing or unreadable file, unknown format, more than ``max_triangles`` triangles, a truncated
            binary STL, GLB or PLY, a face index out of range (the whole file is refused, naming the line of an
            OBJ), no triangles left after cleaning, zero extent. The message is one line naming the file and the reason.
    """
    path = Path(path)
    if not path.is_file():
        raise MeshError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        raise MeshError(f"{path}: unknown mesh format {suffix!r} (expected one of {', '.join(MESH_SUFFIXES)})")
    warnings: list[str] = []
    try:
        _check_not_truncated(path, path.stat().st_size)
        _check_triangle_count(path, _declared_triangles(path), max_triangles, declared=True)
        if suffix == ".obj":
            warnings += _obj_material_problems(path)
        read = _read_npz(path) if suffix == ".npz" else _read_file(path)
    except MeshError:
        raise
    except Exception as error:  # Open3D and numpy raise many kinds; the user needs file + reason
        reason = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise MeshError(f"{path}: unreadable ({reason})") from error
    if read.num_triangles == 0:
        index_error = _obj_index_error(path) if suffix == ".obj" else None
        if index_error is not None:
            raise MeshError(f"{path}: {index_error}")
        raise MeshError(f"{path}: no triangles (unreadable or empty file)")
    _check_triangle_count(path, read.num_triangles, max_triangles, declared=False)
    if suffix == ".ply":
        _check_ply_complete(path, read)
    _check_face_indices(path, read)
    read.name, read.source = path.stem, str(path)
    mesh = clean(read)
    if mesh.num_triangles == 0:
        raise MeshError(_all_degenerate_reason(path, read))
    if mesh.info["dropped_nonfinite"]:
        warnings.append(
            f"{path}: dropped {mesh.info['dropped_nonfinite']} of {mesh.info['triangles_in']} triangles that use a "
            "NaN or infinite vertex"
        )
    mesh.info["warnings"] = warnings
    if normalize:
        mesh = _normalize(mesh, up_axis=up_axis, size=size)
    elif up_axis != "z":
        mesh.vertices = convert_up_axis(mesh.vertices, up_axis).astype(np.float32)
    return mesh
