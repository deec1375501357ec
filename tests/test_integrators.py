"""Integrators: empirical order against exact solutions, the exact parabola, and
what each method declares."""
import math

import numpy as np
import pytest

from symplectic_raytracing import core
from symplectic_raytracing.core.paths import integrators
from symplectic_raytracing.core.paths.integrators import METHODS, NINESTAGE4, YOSHIDA4
from symplectic_raytracing.reference.exact_flows import (ELL, N0, OMEGA, oscillator_exact,  # noqa: F401
                                                        oscillator_field, rotor_exact, rotor_field)

def integrate(field, method, q, p, h, n):
    m = integrators.get(method)
    for _ in range(n):
        q, p, ok = m.step(field, q, p, h)
        assert ok.all()
    return q, p


def fitted_order(field, exact, method, q0, p0, total, counts):
    errs, hs = [], []
    for n in counts:
        h = total / n
        q, p = integrate(field, method, q0, p0, h, n)
        qe, pe = exact(q0, p0, total)
        errs.append(max(np.abs(q - qe).max(), np.abs(p - pe).max()))
        hs.append(h)
    return np.polyfit(np.log(hs), np.log(errs), 1)[0], errs


Q0 = np.array([[0.0, 0.0, 0.3], [0.1, -0.2, -0.2]])
P0 = np.array([[0.6, 0.2, 0.5], [0.3, 0.1, -0.4]])


@pytest.mark.parametrize("method", list(METHODS))
def test_empirical_order_separable(method):
    m = METHODS[method]
    counts = {1: [40, 80, 160, 320], 2: [20, 40, 80, 160], 4: [10, 20, 40, 80]}[m.order]
    if m.weights == NINESTAGE4:
        counts = [4, 8, 16, 32]
    slope, errs = fitted_order(oscillator_field(), oscillator_exact, method, Q0, P0, 4.0, counts)
    assert abs(slope - m.order) <= 0.15, (slope, errs)


@pytest.mark.parametrize("method", list(METHODS))
def test_empirical_order_non_separable(method):
    m = METHODS[method]
    if m.kind == "split":   # exact sub-flows exist for Kerr-Schild only (test_kerr_schild_explicit)
        with pytest.raises(ValueError):
            m.step(rotor_field(), Q0, P0, 0.1)
        return
    q0, p0 = 0.5 * Q0 + 0.3, 0.5 * P0
    counts = {1: [40, 80, 160, 320], 2: [20, 40, 80, 160], 4: [10, 20, 40, 80]}[m.order]
    if method == "ninestage4":
        counts = [4, 8, 16, 32]
    slope, errs = fitted_order(rotor_field(), rotor_exact, method, q0, p0, 3.0, counts)
    assert abs(slope - m.order) <= 0.15, (slope, errs)


def parabola_field(a=1.0, b=0.3):
    return core.fields.medium(core.paths.profiles.from_callable(lambda x, y, z, t: np.sqrt(a + b * z)))


@pytest.mark.parametrize("method", ["strang", "yoshida4", "ninestage4"])
def test_parabola_is_exact_to_round_off_for_order_two_and_up(method):
    b = 0.3
    q0, p0 = np.array([[0.0, 0.0, 0.0]]), np.array([[1.0, 0.0, -0.2]])
    h, n = 0.25, 40
    q, p = integrate(parabola_field(b=b), method, q0, p0, h, n)
    tau = h * n
    np.testing.assert_allclose(p, p0 + [[0, 0, b / 2 * tau]], atol=1e-13)
    np.testing.assert_allclose(q, q0 + p0 * tau + [[0, 0, b / 4 * tau ** 2]], atol=1e-12)


def test_parabola_euler_error_is_first_order():
    b = 0.3
    q0, p0 = np.array([[0.0, 0.0, 0.0]]), np.array([[1.0, 0.0, -0.2]])
    errs = []
    for h in (0.1, 0.05, 0.025):
        n = int(round(4.0 / h))
        q, _ = integrate(parabola_field(b=b), "euler", q0, p0, h, n)
        errs.append(abs(q[0, 2] - (p0[0, 2] * 4.0 + b / 4 * 16.0)))
    assert errs[0] > 1e-3                      # visibly wrong
    np.testing.assert_allclose(errs[0] / errs[1], 2.0, rtol=0.02)
    np.testing.assert_allclose(errs[1] / errs[2], 2.0, rtol=0.02)


def test_composition_coefficients_from_closed_forms():
    d1, d2, _ = YOSHIDA4
    np.testing.assert_allclose(d1, (4 + 2 ** (2 / 3) + 2 ** (4 / 3)) / 6, rtol=1e-15)
    np.testing.assert_allclose(d2, -(1 + 2 ** (1 / 3)) ** 2 / 3, rtol=1e-15)
    np.testing.assert_allclose(d1, 1.351207191959657634, rtol=1e-15)
    for w in (YOSHIDA4, NINESTAGE4):
        assert math.isclose(sum(w), 1.0, abs_tol=1e-15)
        assert abs(sum(x ** 3 for x in w)) < 1e-15


def test_methods_declare_order_and_symplecticity():
    assert {m: (METHODS[m].order, METHODS[m].symplectic) for m in METHODS} == {
        "euler": (1, True), "strang": (2, True), "yoshida4": (4, True),
        "ninestage4": (4, True), "rk4": (4, False), "split9": (4, True), "split4": (4, True)}
    with pytest.raises(ValueError, match="method must be one of"):
        integrators.get("leapfrog8")


def test_symplectic_step_preserves_phase_space_area_non_separable():
    # Jacobian of one implicit step has determinant 1 and satisfies J^T Omega J = Omega
    field = rotor_field()
    m = METHODS["yoshida4"]
    z0 = np.array([0.4, -0.1, 0.2, 0.3, 0.5, -0.2])
    eps = 1e-6
    cols = []
    for i in range(6):
        dz = np.zeros(6)
        dz[i] = eps
        a = np.concatenate(m.step(field, (z0 + dz)[None, :3], (z0 + dz)[None, 3:], 0.2)[:2], axis=1)
        b = np.concatenate(m.step(field, (z0 - dz)[None, :3], (z0 - dz)[None, 3:], 0.2)[:2], axis=1)
        cols.append(((a - b) / (2 * eps))[0])
    jac = np.array(cols).T
    omega = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.eye(3), np.zeros((3, 3))]])
    np.testing.assert_allclose(jac.T @ omega @ jac, omega, atol=1e-7)


@pytest.mark.parametrize("method", ["strang", "yoshida4", "ninestage4"])
def test_handing_on_the_closing_force_changes_nothing(method):
    """First same as last: a separable step ends with a kick at the new q, the next one
    opens with a kick there; handing the force on gives the same numbers bit for bit,
    one gradient evaluation fewer per step."""
    field = oscillator_field()
    m = integrators.get(method)
    assert m.reuses_force(field)
    q, p = Q0.copy(), P0.copy()
    qr, pr = Q0.copy(), P0.copy()
    force = field.grad_q(qr, pr)
    for _ in range(50):
        q, p, _ = m.step(field, q, p, 0.1)
        qr, pr, ok, force = m.step_reusing_force(field, qr, pr, 0.1, force)
        assert ok.all()
        np.testing.assert_array_equal(force, field.grad_q(qr, pr))
    np.testing.assert_array_equal(q, qr)
    np.testing.assert_array_equal(p, pr)


def test_only_kick_to_kick_steps_hand_on_their_force():
    sep = oscillator_field()
    assert not integrators.get("euler").reuses_force(sep)     # ends with a drift
    assert not integrators.get("rk4").reuses_force(sep)
    assert not integrators.get("yoshida4").reuses_force(rotor_field())   # not separable
