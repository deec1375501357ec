"""What Principled's dielectric specular layer costs in shading (core/render/principled.py),
one core, Embree.

    .venv/bin/python bench/specular_layer.py [--rays 200000] [--repeat 5]

A floor under a grid of straight camera rays (flat field: the numbers are shading, not
bending), a sun, a point light and a 1 m area light (sampled), world ambient: the
same floor with Specular IOR Level 0 (the Lambert of before) and 0.5 (Blender's
default: the layer). Best of ``--repeat``; seconds per million camera rays.
"""
import argparse
import time

import numpy as np

from symplectic_raytracing import core
from symplectic_raytracing.bridge.embree import EmbreeIntersector
from symplectic_raytracing.core.render.shading import Light, Material, ShadingScene, World, shade


def scene(level: float):
    h = 10.0
    a, b, c, d = (-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)
    tris = np.array([[a, b, c], [a, c, d]], float)
    shading = ShadingScene(
        materials=[Material(base_color=(0.8, 0.7, 0.6), roughness=0.4,
                            specular_ior_level=level)],
        triangle_material=[0, 0],
        lights=[Light(kind="SUN", direction=(-0.3, 0.2, -1.0), power=3.0),
                Light(kind="POINT", position=(2.0, -1.0, 5.0), power=800.0),
                Light(kind="AREA", position=(-1.0, 1.0, 4.0), power=500.0, size=1.0)],
        world=World(color=(0.1, 0.1, 0.1)))
    return shading, EmbreeIntersector(tris.astype(np.float32))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rays", type=int, default=200_000)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    side = int(np.sqrt(args.rays))
    g = (np.arange(side) + 0.5) / side * 7.0 - 3.5
    x, y = np.meshgrid(g, g)
    origins = np.stack([x.ravel(), y.ravel() - 6.0, np.full(x.size, 4.0)], axis=1)
    directions = np.tile([0.05, 0.8, -0.6], (len(origins), 1))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    flat = core.fields.flat()
    for level in (0.0, 0.5):
        shading, embree = scene(level)
        res = core.trace(flat, origins, directions, intersect=embree)
        best = np.inf
        for _ in range(args.repeat):
            t0 = time.perf_counter()
            shade(res, shading, embree)
            best = min(best, time.perf_counter() - t0)
        print(f"Specular IOR Level {level}: {best * 1e6 / len(origins):6.3f} s per million "
              f"rays ({len(origins)} rays, best of {args.repeat})")


if __name__ == "__main__":
    main()
