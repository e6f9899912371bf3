"""The scene bank: K scenes' triangles and BVHs packed into flat Taichi fields with per-scene offsets.

Every environment renders one scene of the bank, chosen by an index (``scene_ids`` of
:meth:`nbvtai.sim.Renderer.render`), so giving an environment another scene is an index write: no
field is reallocated and no kernel recompiled.

Device layout, chosen for the traversal in :mod:`nbvtai.sim.raycast`:

- ``nodes`` (M, 8) float32, depth-first, all scenes one after the other: box min xyz, max xyz
  (metres), then ``first`` and ``count`` as int32 bit patterns. ``first`` holds *global* indices (the
  scene's node or triangle offset is added at packing time), so the traversal never adds offsets.
- ``triangles`` (T, 9) float32 in leaf order, pre-gathered for Moller-Trumbore: v0, e1 = v1 - v0,
  e2 = v2 - v0; plus ``tri_albedo`` (float32) and ``tri_id`` (int32, the index into the *original*
  mesh's triangle array).
- per scene: ``scene_root`` (int32, global index of the root node) and ``scene_triangles`` (int32, its
  triangle count, which picks the renderer's frustum-cut order).
- colour, in leaf order: ``tri_color`` (RGB float32 in [0, 1], the base colour), ``tri_texture``
  (int32 global texture index, -1 for none) and ``tri_uv`` (6 float32: u, v of the three corners).
  A bank without colours (``has_color`` False) or without textures (``has_textures`` False) holds one
  unused entry in those fields, and the renderer compiles without the code that reads them.
- textures: every scene's images in one flat texel field ``texels`` (RGB uint8, row after row, row 0
  the top of an image), ``texture_shape`` (int32 first texel, width, height per texture).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import taichi as ti

from nbvtai import backend
from nbvtai.geometry.bvh import BVH, build_bvh
from nbvtai.geometry.mesh import Mesh
from nbvtai.sim.fields import FieldGroup


@ti.data_oriented
class SceneBank:
    """K meshes and their BVHs in flat Taichi fields; scene ``s`` is rendered by index ``s``.

    Args:
        meshes: the scenes, each with at least one triangle (vertices in metres, z up).
        bvhs: optional prebuilt BVHs, one per mesh (``build_bvh(mesh.triangle_vertices())``);
            built here when omitted.

    Attributes:
        bounds: (K, 2, 3) float32 host array, min and max corner of every scene's triangles, metres.
        names: scene names, from ``Mesh.name``.
        num_triangles: (K,) int64 triangles per scene.
        triangle_offsets, node_offsets: (K,) int64 start of each scene in the flat triangle and node fields.
    """

    def __init__(self, meshes: Sequence[Mesh], bvhs: Sequence[BVH] | None = None) -> None:
        backend.ensure_initialized()
        meshes = list(meshes)
        if not meshes:
            raise ValueError("meshes: the scene bank needs at least one mesh")
        if bvhs is not None and len(bvhs) != len(meshes):
            raise ValueError(f"bvhs: expected {len(meshes)} BVHs (one per mesh), got {len(bvhs)}")
        corners_all, albedo_all, ids_all = [], [], []
        color_all, texture_all, uv_all, images = [], [], [], []
        node_min_all, node_max_all, node_first_all, node_count_all = [], [], [], []
        bounds = np.zeros((len(meshes), 2, 3), dtype=np.float32)
        triangle_offsets = np.zeros(len(meshes), dtype=np.int64)
        node_offsets = np.zeros(len(meshes), dtype=np.int64)
        triangle_offset = node_offset = 0
        for k, mesh in enumerate(meshes):
            if mesh.num_triangles == 0:
                raise ValueError(f"meshes[{k}] ({mesh.name or 'unnamed'}): has no triangles")
            corners = mesh.triangle_vertices().astype(np.float32)
            if not np.all(np.isfinite(corners)):
                raise ValueError(f"meshes[{k}] ({mesh.name or 'unnamed'}): has NaN or infinite vertices")
            bvh = build_bvh(corners) if bvhs is None else bvhs[k]
            if bvh.num_triangles != mesh.num_triangles:
                raise ValueError(f"bvhs[{k}]: built for {bvh.num_triangles} triangles, mesh has {mesh.num_triangles}")
            order = bvh.triangle_order
            corners_all.append(corners[order])
            albedo = np.asarray(mesh.albedo, dtype=np.float32).reshape(-1)
            if albedo.shape[0] != mesh.num_triangles:
                raise ValueError(f"meshes[{k}]: albedo has {albedo.shape[0]} values for {mesh.num_triangles} triangles")
            albedo_all.append(albedo[order])
            ids_all.append(order.astype(np.int32))
            color_all.append(mesh.base_rgb()[order])
            if mesh.is_textured:
                # Texture indices are made global: scene k's images follow the images of scenes 0..k-1.
                local = np.asarray(mesh.texture_index, dtype=np.int32)[order]
                texture_all.append(np.where(local >= 0, local + len(images), -1).astype(np.int32))
                uv_all.append(np.asarray(mesh.uv, dtype=np.float32)[order].reshape(-1, 6))
                images.extend(np.asarray(image, dtype=np.uint8) for image in mesh.textures)
            else:
                texture_all.append(np.full(mesh.num_triangles, -1, dtype=np.int32))
                uv_all.append(None)
            leaf = bvh.count > 0
            node_min_all.append(bvh.bounds_min)
            node_max_all.append(bvh.bounds_max)
            node_first_all.append(
                np.where(leaf, bvh.first.astype(np.int64) + triangle_offset, bvh.first.astype(np.int64) + node_offset)
            )
            node_count_all.append(bvh.count)
            bounds[k, 0] = corners.reshape(-1, 3).min(axis=0)
            bounds[k, 1] = corners.reshape(-1, 3).max(axis=0)
            triangle_offsets[k], node_offsets[k] = triangle_offset, node_offset
            triangle_offset += mesh.num_triangles
            node_offset += bvh.num_nodes
        if max(triangle_offset, node_offset) >= 2**31:
            raise ValueError("meshes: more than 2^31 triangles or nodes in one bank (int32 indices)")

        self.bounds = bounds
        self.names = [mesh.name for mesh in meshes]
        self.num_scenes = len(meshes)
        self.num_triangles = np.array([mesh.num_triangles for mesh in meshes], dtype=np.int64)
        self.triangle_offsets = triangle_offsets
        self.node_offsets = node_offsets
        self.total_triangles = int(triangle_offset)
        self.total_nodes = int(node_offset)

        corners = np.concatenate(corners_all)
        # One 32-byte record per node (two per cache line): min xyz, max xyz, then the int32 fields
        # first and count stored bit for bit in the float32 slots (read back with ti.bit_cast).
        nodes = np.empty((self.total_nodes, 8), dtype=np.float32)
        nodes[:, 0:3] = np.concatenate(node_min_all)
        nodes[:, 3:6] = np.concatenate(node_max_all)
        nodes[:, 6] = np.concatenate(node_first_all).astype(np.int32).view(np.float32)
        nodes[:, 7] = np.concatenate(node_count_all).astype(np.int32).view(np.float32)
        # One 36-byte record per leaf-order triangle: v0, e1 = v1 - v0, e2 = v2 - v0 (Moller-Trumbore).
        triangles = np.concatenate(
            [corners[:, 0], corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]], axis=1
        )
        self.num_textures = len(images)
        self.has_textures = bool(images)
        self.has_color = any(mesh.color is not None for mesh in meshes) or self.has_textures
        colors = np.concatenate(color_all) if self.has_color else np.zeros((1, 3), np.float32)
        textures = np.concatenate(texture_all) if self.has_textures else np.full(1, -1, np.int32)
        uv = np.zeros((self.total_triangles if images else 1, 6), dtype=np.float32)
        if images:
            uv[:] = np.concatenate(
                [np.zeros((len(t), 6), np.float32) if u is None else u for u, t in zip(uv_all, texture_all)]
            )
        shapes = np.array([(0, image.shape[1], image.shape[0]) for image in images] or [(0, 1, 1)], dtype=np.int64)
        shapes[:, 0] = np.concatenate([[0], np.cumsum(shapes[:-1, 1] * shapes[:-1, 2])])
        texels = np.concatenate([image.reshape(-1, 3) for image in images]) if images else np.zeros((1, 3), np.uint8)
        if len(texels) >= 2**31:
            raise ValueError("meshes: more than 2^31 texels in one bank (int32 indices)")
        fields = FieldGroup()
        self.nodes = fields.vector(8, ti.f32, self.total_nodes)
        self.triangles = fields.vector(9, ti.f32, self.total_triangles)
        self.tri_albedo = fields.scalar(ti.f32, self.total_triangles)
        self.tri_id = fields.scalar(ti.i32, self.total_triangles)
        self.scene_root = fields.scalar(ti.i32, self.num_scenes)
        self.scene_triangles = fields.scalar(ti.i32, self.num_scenes)
        self.tri_color = fields.vector(3, ti.f32, len(colors))
        self.tri_texture = fields.scalar(ti.i32, len(textures))
        self.tri_uv = fields.vector(6, ti.f32, len(uv))
        self.texels = fields.vector(3, ti.u8, len(texels))
        self.texture_shape = fields.vector(3, ti.i32, len(shapes))
        fields.finalize()
        self._nbytes = fields.nbytes
        self.nodes.from_numpy(nodes)
        self.triangles.from_numpy(np.ascontiguousarray(triangles, dtype=np.float32))
        self.tri_albedo.from_numpy(np.clip(np.concatenate(albedo_all), 0.0, 1.0))
        self.tri_id.from_numpy(np.concatenate(ids_all))
        self.scene_root.from_numpy(node_offsets.astype(np.int32))
        self.scene_triangles.from_numpy(self.num_triangles.astype(np.int32))
        self.tri_color.from_numpy(np.clip(colors, 0.0, 1.0).astype(np.float32))
        self.tri_texture.from_numpy(textures)
        self.tri_uv.from_numpy(uv)
        self.texels.from_numpy(np.ascontiguousarray(texels, dtype=np.uint8))
        self.texture_shape.from_numpy(shapes.astype(np.int32))

    @property
    def nbytes(self) -> int:
        """Device bytes of all the bank's fields (geometry, colour and textures)."""
        return int(self._nbytes)

    @property
    def bytes_per_triangle(self) -> float:
        """Device bytes per triangle, nodes included."""
        return self.nbytes / max(self.total_triangles, 1)

    def __len__(self) -> int:
        return self.num_scenes

    def __repr__(self) -> str:
        return (
            f"SceneBank({self.num_scenes} scenes, {self.total_triangles} triangles, {self.total_nodes} nodes, "
            f"{self.nbytes / 2**20:.1f} MiB)"
        )
