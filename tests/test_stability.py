"""Stability: where each method stops being stable, what long integrations do to the
energy, and that failures near the hole (or from absurd steps) are per-ray values,
never NaN pixels or exceptions.

Linear stability is computed exactly here, from the methods' own kick/drift
coefficients: on the oscillator medium n^2 = n0^2 (1 - z^2/l^2) the z-motion is
harmonic with omega = n0/l, and in the scaled variables (z, p_z/omega) a kick of
c h is [[1, 0], [-c x, 1]] and a drift [[1, c x], [0, 1]] with x = omega h. The
step's transfer matrix M(x) is a product of those: a polynomial matrix with
det M = 1, stable (bounded orbits) while |tr M(x)| < 2. RK4's is
R(x J) = (1 - x^2/2 + x^4/24) I + (x - x^3/6) J, J = [[0, 1], [-1, 0]], stable
(not growing) while |R(ix)| <= 1, i.e. x <= 2 sqrt 2.
"""
import math

import numpy as np
import pytest
from numpy.polynomial import Polynomial

from symplectic_raytracing import core
from symplectic_raytracing.core import Status
from symplectic_raytracing.core.paths import integrators
from symplectic_raytracing.core.paths.integrators import METHODS
from symplectic_raytracing.reference.schwarzschild import fan
from symplectic_raytracing.reference.exact_flows import ELL, N0, OMEGA, oscillator_field

B_C = 1.5 * math.sqrt(3.0)
X = Polynomial([0.0, 1.0])
ONE, ZERO = Polynomial([1.0]), Polynomial([0.0])


# --- exact linear stability ----------------------------------------------------
def kick_drift_program(method):
    """The method's sequence of (kick | drift, coefficient), from its public
    description: Euler is kick then drift; a composition is kick(w/2) drift(w)
    kick(w/2) per weight (merging adjacent kicks would not change the product)."""
    m = METHODS[method]
    if m.kind == "euler":
        return [("kick", 1.0), ("drift", 1.0)]
    out = []
    for w in m.weights:
        out += [("kick", 0.5 * w), ("drift", w), ("kick", 0.5 * w)]
    return out


def _matmul(a, b):
    return [[a[i][0] * b[0][j] + a[i][1] * b[1][j] for j in range(2)] for i in range(2)]


def transfer_matrix(method):
    """2x2 matrix of polynomials in x = omega h: one step on (z, p_z / omega)."""
    if METHODS[method].kind == "rk4":
        a = 1 - X ** 2 / 2 + X ** 4 / 24
        b = X - X ** 3 / 6
        return [[a, b], [-b, a]]
    m = [[ONE, ZERO], [ZERO, ONE]]
    for op, c in kick_drift_program(method):
        t = [[ONE, ZERO], [-c * X, ONE]] if op == "kick" else [[ONE, c * X], [ZERO, ONE]]
        m = _matmul(t, m)
    return m


def stability_limit(method):
    """Smallest x = omega h > 0 beyond which the linear map has growing solutions."""
    m = transfer_matrix(method)
    if METHODS[method].kind == "rk4":
        growth = m[0][0] ** 2 + m[0][1] ** 2 - 1          # |R(ix)|^2 - 1
        roots = growth.roots()
        test = lambda x: growth(x) > 0  # noqa: E731
    else:
        tr = m[0][0] + m[1][1]
        roots = np.concatenate([(tr - 2).roots(), (tr + 2).roots()])
        test = lambda x: abs(tr(x)) > 2  # noqa: E731
    real = np.sort(roots[(np.abs(roots.imag) < 1e-9) & (roots.real > 1e-6)].real)
    # the first root where the map really turns unstable (not a tangency)
    return next(r for r in real if test(r * (1 + 1e-7)))


def growth_per_step(method, x):
    m = np.array([[e(x) for e in row] for row in transfer_matrix(method)])
    return float(np.max(np.abs(np.linalg.eigvals(m))))


def test_stability_polynomials_are_symplectic_and_give_the_known_limits():
    for method in ("euler", "strang", "yoshida4", "ninestage4"):
        m = transfer_matrix(method)
        det = m[0][0] * m[1][1] - m[0][1] * m[1][0]
        np.testing.assert_allclose(det.coef, [1.0] + [0.0] * (len(det.coef) - 1), atol=1e-12)
    limits = {m: stability_limit(m) for m in METHODS}
    # leapfrog/Strang: tr = 2 - x^2; kick-drift Euler has the same trace
    assert limits["strang"] == pytest.approx(2.0, abs=1e-12)
    assert limits["euler"] == pytest.approx(2.0, abs=1e-12)
    assert limits["rk4"] == pytest.approx(2.0 * math.sqrt(2.0), abs=1e-12)
    # compositions: about 2 / max|gamma| ... and computed exactly (Yoshida's triple
    # jump is known to be stable for omega h < 1.5734)
    assert limits["yoshida4"] == pytest.approx(1.5734019, abs=1e-6)
    assert limits["ninestage4"] == pytest.approx(3.0478359, abs=1e-6)
    for method in ("yoshida4", "ninestage4"):
        gmax = max(abs(w) for w in METHODS[method].weights)
        assert 0.5 * 2 / gmax < limits[method] < 1.4 * 2 / gmax
    # negative sub-steps shrink the stable range per unit of work (force evaluations)
    per_kick = {m: limits[m] / integrators.gradient_evaluations(m, oscillator_field())
                for m in ("strang", "yoshida4", "ninestage4")}
    assert per_kick["strang"] > per_kick["yoshida4"] > per_kick["ninestage4"]


@pytest.mark.parametrize("method", list(METHODS))
def test_bounded_just_below_and_divergent_just_above_the_limit(method):
    field = oscillator_field()
    m = integrators.get(method)
    x_lim = stability_limit(method)
    z0 = 1e-7
    q0 = np.array([[0.0, 0.0, z0]])
    p0 = np.array([[0.5, 0.0, 0.0]])
    above = 1.03 * x_lim
    rate = growth_per_step(method, above)
    assert rate > 1.0
    n_steps = min(4000, max(300, int(math.log(1e5) / math.log(rate)) + 50))
    peaks = {}
    for name, x in (("below", 0.97 * x_lim), ("above", above)):
        q, p = q0.copy(), p0.copy()
        peak, finite = 0.0, True
        for _ in range(n_steps):
            with np.errstate(all="ignore"):
                q, p, ok = m.step(field, q, p, x / OMEGA)
            if not ok.all():
                finite = False          # left the duct |z| < l: n^2 < 0, flagged
                break
            peak = max(peak, abs(q[0, 2]), abs(p[0, 2]) / OMEGA)
        peaks[name] = (peak, finite)
    peak, finite = peaks["below"]
    assert finite and peak < 30 * z0, (method, peaks)
    peak, finite = peaks["above"]
    assert (not finite) or peak > 1e4 * z0, (method, peaks)


# --- long integrations -----------------------------------------------------------
class Duct(core.fields.Field):
    """The oscillator medium with its force written out (no dual numbers), so that
    10^5 steps take seconds; checked against the dual-number version below."""

    name = "duct"
    separable = True
    kinetic_form = "quadratic"

    def kinetic(self, p):
        return 0.5 * (p[0] * p[0] + p[1] * p[1] + p[2] * p[2])

    def potential(self, q):
        return -0.5 * N0 * N0 * (1.0 - q[2] * q[2] / (ELL * ELL))

    def grad_q(self, q, p):
        g = np.zeros_like(q)
        g[:, 2] = OMEGA * OMEGA * q[:, 2]
        return g

    def momentum(self, origins, directions):
        return N0 * np.sqrt(1.0 - np.asarray(origins)[:, 2:3] ** 2 / ELL ** 2) * directions


def test_written_out_duct_matches_the_dual_number_medium():
    q = np.array([[0.1, -0.3, 0.25], [0.0, 0.2, -0.4]])
    p = np.array([[0.7, 0.1, 0.3], [0.4, -0.2, 0.5]])
    ref = oscillator_field()
    np.testing.assert_allclose(Duct().grad_q(q, p), ref.grad_q(q, p), atol=1e-14)
    np.testing.assert_allclose(Duct().value(q, p), ref.value(q, p), atol=1e-14)


LONG_STEPS = 100_000


def energy_history(method, h, steps=LONG_STEPS):
    """|H - H0| of four rays after every step (vectorised across the rays)."""
    field = Duct()
    m = integrators.get(method)
    q = np.array([[0.0, 0.0, 0.3], [0.0, 0.0, -0.1], [0.0, 0.0, 0.0], [1.0, 2.0, 0.2]])
    p = np.array([[0.6, 0.0, 0.2], [0.7, 0.1, -0.3], [0.5, 0.0, 0.45], [0.3, 0.3, 0.1]])
    h0 = field.value(q, p)
    out = np.empty((steps, len(q)))
    for k in range(steps):
        q, p, ok = m.step(field, q, p, h)
        out[k] = np.abs(field.value(q, p) - h0)
    assert ok.all()
    # relative to each ray's oscillator energy (H0 includes the constant -n0^2/2)
    e_osc = 0.5 * OMEGA ** 2 * 0.3 ** 2
    return out / e_osc


H_LONG = 0.3 / OMEGA    # omega h = 0.3: ~21 steps per period, 4800 periods


@pytest.mark.slow
@pytest.mark.parametrize("method", ["euler", "strang", "yoshida4", "ninestage4"])
def test_symplectic_energy_error_stays_bounded_over_1e5_steps(method):
    err = energy_history(method, H_LONG)
    early = err[:2000].max(axis=0)           # ~95 periods: the oscillation's full swing
    late = err[-2000:].max(axis=0)
    overall = err.max(axis=0)
    assert np.all(overall <= 1.5 * early), (early, overall)
    assert np.all(late <= 1.5 * early) and np.all(late >= early / 1.5), (early, late)


@pytest.mark.slow
def test_rk4_energy_error_grows_over_1e5_steps():
    err = energy_history("rk4", H_LONG)
    e1k, e10k, e100k = err[999], err[9999], err[-1]
    assert np.all(e100k > 30 * err[:1000].max(axis=0)), (e1k, e100k)
    # steady drift (|R(ix)|^2 = 1 - x^6/72 + x^8/576 per step): roughly linear in time
    ratio = e100k / e10k
    assert np.all((ratio > 5) & (ratio < 12)), ratio
    # and at the same step it ends far worse than the symplectic method
    assert np.all(e100k > 100 * energy_history("yoshida4", H_LONG, 2000).max(axis=0))


# --- near the photon sphere and the horizon -------------------------------------
def assert_all_finite(res):
    for name in ("position", "direction", "momentum", "hamiltonian_error", "path_length"):
        a = getattr(res, name)
        assert np.all(np.isfinite(a)), (name, a)
    np.testing.assert_allclose(np.linalg.norm(res.direction, axis=1), 1.0, atol=1e-9)
    counts = res.counts()
    assert sum(counts.values()) == len(res)
    for s in Status:
        if s != Status.RUNNING:
            assert counts[s.name] == np.count_nonzero(res.status == s)
    assert not np.any(res.status == Status.RUNNING)


@pytest.mark.slow
def test_newton_failures_are_caught_per_ray_and_do_not_touch_other_rays():
    # Kerr-Schild with a step far too large for rays passing near the photon sphere
    field = core.fields.schwarzschild(1.0, form="kerr_schild")
    impacts = [0.0, 1.5, 1.01 * B_C, 3.0, 6.0, 20.0, 35.0]
    q0, p0 = fan(field, impacts)
    res = core.trace_canonical(field, q0, p0, step=0.5)
    assert_all_finite(res)
    failed = res.status == Status.FAILED
    assert failed.any() and not failed.all(), res.counts()
    assert np.all(res.status[:2] == Status.CAPTURED)        # aimed into the hole
    assert np.all(res.status[-2:] == Status.ESCAPED)        # far enough out (b = 20, 35 r_g)
    # a failed ray reports where it was before the step that failed: inside the
    # influence ball, finite, with the steps it took counted
    assert np.all(res.steps[failed] >= 1)
    assert np.all(np.linalg.norm(res.position[failed], axis=1) < field.influence_radius)
    # every ray is its own: traced alone it ends exactly as in the batch
    for k in range(len(impacts)):
        alone = core.trace_canonical(field, q0[k:k + 1], p0[k:k + 1], step=0.5)
        assert alone.status[0] == res.status[k] and alone.steps[0] == res.steps[k]
        np.testing.assert_array_equal(alone.direction[0], res.direction[k])


@pytest.mark.slow
def test_kerr_schild_radial_infall_crosses_the_horizon_smoothly():
    field = core.fields.schwarzschild(1.0, form="kerr_schild", capture="horizon")
    res = core.trace(field, [[10.0, 0.0, 0.0]], [[-1.0, 0.0, 0.0]])
    assert res.status[0] == Status.CAPTURED, res.counts()
    r = np.linalg.norm(res.position[0])
    assert r < 1.0                                   # through r = r_g, stopped inside
    # ingoing Kerr-Schild coordinates are regular on the horizon: for the ingoing
    # radial photon p = -E r_hat exactly (H = 0 for every r), so p stays finite
    np.testing.assert_allclose(res.momentum[0], [-1.0, 0.0, 0.0], atol=1e-10)
    assert res.hamiltonian_error[0] < 1e-12
    assert_all_finite(res)


@pytest.mark.slow
def test_kerr_schild_oblique_infall_reaches_inside_the_horizon():
    field = core.fields.schwarzschild(1.0, form="kerr_schild", capture="horizon")
    q0, p0 = fan(field, [0.5, 1.5, 2.5])
    res = core.trace_canonical(field, q0, p0)
    assert np.all(res.status == Status.CAPTURED), res.counts()
    assert np.all(np.linalg.norm(res.position, axis=1) < 1.0)
    assert np.all(np.abs(res.momentum) < 1e3)
    assert res.hamiltonian_error.max() < 1e-6
    assert_all_finite(res)


@pytest.mark.parametrize("capture", ["photon_sphere", "horizon"])
def test_isotropic_infall_ends_finite(capture):
    field = core.fields.schwarzschild(1.0, form="isotropic", capture=capture)
    res = core.trace(field, [[10.0, 0.0, 0.0], [10.0, 0.0, 0.0]],
                     [[-1.0, 0.0, 0.0], [-1.0, 0.1, 0.0]], max_steps=3000)
    assert_all_finite(res)
    if capture == "photon_sphere":
        assert np.all(res.status == Status.CAPTURED), res.counts()
    else:
        # n -> infinity at the isotropic horizon rho = r_g/4: the re-timed steps
        # shrink on the way in, so the ray may still be approaching when max_steps
        # runs out; it must never come back NaN or escape
        assert np.all(np.isin(res.status, [Status.CAPTURED, Status.MAX_STEPS])), res.counts()
        assert np.all(np.linalg.norm(res.position, axis=1) < 0.5)


# --- steps far too large in a full trace -------------------------------------
def camera_rays(n=12, distance=15.0, half_angle=0.35):
    """An n x n fan of camera rays from (0, -distance, 0) towards the hole."""
    a = np.linspace(-half_angle, half_angle, n)
    ax, az = np.meshgrid(a, a)
    d = np.stack([np.tan(ax).ravel(), np.ones(n * n), np.tan(az).ravel()], axis=1)
    return np.array([[0.0, -distance, 0.0]]), d / np.linalg.norm(d, axis=1)[:, None]


@pytest.mark.parametrize("form, method, step, must_fail", [
    ("kerr_schild", "yoshida4", 1.0, True),     # Newton cannot converge: flagged
    ("kerr_schild", "strang", 3.0, True),
    ("kerr_schild", "euler", 5.0, False),       # converges to a wrong answer: finite
    ("kerr_schild", "rk4", 30.0, False),
    ("isotropic", "yoshida4", 3.0, False),
    ("isotropic", "rk4", 30.0, False),
    ("isotropic", "strang", 1000.0, False),
])
def test_absurd_steps_give_finite_flagged_results(form, method, step, must_fail):
    field = core.fields.schwarzschild(1.0, form=form)
    origin, d = camera_rays()
    res = core.trace(field, origin, d, method=method, step=step, max_steps=300)
    assert_all_finite(res)
    if must_fail:
        assert res.counts()["FAILED"] > 0, res.counts()
    from symplectic_raytracing.core.render import diagnostics
    for name, img in diagnostics.diagnostic_images(res, 12, 12).items():
        assert np.all(np.isfinite(img)), name


def test_absurd_steps_in_a_medium_stay_finite():
    field = core.fields.medium(core.paths.profiles.heat_shimmer(turbulence_kelvin=2.0))
    origin = np.array([[0.0, 0.0, 0.3]])
    a = np.linspace(-0.02, 0.02, 64)
    d = np.stack([np.ones_like(a), 0.1 * a, a], axis=1)
    for step in (50.0, 1e4):
        res = core.trace(field, origin, d / np.linalg.norm(d, axis=1)[:, None], step=step,
                         max_steps=200)
        assert_all_finite(res)
