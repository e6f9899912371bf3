"""Textured colour views: UV textures load from OBJ + MTL and GLB, and the renderer samples them.

The references are hand computations: pixel -> ray -> hit point on a quad -> UV -> texel, times the
headlight shading of docs/design.md; and the luma of LUMA_WEIGHTS for the gray.
"""

from __future__ import annotations

import io
import json
import math
import struct

import numpy as np
import pytest
from PIL import Image

from nbvtai.geometry.mesh import LUMA_WEIGHTS, NO_TEXTURE, Mesh, clean, load_mesh
from nbvtai.sim import Renderer, SceneBank
from nbvtai.sim.raycast import AMBIENT

GRAY = 32
"""Side of the rendered gray (and RGB) view in pixels."""
DISTANCE_M = 2.0
"""The quad's distance in front of the camera (the camera at the origin's x, looking along +x)."""
HEIGHT_M = 5.0
"""Height of the camera and of the quad's centre."""
REPEATS = 2
"""The texture repeats twice across the quad each way: UVs run 0..2 (repeat wrap)."""
BASE_RGB = (1.0, 0.5, 0.25)
"""The textured quad's base colour, which multiplies its texels."""


def _checker() -> np.ndarray:
    """A 4 x 4 RGB image whose 16 texels are all different (row 0 is the top of the image)."""
    rows, cols = np.meshgrid(np.arange(4), np.arange(4), indexing="ij")
    return np.stack([40 + 60 * cols, 30 + 70 * rows, 200 - 40 * cols - 10 * rows], axis=-1).astype(np.uint8)


def _quad(textured: bool) -> Mesh:
    """A 2 x 2 m square in the plane x = DISTANCE_M facing the camera, UV (0, 0) at y = +1, z = HEIGHT_M - 1.

    u grows with -y (the camera's right) and v with z (up), REPEATS times across the square.
    """
    d, h = DISTANCE_M, HEIGHT_M
    vertices = np.array([[d, 1, h - 1], [d, -1, h - 1], [d, -1, h + 1], [d, 1, h + 1]], dtype=np.float32)
    triangles = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int32)
    corner_uv = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=np.float32) * REPEATS
    if not textured:
        return Mesh(vertices, triangles, np.full(2, 0.6, np.float32), name="gray-quad")
    return Mesh(
        vertices,
        triangles,
        np.full(2, 0.5, np.float32),
        name="textured-quad",
        color=np.tile(np.array(BASE_RGB, np.float32), (2, 1)),
        uv=corner_uv[triangles],
        texture_index=np.zeros(2, np.int32),
        textures=[_checker()],
    )


@pytest.fixture(scope="module")
def bank() -> SceneBank:
    return SceneBank([_quad(textured=True), _quad(textured=False)])


@pytest.fixture(scope="module")
def frames(bank):
    """Scene 0 (textured) and scene 1 (gray) seen head-on, with and without the RGB output."""
    pose = np.array([[[0.0, 0.0, HEIGHT_M, 0.0, 0.0]], [[0.0, 0.0, HEIGHT_M, 0.0, 0.0]]], dtype=np.float32)
    with_rgb = Renderer(bank, width=8, height=8, gray_size=GRAY, rgb=True).render(pose, [0, 1])
    without = Renderer(bank, width=8, height=8, gray_size=GRAY).render(pose, [0, 1])
    return with_rgb, without


def _hand_computed_quad_pixels():
    """(row, column, texel row, texel column, light) of the gray view's pixels well inside a texel of the quad."""
    focal = (GRAY / 2.0) / math.tan(math.radians(90.0) / 2.0)
    pixels = []
    for i in range(GRAY):
        for j in range(GRAY):
            a = (j + 0.5 - GRAY / 2.0) / focal  # along the camera's right r = -y
            b = (i + 0.5 - GRAY / 2.0) / focal  # down the image, against u = +z
            y, z = -a * DISTANCE_M, HEIGHT_M - b * DISTANCE_M  # the hit at z-depth DISTANCE_M
            if abs(y) >= 1.0 or abs(z - HEIGHT_M) >= 1.0:
                continue
            u, v = (1.0 - y) / 2.0 * REPEATS, (z - HEIGHT_M + 1.0) / 2.0 * REPEATS
            across, down = (u % 1.0) * 4.0, ((1.0 - v) % 1.0) * 4.0
            if min(across % 1.0, 1.0 - across % 1.0, down % 1.0, 1.0 - down % 1.0) < 0.05:
                continue  # too close to a texel edge for float32 rounding to be sure of the texel
            cosine = 1.0 / math.sqrt(1.0 + a * a + b * b)  # the ray against the normal -x
            pixels.append((i, j, int(down), int(across), AMBIENT + (1.0 - AMBIENT) * cosine))
    return pixels


def test_textured_quad_renders_its_texels_times_the_headlight(frames):
    rgb, gray = frames[0]["rgb"][0, 0].astype(int), frames[0]["gray"][0, 0].astype(int)
    image = _checker().astype(np.float64) / 255.0
    pixels = _hand_computed_quad_pixels()
    assert len(pixels) > 100
    seen_texels = set()
    for i, j, row, column, light in pixels:
        color = np.array(BASE_RGB) * image[row, column]
        expected_rgb = np.round(255.0 * color * light)
        expected_gray = round(255.0 * float(np.dot(LUMA_WEIGHTS, color)) * light)
        assert np.abs(rgb[i, j] - expected_rgb).max() <= 1, (i, j, rgb[i, j], expected_rgb)
        assert abs(gray[i, j] - expected_gray) <= 1, (i, j, gray[i, j], expected_gray)
        seen_texels.add((row, column))
    assert len(seen_texels) == 16  # every texel shows, each twice over (repeat wrap)


def test_gray_view_is_the_same_with_and_without_rgb(frames):
    with_rgb, without = frames
    np.testing.assert_array_equal(with_rgb["gray"], without["gray"])
    for name in ("depth", "hit_kind", "triangle_id"):
        np.testing.assert_array_equal(with_rgb[name], without[name])
    assert "rgb" not in without
    assert with_rgb["rgb"].shape == (2, 1, GRAY, GRAY, 3) and with_rgb["rgb"].dtype == np.uint8


def test_untextured_mesh_renders_its_albedo_in_gray_and_rgb_alike(frames):
    frame = frames[0]
    gray, rgb = frame["gray"][1, 0].astype(int), frame["rgb"][1, 0].astype(int)
    for i, j, _, _, light in _hand_computed_quad_pixels():
        assert abs(gray[i, j] - round(255.0 * 0.6 * light)) <= 1
    # R = G = B = gray everywhere: the building, the ground (128) and the sky (0).
    np.testing.assert_array_equal(rgb, np.repeat(gray[:, :, None], 3, axis=2))


def test_gray_bank_renders_rgb_as_its_gray(frames):
    """A bank of gray meshes alone (no colour fields read) gives the gray of the mixed bank, in three channels."""
    bank = SceneBank([_quad(textured=False)])
    assert not bank.has_color and not bank.has_textures
    pose = np.array([[[0.0, 0.0, HEIGHT_M, 0.0, 0.0]]], dtype=np.float32)
    frame = Renderer(bank, width=8, height=8, gray_size=GRAY, rgb=True).render(pose, [0])
    np.testing.assert_array_equal(frame["gray"][0], frames[0]["gray"][1])
    np.testing.assert_array_equal(frame["rgb"][0], frames[0]["rgb"][1])


def test_scene_bank_packs_textures_with_global_offsets():
    second = _quad(textured=True)
    second.textures = [np.full((2, 3, 3), 7, np.uint8), _checker()]
    second.texture_index = np.array([NO_TEXTURE, 1], np.int32)
    bank = SceneBank([_quad(textured=True), _quad(textured=False), second])
    assert bank.num_textures == 3
    np.testing.assert_array_equal(bank.texture_shape.to_numpy(), [[0, 4, 4], [16, 3, 2], [22, 4, 4]])
    texture = bank.tri_texture.to_numpy()
    order = np.argsort(bank.tri_id.to_numpy()[4:6])  # scene 2's leaf order back to its triangle order
    np.testing.assert_array_equal(texture[4:6][order], [NO_TEXTURE, 2])
    np.testing.assert_array_equal(texture[2:4], [NO_TEXTURE, NO_TEXTURE])
    np.testing.assert_array_equal(bank.texels.to_numpy()[22:], _checker().reshape(-1, 3))


# ---------------------------------------------------------------------- loading textured files

IMAGE = np.zeros((4, 4, 3), np.uint8)
IMAGE[0, 0] = (255, 0, 0)  # top-left red
IMAGE[3, 0] = (0, 255, 0)  # bottom-left green
IMAGE[0, 3] = (0, 0, 255)  # top-right blue
POSITIONS = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], np.float32)
INDICES = np.array([[0, 1, 2], [0, 2, 3]], np.int64)


def _write_glb(path, uvs: np.ndarray, base_color=(1.0, 1.0, 1.0, 1.0)) -> None:
    """A one-primitive glTF 2.0 binary with the image embedded as PNG; glTF UVs have v down the image."""
    png = io.BytesIO()
    Image.fromarray(IMAGE).save(png, format="PNG")
    blobs = [POSITIONS.astype("<f4").tobytes(), uvs.astype("<f4").tobytes(), INDICES.astype("<u4").tobytes()]
    blobs.append(png.getvalue())
    views, binary = [], b""
    for blob in blobs:
        views.append({"buffer": 0, "byteOffset": len(binary), "byteLength": len(blob)})
        binary += blob + b"\0" * ((-len(blob)) % 4)
    document = {
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "TEXCOORD_0": 1}, "indices": 2, "material": 0}]}],
        "materials": [{"pbrMetallicRoughness": {"baseColorTexture": {"index": 0}, "baseColorFactor": base_color}}],
        "textures": [{"source": 0}],
        "images": [{"bufferView": 3, "mimeType": "image/png"}],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 0]},
            {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC2"},
            {"bufferView": 2, "componentType": 5125, "count": 6, "type": "SCALAR"},
        ],
        "bufferViews": views,
        "buffers": [{"byteLength": len(binary)}],
    }
    text = json.dumps(document).encode()
    text += b" " * ((-len(text)) % 4)
    header = struct.pack("<III", 0x46546C67, 2, 12 + 8 + len(text) + 8 + len(binary))
    chunks = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(binary), 0x004E4942) + binary
    path.write_bytes(header + chunks)


def _corner_texels(mesh: Mesh) -> list[tuple[int, ...]]:
    """The texel under each of the first triangle's corners, looked up the renderer's way (v up the image)."""
    image = mesh.textures[mesh.texture_index[0]]
    height, width = image.shape[:2]
    texels = []
    for u, v in mesh.uv[0]:
        column = min(int((u % 1.0) * width), width - 1)
        row = min(int(((1.0 - v) % 1.0) * height), height - 1)
        texels.append(tuple(int(c) for c in image[row, column]))
    return texels


def test_obj_with_mtl_loads_uvs_and_image(tmp_path):
    Image.fromarray(IMAGE).save(tmp_path / "checker.png")
    (tmp_path / "quad.mtl").write_text("newmtl painted\nKd 1 1 1\nmap_Kd checker.png\n")
    (tmp_path / "quad.obj").write_text(
        "mtllib quad.mtl\n"
        + "".join(f"v {x} {y} {z}\n" for x, y, z in POSITIONS)
        # OBJ's v points up the image: (0, 0) is its bottom-left corner.
        + "vt 0.01 0.01\nvt 0.99 0.01\nvt 0.99 0.99\nvt 0.01 0.99\nusemtl painted\nf 1/1 2/2 3/3\nf 1/1 3/3 4/4\n"
    )
    mesh = load_mesh(tmp_path / "quad.obj", normalize=False)
    assert mesh.is_textured and len(mesh.textures) == 1
    np.testing.assert_array_equal(mesh.textures[0], IMAGE)
    np.testing.assert_array_equal(mesh.texture_index, [0, 0])
    assert mesh.uv.shape == (2, 3, 2)
    # Corner (0, 0, 0) at vt (0.01, 0.01): the bottom-left texel (green); (1, 0, 0) at the bottom-right (black).
    assert _corner_texels(mesh)[:2] == [(0, 255, 0), (0, 0, 0)]
    np.testing.assert_allclose(mesh.base_rgb(), 1.0)


def test_glb_loads_uvs_image_and_base_colour_and_survives_mesh_npz(tmp_path):
    # glTF UVs: (0, 0) is the image's top-left; vertex (0, 0, 0) shows red, (1, 1, 0) the bottom-right.
    uvs = np.array([[0.01, 0.01], [0.99, 0.01], [0.99, 0.99], [0.01, 0.99]], np.float32)
    _write_glb(tmp_path / "quad.glb", uvs, base_color=[0.5, 1.0, 1.0, 1.0])
    mesh = load_mesh(tmp_path / "quad.glb", normalize=False)
    assert mesh.is_textured
    np.testing.assert_array_equal(mesh.textures[0], IMAGE)
    corners = {
        tuple(np.round(mesh.vertices[k]).astype(int)): texel
        for k, texel in zip(mesh.triangles[0], _corner_texels(mesh))
    }
    assert corners[(0, 0, 0)] == (255, 0, 0) and corners[(1, 0, 0)] == (0, 0, 255)
    np.testing.assert_allclose(mesh.base_rgb(), [[0.5, 1.0, 1.0]] * 2)
    mesh.save(tmp_path / "mesh.npz")
    again = load_mesh(tmp_path / "mesh.npz", normalize=False)
    for name in ("vertices", "triangles", "albedo", "color", "uv", "texture_index"):
        np.testing.assert_array_equal(getattr(again, name), getattr(mesh, name))
    np.testing.assert_array_equal(again.textures[0], IMAGE)
    assert again.content_hash() == mesh.content_hash()


def test_untextured_mesh_npz_keeps_its_arrays_and_hash(tmp_path):
    mesh = _quad(textured=False)
    digest = mesh.content_hash()
    mesh.save(tmp_path / "mesh.npz")
    with np.load(tmp_path / "mesh.npz") as data:
        assert sorted(data.files) == ["albedo", "name", "source", "triangles", "vertices"]
    again = load_mesh(tmp_path / "mesh.npz", normalize=False)
    assert again.color is None and again.texture_index is None and not again.is_textured
    assert again.content_hash() == digest


def test_cleaning_keeps_uvs_with_their_triangles():
    mesh = _quad(textured=True)
    # A zero-area triangle and a duplicate of triangle 1, each with UVs of its own, both dropped.
    mesh.triangles = np.array([[0, 1, 2], [0, 0, 3], [0, 2, 3], [3, 2, 0]], np.int32)
    mesh.albedo = np.full(4, 0.5, np.float32)
    mesh.color = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], np.float32)
    mesh.uv = np.arange(24, dtype=np.float32).reshape(4, 3, 2)
    mesh.texture_index = np.array([0, NO_TEXTURE, 0, NO_TEXTURE], np.int32)

    cleaned = clean(mesh)
    assert cleaned.num_triangles == 2
    np.testing.assert_array_equal(cleaned.uv, mesh.uv[[0, 2]])
    np.testing.assert_array_equal(cleaned.color, mesh.color[[0, 2]])
    np.testing.assert_array_equal(cleaned.texture_index, [0, 0])


def test_nbv_render_writes_the_rgb_view(tmp_path):
    from typer.testing import CliRunner

    from cli.main import app

    uvs = np.array([[0.01, 0.01], [0.99, 0.01], [0.99, 0.99], [0.01, 0.99]], np.float32)
    _write_glb(tmp_path / "quad.glb", uvs)
    out, picture = tmp_path / "view.npz", tmp_path / "view.png"
    # The flat quad is rescaled to 15 x 15 m on the ground; straight down from 20 m it is the view's middle.
    args = [
        "render",
        str(tmp_path / "quad.glb"),
        "--pose",
        "0",
        "0",
        "20",
        "90",
        "0",
        "--width",
        "32",
        "--height",
        "32",
    ]
    result = CliRunner().invoke(app, args + ["--out", str(out), "--rgb-png", str(picture), "--arch", "cpu"])
    assert result.exit_code == 0, result.output
    with np.load(out) as data:
        rgb, gray = data["rgb"], data["gray"]
    np.testing.assert_array_equal(np.asarray(Image.open(picture)), rgb)
    assert rgb.shape == (32, 32, 3) and rgb.dtype == np.uint8
    dominant = {
        tuple(int(c) for c in np.argmax(pixel) == np.arange(3)) for pixel in rgb.reshape(-1, 3) if pixel.max() > 60
    }
    assert dominant == {
        (1, 0, 0),
        (0, 1, 0),
        (0, 0, 1),
    }  # the red, green and blue texels show; ground, black texels are gray
    weights = np.array(LUMA_WEIGHTS)
    assert np.abs(rgb.astype(float) @ weights - gray).max() <= 2  # gray is the colour's luma (two roundings)


# ---------------------------------------------------------------------- procedural houses


def test_procedural_house_walls_carry_texture_edges():
    import dataclasses

    from nbvtai.data.inputs import SceneJob
    from nbvtai.geometry import procedural
    from nbvtai.geometry.procedural.textures import HOUSE_TEXTURE_VERSION

    spec = procedural.house_specs(2, seed=0)[1]
    assert spec.textures == HOUSE_TEXTURE_VERSION
    plain_spec = dataclasses.replace(spec, textures=0)
    textured, plain = clean(procedural.generate(spec)), clean(procedural.generate(plain_spec))
    # The textures leave the geometry alone, and the untextured spec is the palette albedo alone.
    np.testing.assert_array_equal(textured.vertices, plain.vertices)
    np.testing.assert_array_equal(textured.triangles, plain.triangles)
    np.testing.assert_array_equal(textured.albedo, plain.albedo)
    assert plain.texture_index is None and textured.is_textured
    assert SceneJob("a", "train", spec=spec).input_hash() != SceneJob("a", "train", spec=plain_spec).input_hash()
    # The same pose on both, depth and gray views on one pixel grid: a wall's gray has edges with the texture.
    size = 64
    renderer = Renderer(SceneBank([textured, plain]), width=size, height=size, gray_size=size)
    pose = np.array([[[-9.0, -3.0, 4.0, 0.15, 0.3]]] * 2, dtype=np.float32)
    frame = renderer.render(pose, [0, 1])
    ids = frame["triangle_id"][0, 0]
    corners = textured.triangle_vertices().astype(np.float64)
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals = np.round(normals / np.linalg.norm(normals, axis=1, keepdims=True), 3)
    # One wall plane: the wall-textured pixels whose triangles share the most common normal (one shading).
    on_wall = (ids >= 0) & (textured.texture_index[np.maximum(ids, 0)] == 0)
    planes, counts = np.unique(normals[ids[on_wall]], axis=0, return_counts=True)
    wall = on_wall & np.all(normals[np.maximum(ids, 0)] == planes[np.argmax(counts)], axis=-1)
    assert wall.sum() > 200
    np.testing.assert_array_equal(frame["triangle_id"][1, 0], ids)

    def edge_strength(gray: np.ndarray) -> float:
        """Mean |difference| of vertically and horizontally adjacent pixels both on the wall: edges, not shading."""
        gray = gray.astype(float)
        down = np.abs(np.diff(gray, axis=0))[wall[1:] & wall[:-1]]
        across = np.abs(np.diff(gray, axis=1))[wall[:, 1:] & wall[:, :-1]]
        return float(np.concatenate([down, across]).mean())

    textured_edges, plain_edges = edge_strength(frame["gray"][0, 0]), edge_strength(frame["gray"][1, 0])
    assert textured_edges > 5.0 and textured_edges > 4.0 * plain_edges, (textured_edges, plain_edges)
    assert frame["gray"][0, 0][wall].std() > frame["gray"][1, 0][wall].std()
