"""What normal maps and alpha cost in shading (issue 13), one core, Embree.

    .venv/bin/python bench/normal_alpha.py [--rays 200000] [--repeat 5] [--only opaque]

A floor of 2 x 2 x 2 triangles under a grid of straight camera rays (flat field, so
the numbers are shading and the secondary rays' tracer, not bending), one sun and one
point light, Embree for every ray: the opaque scene (what every scene without these
features pays), the same with a tangent-space normal map (a 64x64 texture), and with
an alpha 0.5 sheet above the floor (the camera rays go on through it, the shadow rays
are re-intersected past it). Best of ``--repeat``; seconds per million camera rays.
``--only opaque`` times just the first case (to compare two checkouts).
"""
import argparse
import time

import numpy as np

from symplectic_raytracing import core
from symplectic_raytracing.bridge.embree import EmbreeIntersector
from symplectic_raytracing.core.render.shading import Light, Material, ShadingScene, World, shade
from symplectic_raytracing.core.paths.tracer import Tracing


def quad(z, half=10.0):
    a, b, c, d = (-half, -half, z), (half, -half, z), (half, half, z), (-half, half, z)
    return (np.array([[a, b, c], [a, c, d]], float),
            np.array([[(0, 0), (1, 0), (1, 1)], [(0, 0), (1, 1), (0, 1)]], float))


def scene(kind: str):
    """The shading scene and Embree intersector of one case (the sheet is there only
    for "alpha")."""
    parts = [quad(0.0)] + ([quad(1.0, 4.0)] if kind == "alpha" else [])
    tris = np.concatenate([p[0] for p in parts])
    uv = np.concatenate([p[1] for p in parts])
    rng = np.random.default_rng(1)
    bumps = (0.5 + 0.2 * rng.standard_normal((64, 64, 4))).astype(np.float32)
    bumps[..., 2] = 1.0
    floor_mat = Material(base_color=(0.8, 0.7, 0.6),
                         **({"normal_map": bumps} if kind == "normal map" else {}))
    sheet_mat = Material(base_color=(0.2, 0.4, 0.9), **({"alpha": 0.5} if kind == "alpha"
                                                          else {}))
    n = len(tris)
    kwargs = {}
    if kind == "normal map":
        kwargs = dict(triangle_tangents=np.tile([1.0, 0, 0], (n, 3, 1)),
                      triangle_tangent_sign=np.ones((n, 3)))
    shading = ShadingScene(
        materials=[floor_mat] + ([sheet_mat] if kind == "alpha" else []),
        triangle_material=[0, 0, 1, 1][:n],
        triangle_uv=uv,
        lights=[Light(kind="SUN", direction=(-0.3, 0.2, -1.0), power=3.0),
                Light(kind="POINT", position=(2.0, -1.0, 5.0), power=800.0)],
        world=World(color=(0.1, 0.1, 0.1)),
        triangle_normals=np.tile([0.0, 0, 1], (n, 3, 1)), **kwargs)
    return shading, EmbreeIntersector(tris.astype(np.float32))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rays", type=int, default=200_000)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--only", choices=("opaque",))
    args = ap.parse_args()
    side = int(np.sqrt(args.rays))
    g = (np.arange(side) + 0.5) / side * 7.0 - 3.5
    x, y = np.meshgrid(g, g)
    origins = np.stack([x.ravel(), y.ravel(), np.full(x.size, 6.0)], axis=1)
    directions = np.tile([0.05, 0.02, -1.0], (len(origins), 1))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    flat = core.fields.flat()
    kinds = ["opaque"] if args.only else ["opaque", "normal map", "alpha"]
    for kind in kinds:
        shading, embree = scene(kind)
        res = core.trace(flat, origins, directions, intersect=embree)
        bounces = core.render.secondary.SecondaryRays(Tracing(flat), embree)
        best = np.inf
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            shade(res, shading, embree, secondary=bounces)
            best = min(best, time.perf_counter() - t0)
        print(f"{kind:>10}: {best * 1e6 / len(origins):6.3f} s per million rays "
              f"({len(origins)} rays, best of {args.repeat})")


if __name__ == "__main__":
    main()
