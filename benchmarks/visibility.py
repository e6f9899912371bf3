"""How long does the visible ground truth (``nbv preprocess --gt visible``) take, and what does it keep?

For one procedural house of each family (every sampled surface point on the union's surface, so nearly all
should be kept), the GT points are sampled as preprocessing samples them, then
:func:`nbvtai.geometry.visibility.seen_from_poses` runs on them. Printed per house: the fraction kept and
the time of the test, beside the time of sampling the same points in the same process (the step of
preprocessing it follows). Then the cost of a hidden point, for which every direction is tried: points inside
a closed box, beside Open3D's own rate of casting the same number of rays.

    .venv/bin/python benchmarks/visibility.py [--points 100000] [--rays 1024]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import open3d as o3d

from nbvtai.geometry.mesh import Mesh, clean, normalize
from nbvtai.geometry.procedural import FAMILIES, generate_building, house_specs
from nbvtai.geometry.sampling import raycasting_scene, sample_points, visible_surface
from nbvtai.geometry.visibility import VISIBILITY_RAYS, box_surface, seen_from_poses


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=100_000, help="GT points per house")
    parser.add_argument("--rays", type=int, default=VISIBILITY_RAYS, help="directions per point")
    parser.add_argument("--sampler", default="blue-noise", help="GT sampler (the default recipe's)")
    parser.add_argument("--hidden", type=int, default=5000, help="hidden points for the cost per hidden point")
    args = parser.parse_args()

    print(f"{args.points} GT points per house ({args.sampler}), {args.rays} directions per point")
    for family in sorted(FAMILIES):
        mesh = normalize(clean(generate_building(house_specs(1, seed=3, families=[family])[0])))
        surface, _ = visible_surface(mesh)
        start = time.perf_counter()
        points = sample_points(surface, args.points, args.sampler, seed=0)
        sample_s = time.perf_counter() - start
        start = time.perf_counter()
        kept = seen_from_poses(mesh, points, rays=args.rays)
        visibility_s = time.perf_counter() - start
        print(
            f"{family:10s} {mesh.num_triangles:5d} triangles: kept {100 * kept.mean():7.3f} % "
            f"({int((~kept).sum())} hidden) in {visibility_s:5.2f} s; sampling them took {sample_s:5.2f} s"
        )

    vertices, triangles = box_surface((-5.0, -5.0, 0.0), (5.0, 5.0, 6.0))
    box = Mesh(vertices, triangles.astype(np.int32), np.ones(len(triangles), np.float32), name="box")
    inside = np.random.default_rng(0).uniform((-4, -4, 1), (4, 4, 5), (args.hidden, 3)).astype(np.float32)
    start = time.perf_counter()
    seen = seen_from_poses(box, inside, rays=args.rays)
    hidden_s = time.perf_counter() - start
    assert not seen.any()
    directions = np.random.default_rng(1).normal(size=(args.hidden * args.rays, 3)).astype(np.float32)
    rays = o3d.core.Tensor(np.concatenate([np.repeat(inside, args.rays, axis=0), directions], axis=1))
    scene = raycasting_scene(box)
    start = time.perf_counter()
    scene.cast_rays(rays)
    cast_s = time.perf_counter() - start
    print(
        f"hidden point: {1e3 * hidden_s / args.hidden:.3f} ms each ({args.hidden} inside a closed box); "
        f"Open3D casts its {args.rays} rays alone in {1e3 * cast_s / args.hidden:.3f} ms"
    )


if __name__ == "__main__":
    main()
