"""The explicit symplectic Kerr-Schild method (core.paths.integrators kind "split", SPLIT9 /
SPLIT4 over KerrSchild.exact_flows): its flows, order, accuracy, long-run behaviour and
cameras just outside the horizon."""
import math

import numpy as np
import pytest

from symplectic_raytracing import core
from symplectic_raytracing.core import Status
from symplectic_raytracing.core.paths import integrators
from symplectic_raytracing.core.paths.dual import gradient, variables
from symplectic_raytracing.core.paths.integrators import SPLIT4, SPLIT9
from symplectic_raytracing.reference.exact_flows import oscillator_field, rotor_field
from symplectic_raytracing.reference.schwarzschild import (deflection, fan, measured_deflection,
                                                           wrapped_error)

R_G = 1.0
B_C = 1.5 * math.sqrt(3) * R_G
IMPACTS = [B_C * 1.005, 2.7, 3.0, 4.0, 6.0, 10.0, 20.0, 35.0, 100.0, 1000.0]


def ks(r_g=R_G, center=(0.0, 0.0, 0.0)):
    return core.fields.schwarzschild(r_g, form="kerr_schild", center=center)


@pytest.mark.parametrize("r_g, center", [(1.0, (0.0, 0.0, 0.0)), (0.7, (0.3, -1.0, 2.0))])
def test_the_two_flows_are_the_hamiltonian_flow_of_the_split_hamiltonian(r_g, center):
    # d/dt of outer + inner at t = 0 equals (dK/dp, -dK/dq) of K = (r/r_g) H from duals
    field = ks(r_g, center)
    rng = np.random.default_rng(3)
    q = np.array(center) + rng.normal(size=(6, 3)) * 3 * r_g
    p = rng.normal(size=(6, 3))
    d = variables(*q.T, *p.T)
    g = gradient(field.split_hamiltonian(d[:3], d[3:]), len(q), 6)
    t = 1e-5
    dq = np.zeros_like(q)
    dp = np.zeros_like(p)
    for flow in field.exact_flows():
        (qa, pa), (qb, pb) = flow(q, p, t), flow(q, p, -t)
        dq += (qa - qb) / (2 * t)
        dp += (pa - pb) / (2 * t)
    np.testing.assert_allclose(dq, g[:, 3:], atol=1e-8)
    np.testing.assert_allclose(dp, -g[:, :3], atol=1e-8)


def test_each_flow_is_a_flow_conserving_angular_momentum():
    field = ks()
    rng = np.random.default_rng(4)
    q = rng.normal(size=(5, 3)) * 4
    p = rng.normal(size=(5, 3)) * 0.3
    for flow in field.exact_flows():
        q1, p1 = flow(*flow(q, p, 0.03), 0.05)                  # group property
        q2, p2 = flow(q, p, 0.08)
        np.testing.assert_allclose(q1, q2, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(p1, p2, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(np.cross(q2, p2), np.cross(q, p), rtol=1e-12, atol=1e-13)


def test_a_step_is_symplectic():
    field = ks()
    z0 = np.array([4.0, 1.0, -0.5, -0.6, 0.3, 0.2])
    eps = 1e-6
    cols = []
    for k in range(6):
        dz = np.zeros(6)
        dz[k] = eps
        a = SPLIT9.step(field, (z0 + dz)[None, :3], (z0 + dz)[None, 3:], 0.1)
        b = SPLIT9.step(field, (z0 - dz)[None, :3], (z0 - dz)[None, 3:], 0.1)
        cols.append((np.concatenate([a[0][0], a[1][0]]) - np.concatenate([b[0][0], b[1][0]]))
                    / (2 * eps))
    jac = np.array(cols).T
    omega = np.block([[np.zeros((3, 3)), np.eye(3)], [-np.eye(3), np.zeros((3, 3))]])
    np.testing.assert_allclose(jac.T @ omega @ jac, omega, atol=1e-7)


@pytest.mark.parametrize("method, steps", [(SPLIT9, [0.08, 0.04, 0.02]),
                                           (SPLIT4, [0.02, 0.01, 0.005])])
def test_empirical_order_on_kerr_schild_deflection(method, steps):
    # the non-separable problem this method exists for, against the exact orbit integral
    field = ks()
    b = [1.05 * B_C, 3.0, 6.0]
    q0, p0 = fan(field, b)
    exact = np.array([deflection(x) for x in b])
    errs = []
    for h in steps:
        res = core.trace_canonical(field, q0, p0, method=method, step=h)
        errs.append(np.abs(wrapped_error(measured_deflection(field, q0, p0, res), exact)).max())
    slope = np.polyfit(np.log(steps), np.log(errs), 1)[0]
    assert abs(slope - 4) <= 0.3, (slope, errs)


def test_separable_fields_get_the_explicit_kick_drift_program_bit_for_bit():
    field = oscillator_field()
    q = np.array([[0.0, 0.0, 0.3], [0.1, -0.2, -0.2]])
    p = np.array([[0.6, 0.2, 0.5], [0.3, 0.1, -0.4]])
    for split, comp in ((SPLIT9, "ninestage4"), (SPLIT4, "yoshida4")):
        a = split.step(field, q, p, 0.3)
        b = integrators.get(comp).step(field, q, p, 0.3)
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])


def test_other_non_separable_fields_are_refused():
    with pytest.raises(ValueError, match="exact sub-flows"):
        SPLIT9.step(rotor_field(), np.array([[0.5, 0.2, 0.1]]), np.array([[0.3, 0.1, 0.2]]), 0.1)


def test_declaration():
    assert SPLIT9.symplectic and SPLIT9.order == 4 and not SPLIT9.implicit
    assert SPLIT9.kind == "split" and SPLIT9.weights == integrators.NINESTAGE4
    assert integrators.gradient_evaluations(SPLIT9, ks()) == 0
    assert ks().step_for("split9") == pytest.approx(0.03)


@pytest.mark.slow
def test_deflection_matches_exact_integral_at_its_default_step():
    field = ks()
    q0, p0 = fan(field, IMPACTS)
    res = core.trace_canonical(field, q0, p0, method=SPLIT9)      # step = field.step_for
    assert np.all(res.status == Status.ESCAPED), res.counts()
    err = wrapped_error(measured_deflection(field, q0, p0, res),
                        np.array([deflection(b) for b in IMPACTS]))
    assert np.abs(err).max() <= 1e-6, dict(zip(IMPACTS, err))
    # and no worse than today's default (yoshida4 at 0.02 r_g: 5.7e-8 at 1.01 b_c)
    assert np.abs(err).max() <= 1e-7


def shadow_rays(r_cam, n=120):
    rng = np.random.default_rng(0)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    return np.array([[r_cam, 0.0, 0.0]]), d


def test_camera_just_outside_the_horizon_traces_without_failed_rays():
    # yoshida4 (Newton) fails 30 of these 120 at its default step; the escape cone of a
    # static observer has sin(theta) = (b_c / r) sqrt(1 - r_g / r) around the outward radial
    r_cam = 1.01
    field = ks()
    origin, d = shadow_rays(r_cam)
    res = core.trace(field, origin, d, method=SPLIT9)
    assert res.counts()["FAILED"] == 0 and res.counts()["MAX_STEPS"] == 0, res.counts()
    half = math.asin(B_C / r_cam * math.sqrt(1 - 1 / r_cam))
    angle = np.arccos(np.clip(d[:, 0], -1, 1))
    margin = np.abs(angle - half) > 0.01
    np.testing.assert_array_equal((res.status == Status.ESCAPED)[margin], (angle < half)[margin])
    assert res.hamiltonian_error.max() < 1e-3


def test_split_methods_are_refused_up_front_for_fields_without_exact_flows():
    kerr = core.fields.kerr(1.0, 0.5)
    with pytest.raises(ValueError, match="needs a field with exact sub-flows"):
        core.check_options(kerr, method="split9")
    with pytest.raises(ValueError, match="use 'rk4'"):
        core.trace(kerr, [[0.0, -10.0, 0.0]], [[0.0, 1.0, 0.0]], method="split4")
