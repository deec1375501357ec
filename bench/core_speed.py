"""Ray-steps per second of every integrator on every field, 8k-ray chunks.

    .venv/bin/python bench/core_speed.py [--rays 8192] [--steps 20]

Also prints the share of the time spent inside dual arithmetic (core/paths/dual.py), as
measured by cProfile (tottime of functions in that file over the total). Numbers are
for this machine; they are what the README quotes.
"""
import argparse
import cProfile
import os
import pstats
import time

import numpy as np

from symplectic_raytracing import core
from symplectic_raytracing.core.paths import integrators


def fields():
    return {
        "flat": (core.fields.flat(), [0, 0, 0]),
        "schwarzschild/isotropic": (core.fields.schwarzschild(1.0, form="isotropic"), [0, -8, 0]),
        "schwarzschild/kerr_schild": (core.fields.schwarzschild(1.0), [0, -8, 0]),
        "heat_shimmer": (core.fields.medium(core.paths.profiles.heat_shimmer(turbulence_kelvin=1.0)),
                         [0, 0, 0.3]),
        "paper_mirage": (core.fields.medium(core.paths.profiles.paper_mirage()), [0, 0, 0.8]),
    }


def rays(origin, n, rng):
    d = rng.normal(size=(n, 3))
    d[:, 1] = np.abs(d[:, 1]) + 2.0
    d /= np.linalg.norm(d, axis=1)[:, None]
    return np.tile(origin, (n, 1)).astype(float), d


def run(field, method, q, p, steps):
    m = integrators.get(method)
    h = field.default_step
    t = time.perf_counter()
    for _ in range(steps):
        q, p, ok = m.step(field, q, p, h)
    return time.perf_counter() - t


def dual_share(field, method, q, p, steps):
    prof = cProfile.Profile()
    prof.enable()
    run(field, method, q, p, steps)
    prof.disable()
    st = pstats.Stats(prof)
    total = st.total_tt
    dual = sum(v[2] for k, v in st.stats.items() if k[0].endswith(os.path.join("core", "dual.py")))
    return dual / total if total else 0.0


def chunk_sweep():
    """The tracer's pool size against throughput: the isotropic black hole room rays."""
    field = core.fields.schwarzschild(1.0, form="isotropic", influence_radius=12.0)
    rng = np.random.default_rng(2)
    q, d = rays([0, -8, 0], 65536, rng)
    print(f"{'chunk_size':>10s} {'ray-steps/s':>12s}")
    for chunk in (512, 2048, 4096, 8192, 16384, 32768, 65536):
        t = time.perf_counter()
        res = core.trace(field, q, d, chunk_size=chunk)
        dt = time.perf_counter() - t
        print(f"{chunk:10d} {res.steps.sum() / dt:12.3g}", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--rays", type=int, default=8192)
    ap.add_argument("--steps", type=int, default=10)
    ap.add_argument("--chunks", action="store_true",
                    help="instead: ray-steps/s of a whole trace against chunk_size")
    args = ap.parse_args()
    if args.chunks:
        return chunk_sweep()
    rng = np.random.default_rng(1)
    print(f"{'field':28s} {'method':11s} {'ray-steps/s':>12s} {'us/ray-step':>12s} {'dual share':>10s}")
    for name, (field, origin) in fields().items():
        q, d = rays(origin, args.rays, rng)
        p = field.momentum(q, d)
        for method in integrators.METHODS:
            steps = args.steps if (field.separable or method in ("euler", "rk4")) \
                else max(2, args.steps // 4)
            run(field, method, q, p, 1)  # warm-up
            dt = run(field, method, q, p, steps)
            rate = args.rays * steps / dt
            share = dual_share(field, method, q, p, max(1, steps // 2))
            print(f"{name:28s} {method:11s} {rate:12.3g} {1e6 / rate:12.3f} {share:10.0%}",
                  flush=True)


if __name__ == "__main__":
    main()
