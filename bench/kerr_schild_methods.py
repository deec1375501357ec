"""Work-precision of the Kerr-Schild black hole: implicit (Newton) compositions against
the explicit exact-sub-flow splitting (core.paths.integrators kind "split") and rk4.

Error: max |measured - exact deflection| over the fan b = 1.01 b_c ... 35 r_g (the orbit
integral, symplectic_raytracing.reference.schwarzschild). Cost: wall seconds per ray of
``core.trace_canonical`` on a batch of ``--rays`` rays with impact parameters spread over
the same range (each method timed in the same run, so ratios are comparable).

    .venv/bin/python bench/kerr_schild_methods.py [--rays 1024] [--quick]

Writes docs/images/kerr_schild_work_precision.png and docs/images/kerr_schild_methods.json.
"""
import argparse
import json
import math
import os
import time

import numpy as np

from symplectic_raytracing import core
from symplectic_raytracing.core.paths import integrators
from symplectic_raytracing.reference.schwarzschild import (deflection, fan, measured_deflection,
                                                           wrapped_error)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
B_C = 1.5 * math.sqrt(3.0)
IMPACTS = [1.01 * B_C, 2.65, 2.8, 3.2, 4.0, 6.0, 10.0, 20.0, 35.0]
SWEEP = {
    "yoshida4": [0.04, 0.02, 0.01],
    "ninestage4": [0.2, 0.1, 0.05],
    "rk4": [0.05, 0.02, 0.01],
    "split4": [0.02, 0.01, 0.005],
    "split9": [0.06, 0.04, 0.03, 0.02, 0.01],
}
METHOD = {"split4": integrators.SPLIT4, "split9": integrators.SPLIT9}


def fan_error(field, method, step):
    q0, p0 = fan(field, IMPACTS)
    res = core.trace_canonical(field, q0, p0, method=method, step=step)
    exact = np.array([deflection(b) for b in IMPACTS])
    err = np.abs(wrapped_error(measured_deflection(field, q0, p0, res), exact))
    err[res.status != core.Status.ESCAPED] = math.pi
    return float(err.max()), float(np.median(err)), float(res.steps.mean())


def batch_time(field, method, step, n):
    b = np.linspace(1.01 * B_C, 35.0, n)
    q0, p0 = fan(field, b)
    t = time.perf_counter()
    res = core.trace_canonical(field, q0, p0, method=method, step=step)
    wall = time.perf_counter() - t
    return wall / n, float(res.steps.mean())


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--rays", type=int, default=1024)
    ap.add_argument("--quick", action="store_true", help="one step per method, 256 rays")
    args = ap.parse_args()
    field = core.fields.schwarzschild(1.0, form="kerr_schild")
    rows = []
    for name, steps in SWEEP.items():
        if args.quick:
            steps = steps[1:2]
        method = METHOD.get(name, name)
        for h in steps:
            emax, emed, spr = fan_error(field, method, h)
            n = 256 if args.quick else args.rays      # the same batch for every method
            sec, bspr = batch_time(field, method, h, n)
            rows.append(dict(method=name, step=h, max_error=emax, median_error=emed,
                             fan_steps_per_ray=spr, batch_rays=n, batch_steps_per_ray=bspr,
                             ms_per_ray=1e3 * sec))
            print(f"{name:10s} h={h:<6g} max {emax:.2e} median {emed:.2e} "
                  f"steps/ray {bspr:6.0f} {1e3 * sec:7.3f} ms/ray", flush=True)
    base = next(r for r in rows if r["method"] == "yoshida4" and r["step"] == 0.02)
    for r in rows:
        r["speedup_vs_yoshida4_0.02"] = base["ms_per_ray"] / r["ms_per_ray"]
    out = os.path.join(ROOT, "docs", "images")
    if not args.quick:
        with open(os.path.join(out, "kerr_schild_methods.json"), "w") as fh:
            json.dump(dict(impacts=IMPACTS, rows=rows), fh, indent=1)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(7, 4.8))
    style = {"yoshida4": "o-", "ninestage4": "s-", "rk4": "^--", "split4": "D-", "split9": "*-"}
    label = {"yoshida4": "yoshida4 (implicit, Newton)", "ninestage4": "ninestage4 (implicit, Newton)",
             "rk4": "rk4 (explicit, not symplectic)", "split4": "split4 (explicit, exact sub-flows)",
             "split9": "split9 (explicit, exact sub-flows)"}
    for name in SWEEP:
        rs = [r for r in rows if r["method"] == name]
        ax.loglog([r["ms_per_ray"] for r in rs], [r["max_error"] for r in rs], style[name],
                  label=label[name])
        for r in rs:
            ax.annotate(f"{r['step']:g}", (r["ms_per_ray"], r["max_error"]), fontsize=7,
                        xytext=(3, 3), textcoords="offset points")
    ax.plot(base["ms_per_ray"], base["max_error"], "ko", ms=12, mfc="none",
            label="today's default (yoshida4, 0.02 r_g)")
    ax.set_xlabel(f"wall ms per ray (core.trace_canonical, batch of {rows[0]['batch_rays']} rays)")
    ax.set_ylabel("max deflection error over the fan (rad)")
    ax.set_title("Kerr-Schild, fan b = 1.01 b_c ... 35 r_g (labels: step in r_g)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "kerr_schild_work_precision.png" if not args.quick
                             else "kerr_schild_work_precision_quick.png"), dpi=110)


if __name__ == "__main__":
    main()
