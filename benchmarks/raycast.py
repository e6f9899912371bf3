"""Ray casting throughput of nbvtai's Taichi BVH renderer next to Open3D's RaycastingScene (Embree).

Prints, in one run, million rays per second of both on the same camera rays and their ratio, for
(a) 16 cameras x 128 x 128, (b) 4 x 400 x 400 and (c) 256 x 64 x 64, on a building of boxes (a few
thousand triangles), a ~100k-triangle sphere and a ~1M-triangle sphere, all at building size; the
BVH build time of the ~1M-triangle sphere (whose BVH the last table then renders); and the scene
bank's bytes.

    python benchmarks/raycast.py [--arch cpu] [--repeats 5] [--against ../other-checkout]

nbvtai's figure is the whole ``Renderer.render`` call (rays made on the device, depth + hit kind +
triangle id as numpy arrays, no grayscale; it also intersects the ground plane z = 0); Embree's
is ``cast_rays`` on the same rays, precomputed on the host (mesh only, t, ids, normals and barycentrics
out). Each figure is the best of ``--repeats`` runs after a warm-up that compiles and allocates; the runs
of the two (or three) take turns, so that a busy spell of a shared machine slows them alike.

``--against DIR`` also times the renderer of another checkout (its ``nbvtai/sim/raycast.py``, on this
checkout's scene bank) on the same rays, in turn with the others, and prints the ratio of this checkout's
rate to it: an A/B of a change to the traversal that the machine's noise between two runs would hide.
"""

from __future__ import annotations

import argparse
import importlib.util
import time
from pathlib import Path

import numpy as np
import open3d as o3d

from nbvtai import backend
from nbvtai.geometry.bvh import build_bvh
from nbvtai.geometry.camera import look_at_pose, pixel_directions
from nbvtai.geometry.mesh import Mesh, normalize

CASES = (("a", 16, 128), ("b", 4, 400), ("c", 256, 64))
"""(name, cameras, image side in pixels)."""


def _box(lo, hi, subdivisions: int) -> o3d.geometry.TriangleMesh:
    box = o3d.geometry.TriangleMesh.create_box(*(np.subtract(hi, lo)))
    box.translate(lo)
    return box.subdivide_midpoint(subdivisions)


def building_mesh() -> Mesh:
    """Walls, a gable roof and a porch, subdivided to a few thousand triangles."""
    parts = [_box((-6, -5, 0), (6, 5, 5), 3), _box((6, -2, 0), (8.5, 2, 2.5), 3), _box((-3, -5.5, 0), (-1, -5, 2.2), 2)]
    roof = o3d.geometry.TriangleMesh(
        o3d.utility.Vector3dVector(
            [[-6.5, -5.5, 5], [6.5, -5.5, 5], [6.5, 5.5, 5], [-6.5, 5.5, 5], [-6.5, 0, 8], [6.5, 0, 8]]
        ),
        o3d.utility.Vector3iVector(
            [[0, 1, 5], [0, 5, 4], [3, 4, 5], [3, 5, 2], [0, 4, 3], [1, 2, 5], [0, 3, 2], [0, 2, 1]]
        ),
    )
    parts.append(roof.subdivide_midpoint(3))
    merged = parts[0]
    for part in parts[1:]:
        merged += part
    return _to_mesh(merged, "building")


def _to_mesh(mesh: o3d.geometry.TriangleMesh, name: str) -> Mesh:
    triangles = np.asarray(mesh.triangles, dtype=np.int32)
    raw = Mesh(np.asarray(mesh.vertices, np.float32), triangles, np.full(len(triangles), 0.7, np.float32), name=name)
    return normalize(raw)


def sphere_mesh(resolution: int) -> Mesh:
    """A UV sphere of about 4 r^2 triangles, squashed to building size."""
    return _to_mesh(o3d.geometry.TriangleMesh.create_sphere(1.0, resolution=resolution), f"sphere{resolution}")


def ring_poses(cameras: int, seed: int = 0) -> np.ndarray:
    """Cameras on rings 10-14 m from the centre at 1-11 m height, looking at the building's middle."""
    rng = np.random.default_rng(seed)
    angle = rng.uniform(0, 2 * np.pi, cameras)
    radius = rng.uniform(10, 14, cameras)
    height = rng.uniform(1, 11, cameras)
    positions = np.stack([radius * np.cos(angle), radius * np.sin(angle), height], axis=1)
    return look_at_pose(positions, np.array([0.0, 0.0, 3.0]))


def _best_of_in_turn(functions: dict[str, object], repeats: int) -> dict[str, float]:
    """Best wall seconds of each function over ``repeats`` rounds, the functions taking turns in each round.

    Each round starts one function further on, so that every function runs in every slot equally often:
    timed against itself in a fixed order, the renderer in the second slot read 0-5 % faster.
    """
    best = {name: float("inf") for name in functions}
    names = list(functions)
    for round_index in range(repeats):
        shift = round_index % len(names)
        for name in names[shift:] + names[:shift]:
            start = time.perf_counter()
            functions[name]()
            best[name] = min(best[name], time.perf_counter() - start)
    return best


def _renderer_class_of(checkout: Path):
    """The ``Renderer`` class of another checkout's ``nbvtai/sim/raycast.py`` (imported under its own name)."""
    path = checkout / "nbvtai" / "sim" / "raycast.py"
    if not path.is_file():
        raise SystemExit(f"--against {checkout}: no {path} there")
    spec = importlib.util.spec_from_file_location("nbvtai_against_raycast", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.Renderer


def _compare(mesh: Mesh, bank, repeats: int, against=None) -> None:
    """Print the table of one mesh: nbvtai's and Embree's rate on the same rays of every camera batch."""
    from nbvtai.sim import Renderer  # after backend.init

    embree = o3d.t.geometry.RaycastingScene()
    embree.add_triangles(o3d.core.Tensor(mesh.vertices), o3d.core.Tensor(mesh.triangles.astype(np.uint32)))
    print(f"\n{mesh.name}: {mesh.num_triangles} triangles, {bank.total_nodes} BVH nodes")
    extra = f"{'--against':>12}{'ratio':>8}" if against is not None else ""
    print(f"{'case':<24}{'nbvtai Mrays/s':>16}{'Embree Mrays/s':>16}{'ratio':>8}{extra}")
    for name, cameras, side in CASES:
        classes = {"ours": Renderer} if against is None else {"ours": Renderer, "against": against}
        renderers = {key: cls(bank, width=side, height=side, fov_deg=90.0, gray_size=0) for key, cls in classes.items()}
        poses = ring_poses(cameras)
        directions = pixel_directions(poses, side, side, 90.0).reshape(-1, 3)
        origins = np.broadcast_to(poses[:, None, None, :3], (cameras, side, side, 3)).reshape(-1, 3)
        rays = o3d.core.Tensor(np.concatenate([origins, directions], axis=1).astype(np.float32))
        ids = np.zeros(1, dtype=np.int64)
        for renderer in renderers.values():
            renderer.render(poses[None], ids)  # compile and allocate before timing
        embree.cast_rays(rays)
        calls = {key: (lambda r=renderer, p=poses, i=ids: r.render(p[None], i)) for key, renderer in renderers.items()}
        calls["embree"] = lambda s=embree, r=rays: s.cast_rays(r)
        count = cameras * side * side
        rate = {key: count / seconds / 1e6 for key, seconds in _best_of_in_turn(calls, repeats).items()}
        label = f"({name}) {cameras} x {side}x{side}"
        row = f"{label:<24}{rate['ours']:>16.1f}{rate['embree']:>16.1f}{rate['ours'] / rate['embree']:>7.2f}x"
        if against is not None:
            row += f"{rate['against']:>12.1f}{rate['ours'] / rate['against']:>7.2f}x"
        print(row, flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arch", default="auto", help="Taichi arch (auto, cpu, cuda, vulkan)")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per case; the best is printed")
    parser.add_argument("--build-triangles", type=int, default=1_000_000, help="triangles of the BVH build test")
    parser.add_argument(
        "--against", type=Path, default=None, help="another checkout whose renderer is timed in turn (an A/B)"
    )
    args = parser.parse_args()
    arch = backend.init(args.arch)
    from nbvtai.sim import SceneBank

    against = None if args.against is None else _renderer_class_of(args.against)

    print(f"nbvtai on {arch}; Open3D {o3d.__version__} RaycastingScene (Embree) on the CPU")
    if args.against is not None:
        print(f"--against: the renderer of {args.against}")
    print(f"host: {backend.host_description()}")
    for mesh in (building_mesh(), sphere_mesh(158)):
        _compare(mesh, SceneBank([mesh]), args.repeats, against)

    # BVH build: a UV sphere of about the requested number of triangles, then its ray-cast table.
    resolution = int(np.sqrt(args.build_triangles / 4)) + 1  # a UV sphere has about 4 r^2 triangles
    big = sphere_mesh(resolution)
    corners = big.triangle_vertices()
    start = time.perf_counter()
    bvh = build_bvh(corners)
    elapsed = time.perf_counter() - start
    print(f"\nBVH build: {len(corners)} triangles in {elapsed:.2f} s ({bvh.num_nodes} nodes, depth {bvh.depth})")
    _compare(big, SceneBank([big], bvhs=[bvh]), args.repeats, against)

    # Scene bank memory: 256 scenes of ~5k triangles (the building, repeated).
    house = building_mesh()
    house_bank = SceneBank([house])
    per_triangle = house_bank.bytes_per_triangle
    print(
        f"scene bank: {per_triangle:.1f} bytes per triangle (nodes included); "
        f"256 scenes x 5k triangles = {per_triangle * 256 * 5000 / 1e6:.0f} MB"
    )


if __name__ == "__main__":
    main()
