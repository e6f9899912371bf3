"""Random training shapes (nbvtai.geometry.procedural.shapes): determinism, closed surfaces, features, recipe, CLI."""

import hashlib
import subprocess
import sys
from functools import cache

import numpy as np
import pytest

from nbvtai.data import Dataset, DatasetError, load_recipe, procedural_jobs, recipe_jobs
from nbvtai.geometry.mesh import BUILDING_SIZE_M
from nbvtai.geometry.procedural import ShapeSpec, generate_shape, random_shape, scene_group, shape_specs
from nbvtai.geometry.procedural.shapes import FEATURES, OVERHANG_M, THIN_M, difference, polytope

SEEDS = tuple(range(16))
"""Seeds whose shapes show every feature at least once (each shape takes a fraction of a second)."""


@cache
def _shapes() -> tuple:
    return tuple(random_shape(seed) for seed in SEEDS)


def _digest(mesh) -> str:
    return hashlib.sha256(mesh.vertices.tobytes() + mesh.triangles.tobytes() + mesh.albedo.tobytes()).hexdigest()


class _Rays:
    """Open3D's ray casting on a mesh: the first hit's distance and whether it is a face's back side."""

    def __init__(self, mesh):
        import open3d as o3d

        corners = mesh.triangle_vertices().astype(np.float64)
        self.normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        self.scene = o3d.t.geometry.RaycastingScene()
        self.scene.add_triangles(o3d.core.Tensor(mesh.vertices), o3d.core.Tensor(mesh.triangles.astype(np.uint32)))

    def cast(self, origin, direction) -> tuple[float, bool, np.ndarray]:
        """(distance in metres, inf for a miss; hit from behind; the hit face's normal)."""
        import open3d as o3d

        ray = np.concatenate([origin, direction]).astype(np.float32)[None]
        hit = self.scene.cast_rays(o3d.core.Tensor(ray))
        t = float(hit["t_hit"].numpy()[0])
        if not np.isfinite(t):
            return t, False, np.zeros(3)
        normal = self.normals[int(hit["primitive_ids"].numpy()[0])]
        return t, bool(normal @ direction > 0.0), normal / np.linalg.norm(normal)


def _open3d_components_and_genus(mesh) -> tuple[bool, int, int]:
    """(closed and orientable; components; total genus) by Open3D, independently of the generator's count."""
    import open3d as o3d

    o3 = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(mesh.vertices.astype(np.float64)), o3d.utility.Vector3iVector(mesh.triangles)
    )
    closed = o3.is_edge_manifold(allow_boundary_edges=False) and o3.is_vertex_manifold() and o3.is_orientable()
    components = len(np.unique(np.asarray(o3.cluster_connected_triangles()[0])))
    return closed, components, (2 * components - o3.euler_poincare_characteristic()) // 2


def test_same_seed_gives_the_same_bytes_in_another_process():
    code = (
        "import hashlib; from nbvtai.geometry.procedural import random_shape; m = random_shape(11); "
        "print(hashlib.sha256(m.vertices.tobytes() + m.triangles.tobytes() + m.albedo.tobytes()).hexdigest())"
    )
    other = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert other == _digest(random_shape(11)) == _digest(_shapes()[SEEDS.index(11)])


def test_different_seeds_give_different_shapes():
    digests = {_digest(mesh) for mesh in _shapes()}
    assert len(digests) == len(SEEDS)
    extents = np.array([np.ptp(mesh.vertices, axis=0) for mesh in _shapes()])
    # Random proportions and scale: footprints and heights spread over a wide range.
    assert extents[:, 0].max() / extents[:, 0].min() > 1.5 and extents[:, 2].max() / extents[:, 2].min() > 1.5


def test_specs_give_tens_of_thousands_of_distinct_named_shapes():
    specs = shape_specs(20000, seed=0)
    assert len({s.seed for s in specs}) == len({s.name for s in specs}) == 20000
    assert specs[3].name == "shape_random_0003" and scene_group(specs[12345].name) == "random"
    assert shape_specs(4, seed=1)[:2] != specs[:2] and shape_specs(4, seed=0)[:3] == specs[:3]


@pytest.mark.parametrize("seed", SEEDS[:4])
def test_shapes_are_closed_and_outward(seed, back_face_hits):
    mesh = _shapes()[SEEDS.index(seed)]
    closed, components, _ = _open3d_components_and_genus(mesh)
    assert closed and components == mesh.info["components"]
    assert back_face_hits(mesh) == 0.0


def test_shapes_lie_in_the_building_box():
    for mesh in _shapes():
        lo, hi = mesh.bounds()
        assert np.all(hi - lo <= np.asarray(BUILDING_SIZE_M) + 1e-5), mesh.info["bounds_m"]
        assert abs(lo[2]) < 1e-6 and np.allclose(lo[:2] + hi[:2], 0.0, atol=1e-4)


def test_every_feature_occurs_and_each_claim_holds():
    seen: set[str] = set()
    for mesh in _shapes():
        rays = _Rays(mesh)
        _, components, genus = _open3d_components_and_genus(mesh)
        lo, hi = mesh.bounds()
        claimed = set(mesh.info["features"])
        seen |= claimed
        assert claimed <= set(FEATURES)
        assert ("parts" in claimed) <= (components > 1)
        for probe in mesh.info["probes"]:
            point, direction = np.array(probe["point_m"]), np.array(probe["direction"])
            feature = probe["feature"]
            if feature == "hole":  # a line through the bounding box that no face stops, round a handle
                assert np.all(point > lo) and np.all(point < hi) and genus > 0
                assert rays.cast(point - 40.0 * direction, direction)[0] == np.inf
            elif feature in ("opening", "cavity"):
                # From 1 m outside, through the opening: the ray passes the wall's plane and stops on an inside
                # face, seen from its front.
                t, behind, _ = rays.cast(point - direction, direction)
                assert 1.1 < t < 20.0 and not behind
                inside = point + (t - 1.05) * direction
                across = [a for a in np.eye(3) if abs(a @ direction) < 0.5]
                reach = [rays.cast(inside, s * a)[0] for a in across for s in (1.0, -1.0)]
                if feature == "cavity":  # closed on every side but the opening's, and wider than the opening
                    assert max(reach) < 20.0 and max(reach) > probe["aperture_m"]
            elif feature == "overhang":  # straight up from the ground or a sill to a face that looks down
                t, behind, normal = rays.cast(point + [0.0, 0.0, 0.01], direction)
                assert OVERHANG_M - 0.02 <= t < 20.0 and not behind and normal[2] < -0.5
            elif feature == "thin":  # inside a solid, at most THIN_M between its faces along the direction
                forward, backward = rays.cast(point, direction), rays.cast(point, -direction)
                assert forward[1] and backward[1] and forward[0] + backward[0] <= THIN_M + 1e-4
    assert seen == set(FEATURES)


def test_difference_of_boxes_has_the_volume_of_the_difference():
    from nbvtai.geometry.procedural.csg import box_part

    def volume(part) -> float:
        return sum(
            0.5 * float(np.cross(f[1:-1] - f[0], f[2:] - f[0]).sum(axis=0) @ p[:3]) * p[3] / 3.0
            for p, f in zip(part.planes, part.faces)
        )

    block = box_part((0, 0, 0), (4, 2, 3), 0.5)
    cutter = box_part((1, -1, 1), (2, 3, 2), 0.0)  # a 1 x 1 m hole through the 2 m depth
    pieces = difference(block, cutter)
    assert sum(volume(p) for p in pieces) == pytest.approx(24.0 - 2.0)
    assert all(p.albedo == 0.5 for p in pieces)
    assert polytope(np.vstack([block.planes, [[0, 0, -1, -3.0]]]), 0.5) is None  # z <= 3 and z >= 3: flat


def test_procedural_shapes_are_train_and_val_only():
    jobs = procedural_jobs(3, 0, seed=0, val=2, kind="shapes")
    assert [(j.name, j.split) for j in jobs] == [
        ("shape_random_0000", "train"), ("shape_random_0001", "train"), ("shape_random_0002", "train"),
        ("shape_random_0003", "val"), ("shape_random_0004", "val"),
    ]  # fmt: skip
    assert [j.spec for j in jobs] == shape_specs(5, seed=0)
    with pytest.raises(DatasetError, match="train and val only"):
        procedural_jobs(3, 1, kind="shapes")


def test_recipe_shapes_key_adds_shapes_and_leaves_the_rest(tmp_path):
    recipe = tmp_path / "r.yaml"
    recipe.write_text("procedural: {train: 2, test: 1}\nobjects: {train: 1}\n")
    before = recipe_jobs(load_recipe(recipe), recipe)
    recipe.write_text("procedural: {train: 2, test: 1}\nobjects: {train: 1}\nshapes: {train: 2, val: 1}\n")
    after = recipe_jobs(load_recipe(recipe), recipe)
    assert after[: len(before)] == before
    assert [(j.name, j.split) for j in after[len(before) :]] == [
        ("shape_random_0000", "train"), ("shape_random_0001", "train"), ("shape_random_0002", "val"),
    ]  # fmt: skip
    recipe.write_text("shapes: {train: 1, test: 1}\n")
    with pytest.raises(Exception, match="test"):
        load_recipe(recipe)


def test_cli_preprocess_procedural_shapes(tmp_path, procedural_cli):
    out = tmp_path / "shapes"
    procedural_cli("shapes", out)
    data = Dataset(out)
    assert data.scenes() == [f"shape_random_{i:04d}" for i in range(3)]
    assert set(data.splits) <= {"train", "val"}  # the default split's test share goes to train
    for spec in shape_specs(3, seed=0):
        meta = data.meta(spec.name)
        assert meta["generator"]["seed"] == spec.seed and set(meta["generator"]["features"]) <= set(FEATURES)
        # Shapes keep their generated size: the building box maps onto the default target box unscaled.
        generated = generate_shape(ShapeSpec(spec.name, spec.category, spec.seed)).bounds()
        np.testing.assert_allclose(data.load_mesh(spec.name).bounds(), generated, atol=1e-3)
        assert len(data.gt_points(spec.name)) > 0
