"""Work-precision charts: error against cost for every integrator, and Fig. 4.

    .venv/bin/python bench/work_precision.py            # everything, into docs/
    .venv/bin/python bench/work_precision.py --quick    # a small sweep, into a temp dir

About 4 minutes on 2 cores (--jobs 2), --quick about 1.5.

Writes docs/work_precision_schwarzschild.png, docs/work_precision_heat_shimmer.png,
docs/energy_error_fig4.png and docs/work_precision.json (docs/accuracy.md explains
them). matplotlib and scipy are bench dependencies only (requirements-dev.txt).

What is measured
----------------
* Schwarzschild (both coordinate forms, default influence radius 40 r_g): a fan of
  rays with exactly known deflection (impact parameters 1.01 b_c ... 35 r_g, exact
  canonical initial conditions from reference/schwarzschild.impact_ray, started
  just inside the influence radius), traced with ``core.trace_canonical`` at a sweep
  of steps. Error = |measured - exact deflection| (rad), max and median over the fan;
  a ray that should escape and did not counts as an error of pi.
* Heat shimmer (core.paths.profiles.heat_shimmer, with and without 1 K of turbulence):
  grazing rays from a camera 0.3 m over the hot ground at 30-98 % of the critical
  angle, integrated over 120 m of path (tau = 120). Error = |q(tau) - q_ref(tau)| (m)
  against scipy DOP853 at rtol 1e-13 (checked by the sweep itself: rk4, yoshida4 and
  ninestage4 converge to it at their order, down to ~1e-11 m; ``best_agreement_m``).
* Cost, two ways, both measured:
  - derivative evaluations per ray: every dual-number evaluation of H is counted per
    ray where it happens (``install_counters``: each seeding of dual variables is a
    gradient of that many rays: a kick, an RK stage, a Newton iteration; each
    nested-dual Hessian of the implicit Kerr-Schild steps counts once more);
  - wall seconds per ray = mean steps per ray x seconds per ray-step measured with
    ``core.trace_canonical`` on a render-sized batch of 4096 ray states drawn from the
    fan's own trajectories (so Newton iteration counts are representative). The
    vectorised tracer is built for big batches; timing the 9-ray fan itself would
    only measure numpy's per-call overhead (that number is in the JSON, ``fan_wall_s``).
* Outside reference: scipy's solve_ivp(DOP853) with an rtol sweep on the same
  Hamiltonian equations (``core.paths.integrators.derivatives``), one ray at a time (adaptive step
  control is per ray; that is how solve_ivp is used by pure-Python tracers), so its
  wall time is per ray, serial.
* Fig. 4 of the paper: |H| along one long ray (photon-sphere grazing orbit
  b = 1.001 b_c in both forms, a long grazing heat-shimmer ray, a ray trapped in a
  graded-index duct) for rk4 and yoshida4 at the same step.

Error/count sweeps run in ``--jobs`` worker processes (default 2); every wall-time
measurement runs afterwards in the main process, one at a time.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from types import SimpleNamespace

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
from symplectic_raytracing import core
from symplectic_raytracing.core import Status
from symplectic_raytracing.core.paths import integrators
from symplectic_raytracing.core.paths import dual
from symplectic_raytracing.core.paths.dual import value
from symplectic_raytracing.reference.schwarzschild import (deflection, fan, impact_ray,
                                     measured_deflection, wrapped_error)

R_G = 1.0
B_C = 1.5 * math.sqrt(3.0) * R_G
METHOD_ORDER = ["euler", "strang", "yoshida4", "ninestage4", "rk4"]
IMPACTS = [1.01 * B_C, 2.65, 2.8, 3.2, 4.0, 6.0, 10.0, 20.0, 35.0]
QUICK_IMPACTS = [1.01 * B_C, 3.2, 6.0, 20.0]
LOST = math.pi            # error charged to a ray that should escape but did not
PROBE_RAYS = 4096         # render-sized batch for the wall-time probes
PROBE_STEPS = 5

# step sweeps in r_g (Schwarzschild: the re-timed step of core.fields, see its
# docstrings) and metres of path (heat shimmer). Each field's default step is added
# to its yoshida4 sweep (so the default lies on the curve).
STEPS = {
    "isotropic": {
        "euler": [0.2, 0.1, 0.05, 0.02, 0.01, 0.005, 0.0025],
        "strang": [0.5, 0.2, 0.1, 0.05, 0.02, 0.01, 0.005, 0.0025],
        "yoshida4": [0.2, 0.1, 0.05, 0.02, 0.01, 0.005, 0.0025, 0.00125],
        "ninestage4": [1.0, 0.5, 0.25, 0.1, 0.05, 0.02, 0.01],
        "rk4": [0.4, 0.2, 0.1, 0.05, 0.02, 0.01, 0.005, 0.0025],
    },
    "kerr_schild": {
        "euler": [0.1, 0.05, 0.02, 0.01, 0.005],
        "strang": [0.2, 0.1, 0.05, 0.02, 0.01, 0.005],
        "yoshida4": [0.3, 0.2, 0.1, 0.05, 0.02, 0.01],
        "ninestage4": [0.5, 0.2, 0.1, 0.05, 0.02],
        "rk4": [0.4, 0.2, 0.1, 0.05, 0.02, 0.01, 0.005, 0.0025],
    },
}
QUICK_STEPS = {
    "isotropic": {"euler": [0.1, 0.02], "strang": [0.2, 0.05], "yoshida4": [0.1, 0.05],
                  "ninestage4": [0.5, 0.1], "rk4": [0.2, 0.05]},
    "kerr_schild": {"euler": [0.1, 0.05], "strang": [0.2, 0.1], "yoshida4": [0.2, 0.1],
                    "ninestage4": [0.5, 0.2], "rk4": [0.2, 0.05]},
}
# what-if: the Kerr-Schild implicit steps with a tighter Newton tolerance than
# core.paths.integrators.NEWTON_TOL (shows where their error floor comes from)
WHAT_IF_NEWTON_TOL = 1e-14
WHAT_IF_STEPS = {"ninestage4": [0.2, 0.1, 0.05, 0.02], "yoshida4": [0.02, 0.01]}
QUICK_WHAT_IF_STEPS = {"ninestage4": [0.2]}
DOP_TOLS = [1e-3, 1e-5, 1e-7, 1e-9, 1e-11, 1e-13]
QUICK_DOP_TOLS = [1e-4, 1e-8, 1e-12]

# heat shimmer: tau = 120 (path length ~ 120 m at n ~ 1); steps = TAU / N
SHIMMER_TAU = 120.0
SHIMMER_Z0 = 0.3
SHIMMER_FRACTIONS = [0.3, 0.6, 0.8, 0.9, 0.95, 0.98]
SHIMMER_N = {
    "euler": [120, 240, 480, 960, 1920, 3840, 7680],
    "strang": [60, 120, 240, 480, 960, 1920, 3840, 7680],
    "yoshida4": [30, 60, 120, 240, 480, 960, 1920, 3840, 7680],
    "ninestage4": [15, 30, 60, 120, 240, 480, 960, 1920],
    "rk4": [30, 60, 120, 240, 480, 960, 1920, 3840],
}
QUICK_SHIMMER_N = {m: v[1:6:2] for m, v in SHIMMER_N.items()}
SHIMMER_VARIANTS = {"turbulence_1K": 1.0, "no_turbulence": 0.0}


# --------------------------------------------------------------------------------
# fields and instrumentation
# --------------------------------------------------------------------------------
def schwarzschild(form):
    return core.fields.schwarzschild(R_G, form=form)


def shimmer(turbulence):
    return core.fields.medium(core.paths.profiles.heat_shimmer(turbulence_kelvin=turbulence))


def make_field(spec):
    kind, arg = spec
    return schwarzschild(arg) if kind == "schwarzschild" else shimmer(arg)


#: the supported counting hook of core (per-ray gradient and Hessian evaluations)
Tally = dual.EVALUATIONS


def install_counters():
    """Count every derivative evaluation, per ray, where it happens
    (core.paths.dual.EVALUATIONS: each seeding of dual variables outside a Hessian is one
    gradient of n rays; a nested-dual Hessian is one Hessian)."""
    Tally.enabled = True


# --------------------------------------------------------------------------------
# Schwarzschild fan
# --------------------------------------------------------------------------------
def exact_deflections(impacts):
    return np.array([deflection(b, R_G) for b in impacts])


def schwarzschild_errors(field, q0, p0, res, exact):
    err = np.abs(wrapped_error(measured_deflection(field, q0, p0, res), exact))
    err = np.where(res.status == Status.ESCAPED, err, LOST)
    return err


def run_schwarzschild(task):
    form, method, h, impacts, newton_tol = task
    field = schwarzschild(form)
    q0, p0 = fan(field, impacts)
    exact = exact_deflections(impacts)
    install_counters()
    max_steps = int(6 * field.influence_radius / h) + 2000
    saved = integrators.NEWTON_TOL
    if newton_tol is not None:
        integrators.NEWTON_TOL = newton_tol
    Tally.reset()
    t = time.perf_counter()
    try:
        res = core.trace_canonical(field, q0, p0, method=method, step=h, max_steps=max_steps)
    finally:
        integrators.NEWTON_TOL = saved
    wall = time.perf_counter() - t
    err = schwarzschild_errors(field, q0, p0, res, exact)
    n = len(impacts)
    return dict(form=form, method=method, step=h, newton_tol=newton_tol or saved,
                what_if=newton_tol is not None, max_error=float(err.max()),
                median_error=float(np.median(err)), errors=err.tolist(),
                counts=res.counts(), mean_steps=float(res.steps.mean()),
                max_steps=int(res.steps.max()),
                gradients_per_ray=Tally.gradients / n, hessians_per_ray=Tally.hessians / n,
                evaluations_per_ray=Tally.total / n,
                formula_evaluations_per_ray=float(
                    integrators.gradient_evaluations(method, field) * res.steps.mean()),
                max_hamiltonian_error=float(res.hamiltonian_error.max()),
                fan_wall_s=wall)


def dop853_schwarzschild(form, tol, impacts):
    """solve_ivp(DOP853) per ray on the field's own equations, stopped where the ray
    leaves the influence ball (as the tracer does); direction from the exact tail."""
    from scipy.integrate import solve_ivp

    field = schwarzschild(form)
    install_counters()
    q0, p0 = fan(field, impacts)
    exact = exact_deflections(impacts)
    big_r = field.influence_radius
    errs, walls, evals, fails = [], [], [], 0
    for k in range(len(impacts)):
        def rhs(t, y):
            dq, dp = integrators.derivatives(field, y[None, :3], y[None, 3:])
            return np.concatenate([dq[0], dp[0]])

        def leave(t, y):
            return math.sqrt(y[0] ** 2 + y[1] ** 2 + y[2] ** 2) - big_r
        leave.terminal, leave.direction = True, 1

        def fall(t, y):   # inside the photon sphere moving in: lost (as the tracer says)
            return float(field.areal_radius(y[None, :3])[0]) - 1.45 * R_G
        fall.terminal, fall.direction = True, -1

        Tally.reset()
        t = time.perf_counter()
        sol = solve_ivp(rhs, (0.0, 1e5), np.concatenate([q0[k], p0[k]]), method="DOP853",
                        rtol=tol, atol=tol, events=(leave, fall))
        if len(sol.t_events[0]):
            y = sol.y_events[0][0]
            d = field.asymptotic_direction(y[None, :3], y[None, 3:])
            walls.append(time.perf_counter() - t)
            got = measured_deflection(field, q0[k:k + 1], p0[k:k + 1],
                                      SimpleNamespace(direction=d))
            errs.append(abs(float(wrapped_error(got, exact[k:k + 1])[0])))
        else:
            walls.append(time.perf_counter() - t)
            errs.append(LOST)
            fails += 1
        evals.append(Tally.total)
    errs = np.array(errs)
    return dict(form=form, method="dop853", rtol=tol, max_error=float(errs.max()),
                median_error=float(np.median(errs)), errors=errs.tolist(), lost=fails,
                evaluations_per_ray=float(np.mean(evals)),
                wall_per_ray_s=float(np.mean(walls)))


def schwarzschild_pool(form, impacts):
    """Ray states spread along the fan's trajectories (rk4, h = 0.1 r_g: cheap and
    accurate enough for a timing sample), to time steps on a render-sized batch."""
    field = schwarzschild(form)
    q, p = fan(field, impacts)
    m = integrators.get("rk4")
    big_r2 = field.influence_radius ** 2
    states = []
    live = np.ones(len(q), bool)
    for _ in range(int(8 * field.influence_radius / 0.1)):
        q, p, ok = m.step(field, q, p, 0.1)
        rel = q - field.center
        inside = np.einsum("ij,ij->i", rel, rel) < big_r2
        live &= ok & inside & ~field.captured(q, p)
        if not live.any():
            break
        states.append(np.concatenate([q[live], p[live]], axis=1))
    return np.concatenate(states)


# --------------------------------------------------------------------------------
# heat shimmer
# --------------------------------------------------------------------------------
def shimmer_rays(field, fractions=SHIMMER_FRACTIONS):
    prof = field.profile
    n_ground = float(np.asarray(value(prof(0.0, 0.0, 0.0, 0.0))))
    n_cam = float(np.asarray(value(prof(0.0, 0.0, SHIMMER_Z0, 0.0))))
    theta_c = math.acos(n_ground / n_cam)   # grazing angle that just turns at the ground
    th = np.asarray(fractions) * theta_c
    d = np.stack([np.cos(th), np.zeros_like(th), -np.sin(th)], axis=1)
    q0 = np.tile([0.0, 0.0, SHIMMER_Z0], (len(th), 1))
    return q0, field.momentum(q0, d), theta_c


def dop853_medium(field, q0, p0, tau, tol):
    from scipy.integrate import solve_ivp
    install_counters()
    out, walls, evals = [], [], []
    for k in range(len(q0)):
        def rhs(t, y):
            dq, dp = integrators.derivatives(field, y[None, :3], y[None, 3:])
            return np.concatenate([dq[0], dp[0]])
        Tally.reset()
        t = time.perf_counter()
        sol = solve_ivp(rhs, (0.0, tau), np.concatenate([q0[k], p0[k]]), method="DOP853",
                        rtol=tol, atol=tol)
        walls.append(time.perf_counter() - t)
        evals.append(Tally.total)
        out.append(sol.y[:, -1])
    out = np.array(out)
    return out[:, :3], out[:, 3:], np.array(walls), np.array(evals)


def shimmer_reference(variant):
    field = shimmer(SHIMMER_VARIANTS[variant])
    q0, p0, theta_c = shimmer_rays(field)
    qr, pr, _, _ = dop853_medium(field, q0, p0, SHIMMER_TAU, 1e-13)
    return dict(variant=variant, q_ref=qr.tolist(), p_ref=pr.tolist(), theta_c=theta_c)


def run_shimmer(task):
    """Steps of ``h`` up to tau; where h does not divide tau (a default step), the last
    step is shortened to land on tau (as a ray's last chord ends at its hit)."""
    variant, method, h = task
    field = shimmer(SHIMMER_VARIANTS[variant])
    q0, p0, _ = shimmer_rays(field)
    install_counters()
    Tally.reset()
    m = integrators.get(method)
    n_full = int(math.floor(SHIMMER_TAU / h + 1e-9))
    rest = SHIMMER_TAU - n_full * h
    hs = [h] * n_full + ([rest] if rest > 1e-9 * h else [])
    n = len(hs)
    q, p = q0.copy(), p0.copy()
    ok_all = np.ones(len(q), bool)
    t = time.perf_counter()
    for hk in hs:
        with np.errstate(all="ignore"):
            q, p, ok = m.step(field, q, p, hk)
        ok_all &= ok
    wall = time.perf_counter() - t
    k = len(q0)
    return dict(variant=variant, method=method, step=h, steps=n,
                q_end=np.where(ok_all[:, None], q, np.nan).tolist(),
                gradients_per_ray=Tally.gradients / k,
                evaluations_per_ray=Tally.total / k,
                formula_evaluations_per_ray=float(integrators.gradient_evaluations(method, field) * n),
                max_hamiltonian_error=float(np.abs(field.physical(q, p)).max()),
                fan_wall_s=wall)


def shimmer_pool(variant):
    field = shimmer(SHIMMER_VARIANTS[variant])
    q, p, _ = shimmer_rays(field)
    m = integrators.get("rk4")
    states = []
    for _ in range(480):
        q, p, ok = m.step(field, q, p, SHIMMER_TAU / 480)
        states.append(np.concatenate([q, p], axis=1))
    return np.concatenate(states)


# --------------------------------------------------------------------------------
# wall-time probes (main process, one at a time)
# --------------------------------------------------------------------------------
def probe(field, pool, method, h, rng, repeats=2):
    """Seconds per ray-step of core.trace_canonical on PROBE_RAYS states of the pool."""
    idx = rng.integers(0, len(pool), PROBE_RAYS)
    q, p = pool[idx, :3].copy(), pool[idx, 3:].copy()
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        res = core.trace_canonical(field, q, p, method=method, step=h, max_steps=PROBE_STEPS)
        dt = time.perf_counter() - t
        best = min(best, dt / max(1, int(res.steps.sum())))
    return best


# --------------------------------------------------------------------------------
# Fig. 4: |H| along one long ray
# --------------------------------------------------------------------------------
def long_ray_h(field, q, p, method, h, max_steps, stop):
    m = integrators.get(method)
    hs = []
    for k in range(max_steps):
        with np.errstate(all="ignore"):
            q, p, ok = m.step(field, q, p, h)
        if not ok.all():
            break
        hs.append(float(abs(field.physical(q, p)[0] - field.H0)))
        if stop(q, p):
            break
    return np.array(hs)


def run_fig4(task):
    panel, method = task
    if panel in ("kerr_schild", "isotropic"):
        field = schwarzschild(panel)
        q, p = impact_ray(field, 1.001 * B_C, 0.999 * field.influence_radius)
        h = field.default_step

        def stop(q, p):
            return bool(field.region.leaving(q, field.velocity(q, p))[0] or
                        field.captured(q, p)[0])
        hs = long_ray_h(field, q, p, method, h, 100000, stop)
        desc = f"b = 1.001 b_c past the photon sphere, r = 40 r_g and back, h = {h:g} r_g"
    elif panel == "heat_shimmer":
        field = shimmer(1.0)
        q, p, _ = shimmer_rays(field, [0.98])
        h = field.default_step

        def stop(q, p):
            return bool(field.region.leaving(q, field.velocity(q, p))[0])
        hs = long_ray_h(field, q, p, method, h, 100000, stop)
        desc = f"1 K turbulence, 0.98 of the critical angle, until it leaves the layer, h = {h:g} m"
    else:   # graded-index duct: the exact oscillator medium of tests/test_integrators.py
        from symplectic_raytracing.reference.exact_flows import oscillator_field, OMEGA
        field = oscillator_field()
        q = np.array([[0.0, 0.0, 0.3]])
        p = field.momentum(q, np.array([[0.8, 0.0, 0.6]]))
        h = FIG4_STEPS[panel]
        hs = long_ray_h(field, q, p, method, h, 20000, lambda q, p: False)
        desc = f"n^2 = n0^2 (1 - z^2/l^2), a trapped ray, h = {h:g} (omega h = {OMEGA * h:.2f})"
    return dict(panel=panel, method=method, step=h, description=desc, steps=len(hs),
                h_error=hs.tolist(), max=float(hs.max()) if len(hs) else None,
                final=float(hs[-1]) if len(hs) else None)


#: the long rays of Fig. 4; all at the field's default step except the duct (omega h = 0.3)
FIG4_STEPS = {"kerr_schild": None, "isotropic": None, "heat_shimmer": None, "duct": 0.2}


# --------------------------------------------------------------------------------
# plots
# --------------------------------------------------------------------------------
COLORS = {"euler": "#8c564b", "strang": "#1f77b4", "yoshida4": "#d62728",
          "ninestage4": "#2ca02c", "rk4": "#9467bd", "dop853": "#555555"}
LABELS = {"euler": "euler (symplectic, 1st order)", "strang": "strang (2nd)",
          "yoshida4": "yoshida4 (4th, default)", "ninestage4": "ninestage4 (4th)",
          "rk4": "rk4 (4th, not symplectic)", "dop853": "scipy DOP853 (adaptive 8th, one ray at a time)"}


def _curves(ax, runs, dop, xkey, default, floor, unit, what_if=()):
    for method in METHOD_ORDER:
        rs = sorted([r for r in what_if if r["method"] == method], key=lambda r: r[xkey])
        if rs:
            ax.loglog([r[xkey] for r in rs], [max(r["max_error"], floor) for r in rs], ":s",
                      color=COLORS[method], ms=3, lw=1.2, alpha=0.8,
                      label=f"{method}, Newton tol {rs[0]['newton_tol']:g} (what-if, max)")
    for method in METHOD_ORDER + ["dop853"]:
        rs = dop if method == "dop853" else [r for r in runs if r["method"] == method]
        if not rs:
            continue
        x = np.array([r[xkey] for r in rs])
        order = np.argsort(x)
        x = x[order]
        ymax = np.maximum([rs[i]["max_error"] for i in order], floor)
        ymed = np.maximum([rs[i]["median_error"] for i in order], floor)
        c = COLORS[method]
        ax.loglog(x, ymax, "-o", color=c, ms=4, lw=1.6, label=LABELS[method])
        ax.loglog(x, ymed, "--o", color=c, ms=3, lw=1.0, mfc="none")
    if default is not None:
        ax.loglog([default[xkey]], [max(default["max_error"], floor)], "*", color="k", ms=16,
                  mfc="gold", zorder=5, label=f"our default: yoshida4, h = {default['step']:g} {unit}")
        ax.loglog([default[xkey]], [max(default["median_error"], floor)], "*", color="k", ms=11,
                  mfc="gold", zorder=5)
    ax.grid(True, which="major", alpha=0.4)
    ax.grid(True, which="minor", alpha=0.1)


def plot_work_precision(path, sections, title, ylabel, unit, floor):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(sections), 2, figsize=(13, 5.2 * len(sections)), squeeze=False)
    for row, (name, sec) in enumerate(sections):
        for col, (xkey, xlabel) in enumerate([
                ("wall_per_ray_s", f"wall seconds per ray (batch of {PROBE_RAYS} rays; DOP853: one ray at a time)"),
                ("evaluations_per_ray", "derivative evaluations of H per ray (gradients + Newton Hessians, measured)")]):
            ax = axes[row, col]
            _curves(ax, sec["runs"], sec.get("dop853", []), xkey, sec.get("default"), floor, unit,
                    sec.get("what_if", ()))
            ax.set_xlabel(xlabel)
            ax.set_ylabel(ylabel)
            ax.set_title(f"{name}: max over the fan (solid), median (dashed)", fontsize=10)
    handles = {}
    for ax in axes.flat:
        for hd, lb in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lb, hd)
    fig.legend(list(handles.values()), list(handles.keys()), loc="lower center", ncol=3,
               fontsize=9, frameon=False)
    fig.suptitle(title, fontsize=12)
    fig.tight_layout(rect=(0, 0.07 * 2 / len(sections), 1, 0.97))
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_fig4(path, fig4):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    titles = {"kerr_schild": "Schwarzschild, Kerr-Schild form (implicit steps)",
              "isotropic": "Schwarzschild, isotropic form (explicit steps)",
              "heat_shimmer": "heat shimmer: long grazing mirage ray",
              "duct": "graded-index duct (exact oscillator medium)"}
    fig, axes = plt.subplots(2, 2, figsize=(13, 9))
    for ax, panel in zip(axes.flat, ["kerr_schild", "isotropic", "heat_shimmer", "duct"]):
        for r in fig4:
            if r["panel"] != panel:
                continue
            hs = np.maximum(np.array(r["h_error"]), 1e-18)
            style = "-" if r["method"] == "yoshida4" else "--"
            ax.semilogy(np.arange(1, len(hs) + 1), hs, style, color=COLORS[r["method"]], lw=1.0,
                        label=f"{r['method']} ({len(hs)} steps, max |H| {r['max']:.1e})")
            desc = r["description"]
        ax.set_title(titles[panel] + "\n" + desc, fontsize=9)
        ax.set_xlabel("step")
        ax.set_ylabel("|H - H0| (physical H)")
        ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
    fig.suptitle("Fig. 4 of the paper, reproduced: Hamiltonian error along one long ray, "
                 "rk4 (dashed) against yoshida4 (solid) at the same step", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.96))
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --------------------------------------------------------------------------------
def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a small sweep (1-2 minutes)")
    ap.add_argument("--out", default=None,
                    help="output folder (default docs/, or a temp folder with --quick)")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1))
    args = ap.parse_args()
    out = args.out or (os.path.join(tempfile.gettempdir(), "work_precision_quick") if args.quick
                       else os.path.join(ROOT, "docs"))
    os.makedirs(out, exist_ok=True)
    t_start = time.perf_counter()
    impacts = QUICK_IMPACTS if args.quick else IMPACTS
    steps = QUICK_STEPS if args.quick else STEPS
    tols = QUICK_DOP_TOLS if args.quick else DOP_TOLS
    shimmer_n = QUICK_SHIMMER_N if args.quick else SHIMMER_N

    def log(msg):
        print(f"[{time.perf_counter() - t_start:6.1f} s] {msg}", flush=True)

    # 1. error and count sweeps (and the heat-shimmer references), in parallel,
    #    longest first
    tasks = [(60.0, "r", variant) for variant in SHIMMER_VARIANTS]

    def sch_cost(form, method, h):   # rough seconds, to start the longest first
        per = {"euler": 0.05, "strang": 0.1, "yoshida4": 0.5, "ninestage4": 0.9, "rk4": 0.04}
        return (0.04 if form == "isotropic" else 1.0) * per[method] * 0.5 / h

    for form in ("kerr_schild", "isotropic"):
        for method in METHOD_ORDER:
            hs = sorted(set(steps[form][method]) | (
                {schwarzschild(form).default_step} if method == "yoshida4" else set()),
                reverse=True)
            for h in hs:
                tasks.append((sch_cost(form, method, h), "s", (form, method, h, impacts, None)))
    for method, hs in (QUICK_WHAT_IF_STEPS if args.quick else WHAT_IF_STEPS).items():
        for h in hs:
            tasks.append((sch_cost("kerr_schild", method, h), "s",
                          ("kerr_schild", method, h, impacts, WHAT_IF_NEWTON_TOL)))
    for variant, turbulence in SHIMMER_VARIANTS.items():
        default = shimmer(turbulence).default_step
        for method in METHOD_ORDER:
            hs = {SHIMMER_TAU / n for n in shimmer_n[method]}
            if method == "yoshida4" and not any(math.isclose(h, default) for h in hs):
                hs.add(default)
            for h in sorted(hs, reverse=True):
                tasks.append((1.0 / h, "m", (variant, method, h)))
    for panel in FIG4_STEPS:
        for method in ("rk4", "yoshida4"):
            tasks.append((100 if panel == "kerr_schild" else 5, "f", (panel, method)))
    tasks.sort(key=lambda t: -t[0])
    fn = {"s": run_schwarzschild, "m": run_shimmer, "f": run_fig4, "r": shimmer_reference}
    results = {"s": [], "m": [], "f": [], "r": []}
    with ProcessPoolExecutor(args.jobs) as pool:
        futures = [(kind, pool.submit(fn[kind], task)) for _, kind, task in tasks]
        for i, (kind, fut) in enumerate(futures):
            r = fut.result()
            results[kind].append(r)
            if kind == "s":
                log(f"{i + 1}/{len(futures)} {r['form']} {r['method']} h={r['step']:.4g}"
                    f"{' (what-if)' if r['what_if'] else ''}: max {r['max_error']:.2e} "
                    f"median {r['median_error']:.2e}")
    log("sweeps done")
    refs = {r["variant"]: r for r in results["r"]}
    for r in results["m"]:
        err = np.linalg.norm(np.array(r.pop("q_end")) - np.array(refs[r["variant"]]["q_ref"]),
                             axis=1)
        err = np.where(np.isfinite(err), err, np.inf)
        r.update(max_error=float(err.max()), median_error=float(np.median(err)),
                 errors=err.tolist())

    # 3. timing, one measurement at a time: probes for our methods, DOP853 runs
    rng = np.random.default_rng(7)
    report = {"machine": dict(platform=platform.platform(), processor=platform.processor(),
                              cpus=os.cpu_count(), numpy=np.__version__,
                              python=platform.python_version()),
              "quick": args.quick,
              "definitions": {
                  "error_schwarzschild": "|measured - exact deflection| in radians; pi for a ray "
                                         "that should escape and did not",
                  "error_heat_shimmer": f"|q(tau) - q_ref(tau)| in metres at tau = {SHIMMER_TAU}",
                  "evaluations_per_ray": "measured dual-number evaluations of H (or of the "
                                         "potential, separable fields) per ray: gradients + "
                                         "Newton Hessians",
                  "wall_per_ray_s": f"mean steps per ray x seconds per ray-step of "
                                    f"core.trace_canonical on {PROBE_RAYS} ray states (best of 2); "
                                    "DOP853: measured per ray, one ray at a time",
                  "fan_wall_s": "wall time of the sweep run itself (small batch, parallel "
                                "workers: informational only)"}}
    sch = {}
    for form in ("isotropic", "kerr_schild"):
        field = schwarzschild(form)
        pool_states = schwarzschild_pool(form, impacts)
        runs = sorted([r for r in results["s"] if r["form"] == form],
                      key=lambda r: (r["what_if"], METHOD_ORDER.index(r["method"]), -r["step"]))
        for r in runs:
            r["s_per_ray_step"] = probe(field, pool_states, r["method"], r["step"], rng)
            r["ray_steps_per_s"] = 1.0 / r["s_per_ray_step"]
            r["wall_per_ray_s"] = r["s_per_ray_step"] * r["mean_steps"]
        log(f"{form}: probes done")
        dop = [dop853_schwarzschild(form, tol, impacts) for tol in tols]
        log(f"{form}: DOP853 done")
        default = next((r for r in runs if r["method"] == "yoshida4" and not r["what_if"]
                        and math.isclose(r["step"], field.default_step)), None)
        sch[form] = dict(impacts=impacts, exact_deflection=exact_deflections(impacts).tolist(),
                         influence_radius=field.influence_radius,
                         newton_tol=integrators.NEWTON_TOL,
                         default_step=field.default_step, default=default,
                         runs=[r for r in runs if not r["what_if"]],
                         what_if=[r for r in runs if r["what_if"]], dop853=dop)
    report["schwarzschild"] = sch

    shim = {}
    for variant in SHIMMER_VARIANTS:
        field = shimmer(SHIMMER_VARIANTS[variant])
        q0, p0, theta_c = shimmer_rays(field)
        pool_states = shimmer_pool(variant)
        runs = sorted([r for r in results["m"] if r["variant"] == variant],
                      key=lambda r: (METHOD_ORDER.index(r["method"]), -r["step"]))
        for r in runs:
            r["s_per_ray_step"] = probe(field, pool_states, r["method"], r["step"], rng)
            r["ray_steps_per_s"] = 1.0 / r["s_per_ray_step"]
            r["wall_per_ray_s"] = r["s_per_ray_step"] * r["steps"]
        # the reference checked by independent methods: the best agreement any of the
        # fixed-step methods reaches with it (they converge to it at their order)
        best = min(runs, key=lambda r: r["max_error"])
        refs[variant].update(best_agreement_m=best["max_error"],
                             best_agreement_by=f"{best['method']} h={best['step']:g}")
        dop = []
        qr = np.asarray(refs[variant]["q_ref"])
        for tol in tols[:-1] if tols[-1] <= 1e-13 else tols:
            q, p, walls, evals = dop853_medium(field, q0, p0, SHIMMER_TAU, tol)
            err = np.linalg.norm(q - qr, axis=1)
            dop.append(dict(method="dop853", rtol=tol, max_error=float(err.max()),
                            median_error=float(np.median(err)), errors=err.tolist(),
                            evaluations_per_ray=float(evals.mean()),
                            wall_per_ray_s=float(walls.mean())))
        field = shimmer(SHIMMER_VARIANTS[variant])
        default = next((r for r in runs if r["method"] == "yoshida4"
                        and math.isclose(r["step"], field.default_step)), None)
        shim[variant] = dict(turbulence_kelvin=SHIMMER_VARIANTS[variant], tau=SHIMMER_TAU,
                             camera_height_m=SHIMMER_Z0, critical_angle_rad=theta_c,
                             fractions_of_critical_angle=SHIMMER_FRACTIONS,
                             default_step=field.default_step, default=default,
                             reference={k: v for k, v in refs[variant].items()
                                        if k not in ("q_ref", "p_ref")},
                             runs=runs, dop853=dop)
        log(f"heat shimmer {variant}: probes and DOP853 done")
    report["heat_shimmer"] = shim
    report["fig4"] = sorted(results["f"], key=lambda r: (r["panel"], r["method"]))
    report["total_seconds"] = time.perf_counter() - t_start

    plot_work_precision(
        os.path.join(out, "work_precision_schwarzschild.png"),
        [("isotropic form (explicit)", sch["isotropic"]),
         ("Kerr-Schild form (implicit, Newton)", sch["kerr_schild"])],
        f"Schwarzschild deflection error against cost, fan of {len(impacts)} rays, "
        f"b = 1.01 b_c ... {impacts[-1]:g} r_g",
        "deflection error (rad)", "r_g", 1e-16)
    plot_work_precision(
        os.path.join(out, "work_precision_heat_shimmer.png"),
        [("heat shimmer, 1 K turbulence", shim["turbulence_1K"]),
         ("heat shimmer, no turbulence (preset)", shim["no_turbulence"])],
        f"Heat shimmer: position error after {SHIMMER_TAU:g} m of grazing ray against cost "
        f"({len(SHIMMER_FRACTIONS)} rays at 30-98 % of the critical angle)",
        "position error (m)", "m", 1e-14)
    plot_fig4(os.path.join(out, "energy_error_fig4.png"), report["fig4"])
    for r in report["fig4"]:     # the JSON keeps a block-max envelope (<= 1000 points)
        hs = np.asarray(r.pop("h_error"))
        block = max(1, -(-len(hs) // 1000))
        pad = np.full(-len(hs) % block, -np.inf)
        env = np.concatenate([hs, pad]).reshape(-1, block).max(axis=1) if len(hs) else hs
        r["h_error_block"] = block
        r["h_error_envelope"] = [float(f"{v:.3e}") for v in env]
    with open(os.path.join(out, "work_precision.json"), "w") as fh:
        json.dump(report, fh, indent=1)
    log(f"wrote {out}/work_precision_*.png, energy_error_fig4.png, work_precision.json")


if __name__ == "__main__":
    main()
