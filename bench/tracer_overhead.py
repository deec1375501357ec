"""Per-step cost of core.trace against the bare integrator step (issue 9, item 3).

8192 heat-shimmer rays grazing a road, 200 steps of yoshida4 at the field's default
step: the bare loop of `Integrator.step`, then `core.trace` with no scene and with an
Embree ground plane (chords intersected every step). Prints ray-steps per second and
the ratio trace / bare per ray-step (measured in the same run; compare ratios).

    .venv/bin/python bench/tracer_overhead.py
"""
import json
import time

import numpy as np

from symplectic_raytracing import core
from symplectic_raytracing.bridge.embree import EmbreeIntersector
from symplectic_raytracing.core.paths import integrators

STEPS = 200
N = 8192


def rays():
    rng = np.random.default_rng(0)
    o = np.tile([[0.0, 0.0, 1.0]], (N, 1))
    d = np.stack([np.ones(N), rng.uniform(-0.05, 0.05, N), rng.uniform(-0.01, 0.002, N)], 1)
    return o, d / np.linalg.norm(d, axis=1)[:, None]


def bare(field, method, o, d):
    m, h = integrators.get(method), field.step_for(method)
    q, p = o.copy(), field.momentum(o, d)
    t = time.perf_counter()
    for _ in range(STEPS):
        q, p, _ok = m.step(field, q, p, h)
    return (time.perf_counter() - t) / (STEPS * N)


def main():
    field = core.fields.medium(core.paths.profiles.heat_shimmer())
    o, d = rays()
    road = np.array([[[-10, -1e3, 0], [1e4, -1e3, 0], [1e4, 1e3, 0]],
                     [[-10, -1e3, 0], [1e4, 1e3, 0], [-10, 1e3, 0]]], float)
    scenes = {"no scene": None, "Embree ground": EmbreeIntersector(road)}
    rows = {}
    for name, isect in scenes.items():
        b = bare(field, "yoshida4", o, d)
        t = time.perf_counter()
        res = core.trace(field, o, d, method="yoshida4", max_steps=STEPS, intersect=isect)
        per = (time.perf_counter() - t) / res.steps.sum()
        rows[name] = dict(bare_ray_steps_per_s=1 / b, trace_ray_steps_per_s=1 / per,
                          ratio=per / b, counts=res.counts())
        print(f"{name:14s} bare {1 / b / 1e6:5.2f} M ray-steps/s   trace {1 / per / 1e6:5.2f} M"
              f"   trace/bare per step {per / b:4.2f}")
    with open(__file__.replace(".py", ".json"), "w") as fh:
        json.dump(rows, fh, indent=1)


if __name__ == "__main__":
    main()
