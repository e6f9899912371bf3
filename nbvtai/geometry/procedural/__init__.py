"""Procedural buildings in the spirit of Houses3K: wings, storeys, roofs, openings and add-ons, as a :class:`Mesh`.

A building is a union of convex parts (boxes and small convex hulls): wing cores, facade piers around
recessed windows and doors, roof slabs with overhanging eaves, gable and shed wall prisms, chimneys,
dormers, porches on columns, balconies with parapets, annexes. The union's surface is computed exactly
(:func:`union_surface`): every part's faces are clipped against every other part, so no face lies inside
the solid and touching faces (a pier against the core it sits on) vanish. That matters for coverage: a
ground-truth point on a hidden interior face could never be seen and would cap the coverage ratio.

Families (:data:`FAMILIES`) are distributions over the parts; the test split uses families that training
never sees (:data:`TEST_FAMILIES`), as Houses3K's test batch does. Everything is deterministic per seed.
Units are metres; the base lies on z = 0 and the footprint is centred at the origin.

The generator is split at its seams: :mod:`~nbvtai.geometry.procedural.csg` (convex parts and their union),
:mod:`~nbvtai.geometry.procedural.families` (the family table), :mod:`~nbvtai.geometry.procedural.layout`
(wings of a footprint), :mod:`~nbvtai.geometry.procedural.parts` (facades, roofs, add-ons) and
:mod:`~nbvtai.geometry.procedural.textures` (the materials' images and planar UVs). This module
is the public face: :class:`BuildingSpec`, :func:`house_specs`, :func:`generate_building`.

Objects that are not houses (towers, arches, shelving, blobs, vehicles, rings, ...) come from
:mod:`~nbvtai.geometry.procedural.objects` in categories (:data:`CATEGORIES`, the unseen ones in
:data:`TEST_CATEGORIES`): :class:`ObjectSpec`, :func:`object_specs`, :func:`generate_object`.
:func:`generate` builds any kind of spec.

Random shapes for training only (unions and differences of primitives with openings, cavities, overhangs,
thin parts, holes through and several parts; not a test category) come from
:mod:`~nbvtai.geometry.procedural.shapes`: :class:`ShapeSpec`, :func:`shape_specs`, :func:`generate_shape`.
"""

from __future__ import annotations

import hashlib
import math
import re
from dataclasses import dataclass

import numpy as np

from nbvtai.geometry.mesh import Mesh
from nbvtai.geometry.procedural.csg import ConvexPart, box_part, hull_part, union_surface
from nbvtai.geometry.procedural.families import FAMILIES, TEST_FAMILIES, TRAIN_FAMILIES, Family
from nbvtai.geometry.procedural.layout import draw_uniform, layout_wings
from nbvtai.geometry.procedural.objects import (
    CATEGORIES,
    OBJECT_GENERATOR_VERSION,
    TEST_CATEGORIES,
    TRAIN_CATEGORIES,
    ObjectSpec,
    generate_object,
)
from nbvtai.geometry.procedural.parts import Palette, Style, balcony_parts, facade_parts, porch_parts, roof_parts
from nbvtai.geometry.procedural.shapes import (
    SHAPE_CATEGORY,
    SHAPE_GENERATOR_VERSION,
    ShapeSpec,
    generate_shape,
    random_shape,
)
from nbvtai.geometry.procedural.textures import HOUSE_TEXTURE_VERSION, WALL_KINDS, texture_house

__all__ = [
    "CATEGORIES",
    "FAMILIES",
    "GENERATOR_INFO_KEYS",
    "HOUSE_TEXTURE_VERSION",
    "OBJECT_GENERATOR_VERSION",
    "SHAPE_GENERATOR_VERSION",
    "TEST_CATEGORIES",
    "TRAIN_CATEGORIES",
    "TEST_FAMILIES",
    "TRAIN_FAMILIES",
    "BuildingSpec",
    "ConvexPart",
    "Family",
    "ObjectSpec",
    "ShapeSpec",
    "box_part",
    "generate",
    "generate_building",
    "generate_object",
    "generate_shape",
    "house_specs",
    "object_specs",
    "random_shape",
    "shape_specs",
    "hull_part",
    "union_surface",
]


@dataclass(frozen=True)
class BuildingSpec:
    """What determines one procedural building: its name, family, seed and the version of its textures."""

    name: str
    family: str
    seed: int
    textures: int = HOUSE_TEXTURE_VERSION
    """:data:`HOUSE_TEXTURE_VERSION` for textured materials, 0 for the untextured houses of earlier
    datasets (palette albedo alone); part of the spec, so a new version makes only house scenes stale."""

    @property
    def source(self) -> str:
        """The generator's description, stored as the mesh's source."""
        return f"procedural:houses/{self.family}/seed={self.seed}"


def _spec_seed(base_seed: int, family: str, index: int) -> int:
    """A 63-bit seed for building ``index`` of ``family``: stable across Python versions and processes."""
    digest = hashlib.sha256(f"{base_seed}:{family}:{index}".encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1


def _round_robin(count: int, names: tuple[str, ...], known, what: str):
    """``(name, index within that name)`` for ``count`` items spread round-robin over ``names``."""
    unknown = [n for n in names if n not in known]
    if unknown:
        raise ValueError(f"unknown {what} {unknown}; known: {', '.join(known)}")
    if not names:
        raise ValueError(f"{what}: at least one is needed")
    return [(names[i % len(names)], i // len(names)) for i in range(count)]


SCENE_NAME_PATTERN = re.compile(r"(?P<kind>[a-z]+)_(?P<group>[a-z0-9]+)_(?P<index>[0-9]{4,})")
"""A generated scene's name: ``<kind>_<group>_<index>``, the group a house family, an object category or
``random`` for random shapes (``house_chalet_0003``, ``object_ring_0012``, ``shape_random_12345``), the index
four digits or more."""


def scene_name(prefix: str, group: str, index: int) -> str:
    """The name of the ``index``-th generated scene of a family or category (:data:`SCENE_NAME_PATTERN`)."""
    return f"{prefix}_{group}_{index:04d}"


def scene_group(name: str) -> str | None:
    """The house family or object category in a generated scene's name; None for any other name."""
    match = SCENE_NAME_PATTERN.fullmatch(name)
    return match["group"] if match else None


def house_specs(
    count: int, seed: int = 0, families: tuple[str, ...] | list[str] | None = None, prefix: str = "house"
) -> list[BuildingSpec]:
    """``count`` building specs spread round-robin over ``families`` (default: all), deterministic in ``seed``."""
    families = tuple(families) if families is not None else tuple(FAMILIES)
    return [
        BuildingSpec(scene_name(prefix, family, index), family, _spec_seed(seed, family, index))
        for family, index in _round_robin(count, families, FAMILIES, "building families")
    ]


def object_specs(
    count: int, seed: int = 0, categories: tuple[str, ...] | list[str] | None = None, prefix: str = "object"
) -> list[ObjectSpec]:
    """``count`` object specs spread round-robin over ``categories`` (default: all), deterministic in ``seed``.

    Seeds are drawn as the houses' are, from ``objects/<category>``, so no object shares a house's stream.
    """
    categories = tuple(categories) if categories is not None else tuple(CATEGORIES)
    return [
        ObjectSpec(scene_name(prefix, category, index), category, _spec_seed(seed, f"objects/{category}", index))
        for category, index in _round_robin(count, categories, CATEGORIES, "object categories")
    ]


def shape_specs(count: int, seed: int = 0, prefix: str = "shape") -> list[ShapeSpec]:
    """``count`` random-shape specs ``shape_random_<index>``, deterministic in ``seed``.

    Seeds are drawn as the houses' are, from ``shapes/random``, so no shape shares a house's or an object's stream.
    """
    stream = f"shapes/{SHAPE_CATEGORY}"
    return [
        ShapeSpec(scene_name(prefix, SHAPE_CATEGORY, i), SHAPE_CATEGORY, _spec_seed(seed, stream, i))
        for i in range(count)
    ]


GENERATOR_INFO_KEYS = (
    "family", "category", "seed", "variant", "footprint", "storeys", "roof", "genus", "components", "features"
)  # fmt: skip
"""The keys of a generated mesh's ``info`` that a scene's meta.json records under ``generator``."""


def generate(spec: BuildingSpec | ObjectSpec | ShapeSpec) -> Mesh:
    """The mesh of a house spec (:func:`generate_building`), an object spec (:func:`generate_object`) or a
    random-shape spec (:func:`generate_shape`)."""
    if isinstance(spec, ShapeSpec):
        return generate_shape(spec)
    return generate_object(spec) if isinstance(spec, ObjectSpec) else generate_building(spec)


def generate_building(spec: BuildingSpec | int, family: str | None = None) -> Mesh:
    """Generate one building as a :class:`Mesh` (metres, base on z = 0, footprint centred at the origin).

    Args:
        spec: a :class:`BuildingSpec`, or an integer seed (then ``family`` picks the family, default the
            first training family).
        family: the family name when ``spec`` is a seed.

    Returns:
        A mesh whose ``info`` records the family, footprint, storeys, roof kind and the parts drawn.
    """
    if not isinstance(spec, BuildingSpec):
        name = family or TRAIN_FAMILIES[0]
        spec = BuildingSpec(f"house_{name}_seed{int(spec)}", name, int(spec))
    if spec.family not in FAMILIES:
        raise ValueError(f"unknown building family {spec.family!r}; known: {', '.join(FAMILIES)}")
    fam = FAMILIES[spec.family]
    rng = np.random.default_rng(spec.seed)
    footprint, wings = layout_wings(rng, fam)
    palette = Palette(
        wall=draw_uniform(rng, fam.wall_albedo),
        roof=draw_uniform(rng, fam.roof_albedo),
        trim=draw_uniform(rng, fam.trim_albedo),
        window=draw_uniform(rng, fam.window_albedo),
        door=draw_uniform(rng, fam.door_albedo),
    )
    style = Style(
        storey_height=round(draw_uniform(rng, fam.storey_height_m) * 20) / 20,
        pitch=math.tan(math.radians(draw_uniform(rng, fam.pitch_deg))),
        overhang=round(draw_uniform(rng, fam.overhang_m) * 20) / 20,
        recess=float(rng.choice([0.15, 0.2, 0.25])),
        window_spacing=draw_uniform(rng, fam.window_spacing_m),
        window_width=draw_uniform(rng, fam.window_size_m[:2]),
        window_height=draw_uniform(rng, fam.window_size_m[2:]),
        sill_height=0.9 if fam.window_size_m[3] < 2.0 else 0.3,
        sills=bool(rng.random() < fam.p_sill),
        parapet=bool(rng.random() < fam.p_parapet),
        palette=palette,
    )
    parts: list[ConvexPart] = []
    added: list[str] = []
    main = wings[0]
    balcony_side = None
    if main.storeys >= 2 and rng.random() < fam.p_balcony:
        balcony_side = "+y" if main.door_side == "-y" else "-y"
        if footprint in ("U", "courtyard"):
            balcony_side = "-y"
    for index, wing in enumerate(wings):
        parts += facade_parts(wing, index, wings, style, balcony_side if index == 0 else None)
        parts += roof_parts(wing, style, rng, fam)
    if balcony_side is not None:
        parts += balcony_parts(main, balcony_side, style, rng)
        added.append("balcony")
    if rng.random() < fam.p_porch:
        parts += porch_parts(main, style, rng)
        added.append("porch")
    if wings[-1].annex:
        added.append("annex")
    triangles, albedo = union_surface(parts)
    # Each face keeps its part's albedo, which names its palette entry (draws from continuous ranges).
    materials = np.full(len(albedo), "trim", dtype=object)
    for material in ("door", "trim", "roof", "window", "wall"):
        materials[albedo == np.float32(getattr(palette, material))] = material
    corners = triangles.reshape(-1, 3)
    # Centre the footprint at the origin; round so that shared corners become one vertex exactly.
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    corners = corners - np.array([(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0, lo[2]])
    vertices, inverse = np.unique(np.round(corners, 6), axis=0, return_inverse=True)
    mesh = Mesh(
        vertices=vertices.astype(np.float32),
        triangles=inverse.reshape(-1, 3).astype(np.int32),
        albedo=albedo,
        name=spec.name,
        source=spec.source,
        info={
            "family": spec.family,
            "seed": spec.seed,
            "footprint": footprint,
            "storeys": int(main.storeys),
            "roof": main.roof,
            "wings": len(wings),
            "parts": len(parts),
            "extras": added,
        },
    )
    if spec.textures:
        # The wall's kind comes from the seed's low bit, not from ``rng``: the geometry's draws stay as they were.
        mesh = texture_house(mesh, materials, WALL_KINDS[spec.seed % len(WALL_KINDS)])
    return mesh
