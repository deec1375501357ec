"""Shadow outlines of Kerr holes, traced, against Bardeen's critical curves.

    .venv/bin/python bench/kerr_shadows.py [--quick]

A distant ZAMO camera (r_o = 10^4 M, the field's default observer; static to
O(M^2 a / r_o^2) there) at inclination 90 deg (equatorial) and 60 deg looks at holes
of spin a/M = 0, 0.5, 0.9, 0.99 (r_g = 2, lengths in M). Along 48 rays of the image
plane from the middle of the shadow (alpha = the mean of its left and right edges,
beta = 0) the edge is bisected between captured and escaped light with core.trace,
the field's preferred method and its default step (influence radius 30 r_g): 14
halvings of a 3-7 M bracket, to 2.4e-4 M (0.008 px). The found edge is compared with
Bardeen's curve (reference/kerr.py) along the same ray: the max deviation per case
in M and in pixels of a 512-px image 16 M wide (the tests' frame). Writes
bench/kerr_shadows.json and docs/images/kerr_shadows.png.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from symplectic_raytracing import core  # noqa: E402
from symplectic_raytracing.core import Status  # noqa: E402
from symplectic_raytracing.reference.kerr import camera_rays, critical_curve  # noqa: E402

R_G, M = 2.0, 1.0
R_O = 1e4 * M
FOV, WIDTH = 16.0 * M, 512
PX = FOV / WIDTH
SPINS = (0.0, 0.5, 0.9, 0.99)
INCLINATIONS = (90, 60)


def bardeen_outline(chi, theta_o, n=4000):
    """Closed outline (alpha, beta) of Bardeen's curve (both halves); a = 0: the circle
    of radius 3 sqrt(3) M."""
    if chi == 0.0:
        t = np.linspace(0, 2 * np.pi, n)
        return 3 * math.sqrt(3) * M * np.cos(t), 3 * math.sqrt(3) * M * np.sin(t)
    al, be = critical_curve(chi, theta_o, n)
    order = np.argsort(al)
    al, be = al[order], be[order]
    return np.concatenate([al, al[::-1]]), np.concatenate([be, -be[::-1]])


def radius_along(al, be, mid, ang):
    """Distance from (mid, 0) to the closed outline along directions ``ang`` (the
    outline is star-shaped about its middle): interpolated in the polar angle."""
    phi = np.arctan2(be, al - mid)
    rad = np.hypot(al - mid, be)
    order = np.argsort(phi)
    phi, rad = phi[order], rad[order]
    phi = np.concatenate([phi - 2 * np.pi, phi, phi + 2 * np.pi])
    rad = np.tile(rad, 3)
    return np.interp(np.mod(ang + np.pi, 2 * np.pi) - np.pi, phi, rad)


def trace_edge(chi, theta_o, angles, iterations, observer="zamo"):
    """(alpha, beta) of the traced edge along ``angles`` from the shadow's middle."""
    field = core.fields.kerr(R_G, chi, influence_radius=30 * R_G, observer=observer)
    al, _ = bardeen_outline(chi, theta_o)
    mid = 0.5 * (al.min() + al.max())    # the ray's origin only: any inner point works
    lo = np.full(len(angles), 3.0 * M)
    hi = np.full(len(angles), 7.0 * M)
    c, s = np.cos(angles), np.sin(angles)

    def captured(rad):
        o, d = camera_rays(theta_o, np.stack([mid + rad * c, rad * s], axis=1), R_O, M)
        res = core.trace(field, o, d, method=field.preferred_method)
        bad = ~np.isin(res.status, (Status.CAPTURED, Status.ESCAPED))
        if bad.any():
            raise RuntimeError(f"rays neither captured nor escaped: {res.counts()}")
        return res.status == Status.CAPTURED

    assert captured(lo).all() and not captured(hi).any()
    for _ in range(iterations):
        m = 0.5 * (lo + hi)
        cap = captured(m)
        lo, hi = np.where(cap, m, lo), np.where(cap, hi, m)
    rad = 0.5 * (lo + hi)
    return mid + rad * c, rad * s, mid, rad


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="18 angles, 10 halvings")
    args = ap.parse_args()
    n_ang, iterations = (18, 10) if args.quick else (48, 14)
    angles = np.linspace(0, 2 * np.pi, n_ang, endpoint=False)
    t0 = time.perf_counter()
    cases, curves = [], {}
    for inc in INCLINATIONS:
        theta_o = math.radians(inc)
        for chi in SPINS:
            t = time.perf_counter()
            al_t, be_t, mid, rad = trace_edge(chi, theta_o, angles, iterations)
            al_b, be_b = bardeen_outline(chi, theta_o)
            dev = rad - radius_along(al_b, be_b, mid, angles)
            worst = float(np.abs(dev).max())
            cases.append(dict(spin=chi, inclination_deg=inc, angles=n_ang,
                              max_deviation_M=worst, max_deviation_px=worst / PX,
                              mean_deviation_M=float(dev.mean()),
                              bracket_M=float(4.0 * M / 2 ** iterations),
                              seconds=round(time.perf_counter() - t, 2)))
            curves[(inc, chi)] = (al_t, be_t, al_b, be_b)
            print(f"a/M = {chi:4}  i = {inc:2} deg: max |edge - Bardeen| = {worst:.2e} M "
                  f"= {worst / PX:.4f} px  ({cases[-1]['seconds']} s)", flush=True)
    total = time.perf_counter() - t0
    out = dict(
        what="Kerr shadow edges traced (core.trace, the field's preferred method "
             "and default step, ZAMO camera at 1e4 M) against Bardeen's critical curve",
        units="M (r_g = 2M); px of a 512-px image 16 M wide", r_o_M=R_O, fov_M=FOV,
        width_px=WIDTH, iterations=iterations, quick=bool(args.quick),
        seconds=round(total, 1), cases=cases)
    if not args.quick:
        with open(os.path.join(ROOT, "bench", "kerr_shadows.json"), "w") as fh:
            json.dump(out, fh, indent=1)
            fh.write("\n")
    plot(curves, cases, os.path.join(ROOT, "docs", "images", "kerr_shadows.png")
         if not args.quick else os.path.join(ROOT, "bench", "kerr_shadows_quick.png"))
    print(f"total {total:.1f} s")


def plot(curves, cases, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    colours = dict(zip(SPINS, ("#444444", "#1f77b4", "#d62728", "#ff7f0e")))
    fig, axes = plt.subplots(1, len(INCLINATIONS), figsize=(9.6, 4.9), sharey=True)
    worst = {(c["inclination_deg"], c["spin"]): c["max_deviation_px"] for c in cases}
    for ax, inc in zip(axes, INCLINATIONS):
        for chi in SPINS:
            al_t, be_t, al_b, be_b = curves[(inc, chi)]
            ax.plot(al_b, be_b, "-", color=colours[chi], lw=1.2,
                    label=f"a/M = {chi:g}  (max {worst[(inc, chi)]:.3f} px)")
            ax.plot(al_t, be_t, "o", color=colours[chi], ms=2.6, mfc="none", mew=0.8)
        ax.set_aspect("equal")
        ax.set_xlim(-7.5, 7.5)
        ax.set_ylim(-6.5, 6.5)
        ax.axhline(0, color="#bbbbbb", lw=0.5)
        ax.axvline(0, color="#bbbbbb", lw=0.5)
        ax.set_title(f"inclination {inc} deg", fontsize=10)
        ax.set_xlabel("alpha [M] (approaching side left)")
        ax.legend(fontsize=7.5, loc="lower left", frameon=False)
    axes[0].set_ylabel("beta [M]")
    fig.suptitle("Kerr shadows: traced edge (circles, ZAMO camera at 1e4 M) vs Bardeen's "
                 "curve (lines); px of a 512-px image 16 M wide", fontsize=9.5)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


if __name__ == "__main__":
    main()
