"""Batched BVH ray casting: depth, hit kind, triangle id, grayscale (and RGB) for every view in one launch.

:class:`Renderer` renders poses of shape (N envs, A drones, 5) against a :class:`SceneBank`; env n
sees scene ``scene_ids[n]``. One kernel launch covers every pixel of every view, of both images: the
depth image (W x H, with hit kind and triangle id) and the grayscale view (G x G, its own resolution,
not a downsampled depth image; optionally its RGB twin at the same resolution). Conventions
(docs/design.md): ray ``d = f + a r - b u`` has unit component along the optical axis, so the ray
parameter of a hit *is* its z-depth; ``near`` and ``far`` bound
that z-depth.

Traversal: one thread renders an 8 x 8 tile of pixels. It first walks the BVH once with the tile's
frustum (the cone of its rays, from the shared camera origin; depth first on small scenes, breadth first
on large ones) and keeps a *cut*: at most
``_CUT_SIZE`` subtrees that hold every hit of the tile's rays, sorted by a lower bound on their
z-depth. Each subtree's image-plane rectangle is tested once per column and once per row of the tile
(a ray's offset a depends on its column only, b on its row only), which gives every column and row a
bit mask of the subtrees it can see. Each ray then walks only the subtrees of its column mask AND its
row mask, in that order, and stops at the first one that lies behind its best hit: tiles of sky or
ground cost no per-ray node visit at all, and the top levels of the tree are visited once per tile
instead of once per ray. Inside a subtree a ray walks with a stack:
both children's boxes are tested at the parent with the slab test on a precomputed inverse direction;
the nearer child is visited first and the farther one pushed with its entry distance, which is
compared with the best hit when popped, so subtrees behind a found hit are skipped. The ground plane
z = 0 is intersected analytically *before* the walk and its distance starts the best hit, so the walk
never descends into anything below the ground.

On the CPU the kernel writes the frame straight into fresh numpy arrays (a kernel reads and writes
numpy memory in place), so ``render`` copies nothing out; elsewhere it renders into preallocated
device buffers and copies those out.

Colour (docs/design.md): a building pixel's colour is its triangle's base RGB times, for a textured
triangle, the texel its UV falls in (nearest texel, repeat wrap; the UV interpolated with the hit's
barycentrics, which are recomputed for the one hit triangle), times the headlight shading. Its gray
is the Rec. 709 luma of that colour; an untextured triangle's gray is its grayscale albedo times the
shading, as before colours existed.
"""

# No `from __future__ import annotations`: Taichi reads kernel annotations as objects, not strings.
import math
from collections import OrderedDict

import numpy as np
import taichi as ti

from nbvtai import backend
from nbvtai.config import CameraConfig
from nbvtai.geometry.bvh import MAX_DEPTH
from nbvtai.geometry.mesh import LUMA_WEIGHTS
from nbvtai.sim.camera import camera_basis, pixel_direction, pixel_offsets
from nbvtai.sim.frame import HIT_BUILDING, HIT_GROUND, HIT_SKY
from nbvtai.sim.scene_bank import SceneBank

GROUND_GRAY = 128
"""Grayscale value of the ground (a fixed mid grey)."""
AMBIENT = 0.3
"""Ambient share of the grayscale shading: gray = albedo x (AMBIENT + (1 - AMBIENT) |cos|)."""

_STACK_SIZE = MAX_DEPTH + 4
"""Traversal stack entries: one pushed far child per level at most, and the build bounds the depth."""
_BARYCENTRIC_SLACK = 1e-6
"""Barycentric tolerance: rays through a shared edge hit one of its triangles despite float32 rounding."""
_BOX_SLACK = 1.0 + 2.0 * 1.19e-7 * 3
"""Scale on a box's exit distance that keeps float32 slab tests conservative (Ize 2013, robust BVH)."""
_TILE = 8
"""Side in pixels of the square tiles of both images; one thread renders a tile, after one frustum walk."""
_CUT_SIZE = 32
"""Most subtrees in a tile's frustum cut (the BVH nodes the tile's rays start from); at most 32, the bits of a mask."""
assert _CUT_SIZE <= _STACK_SIZE, "the cut's breadth-first queue lives in the traversal stack"
_BREADTH_FIRST_TRIANGLES = 8192
"""Scenes with more triangles fill each tile's cut breadth first, smaller ones depth first: the faster walk on
each side (results/benchmarks/cpu-2core.txt, 2026-12-21: breadth first wins from about 10k triangles up)."""
_RECT_SLACK = 1e-5
"""Relative slack on a subtree's image-plane rectangle (its sides are ratios of rounded dot products)."""
_RECT_MIN_DEPTH = 1e-3
"""Boxes whose nearest corner is closer than this (metres of z-depth) get the whole image plane."""
_CUT_SLACK = 1e-5
"""Relative (and metre) slack taken off a subtree's z-depth lower bound before it may skip the subtree."""
_GROUND_TIE = 1.0 + 1e-6
"""Relative slack past the ground distance within which a building face still beats the ground plane."""
_NUMPY_DTYPES = {ti.f32: np.float32, ti.i32: np.int32, ti.u8: np.uint8}
_BUFFER_SHAPES_KEPT = 4
"""Output buffers are kept for this many distinct batch shapes (least recently used dropped)."""


def _check_array(value: np.ndarray, name: str, ndim: int, last: int | None = None) -> np.ndarray:
    array = np.asarray(value)
    if array.ndim != ndim or (last is not None and array.shape[-1] != last) or array.size == 0:
        want = f"{ndim}-D" + (f" with last dimension {last}" if last is not None else "")
        raise ValueError(f"{name}: expected a non-empty {want} array, got shape {array.shape}")
    return array


@ti.data_oriented
class Renderer:
    """Depth, hit kind, triangle id and grayscale images of many views of a :class:`SceneBank`.

    Args:
        bank: the scenes.
        width, height: depth image size in pixels.
        fov_deg: horizontal field of view in degrees (both images).
        gray_size: side in pixels of the square grayscale view; 0 renders none.
        near, far: z-depth range in metres; hits outside it read as no hit (depth 0, hit kind sky).
        rgb: also render the grayscale view's colour twin (``rgb`` of :meth:`render`); off by default,
            so that a renderer that needs no colour compiles and runs no colour code.
    """

    def __init__(
        self,
        bank: SceneBank,
        width: int = 400,
        height: int = 400,
        fov_deg: float = 90.0,
        gray_size: int = 64,
        near: float = 0.001,
        far: float = 50.0,
        rgb: bool = False,
    ) -> None:
        backend.ensure_initialized()
        if not isinstance(bank, SceneBank):
            raise ValueError(f"bank: expected a SceneBank, got {type(bank).__name__}")
        if int(width) < 1 or int(height) < 1:
            raise ValueError(f"width, height: must be at least 1 pixel, got {width} x {height}")
        if int(gray_size) < 0:
            raise ValueError(f"gray_size: must be >= 0, got {gray_size}")
        if not 0.0 < float(fov_deg) < 180.0:
            raise ValueError(f"fov_deg: must lie in (0, 180) degrees, got {fov_deg}")
        if not (math.isfinite(near) and math.isfinite(far) and 0.0 <= near < far):
            raise ValueError(f"near, far: need 0 <= near < far (metres), got {near} and {far}")
        self.bank = bank
        self.width, self.height, self.gray_size = int(width), int(height), int(gray_size)
        self.fov_deg = float(fov_deg)
        self.near, self.far = float(near), float(far)
        self.rgb = bool(rgb)
        tan_half = math.tan(math.radians(self.fov_deg) / 2.0)
        self.focal_px = (self.width / 2.0) / tan_half
        self.gray_focal_px = (max(self.gray_size, 1) / 2.0) / tan_half
        self._buffers: OrderedDict[tuple, dict[str, ti.Ndarray]] = OrderedDict()
        self._last: tuple | None = None

    @classmethod
    def from_config(cls, bank: SceneBank, config: CameraConfig) -> "Renderer":
        """A renderer of ``bank`` with the camera of a :class:`CameraConfig` (resolution, FOV, near/far)."""
        return cls(
            bank,
            width=config.depth_width,
            height=config.depth_height,
            fov_deg=config.fov_deg,
            gray_size=config.gray_size,
            near=config.near_m,
            far=config.far_m,
            rgb=config.rgb,
        )

    # ------------------------------------------------------------------ device code

    @ti.func
    def _slab(self, node, origin_scaled, inv_direction, t_min, t_max):
        """Entry and exit distance of the ray through the box of ``node`` (entry > exit: missed)."""
        record = self.bank.nodes[node]
        box_min = ti.math.vec3(record[0], record[1], record[2])
        box_max = ti.math.vec3(record[3], record[4], record[5])
        t_lo = box_min * inv_direction - origin_scaled
        t_hi = box_max * inv_direction - origin_scaled
        near = ti.min(t_lo, t_hi)
        far = ti.max(t_lo, t_hi)
        entry = ti.max(ti.max(near[0], near[1]), ti.max(near[2], t_min))
        exit_ = ti.min(ti.min(far[0], far[1]), far[2]) * _BOX_SLACK
        exit_ = ti.min(exit_, t_max)
        return entry, exit_

    @ti.func
    def _intersect_triangle(self, tri, origin, direction, t_min, t_max):
        """Ray parameter of the hit with leaf-order triangle ``tri`` in [t_min, t_max); inf if none.

        Moller & Trumbore 1997, with the barycentric and distance tests done on the numerators scaled
        by |det|, so that the one division happens only for a hit that is kept.
        """
        t = ti.math.inf
        record = self.bank.triangles[tri]
        e1 = ti.math.vec3(record[3], record[4], record[5])
        e2 = ti.math.vec3(record[6], record[7], record[8])
        p = ti.math.cross(direction, e2)
        det = ti.math.dot(e1, p)
        size = ti.abs(det)
        if size > 1e-30:
            sign = 1.0 if det > 0.0 else -1.0
            s = origin - ti.math.vec3(record[0], record[1], record[2])
            u = ti.math.dot(s, p) * sign
            slack = _BARYCENTRIC_SLACK * size
            if u >= -slack and u <= size + slack:
                q = ti.math.cross(s, e1)
                v = ti.math.dot(direction, q) * sign
                if v >= -slack and u + v <= size + slack:
                    distance = ti.math.dot(e2, q)
                    scaled = distance * sign
                    if scaled >= t_min * size and scaled < t_max * size:
                        t = distance / det
        return t

    @ti.func
    def _inverse(self, direction):
        """Componentwise 1 / direction, a zero component replaced by a tiny one of the same sign."""
        inv_direction = ti.math.vec3(0.0)
        for c in ti.static(range(3)):
            # A zero component would make 0 * inf = NaN in the slab test; a tiny one keeps it ordered.
            d = direction[c]
            if ti.abs(d) < 1e-20:
                d = 1e-20 if d >= 0.0 else -1e-20
            inv_direction[c] = 1.0 / d
        return inv_direction

    @ti.func
    def _walk(
        self,
        start,
        origin,
        direction,
        inv_direction,
        t_min,
        best_t,
        best_tri,
        stack_node: ti.template(),
        stack_entry: ti.template(),
    ):
        """Closest hit in the subtree of node ``start`` nearer than ``best_t``: updated (best_t, best_tri)."""
        origin_scaled = origin * inv_direction
        top = 0
        node = start
        entry, exit_ = self._slab(node, origin_scaled, inv_direction, t_min, best_t)
        if entry > exit_:
            node = -1
        while node >= 0:
            count = ti.bit_cast(self.bank.nodes[node][7], ti.i32)
            pop = False
            if count > 0:
                first = ti.bit_cast(self.bank.nodes[node][6], ti.i32)
                for k in range(count):
                    t = self._intersect_triangle(first + k, origin, direction, t_min, best_t)
                    if t >= t_min and t < best_t:
                        best_t = t
                        best_tri = first + k
                pop = True
            else:
                left = node + 1
                right = ti.bit_cast(self.bank.nodes[node][6], ti.i32)
                left_entry, left_exit = self._slab(left, origin_scaled, inv_direction, t_min, best_t)
                right_entry, right_exit = self._slab(right, origin_scaled, inv_direction, t_min, best_t)
                hit_left = left_entry <= left_exit
                hit_right = right_entry <= right_exit
                if hit_left and hit_right:
                    # Nearer child first; the farther one waits on the stack with its entry distance.
                    if left_entry <= right_entry:
                        node = left
                        stack_node[top] = right
                        stack_entry[top] = right_entry
                    else:
                        node = right
                        stack_node[top] = left
                        stack_entry[top] = left_entry
                    top += 1
                elif hit_left:
                    node = left
                elif hit_right:
                    node = right
                else:
                    pop = True
            if pop:
                node = -1
                while top > 0 and node < 0:
                    top -= 1
                    if stack_entry[top] < best_t:
                        node = stack_node[top]
        return best_t, best_tri

    @ti.func
    def _trace(self, scene, origin, direction, t_min, t_max):
        """Closest triangle hit of one ray in ``scene`` with t in [t_min, t_max): (t, leaf-order id or -1)."""
        stack_node = ti.Vector([0] * _STACK_SIZE, dt=ti.i32)
        stack_entry = ti.Vector([0.0] * _STACK_SIZE, dt=ti.f32)
        return self._walk(
            self.bank.scene_root[scene],
            origin,
            direction,
            self._inverse(direction),
            t_min,
            t_max,
            -1,
            stack_node,
            stack_entry,
        )

    @ti.func
    def _light(self, tri, direction) -> ti.f32:
        """Headlight shading in [AMBIENT, 1] of a hit on leaf-order triangle ``tri``: ambient + diffuse.

        The light sits at the camera, so the diffuse term is |cos| of the angle between the ray and the
        face normal (two-sided: meshes from the wild do not agree on winding).
        """
        record = self.bank.triangles[tri]
        normal = ti.math.cross(
            ti.math.vec3(record[3], record[4], record[5]), ti.math.vec3(record[6], record[7], record[8])
        )
        cosine = ti.abs(ti.math.dot(normal, direction)) / ti.max(normal.norm() * direction.norm(), 1e-30)
        return AMBIENT + (1.0 - AMBIENT) * cosine

    @ti.func
    def _texel(self, tri, texture, origin, direction):
        """RGB in [0, 1] of the texel of ``texture`` that the ray's hit on leaf-order ``tri`` falls in.

        The barycentrics (u, v) of the hit (hit = v0 + u e1 + v e2) are Moller-Trumbore's, recomputed
        for this one triangle; they weight the corners' UVs. Nearest texel, repeat wrap; UV v points up
        the image (row 0 is its top).
        """
        record = self.bank.triangles[tri]
        e1 = ti.math.vec3(record[3], record[4], record[5])
        e2 = ti.math.vec3(record[6], record[7], record[8])
        p = ti.math.cross(direction, e2)
        inv_det = 1.0 / ti.math.dot(e1, p)  # nonzero: the ray hit this triangle
        s = origin - ti.math.vec3(record[0], record[1], record[2])
        u = ti.math.dot(s, p) * inv_det
        v = ti.math.dot(direction, ti.math.cross(s, e1)) * inv_det
        corners = self.bank.tri_uv[tri]
        w = 1.0 - u - v
        tex_u = w * corners[0] + u * corners[2] + v * corners[4]
        tex_v = w * corners[1] + u * corners[3] + v * corners[5]
        shape = self.bank.texture_shape[texture]
        width, height = shape[1], shape[2]
        across = tex_u - ti.floor(tex_u)
        down = (1.0 - tex_v) - ti.floor(1.0 - tex_v)
        column = ti.min(ti.cast(across * width, ti.i32), width - 1)
        row = ti.min(ti.cast(down * height, ti.i32), height - 1)
        texel = self.bank.texels[shape[0] + row * width + column]
        return ti.math.vec3(ti.cast(texel[0], ti.f32), ti.cast(texel[1], ti.f32), ti.cast(texel[2], ti.f32)) / 255.0

    @ti.func
    def _shade(self, tri, origin, direction):
        """Gray in [0, 255] and RGB in [0, 255] of a hit on leaf-order triangle ``tri``.

        Untextured: gray = 255 albedo x light (the grayscale albedo, exactly as before colours existed)
        and RGB = 255 base colour x light. Textured: the colour is base colour x texel, the gray its luma.
        """
        light = self._light(tri, direction)
        gray = 255.0 * self.bank.tri_albedo[tri] * light
        color = ti.math.vec3(self.bank.tri_albedo[tri])
        # A bank without colours or textures compiles without their reads (the gray path of a gray bank).
        if ti.static(self.bank.has_color):
            color = self.bank.tri_color[tri]
        if ti.static(self.bank.has_textures):
            texture = self.bank.tri_texture[tri]
            if texture >= 0:
                color = color * self._texel(tri, texture, origin, direction)
                luma = LUMA_WEIGHTS[0] * color[0] + LUMA_WEIGHTS[1] * color[1] + LUMA_WEIGHTS[2] * color[2]
                gray = 255.0 * luma * light
        return gray, 255.0 * color * light

    @ti.func
    def _ground(self, origin, direction, near, far, ground):
        """Where the walk may stop and what a ray that hits no building sees: (t_max, kind, t_walk).

        A building face on the ground (a floor seen from inside) wins the tie with the plane: the walk
        (``t_walk``) runs a hair past the ground distance.
        """
        t_max = far
        kind = HIT_SKY
        if ground != 0 and direction[2] < 0.0 and origin[2] > 0.0:
            t_ground = -origin[2] / direction[2]
            if t_ground >= near and t_ground <= far:
                t_max = t_ground
                kind = HIT_GROUND
        return t_max, kind, t_max * _GROUND_TIE if kind == HIT_GROUND else t_max

    @ti.func
    def _resolve(self, t, tri, t_max, kind):
        """Final (t, kind) of a ray from its closest triangle hit and its ground or sky fallback."""
        if tri >= 0:
            kind = HIT_BUILDING
        else:
            t = t_max
        if kind == HIT_SKY:
            t = 0.0
        return t, kind

    @ti.func
    def _original_triangle(self, tri) -> ti.i32:
        """Index in the original mesh of leaf-order triangle ``tri``; -1 for no triangle (``tri`` = -1)."""
        original = -1
        if tri >= 0:
            original = self.bank.tri_id[tri]
        return original

    @ti.func
    def _cast(self, scene, origin, direction, near, far, ground):
        """One ray against the ground plane and the scene: (t, hit kind, leaf-order triangle or -1)."""
        t_max, kind, t_walk = self._ground(origin, direction, near, far, ground)
        t, tri = self._trace(scene, origin, direction, near, t_walk)
        t, kind = self._resolve(t, tri, t_max, kind)
        return t, kind, tri

    @ti.func
    def _frustum_box(self, node, origin, forward, n0, n1, n2, n3, near, t_far):
        """Whether the box of ``node`` may hold a hit of a ray of the tile frustum, and a z-depth lower bound.

        The frustum is the cone of the tile's rays (planes through the origin with inward normals
        n0..n3) cut to z-depths [near, t_far]. A box lies outside a plane when its corner farthest
        along the normal is behind it; the z-depth bounds are the box's extent along ``forward``.
        """
        record = self.bank.nodes[node]
        lo = ti.math.vec3(record[0], record[1], record[2]) - origin
        hi = ti.math.vec3(record[3], record[4], record[5]) - origin
        inside = True
        for n in ti.static((n0, n1, n2, n3)):
            reach = ti.max(n * lo, n * hi)
            if reach[0] + reach[1] + reach[2] < 0.0:
                inside = False
        f_lo = forward * lo
        f_hi = forward * hi
        low = ti.min(f_lo, f_hi)
        high = ti.max(f_lo, f_hi)
        lower = low[0] + low[1] + low[2]
        upper = high[0] + high[1] + high[2]
        slack = _CUT_SLACK * (ti.abs(lower) + ti.abs(upper) + 1.0)
        lower -= slack
        if upper + slack < near or lower > t_far:
            inside = False
        return inside, lower

    @ti.func
    def _frustum_children(self, node, origin, forward, n0, n1, n2, n3, near, t_far):
        """Both children of inner ``node``, each with :meth:`_frustum_box`'s verdict and z-depth bound."""
        left = node + 1
        right = ti.bit_cast(self.bank.nodes[node][6], ti.i32)
        in_left, left_bound = self._frustum_box(left, origin, forward, n0, n1, n2, n3, near, t_far)
        in_right, right_bound = self._frustum_box(right, origin, forward, n0, n1, n2, n3, near, t_far)
        return left, in_left, left_bound, right, in_right, right_bound

    @ti.func
    def _depth_first_cut(
        self,
        root,
        origin,
        forward,
        n0,
        n1,
        n2,
        n3,
        near,
        t_far,
        cut_node: ti.template(),
        cut_bound: ti.template(),
        stack_node: ti.template(),
        stack_entry: ti.template(),
    ):
        """The cut of a small scene, unsorted: a depth-first walk of the BVH with the tile's frustum.

        Nearer child first: leaves inside the frustum join the cut; once the cut (with the pending
        stack) would overflow, the current and pending subtrees join it unexpanded. Returns the number
        of entries.
        """
        count = 0
        top = 0
        node = root
        inside, bound = self._frustum_box(node, origin, forward, n0, n1, n2, n3, near, t_far)
        if not inside:
            node = -1
        while node >= 0:
            take = ti.bit_cast(self.bank.nodes[node][7], ti.i32) > 0 or count + top + 2 > _CUT_SIZE
            if take:
                cut_node[count] = node
                cut_bound[count] = bound
                count += 1
                node = -1
            else:
                left, in_left, left_bound, right, in_right, right_bound = self._frustum_children(
                    node, origin, forward, n0, n1, n2, n3, near, t_far
                )
                if in_left and in_right:
                    if left_bound <= right_bound:
                        node, bound = left, left_bound
                        stack_node[top], stack_entry[top] = right, right_bound
                    else:
                        node, bound = right, right_bound
                        stack_node[top], stack_entry[top] = left, left_bound
                    top += 1
                elif in_left:
                    node, bound = left, left_bound
                elif in_right:
                    node, bound = right, right_bound
                else:
                    node = -1
            if node < 0 and top > 0:
                top -= 1
                node, bound = stack_node[top], stack_entry[top]
        return count

    @ti.func
    def _breadth_first_cut(
        self,
        root,
        origin,
        forward,
        n0,
        n1,
        n2,
        n3,
        near,
        t_far,
        cut_node: ti.template(),
        cut_bound: ti.template(),
        stack_node: ti.template(),
        stack_entry: ti.template(),
    ):
        """The cut of a large scene, unsorted: a breadth-first walk of the BVH with the tile's frustum.

        A first-in first-out queue of subtrees (in ``stack_node`` / ``stack_entry``, used as a ring of
        ``_CUT_SIZE`` entries) starts at the root; a popped inner node queues those of its children inside
        the frustum, a popped leaf joins the cut, and once the cut with the queue would overflow every
        popped subtree joins it unexpanded. Returns the number of entries.
        """
        count = 0
        head = 0
        queued = 0
        inside, bound = self._frustum_box(root, origin, forward, n0, n1, n2, n3, near, t_far)
        if inside:
            stack_node[0], stack_entry[0] = root, bound
            queued = 1
        while queued > 0:
            node, bound = stack_node[head], stack_entry[head]
            head = (head + 1) % _CUT_SIZE
            queued -= 1
            # Expanding adds at most one entry net (two children for the node); the cut stays <= _CUT_SIZE.
            if ti.bit_cast(self.bank.nodes[node][7], ti.i32) > 0 or count + queued + 2 > _CUT_SIZE:
                cut_node[count], cut_bound[count] = node, bound
                count += 1
            else:
                left, in_left, left_bound, right, in_right, right_bound = self._frustum_children(
                    node, origin, forward, n0, n1, n2, n3, near, t_far
                )
                if in_left:
                    tail = (head + queued) % _CUT_SIZE
                    stack_node[tail], stack_entry[tail] = left, left_bound
                    queued += 1
                if in_right:
                    tail = (head + queued) % _CUT_SIZE
                    stack_node[tail], stack_entry[tail] = right, right_bound
                    queued += 1
        return count

    @ti.func
    def _frustum_cut(
        self,
        scene,
        origin,
        forward,
        n0,
        n1,
        n2,
        n3,
        near,
        t_far,
        cut_node: ti.template(),
        cut_bound: ti.template(),
        stack_node: ti.template(),
        stack_entry: ti.template(),
    ):
        """The tile's cut: subtrees that together hold every hit of the tile's rays, by z-depth bound.

        Returns the number of entries, sorted by their z-depth lower bound, so that a ray may stop at the
        first entry that lies behind its best hit. The walk that fills the cut depends on the scene's size
        (``_BREADTH_FIRST_TRIANGLES``). Depth first, a cut that fills holds the leaves of one path and
        the large siblings pending along it, which most rays then walk from near the root; breadth first,
        it is one level of the tree (or near it) wherever it fills: subtrees of similar size, each seen
        by a few of the tile's rays. On scenes of a few thousand triangles the depth-first walk is the
        faster by a few per cent (results/benchmarks/cpu-2core.txt).
        """
        root = self.bank.scene_root[scene]
        count = 0
        if self.bank.scene_triangles[scene] > _BREADTH_FIRST_TRIANGLES:
            count = self._breadth_first_cut(
                root, origin, forward, n0, n1, n2, n3, near, t_far, cut_node, cut_bound, stack_node, stack_entry
            )
        else:
            count = self._depth_first_cut(
                root, origin, forward, n0, n1, n2, n3, near, t_far, cut_node, cut_bound, stack_node, stack_entry
            )
        # Insertion sort by bound (at most _CUT_SIZE entries).
        for k in range(1, count):
            held_node, held_bound = cut_node[k], cut_bound[k]
            m = k
            while m > 0 and cut_bound[m - 1] > held_bound:
                cut_node[m], cut_bound[m] = cut_node[m - 1], cut_bound[m - 1]
                m -= 1
            cut_node[m], cut_bound[m] = held_node, held_bound
        return count

    @ti.func
    def _screen_rect(self, node, origin, forward, right, up):
        """Image-plane rectangle (a_lo, a_hi, b_lo, b_hi) that holds every ray f + a r - b u into a box.

        A ray through point q (relative to the origin) has a = q.r / q.f and b = -q.u / q.f; over a box
        in front of the camera these ratios are extreme at its corners. A box that reaches behind the
        camera plane gets the whole plane.
        """
        record = self.bank.nodes[node]
        lo = ti.math.vec3(record[0], record[1], record[2]) - origin
        hi = ti.math.vec3(record[3], record[4], record[5]) - origin
        a_lo, a_hi = -ti.math.inf, ti.math.inf
        b_lo, b_hi = -ti.math.inf, ti.math.inf
        z_lo = ti.min(forward * lo, forward * hi)
        if z_lo[0] + z_lo[1] + z_lo[2] > _RECT_MIN_DEPTH:
            a_lo, a_hi = ti.math.inf, -ti.math.inf
            b_lo, b_hi = ti.math.inf, -ti.math.inf
            for corner in ti.static(range(8)):
                q = ti.math.vec3(
                    hi[0] if corner & 1 else lo[0], hi[1] if corner & 2 else lo[1], hi[2] if corner & 4 else lo[2]
                )
                inv_z = 1.0 / ti.math.dot(q, forward)
                a = ti.math.dot(q, right) * inv_z
                b = -ti.math.dot(q, up) * inv_z
                a_lo, a_hi = ti.min(a_lo, a), ti.max(a_hi, a)
                b_lo, b_hi = ti.min(b_lo, b), ti.max(b_hi, b)
            margin_a = _RECT_SLACK * (1.0 + ti.abs(a_lo) + ti.abs(a_hi))
            margin_b = _RECT_SLACK * (1.0 + ti.abs(b_lo) + ti.abs(b_hi))
            a_lo, a_hi = a_lo - margin_a, a_hi + margin_a
            b_lo, b_hi = b_lo - margin_b, b_hi + margin_b
        return a_lo, a_hi, b_lo, b_hi

    @ti.func
    def _cast_cut(
        self,
        origin,
        direction,
        near,
        far,
        entries,
        cut_node: ti.template(),
        cut_bound: ti.template(),
        stack_node: ti.template(),
        stack_entry: ti.template(),
    ):
        """One camera ray against the ground and the subtrees of its tile's cut: (t, kind, triangle or -1).

        ``entries`` has bit k set when cut entry k's image-plane rectangle holds the ray. The entries
        are sorted by z-depth bound, so skipping those without the bit keeps the stop at the first one
        behind the best hit exact.
        """
        t_max, kind, t_walk = self._ground(origin, direction, near, far, 1)
        inv_direction = self._inverse(direction)
        best_t = t_walk
        best_tri = -1
        k = 0
        while entries != 0:
            if entries & 1:
                if cut_bound[k] >= best_t:
                    break
                best_t, best_tri = self._walk(
                    cut_node[k], origin, direction, inv_direction, near, best_t, best_tri, stack_node, stack_entry
                )
            entries >>= ti.u32(1)
            k += 1
        t, kind = self._resolve(best_t, best_tri, t_max, kind)
        return t, kind, best_tri

    @ti.kernel
    def _render_kernel(
        self,
        poses: ti.types.ndarray(dtype=ti.f32, ndim=3),
        scene_ids: ti.types.ndarray(dtype=ti.i32, ndim=1),
        depth: ti.types.ndarray(dtype=ti.f32, ndim=4),
        hit_kind: ti.types.ndarray(dtype=ti.u8, ndim=4),
        triangle_id: ti.types.ndarray(dtype=ti.i32, ndim=4),
        gray: ti.types.ndarray(dtype=ti.u8, ndim=4),
        rgb: ti.types.ndarray(dtype=ti.u8, ndim=5),
        with_rgb: ti.template(),
        gray_size: ti.i32,
        focal_px: ti.f32,
        gray_focal_px: ti.f32,
        near: ti.f32,
        far: ti.f32,
    ):
        num_drones = poses.shape[1]
        height, width = depth.shape[2], depth.shape[3]
        depth_tiles = ((width + _TILE - 1) // _TILE) * ((height + _TILE - 1) // _TILE)
        gray_tiles = ((gray_size + _TILE - 1) // _TILE) ** 2
        # Tiles of the depth image and of the grayscale view of every view in one flat parallel loop.
        for view, tile in ti.ndrange(poses.shape[0] * num_drones, depth_tiles + gray_tiles):
            env = view // num_drones
            drone = view % num_drones
            origin = ti.math.vec3(poses[env, drone, 0], poses[env, drone, 1], poses[env, drone, 2])
            forward, right, up = camera_basis(poses[env, drone, 3], poses[env, drone, 4])
            is_gray = tile >= depth_tiles
            index, rows, cols, focal = tile, height, width, focal_px
            if is_gray:
                index, rows, cols, focal = tile - depth_tiles, gray_size, gray_size, gray_focal_px
            across = (cols + _TILE - 1) // _TILE
            i0 = (index // across) * _TILE
            j0 = (index % across) * _TILE
            # The tile's rays f + a r - b u span a in [a0, a1], b in [b0, b1] (pixel edges: half a
            # pixel of margin around the outermost ray). Inward normals of the four side planes:
            a0 = (j0 - cols * 0.5) / focal
            a1 = (j0 + _TILE - cols * 0.5) / focal
            b0 = (i0 - rows * 0.5) / focal
            b1 = (i0 + _TILE - rows * 0.5) / focal
            n0 = right - a0 * forward
            n1 = a1 * forward - right
            n2 = -up - b0 * forward
            n3 = up + b1 * forward
            stack_node = ti.Vector([0] * _STACK_SIZE, dt=ti.i32)
            stack_entry = ti.Vector([0.0] * _STACK_SIZE, dt=ti.f32)
            cut_node = ti.Vector([0] * _CUT_SIZE, dt=ti.i32)
            cut_bound = ti.Vector([0.0] * _CUT_SIZE, dt=ti.f32)
            cut_count = self._frustum_cut(
                scene_ids[env],
                origin,
                forward,
                n0,
                n1,
                n2,
                n3,
                near,
                far * _GROUND_TIE,
                cut_node,
                cut_bound,
                stack_node,
                stack_entry,
            )
            # Which cut entries each column and each row of the tile can see: a ray's a depends on
            # its column only and b on its row only, so the rectangle test of entry k for pixel
            # (i, j) is bit k of column_entries[j - j0] & row_entries[i - i0], and a ray loops over
            # the entries it can see instead of testing every rectangle.
            column_entries = ti.Vector([0] * _TILE, dt=ti.u32)
            row_entries = ti.Vector([0] * _TILE, dt=ti.u32)
            for k in range(cut_count):
                a_lo, a_hi, b_lo, b_hi = self._screen_rect(cut_node[k], origin, forward, right, up)
                bit = ti.u32(1) << ti.u32(k)
                for step in range(_TILE):
                    a, b = pixel_offsets(i0 + step, j0 + step, cols, rows, focal)
                    if a >= a_lo and a <= a_hi:
                        column_entries[step] |= bit
                    if b >= b_lo and b <= b_hi:
                        row_entries[step] |= bit
            for within in range(_TILE * _TILE):
                i = i0 + within // _TILE
                j = j0 + within % _TILE
                if i < rows and j < cols:
                    direction = pixel_direction(forward, right, up, i, j, cols, rows, focal)
                    t, kind, tri = self._cast_cut(
                        origin,
                        direction,
                        near,
                        far,
                        column_entries[within % _TILE] & row_entries[within // _TILE],
                        cut_node,
                        cut_bound,
                        stack_node,
                        stack_entry,
                    )
                    if is_gray:
                        value = 0.0
                        color = ti.math.vec3(0.0)
                        if kind == HIT_BUILDING:
                            value, color = self._shade(tri, origin, direction)
                        elif kind == HIT_GROUND:
                            value = GROUND_GRAY
                            color = ti.math.vec3(GROUND_GRAY)
                        gray[env, drone, i, j] = ti.u8(ti.min(ti.round(value), 255.0))
                        if ti.static(with_rgb):
                            for c in ti.static(range(3)):
                                rgb[env, drone, i, j, c] = ti.u8(ti.min(ti.round(color[c]), 255.0))
                    else:
                        depth[env, drone, i, j] = t
                        hit_kind[env, drone, i, j] = ti.u8(kind)
                        triangle_id[env, drone, i, j] = self._original_triangle(tri)

    @ti.kernel
    def _rays_kernel(
        self,
        origins: ti.types.ndarray(dtype=ti.f32, ndim=2),
        directions: ti.types.ndarray(dtype=ti.f32, ndim=2),
        scene_ids: ti.types.ndarray(dtype=ti.i32, ndim=1),
        t_hit: ti.types.ndarray(dtype=ti.f32, ndim=1),
        hit_kind: ti.types.ndarray(dtype=ti.u8, ndim=1),
        triangle_id: ti.types.ndarray(dtype=ti.i32, ndim=1),
        near: ti.f32,
        far: ti.f32,
        ground: ti.i32,
    ):
        for r in range(origins.shape[0]):
            origin = ti.math.vec3(origins[r, 0], origins[r, 1], origins[r, 2])
            direction = ti.math.vec3(directions[r, 0], directions[r, 1], directions[r, 2])
            t, kind, tri = self._cast(scene_ids[r], origin, direction, near, far, ground)
            t_hit[r] = t
            hit_kind[r] = ti.u8(kind)
            triangle_id[r] = self._original_triangle(tri)

    # ------------------------------------------------------------------ host API

    def _buffers_for(self, key: tuple, shapes: dict[str, tuple[tuple[int, ...], object]]) -> dict[str, ti.Ndarray]:
        """Device buffers for one batch shape: made on first use, then reused (kept for a few shapes)."""
        buffers = self._buffers.get(key)
        if buffers is None:
            buffers = {name: ti.ndarray(dtype, shape) for name, (shape, dtype) in shapes.items()}
            self._buffers[key] = buffers
            while len(self._buffers) > _BUFFER_SHAPES_KEPT:
                self._buffers.popitem(last=False)
        else:
            self._buffers.move_to_end(key)
        return buffers

    def _check_scene_ids(self, scene_ids: np.ndarray, count: int, name: str = "scene_ids") -> np.ndarray:
        ids = np.asarray(scene_ids)
        if ids.ndim == 0:
            ids = np.full(count, ids)
        if ids.shape != (count,):
            raise ValueError(f"{name}: expected shape ({count},), got {ids.shape}")
        if not np.issubdtype(ids.dtype, np.integer):
            raise ValueError(f"{name}: expected integer scene indices, got dtype {ids.dtype}")
        if ids.size and (ids.min() < 0 or ids.max() >= self.bank.num_scenes):
            raise ValueError(f"{name}: indices must lie in [0, {self.bank.num_scenes}), got {ids.min()}..{ids.max()}")
        return ids.astype(np.int32)

    def render(self, poses: np.ndarray, scene_ids: np.ndarray) -> dict[str, object]:
        """Render every view of a batch in one kernel launch.

        Args:
            poses: (N, A, 5) float32 poses (x, y, z in metres, pitch, yaw in radians); (A, 5) is read as N = 1.
            scene_ids: (N,) int, the bank scene that env n sees (a scalar applies to every env).

        Returns:
            A dict of numpy arrays: ``depth`` (N, A, H, W) float32 z-depth in metres (0: no hit within
            near and far), ``hit_kind`` (N, A, H, W) uint8 (0 sky, 1 ground, 2 building),
            ``triangle_id`` (N, A, H, W) int32 (index into the original mesh's triangles, -1 where no
            building is hit), ``gray`` (N, A, G, G) uint8; with ``rgb`` set, ``rgb`` (N, A, G, G, 3)
            uint8 (the gray view's colour twin); plus ``fov_deg`` (float) and ``poses`` (the (N, A, 5)
            float32 poses used).

        Raises:
            ValueError: poses of the wrong shape or with NaN or infinite values; scene ids out of range.
        """
        poses = _check_array(poses, "poses", np.ndim(poses), 5)
        if poses.ndim == 2:
            poses = poses[None]
        if poses.ndim != 3:
            raise ValueError(f"poses: expected shape (N, A, 5), got {poses.shape}")
        if not np.all(np.isfinite(poses)):
            raise ValueError("poses: contain NaN or infinite values")
        poses = np.ascontiguousarray(poses, dtype=np.float32)
        num_envs, num_drones = poses.shape[:2]
        ids = self._check_scene_ids(scene_ids, num_envs)
        gray_side = max(self.gray_size, 1)  # a Taichi ndarray cannot have a zero-sized axis
        shapes = {
            "poses": ((num_envs, num_drones, 5), ti.f32),
            "scene_ids": ((num_envs,), ti.i32),
            "depth": ((num_envs, num_drones, self.height, self.width), ti.f32),
            "hit_kind": ((num_envs, num_drones, self.height, self.width), ti.u8),
            "triangle_id": ((num_envs, num_drones, self.height, self.width), ti.i32),
            "gray": ((num_envs, num_drones, gray_side, gray_side), ti.u8),
            # Without colour the kernel writes no RGB: one texel of a placeholder keeps its signature.
            "rgb": ((num_envs, num_drones, gray_side, gray_side, 3) if self.rgb else (1, 1, 1, 1, 3), ti.u8),
        }
        key = ("render", num_envs, num_drones)
        if backend.current_arch() == "cpu":
            # On the CPU a kernel reads and writes numpy arrays in place: the frame is rendered
            # straight into fresh arrays (the caller's to keep), with no device buffer and no copy out.
            frame = {name: np.empty(shape, _NUMPY_DTYPES[dtype]) for name, (shape, dtype) in shapes.items()}
            frame["poses"], frame["scene_ids"] = poses, ids
            self._launch(frame)
            self._last = (key, shapes, frame)
        else:
            buffers = self._buffers_for(key, shapes)
            buffers["poses"].from_numpy(poses)
            buffers["scene_ids"].from_numpy(ids)
            self._launch(buffers)
            self._last = (key, shapes, None)
            names = ("depth", "hit_kind", "triangle_id", "gray") + (("rgb",) if self.rgb else ())
            frame = {name: buffers[name].to_numpy() for name in names}
        gray, rgb = frame["gray"], frame["rgb"]
        if self.gray_size == 0:
            gray = np.zeros((num_envs, num_drones, 0, 0), dtype=np.uint8)
            rgb = np.zeros((num_envs, num_drones, 0, 0, 3), dtype=np.uint8)
        result = {
            "depth": frame["depth"],
            "hit_kind": frame["hit_kind"],
            "triangle_id": frame["triangle_id"],
            "gray": gray,
            "fov_deg": self.fov_deg,
            "poses": poses.copy(),
        }
        if self.rgb:
            result["rgb"] = rgb
        return result

    def _launch(self, arrays: dict[str, object]) -> None:
        """Run the render kernel on a dict of arrays (numpy on the CPU, Taichi ndarrays elsewhere)."""
        self._render_kernel(
            arrays["poses"],
            arrays["scene_ids"],
            arrays["depth"],
            arrays["hit_kind"],
            arrays["triangle_id"],
            arrays["gray"],
            arrays["rgb"],
            self.rgb,
            self.gray_size,
            self.focal_px,
            self.gray_focal_px,
            self.near,
            self.far,
        )

    def device_buffers(self) -> dict[str, ti.Ndarray]:
        """The Taichi ndarrays that hold what the last :meth:`render` wrote (depth, hit_kind, triangle_id, gray, poses).

        Later device stages (occupancy, coverage) can read them without a round trip through the host.
        They are overwritten by the next render of the same batch shape. On the CPU, where a frame is
        rendered straight into numpy arrays, this call fills them from the last frame.
        """
        if self._last is None:
            raise RuntimeError("device_buffers: nothing rendered yet")
        key, shapes, frame = self._last
        buffers = self._buffers_for(key, shapes)
        if frame is not None:
            for name, array in frame.items():
                buffers[name].from_numpy(array)
            self._last = (key, shapes, None)
        return dict(buffers)

    def render_rays(
        self,
        origins: np.ndarray,
        directions: np.ndarray,
        scene_ids: np.ndarray | int = 0,
        ground: bool = True,
    ) -> dict[str, np.ndarray]:
        """Cast arbitrary rays (for tests and benchmarks on exactly the rays another tracer gets).

        Args:
            origins: (R, 3) ray origins in metres.
            directions: (R, 3) directions (any nonzero length).
            scene_ids: (R,) int bank scene of each ray, or one int for all.
            ground: also intersect the ground plane z = 0.

        Returns:
            ``t`` (R,) float32 ray parameter of the hit in units of ``|direction|`` (0: none within
            [near, far]), ``hit_kind`` (R,) uint8, ``triangle_id`` (R,) int32 (original mesh index, -1).
        """
        origins = _check_array(origins, "origins", 2, 3)
        directions = _check_array(directions, "directions", 2, 3)
        if directions.shape != origins.shape:
            raise ValueError(f"directions: shape {directions.shape} differs from origins' {origins.shape}")
        for name, array in (("origins", origins), ("directions", directions)):
            if not np.all(np.isfinite(array)):
                raise ValueError(f"{name}: contain NaN or infinite values")
        count = origins.shape[0]
        ids = self._check_scene_ids(scene_ids, count)
        buffers = self._buffers_for(
            ("rays", count),
            {
                "origins": ((count, 3), ti.f32),
                "directions": ((count, 3), ti.f32),
                "scene_ids": ((count,), ti.i32),
                "t": ((count,), ti.f32),
                "hit_kind": ((count,), ti.u8),
                "triangle_id": ((count,), ti.i32),
            },
        )
        buffers["origins"].from_numpy(np.ascontiguousarray(origins, dtype=np.float32))
        buffers["directions"].from_numpy(np.ascontiguousarray(directions, dtype=np.float32))
        buffers["scene_ids"].from_numpy(ids)
        self._rays_kernel(
            buffers["origins"],
            buffers["directions"],
            buffers["scene_ids"],
            buffers["t"],
            buffers["hit_kind"],
            buffers["triangle_id"],
            self.near,
            self.far,
            int(bool(ground)),
        )
        return {name: buffers[name].to_numpy() for name in ("t", "hit_kind", "triangle_id")}
