"""Schwarzschild light against the exact references of references.md."""
import math

import numpy as np
import pytest

from symplectic_raytracing import core
from symplectic_raytracing.core import Status
from symplectic_raytracing.reference.schwarzschild import deflection, fan, impact_ray, measured_deflection

R_G = 1.0
B_C = 1.5 * math.sqrt(3) * R_G
# from just above the critical impact parameter to the weak field
IMPACTS = [B_C * 1.005, 2.7, 3.0, 4.0, 6.0, 10.0, 20.0, 35.0, 100.0, 1000.0]


@pytest.mark.parametrize("form", ["isotropic",
                                  pytest.param("kerr_schild", marks=pytest.mark.slow)])
def test_deflection_matches_exact_integral_at_default_settings(form):
    field = core.fields.schwarzschild(R_G, form=form)
    q0, p0 = fan(field, IMPACTS)
    np.testing.assert_allclose(field.impact_parameter(q0, p0), IMPACTS, rtol=1e-12)
    res = core.trace_canonical(field, q0, p0)          # default method and step
    assert np.all(res.status == Status.ESCAPED), res.counts()
    got = measured_deflection(field, q0, p0, res)
    exact = np.array([deflection(b) for b in IMPACTS])
    err = (got - exact + math.pi) % (2 * math.pi) - math.pi
    assert np.abs(err).max() <= 1e-6, dict(zip(IMPACTS, err))


@pytest.mark.slow
@pytest.mark.parametrize("form", ["isotropic", "kerr_schild"])
def test_nine_stage_method_at_its_own_default_step_meets_the_same_target(form):
    # step=None gives ninestage4 its measured longer step (field.step_for)
    field = core.fields.schwarzschild(R_G, form=form)
    assert field.step_for("ninestage4") > 2 * field.step_for("yoshida4")
    q0, p0 = fan(field, IMPACTS)
    res = core.trace_canonical(field, q0, p0, method="ninestage4")
    got = measured_deflection(field, q0, p0, res)
    exact = np.array([deflection(b) for b in IMPACTS])
    err = (got - exact + math.pi) % (2 * math.pi) - math.pi
    assert np.abs(err).max() <= 1e-6, dict(zip(IMPACTS, err))


def test_weak_field_limit_of_the_reference():
    # the reference itself against the weak-field series (third order)
    for b in (200.0, 1000.0):
        x = R_G / b
        series = 2 * x + 15 * math.pi / 16 * x * x + 16 / 3 * x ** 3
        assert abs(deflection(b) - series) < 5 * x ** 4 * 10


def test_exact_tail_agrees_with_reference_for_rays_outside_the_region():
    # a ray that never enters the region gets its deflection from the orbit integral
    field = core.fields.schwarzschild(R_G, form="isotropic", influence_radius=10.0)
    for b in (12.0, 50.0, 400.0):
        q0, p0 = impact_ray(field, b, 5 * b)
        res = core.trace_canonical(field, q0, p0)
        assert res.status[0] == Status.ESCAPED and res.steps[0] == 0
        got = measured_deflection(field, q0, p0, res)[0]
        assert abs(got - deflection(b)) < 1e-10


@pytest.mark.slow
@pytest.mark.parametrize("form", ["isotropic", "kerr_schild"])
def test_rays_below_critical_impact_parameter_are_captured(form):
    field = core.fields.schwarzschild(R_G, form=form)
    impacts = [0.0, 1.0, 2.0, 2.5, B_C * 0.995]
    q0, p0 = fan(field, impacts)
    res = core.trace_canonical(field, q0, p0, max_steps=6000)
    assert np.all(res.status == Status.CAPTURED), res.counts()


@pytest.mark.slow
@pytest.mark.parametrize("form", ["isotropic", "kerr_schild"])
def test_angular_momentum_is_conserved(form):
    field = core.fields.schwarzschild(R_G, form=form, influence_radius=12.0)
    q0, p0 = fan(field, [2.8, 4.0, 8.0])
    res = core.trace_canonical(field, q0, p0)
    l0 = np.cross(q0 - field.center, p0)
    l1 = np.cross(res.position - field.center, res.momentum)
    np.testing.assert_allclose(l1, l0, atol=1e-11)


@pytest.mark.parametrize("form", ["isotropic", "kerr_schild"])
def test_camera_momenta_are_on_the_light_shell(form):
    field = core.fields.schwarzschild(R_G, form=form, center=(1.0, -2.0, 0.5))
    rng = np.random.default_rng(3)
    o = rng.normal(size=(50, 3)) * 4 + field.center
    o = o[np.linalg.norm(o - field.center, axis=1) > 1.6]
    d = rng.normal(size=(len(o), 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    p = field.momentum(o, d)
    assert np.abs(field.physical(o, p)).max() < 1e-13
    # the locally measured direction is along d: dq/dlambda has the same tangential
    # direction as d (spherical symmetry keeps the ray in the plane of r and d)
    v = field.velocity(o, p)
    normal = np.cross(o - field.center, d)
    assert np.abs(np.einsum("ij,ij->i", v, normal)).max() < 1e-12 * np.abs(normal).max() * 10


def test_flat_limit_r_g_zero_is_straight():
    for form in ("isotropic", "kerr_schild"):
        field = core.fields.schwarzschild(0.0, form=form)
        o = np.array([[0.0, -5.0, 0.0]])
        d = np.array([[0.6, 0.8, 0.0]])
        res = core.trace(field, o, d)
        assert res.status[0] == Status.ESCAPED
        np.testing.assert_allclose(res.direction, d, atol=1e-15)


def test_camera_inside_the_horizon_is_refused():
    field = core.fields.schwarzschild(R_G)
    with pytest.raises(ValueError, match="inside the black hole's horizon"):
        core.trace(field, [[0.5, 0, 0]], [[1.0, 0, 0]])


@pytest.mark.parametrize("kwargs, word", [
    (dict(r_g=-1.0), "r_g must be >= 0"),
    (dict(r_g=float("nan")), "r_g must be finite"),
    (dict(r_g=1.0, form="schwarzschild"), "form must be"),
    (dict(r_g=1.0, center=(0, 0)), "center must be three"),
    (dict(r_g=1.0, influence_radius=1.0), "influence_radius must be >= 3 r_g"),
    (dict(r_g=1.0, capture="never"), "capture must be"),
])
def test_bad_black_hole_arguments_name_the_field(kwargs, word):
    with pytest.raises(ValueError, match=word):
        core.fields.schwarzschild(**kwargs)


@pytest.mark.slow
@pytest.mark.parametrize("form", ["isotropic", "kerr_schild"])
def test_a_camera_outside_the_ball_keeps_its_impact_parameter(form):
    # straight to the influence ball, then integrated: E and L of the camera's photon
    # are kept where the ray enters (only the weak bending outside is left out)
    field = core.fields.schwarzschild(R_G, form=form)
    q0, d = np.array([[-1000.0, 8.0, 0.0]]), np.array([[1.0, 0.0, 0.0]])
    b0 = field.impact_parameter(q0, field.momentum(q0, d))
    res = core.trace(field, q0, d)
    assert res.status[0] == Status.ESCAPED and res.steps[0] > 0
    np.testing.assert_allclose(field.impact_parameter(res.position, res.momentum), b0,
                               rtol=1e-10)
    assert res.hamiltonian_error[0] < 1e-8
