"""The field contract (core/paths/fields/base.py), checked on every field family.

Each concrete ``Field`` subclass exported by ``core.fields`` needs an example here (the
first test fails for one without); every written-out derivative (``grad_q``,
``grad_p``, ``grad_both``, ``velocity``) must equal the dual-number derivative of its Hamiltonian, and
the camera's photons must be light (H = 0) where the field says so.
"""
import inspect

import numpy as np
import pytest

from symplectic_raytracing import core
from symplectic_raytracing.core.paths.fields.base import Field, gradient


def _examples():
    shimmer = core.paths.profiles.heat_shimmer(turbulence_kelvin=1.5, ground_z=-1.0)
    return {
        "flat": core.fields.flat(),
        "kerr_schild": core.fields.schwarzschild(1.0, form="kerr_schild", center=(0.3, -0.2, 0.1)),
        "isotropic": core.fields.schwarzschild(1.0, form="isotropic", center=(0.3, -0.2, 0.1)),
        "kerr": core.fields.kerr(1.0, 0.7, center=(0.3, -0.2, 0.1), axis=(0.6, 0.0, 0.8)),
        "medium": core.fields.medium(shimmer, time=0.7),
        "custom_separable": core.fields.custom(
            kinetic=lambda p: 0.5 * (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]),
            potential=lambda q: -0.5 * (1.0 + 0.1 * np.sin(q[0]) * q[2] * q[2])),
        "custom": core.fields.custom(hamiltonian=lambda q, p: 0.5 * (
            (1.0 + 0.1 * q[2] * q[2]) * (p[0] * p[0] + p[1] * p[1] + p[2] * p[2])) - 0.5),
    }


EXAMPLES = _examples()
# camera positions outside every horizon, inside every region
Q = np.array([[4.0, 1.0, 0.5], [-3.0, 2.5, 1.2], [0.5, -5.0, 0.3]])
P = np.array([[0.3, -0.8, 0.2], [0.9, 0.1, -0.3], [-0.2, 0.7, 0.6]])


def test_every_field_family_has_an_example():
    concrete = {cls for _, cls in inspect.getmembers(core.fields, inspect.isclass)
                if issubclass(cls, Field) and not inspect.isabstract(cls) and cls is not Field}
    covered = {type(f) for f in EXAMPLES.values()}
    assert concrete - covered == set(), "add an example of each new field to EXAMPLES"


def test_a_field_must_say_what_the_camera_sees():
    class NoCamera(Field):
        separable = True
    with pytest.raises(TypeError, match="momentum"):
        NoCamera()


def _dual_grad_q(field, q, p):
    if field.separable:
        return gradient(field.potential, q)[1]
    pc = tuple(p.T)
    return gradient(lambda qd: field.hamiltonian(qd, pc), q)[1]


def _dual_grad_p(field, q, p):
    if field.separable:
        return gradient(field.kinetic, p)[1]
    qc = tuple(q.T)
    return gradient(lambda pd: field.hamiltonian(qc, pd), p)[1]


@pytest.mark.parametrize("name", list(EXAMPLES))
def test_written_out_derivatives_equal_the_dual_number_ones(name):
    field = EXAMPLES[name]
    q, p = Q, field.momentum(Q, P / np.linalg.norm(P, axis=1)[:, None])
    np.testing.assert_allclose(field.grad_q(q, p), _dual_grad_q(field, q, p), rtol=1e-12,
                               atol=1e-14)
    np.testing.assert_allclose(field.grad_p(q, p), _dual_grad_p(field, q, p), rtol=1e-12,
                               atol=1e-14)
    gq, gp = field.grad_both(q, p)
    np.testing.assert_allclose(gq, _dual_grad_q(field, q, p), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(gp, _dual_grad_p(field, q, p), rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("name", ["flat", "kerr_schild", "isotropic", "medium"])
def test_velocity_is_the_direction_of_dh_dp_of_the_physical_hamiltonian(name):
    """velocity() is dq/dlambda in the untransformed parameter: parallel to dH/dp of the
    physical H (re-timing K = g H only rescales it on H = 0)."""
    field = EXAMPLES[name]
    d = P / np.linalg.norm(P, axis=1)[:, None]
    p = field.momentum(Q, d)
    if name == "kerr_schild":
        def phys(pd):
            return field._h_and_r(tuple(Q.T), pd)[0]
        ref = gradient(phys, p)[1]
    elif name == "isotropic":
        ref = p                                    # H = (|p|^2 - n^2)/2
    else:
        ref = _dual_grad_p(field, Q, p)
    v = field.velocity(Q, p)
    cos = np.einsum("ij,ij->i", v, ref) / (np.linalg.norm(v, axis=1) * np.linalg.norm(ref, axis=1))
    np.testing.assert_allclose(cos, 1.0, atol=1e-13)


@pytest.mark.parametrize("name", ["flat", "kerr_schild", "isotropic", "medium"])
def test_the_cameras_photons_are_light(name):
    field = EXAMPLES[name]
    d = P / np.linalg.norm(P, axis=1)[:, None]
    p = field.momentum(Q, d)
    np.testing.assert_allclose(field.physical(Q, p), 0.0, atol=1e-13)
    np.testing.assert_allclose(field.value(Q, p), 0.0, atol=1e-13)


@pytest.mark.parametrize("name", list(EXAMPLES))
def test_contract_members_exist_and_step_defaults_are_positive(name):
    field = EXAMPLES[name]
    for member in ("hamiltonian", "physical", "grad_q", "grad_p", "velocity", "momentum",
                   "check_observer", "enter", "captured", "asymptotic_direction", "step_for"):
        assert callable(getattr(field, member)), member
    assert field.region is not None
    for method in core.paths.integrators.METHODS:
        assert field.step_for(method) > 0
    assert field.default_max_steps >= 1
    field.check_observer(Q)                   # these cameras are allowed


@pytest.mark.parametrize("r_g, form, horizon, sphere", [
    (2.0, "kerr_schild", 2.0, 3.0),
    (2.0, "isotropic", 0.5, (2 + 3 ** 0.5) / 2)])
def test_black_hole_radii_in_scene_units_come_from_core(r_g, form, horizon, sphere):
    assert core.fields.horizon_radius(r_g, form) == pytest.approx(horizon, rel=1e-15)
    assert core.fields.photon_sphere_radius(r_g, form) == pytest.approx(sphere, rel=1e-15)
    field = core.fields.schwarzschild(r_g, form=form)
    assert (field.horizon_radius, field.photon_sphere_radius) == (
        core.fields.horizon_radius(r_g, form), core.fields.photon_sphere_radius(r_g, form))
    # the isotropic photon sphere is the areal r = 1.5 r_g
    if form == "isotropic":
        rho = np.array([[sphere, 0.0, 0.0]])
        assert field.areal_radius(rho)[0] == pytest.approx(1.5 * r_g, rel=1e-14)
    with pytest.raises(ValueError, match="form must be"):
        core.fields.horizon_radius(r_g, "boyer_lindquist")
