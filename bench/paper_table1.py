"""The paper's Table 1 case on this machine: a closed cube room with a black hole
inside, 50x50 and 100x100 pixels, r_g = 0.00 and 0.01 (room half-size 1).

    .venv/bin/python bench/paper_table1.py

The paper's best: 100x100 with r_g = 0.01 in 8:48 on one 2.8 GHz Xeon (~19 rays/s).
Here: one core of this machine, numpy + Embree, default method (yoshida4) and steps.
Scene: the cube [-1, 1]^3 (12 triangles, inward), camera at (0, -0.9, 0) looking +y
(50 mm lens, 36 mm sensor), hole at the centre.
"""
import os
import time

import numpy as np

from symplectic_raytracing import core
from symplectic_raytracing.core.render.camera import CameraModel
from symplectic_raytracing.reference.scenes import cube_triangles


def camera(n):
    # camera looks along its -Z: rotate so that -Z_cam = +Y_world, +Y_cam = +Z_world
    m = np.eye(4)
    m[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    m[:3, 3] = [0.0, -0.9, 0.0]
    return CameraModel(matrix_world=m, resolution_x=n, resolution_y=n, lens=20.0)


def main():
    from symplectic_raytracing.bridge.embree import EmbreeIntersector
    scene = EmbreeIntersector(cube_triangles())
    print(f"{'case':28s} {'time s':>8s} {'rays/s':>10s} {'mean steps':>10s}  paper (PC B, 1 CPU)")
    paper = {(0.0, 50): "0:38", (0.01, 50): "2:08", (0.0, 100): "2:42", (0.01, 100): "8:48"}
    for n in (50, 100):
        o, d = camera(n).rays()
        for r_g in (0.0, 0.01):
            for form in ("kerr_schild", "isotropic"):
                field = core.fields.schwarzschild(r_g, form=form)
                t = time.perf_counter()
                res = core.trace(field, o, d, intersect=scene)
                dt = time.perf_counter() - t
                assert res.counts()["FAILED"] == 0
                print(f"r_g={r_g:<5} {n}x{n} {form:12s} {dt:8.3f} {len(o) / dt:10.0f} "
                      f"{res.steps.mean():10.1f}  {paper[(r_g, n)]}", flush=True)


if __name__ == "__main__":
    main()
