"""Kerr light against exact references (references.md, "Kerr").

Units: r_g = 2, so M = 1 and lengths below are in M. The shadow tolerance is 0.1 px of
a 512-px image 16 M wide (px = 16 M / 512 = 0.03125 M, 0.1 px = 3.1e-3 M), which frames
every shadow tested (|alpha| <= 7 M, |beta| <= 5.2 M).
"""
import math

import numpy as np
import pytest

from symplectic_raytracing import core
from symplectic_raytracing.core import Status
from symplectic_raytracing.reference.kerr import (bardeen, camera_rays, critical_curve,
                                                  photon_orbit, static_ut, to_constants,
                                                  zamo)

R_G = 2.0
M = 1.0
PX = 16.0 * M / 512


# --- exact references: reference/kerr.py (Bardeen's curve, photon orbits, observers) --
def mass_shell_energy(field, q, p):
    """E = -p_t solved from g^mn p_m p_n = 0 for given (q, p_i): what H = 0 says E is."""
    _, _, _, f, l = field._arrays(q)
    lp = np.einsum("ij,ij->i", l, p)
    A, B, C = -1.0 - f, f * lp, np.einsum("ij,ij->i", p, p) - f * lp * lp
    disc = np.sqrt(B * B - A * C)
    roots = np.stack([(-B + disc) / A, (-B - disc) / A])
    e = -roots
    return e[np.argmin(np.abs(e - 1.0), axis=0), np.arange(len(q))]


def camera_fan(n=8, seed=4, origin=(1.0, -16.0, 3.0)):
    rng = np.random.default_rng(seed)
    o = np.array([origin])
    d = -o / np.linalg.norm(o) + 0.3 * rng.standard_normal((n, 3))
    return np.broadcast_to(o, (n, 3)).copy(), d / np.linalg.norm(d, axis=1)[:, None]


# --- arguments and the observer -----------------------------------------------------
@pytest.mark.parametrize("spin", [1.0, -0.1, 1.5, float("nan"), "fast"])
def test_spin_outside_zero_to_one_is_refused_by_name(spin):
    with pytest.raises(ValueError, match=r"spin .*\[0, 1\)"):
        core.fields.kerr(R_G, spin)


def test_axis_must_be_a_unit_vector_and_cameras_outside_the_horizon():
    with pytest.raises(ValueError, match="axis must be a unit"):
        core.fields.kerr(R_G, 0.5, axis=(0, 0, 2))
    field = core.fields.kerr(R_G, 0.9)
    r_plus = M * (1 + math.sqrt(1 - 0.81))
    assert field.horizon_radius == pytest.approx(r_plus, rel=1e-15)
    # on the equator the scene radius is sqrt(r^2 + a^2)
    inside = np.array([[math.sqrt((0.99 * r_plus) ** 2 + 0.81), 0.0, 0.0]])
    with pytest.raises(ValueError, match="outer horizon"):
        field.check_observer(inside)
    in_ergo = np.array([[math.sqrt(1.8 ** 2 + 0.81), 0.0, 0.0]])   # r_E = 2M there
    field.check_observer(in_ergo)                                    # ZAMO: allowed
    with pytest.raises(ValueError, match="ergosphere"):
        core.fields.kerr(R_G, 0.9, observer="static").check_observer(in_ergo)


@pytest.mark.parametrize("observer", ["zamo", "static"])
def test_camera_photons_are_light_in_an_orthonormal_frame_of_the_observer(observer):
    axis = np.array([0.3, -0.4, 0.866])
    axis /= np.linalg.norm(axis)
    field = core.fields.kerr(R_G, 0.9, center=(0.5, 0.2, -0.3), axis=axis, observer=observer)
    rng = np.random.default_rng(1)
    q = rng.normal(size=(40, 3))
    q = field.center + q / np.linalg.norm(q, axis=1)[:, None] * rng.uniform(2.6, 30, (40, 1))
    if observer == "zamo":                       # inside the ergosphere too
        q[0] = field.center + math.sqrt(1.6 ** 2 + 0.81) * np.cross(axis, [1.0, 0, 0]) / \
            np.linalg.norm(np.cross(axis, [1.0, 0, 0]))
    field.check_observer(q)
    d = rng.normal(size=(40, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    p = field.momentum(q, d)
    scale = 1.0 + np.einsum("ij,ij->i", p, p)    # |p| ~ 70 near r_+ in the ergosphere
    # round-off of terms of size |p|^2 (measured 5e-14 relative); K = g H, g < 1 + r
    assert np.all(np.abs(field.physical(q, p)) <= 1e-13 * scale)
    assert np.all(np.abs(field.value(q, p)) <= 1e-13 * scale * (1 + np.linalg.norm(q, axis=1)))
    u, e = field.observer_frame(q)
    g = field.metric(q)
    np.testing.assert_allclose(np.einsum("ni,nij,nj->n", u, g, u), -1.0, atol=1e-13)
    np.testing.assert_allclose(np.einsum("ni,nij,naj->na", u, g, e), 0.0, atol=1e-13)
    np.testing.assert_allclose(np.einsum("nai,nij,nbj->nab", e, g, e),
                               np.broadcast_to(np.eye(3), (40, 3, 3)), atol=1e-13)
    assert np.all(u[:, 0] > 0)
    phi = np.concatenate([np.zeros((40, 1)), np.cross(axis, q - field.center)], axis=1)
    ul = np.einsum("nij,nj->ni", g, u)
    if observer == "zamo":          # zero angular momentum
        np.testing.assert_allclose(np.einsum("ni,ni->n", ul, phi), 0.0, atol=1e-13)
        assert np.abs(u[:, 1:]).max() > 1e-3       # it does rotate with the hole
    else:                           # at rest: u along d/dt
        np.testing.assert_allclose(u[:, 1:], 0.0, atol=0)
    # the light seen along d arrives with k proportional to u - d.e (lowered)
    k = field.photon_momentum(q, p)
    want = np.einsum("nij,nj->ni", g, u - np.einsum("na,naj->nj", d, e))
    np.testing.assert_allclose(k, want / -want[:, :1], rtol=1e-12, atol=1e-13)
    # far away the frame is the scene's axes
    far = field.center + np.array([[3e5, 1e5, -2e5]])
    _, ef = field.observer_frame(far)
    np.testing.assert_allclose(ef[0, :, 1:], np.eye(3), atol=2e-5)


def test_velocity_is_dh_dp_of_the_physical_hamiltonian_and_capture_is_exact_radii():
    from symplectic_raytracing.core.paths.fields.base import gradient
    axis = np.array([0.6, 0.0, 0.8])
    field = core.fields.kerr(R_G, 0.7, center=(0.3, -0.2, 0.1), axis=axis)
    o, d = camera_fan(12, seed=2)
    p = field.momentum(o, d)
    ref = gradient(lambda pd: field._h_and_r(tuple(o.T), pd)[0], p)[1]
    np.testing.assert_allclose(field.velocity(o, p), ref, rtol=1e-12, atol=1e-14)
    # radii: r_+ and the prograde photon orbit (the capture radius) from the formulas
    assert field.horizon_radius == pytest.approx(M * (1 + math.sqrt(1 - 0.49)), rel=1e-15)
    assert field.photon_sphere_radius == pytest.approx(photon_orbit(0.7, True), rel=1e-15)
    assert core.fields.photon_orbit_radius(R_G, 0.7, False) == pytest.approx(
        photon_orbit(0.7, False), rel=1e-15)
    # capture: inside r_+ always; inside the prograde photon orbit only moving inward
    a = 0.7 * M
    rs = np.array([0.9 * field.horizon_radius,
                   0.5 * (field.horizon_radius + field.photon_sphere_radius)])
    th = math.radians(45)
    hole = np.stack([np.sqrt(rs ** 2 + a * a) * math.sin(th), 0 * rs, rs * math.cos(th)], 1)
    on_axis = field.center + hole @ field._rot        # hole frame -> scene
    np.testing.assert_allclose(field.boyer_lindquist_radius(on_axis), rs, rtol=1e-13)
    p_out = field.canonical_momentum(on_axis, 0.0, 5.0, radial_sign=1.0)
    p_in = field.canonical_momentum(on_axis, 0.0, 5.0, radial_sign=-1.0)
    assert list(field.captured(on_axis, p_out)) == [True, False]
    assert list(field.captured(on_axis, p_in)) == [True, True]
    hz = core.fields.kerr(R_G, 0.7, center=(0.3, -0.2, 0.1), axis=axis, capture="horizon")
    assert list(hz.captured(on_axis, p_in)) == [True, False]
    # Boyer-Lindquist r of scene points solves the quartic
    r = field.boyer_lindquist_radius(o)
    rel = o - field.center
    rho2, z = np.einsum("ij,ij->i", rel, rel), rel @ axis
    np.testing.assert_allclose(r ** 4 - (rho2 - a * a) * r ** 2 - a * a * z * z, 0.0,
                               atol=1e-9 * rho2.max() ** 2)


# --- a = 0 is Schwarzschild ---------------------------------------------------------
def _spin_zero_pair(angles_deg):
    """The Schwarzschild Kerr-Schild field and Kerr at a = 0 about the same off-origin
    centre, and camera rays at ``angles_deg`` from the direction to the hole."""
    kw = dict(center=(0.2, -0.1, 0.3), influence_radius=6 * R_G)
    ks = core.fields.schwarzschild(R_G, form="kerr_schild", **kw)
    k0 = core.fields.kerr(R_G, 0.0, **kw)
    o = np.tile([[1.0, -10.0, 2.0]], (len(angles_deg), 1))
    to_hole = -o[0] / np.linalg.norm(o[0])
    side = np.cross(to_hole, [0.3, 0.2, 1.0])
    side /= np.linalg.norm(side)
    ang = np.radians(angles_deg)
    d = np.cos(ang)[:, None] * to_hole + np.sin(ang)[:, None] * side
    return ks, k0, o, d


def test_spin_zero_reproduces_the_schwarzschild_kerr_schild_field_ray_for_ray():
    # 2 captured, 2 escaped, none critical
    ks, k0, o, d = _spin_zero_pair([4.0, 9.0, 25.0, 40.0])
    np.testing.assert_allclose(k0.momentum(o, d), ks.momentum(o, d), rtol=0, atol=1e-14)
    a = core.trace(ks, o, d, method="yoshida4", step=0.1)   # any step: the same one
    b = core.trace(k0, o, d, method="yoshida4", step=0.1)
    assert set(a.status) == {Status.ESCAPED, Status.CAPTURED}, a.counts()
    np.testing.assert_array_equal(a.status, b.status)
    np.testing.assert_array_equal(a.steps, b.steps)
    # measured 5e-12 rad and 5e-10 M (round-off of two formulas of the same H)
    np.testing.assert_allclose(b.direction, a.direction, atol=1e-9)
    np.testing.assert_allclose(b.position, a.position, atol=1e-7)
    assert (k0.horizon_radius, k0.photon_sphere_radius) == (ks.horizon_radius,
                                                            ks.photon_sphere_radius)


# --- conserved quantities -------------------------------------------------------------
def test_energy_angular_momentum_and_carter_constant_are_conserved_along_rays():
    axis = np.array([0.2, 0.3, 0.933])
    axis /= np.linalg.norm(axis)
    field = core.fields.kerr(R_G, 0.9, center=(0.3, 0.1, -0.2), axis=axis,
                             influence_radius=6 * R_G)
    o, d = camera_fan(8, seed=7, origin=(1.0, -10.0, 3.0))
    p0 = field.momentum(o, d)
    _, l0, q0 = field.constants(o, p0)
    assert np.abs(q0).max() > 5 and np.abs(l0).max() > 2      # non-trivial rays
    np.testing.assert_allclose(mass_shell_energy(field, o, p0), 1.0, atol=1e-13)
    states = []
    for max_steps in (60, None):     # part way (MAX_STEPS) and at the end
        res = core.trace(field, o, d, method="yoshida4", step=0.08, max_steps=max_steps)
        states.append(res)
    assert set(states[1].status) == {Status.ESCAPED, Status.CAPTURED}, states[1].counts()
    assert np.all(states[0].status == Status.MAX_STEPS)
    for res in states:
        e, lz, qc = field.constants(res.position, res.momentum)
        # measured at chi = 0.9: |dE| 5e-8, |dL_z| 1e-11, |dQ| 6e-8 (Q up to ~30)
        assert np.abs(mass_shell_energy(field, res.position, res.momentum) - 1).max() < 1e-6
        assert np.abs(lz - l0).max() < 1e-8
        assert np.abs(qc - q0).max() < 1e-6 * max(1.0, np.abs(q0).max())


# --- circular photon orbits ----------------------------------------------------------
def tangential_xi(chi, r, prograde):
    """L_z / E of light with a radial turning point at r on the equator (R(r) = 0)."""
    a = chi * M
    sd = math.sqrt(r * r - 2 * M * r + a * a) * (1 if prograde else -1)
    return (r * r + a * a + a * sd) / (a + sd)


def run_orbits(chi, delta=1e-3, step=0.05):
    """Rays started tangentially on the equator at r_c (1 + {0, +delta, -delta}) for the
    prograde and retrograde orbits, integrated with the field's dynamics for one
    revolution; returns (max |r/r_c - 1| of the exact one, final r/r_c - 1 of each)."""
    field = core.fields.kerr(R_G, chi, influence_radius=20 * R_G)
    a = chi * M
    rows = []
    for prograde in (True, False):
        rc = photon_orbit(chi, prograde)
        for f in (1.0, 1 + delta, 1 - delta):
            r = rc * f
            rows.append((prograde, rc, r, tangential_xi(chi, r, prograde)))
    q = np.array([[math.sqrt(r * r + a * a), 0.0, 0.0] for _, _, r, _ in rows])
    p = field.canonical_momentum(q, [x for *_, x in rows], 0.0)
    rc = np.array([row[1] for row in rows])
    integ = core.paths.integrators.get("yoshida4")
    phi_total = np.zeros(len(q))
    phi = np.arctan2(q[:, 1], q[:, 0])
    dev_max = np.zeros(len(q))
    final = np.full(len(q), np.nan)
    live = np.ones(len(q), bool)
    for _ in range(5000):
        qn, pn, ok = integ.step(field, q[live], p[live], step)
        assert ok.all()
        q[live], p[live] = qn, pn
        r = field.boyer_lindquist_radius(q)
        ph = np.arctan2(q[:, 1], q[:, 0])
        phi_total += np.where(live, np.abs((ph - phi + np.pi) % (2 * np.pi) - np.pi), 0.0)
        phi = ph
        dev = r / rc - 1.0
        dev_max = np.where(live, np.maximum(dev_max, np.abs(dev)), dev_max)
        done = live & ((phi_total >= 2 * np.pi) | (np.abs(dev) > 0.3))
        final[done] = dev[done]
        live &= ~done
        if not live.any():
            break
    return dev_max[[0, 3]], final.reshape(2, 3)


@pytest.mark.parametrize("chi", [pytest.param(0.0, marks=pytest.mark.slow),
                                 pytest.param(0.5, marks=pytest.mark.slow), 0.9,
                                 pytest.param(0.99, marks=pytest.mark.slow)])
def test_equatorial_circular_photon_orbits_are_where_the_formula_puts_them(chi):
    if chi > 0:   # the turning-point constant at r_c is Bardeen's critical one
        for prograde in (True, False):
            rc = photon_orbit(chi, prograde)
            assert tangential_xi(chi, rc, prograde) == pytest.approx(bardeen(chi, rc)[0],
                                                                     rel=1e-9)
            assert bardeen(chi, rc)[1] == pytest.approx(0.0, abs=1e-8)
    delta = 1e-3
    exact_dev, final = run_orbits(chi, delta)
    # measured, step 0.05 M (1.25 x default; 4th-order convergence checked at
    # 0.1/0.05/0.025): the exact orbits stay within 1.6e-5 (prograde) and 9.6e-5
    # (retrograde) of r_c for a revolution at chi = 0.9, 9.4e-5 / 1.0e-4 at 0.99;
    # started 1e-3 off they leave: to 5.8e-3 (prograde, chi = 0.9), 1.3e-3 -- 1.5e-3
    # (prograde, 0.99: near the horizon the orbit is barely unstable per turn), 0.3
    # (retrograde, the most unstable)
    assert exact_dev.max() < 0.2 * delta, exact_dev
    assert np.all(final[:, 1] > 1.2 * delta), final        # outside: spirals out
    assert np.all(final[:, 2] < -1.2 * delta), final       # inside: spirals in
    assert np.all(np.abs(final[:, 1:]) > 10 * exact_dev[:, None]), (final, exact_dev)


# --- the shadow -------------------------------------------------------------------------
def edge_states(field, chi, theta_o, alpha, beta, r0):
    """Tracer states of the light seen at image-plane points (alpha, beta) of an observer
    at infinity at inclination theta_o, started at Boyer-Lindquist r0, theta_o (exact
    constants xi, eta: the exact asymptotic treatment of the far leg)."""
    a = chi * M
    xi, eta = to_constants(chi, theta_o, np.asarray(alpha), np.asarray(beta))
    n = len(xi)
    q = np.tile([math.sqrt(r0 * r0 + a * a) * math.sin(theta_o), 0.0, r0 * math.cos(theta_o)],
                (n, 1))
    p = field.canonical_momentum(q, xi, eta, theta_sign=1.0, radial_sign=-1.0)
    assert np.all(np.isfinite(p))
    return q, p


def shadow_offsets(chi, theta_o, n_points, iterations, width=0.1 * PX, step=0.08):
    """Bisect along rays from the shadow's middle between captured and escaped; returns
    (found - Bardeen) distances in px for each edge point."""
    field = core.fields.kerr(R_G, chi, influence_radius=5 * R_G)
    al, be = critical_curve(chi, theta_o, n_points)
    dense_a, _ = critical_curve(chi, theta_o, 400)
    mid = 0.5 * (dense_a.min() + dense_a.max())
    ang = np.arctan2(be, al - mid)
    sc = np.hypot(al - mid, be)
    lo, hi = sc - width, sc + width

    def captured(s):
        ang_s = np.resize(ang, len(s))
        q, p = edge_states(field, chi, theta_o, mid + s * np.cos(ang_s), s * np.sin(ang_s),
                           9.0)
        res = core.trace_canonical(field, q, p, method="yoshida4", step=step)
        assert np.all((res.status == Status.CAPTURED) | (res.status == Status.ESCAPED))
        return res.status == Status.CAPTURED

    both = captured(np.concatenate([lo, hi]))
    assert np.all(both[:len(lo)]) and not np.any(both[len(lo):]), both
    for _ in range(iterations):
        m = 0.5 * (lo + hi)
        c = captured(m)
        lo, hi = np.where(c, m, lo), np.where(c, hi, m)
    return (0.5 * (lo + hi) - sc) / PX


@pytest.mark.slow
@pytest.mark.parametrize("chi, theta_deg", [(0.9, 60), (0.5, 90), (0.99, 85), (0.3, 30)])
def test_shadow_edge_within_a_tenth_of_a_pixel_of_bardeens_curve(chi, theta_deg):
    """6 edge points per case: the ray 0.1 px inside Bardeen's curve is captured, the
    one 0.1 px outside escapes (shadow_offsets asserts it), then 2 bisections locate the
    edge to 0.025 px. Step 0.08 M (2x default): capture depends only on (xi, eta),
    which drift by < 1e-6 along these rays."""
    offsets = shadow_offsets(chi, math.radians(theta_deg), 6, 2)
    print(f"chi={chi} theta={theta_deg}: edge - Bardeen [px]", np.round(offsets, 3))
    assert np.abs(offsets).max() < 0.1, offsets


@pytest.mark.slow
def test_spin_zero_shadow_is_the_schwarzschild_circle():
    field = core.fields.kerr(R_G, 0.0, influence_radius=5 * R_G)
    b_c = 3 * math.sqrt(3) * M
    ang = np.linspace(0, np.pi, 6)
    lo, hi = np.full(6, b_c - 0.2 * PX), np.full(6, b_c + 0.2 * PX)
    for _ in range(3):                      # to 0.05 px
        s = 0.5 * (lo + hi)
        theta_o = math.radians(60)
        q, p = edge_states(field, 0.0, theta_o, s * np.cos(ang), s * np.sin(ang), 9.0)
        c = core.trace_canonical(field, q, p, step=0.08).status == Status.CAPTURED
        lo, hi = np.where(c, s, lo), np.where(c, hi, s)
    assert np.abs(0.5 * (lo + hi) - b_c).max() / PX < 0.1


def test_the_camera_sees_the_hole_spin_the_right_way():
    """Spin up (+z), the camera's left is the side approaching it: prograde light
    (L_z > 0) passes there and the shadow is flattened on the left. chi = 0.9, 80 deg:
    edges at alpha = -2.9 M and +6.8 M; at +-4 M, beta = 0, the left ray escapes and
    the right one is captured (a hole spinning the other way: the reverse)."""
    theta_o = math.radians(80)
    field = core.fields.kerr(R_G, 0.9, influence_radius=6 * R_G)
    o, d = camera_rays(theta_o, [(-4.0, 0.0), (4.0, 0.0)])
    res = core.trace(field, o, d, method="yoshida4", step=0.08)
    assert list(res.status) == [Status.ESCAPED, Status.CAPTURED], res.counts()
    # and the escaped ray's L_z is the image-plane one: xi = -alpha sin(theta_o)
    _, lz, qc = field.constants(res.position[:1], res.momentum[:1])
    xi, eta = to_constants(0.9, theta_o, -4.0, 0.0)
    assert lz[0] == pytest.approx(xi, abs=2e-3) and qc[0] == pytest.approx(eta, abs=2e-2)


@pytest.mark.slow
@pytest.mark.parametrize("chi", [0.9, 0.99])
def test_distant_camera_sees_the_shadow_on_bardeens_curve_with_the_right_handedness(chi):
    """Through the camera (field.momentum, ZAMO at 10^4 M, the straight leg to the
    ball): the edge points left (prograde, flattened side, alpha < 0), right and top of
    an equatorial-ish observer lie within 0.1 px: rays 0.1 px inside are captured, 0.1
    px outside escape. A hole spinning the wrong way would put the left edge ~2 M off."""
    theta_o = math.radians(80)
    field = core.fields.kerr(R_G, chi, influence_radius=30 * R_G)
    al, be = critical_curve(chi, theta_o, 400)
    pts = [(al.min(), be[np.argmin(al)]), (al.max(), be[np.argmax(al)]),
           (al[np.argmax(be)], be.max())]
    mid = 0.5 * (al.min() + al.max())
    rows = []
    for a0, b0 in pts:
        v = np.array([a0 - mid, b0])
        v /= np.linalg.norm(v)
        for s in (-0.1 * PX, 0.1 * PX):
            rows.append((a0 + s * v[0], b0 + s * v[1]))
    o, d = camera_rays(theta_o, rows)
    res = core.trace(field, o, d, method="yoshida4", step=0.08)
    cap = res.status == Status.CAPTURED
    assert list(cap) == [True, False] * 3, (res.counts(), cap)
    assert al.min() < -2.0 * M and al.max() > 6.0 * M      # lopsided: left flattened


@pytest.mark.slow
def test_far_field_spin_error_of_the_asymptotic_direction_falls_as_one_over_r_squared():
    """asymptotic_direction leaves out the spin's bending beyond the ball: compare the
    directions at infinity for balls of 40 and 120 r_g with a 400 r_g one (chi = 0.9).
    Measured: 3.2e-4 rad at 40 r_g, 2.9e-5 at the default 120 r_g."""
    o, d = camera_fan(24, seed=3, origin=(0.0, -30.0, 2.0))
    out = {}
    for radius in (40, 120, 400):
        field = core.fields.kerr(R_G, 0.9, influence_radius=radius * R_G)
        if radius == 120:                           # the default
            assert field.influence_radius == core.fields.kerr(R_G, 0.9).influence_radius
        out[radius] = core.trace(field, o, d, method="yoshida4")
    esc = np.all([out[k].status == Status.ESCAPED for k in out], axis=0)
    assert esc.sum() >= 12
    err = {k: np.arccos(np.clip(np.einsum("ij,ij->i", out[k].direction[esc],
                                          out[400].direction[esc]), -1, 1)).max()
           for k in (40, 120)}
    print("far-field direction error [rad]", err)
    assert err[40] < 6e-4 and err[120] < 1e-4
    assert err[120] < err[40] / 4


# --- frequency shift (issue 12 item 2) -----------------------------------------------------
def bl_r_theta(field, q):
    """Boyer-Lindquist (r, theta) of scene points (hole centred, spin axis scene z)."""
    r = field.boyer_lindquist_radius(q)
    return r, np.arccos(np.clip((q - field.center) @ field.axis / r, -1, 1))


def b_at_camera(field, o, d):
    """b_z = L_z / E of the light seen along d, from the camera's own momentum (exact)."""
    p0 = field.momentum(o, d)
    return -np.cross(o - field.center, p0) @ field.axis


def test_frequency_shift_at_spin_zero_is_the_schwarzschild_fields_ray_for_ray():
    """Sky, surface and captured rays at a = 0 (a plane behind the hole): the same g as
    the Schwarzschild Kerr-Schild field (same rays to 1e-7 M), but 0 for captured light."""
    ks, k0, o, d = _spin_zero_pair([4.0, 9.0, 40.0, 60.0, 80.0, 150.0])
    plane = core.paths.intersect.PlaneIntersector([0.0, 1.0, 0.0], 4.0)
    a = core.trace(ks, o, d, method="yoshida4", step=0.1, intersect=plane)
    b = core.trace(k0, o, d, method="yoshida4", step=0.1, intersect=plane)
    assert set(a.status) == {Status.CAPTURED, Status.HIT, Status.ESCAPED}, a.counts()
    np.testing.assert_array_equal(a.status, b.status)
    ga, gb = ks.frequency_shift(o, a), k0.frequency_shift(o, b)
    cap = b.status == Status.CAPTURED
    np.testing.assert_allclose(gb[~cap], ga[~cap], rtol=0, atol=1e-9)
    assert np.all(gb[cap] == 0.0)
    lapse = math.sqrt(1 - R_G / np.linalg.norm(o[0] - k0.center))
    np.testing.assert_allclose(gb[b.status == Status.ESCAPED], 1 / lapse, rtol=1e-13)


def test_killing_observers_are_the_closed_form_zamo_and_static_and_the_cameras():
    field = core.fields.kerr(R_G, 0.9)
    rng = np.random.default_rng(7)
    q = rng.normal(size=(20, 3)) * 4.0
    q = q[field.boyer_lindquist_radius(q) > 2.2]
    r, th = bl_r_theta(field, q)
    ut, om = field.killing_observer(q)
    ut_ref, om_ref = zamo(0.9, r, th)
    np.testing.assert_allclose(ut, ut_ref, rtol=1e-12)
    np.testing.assert_allclose(om, om_ref, rtol=1e-12)
    u, _ = field.observer_frame(q)                  # the camera is this ZAMO
    np.testing.assert_allclose(u[:, 0], ut, rtol=1e-12)
    np.testing.assert_allclose(u[:, 1:], (ut * om)[:, None] * field._killing_phi(q), atol=1e-12)
    np.testing.assert_allclose(field.killing_observer(q, zamo=False)[0],
                               static_ut(0.9, r, th), rtol=1e-12)
    inside = np.array([[1.9, 0.0, 0.0]])            # r < 2M on the equator: ergosphere
    assert np.isnan(field.killing_observer(inside, zamo=False)[0][0])
    assert np.isfinite(field.killing_observer(inside)[0][0])


def test_the_sky_seen_by_a_zamo_is_blueshifted_ahead_of_its_rotation_and_tends_to_one():
    """chi = 0.9, camera at r = 6M on the equator, looking along +phi (into the rotation:
    the ZAMO moves that way), outward and along -phi: g = u^t (1 - Omega b_z) with the
    closed-form ZAMO and b_z from the camera's own photon momentum; the static camera at
    the same place sees 1/sqrt(1 - 2M/r) in every direction; far away g -> 1 + M/r_o."""
    chi = 0.9
    rho = math.sqrt(36.0 + chi ** 2)
    o = np.tile([[rho, 0.0, 0.0]], (3, 1))
    d = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
    g, fields = {}, {}
    for obs in ("zamo", "static"):
        fields[obs] = core.fields.kerr(R_G, chi, observer=obs, influence_radius=20 * R_G)
        res = core.trace(fields[obs], o, d)
        assert np.all(res.status == Status.ESCAPED), res.counts()
        g[obs] = fields[obs].frequency_shift(o, res)
    ut, om = zamo(chi, 6.0, math.pi / 2)
    b = b_at_camera(fields["zamo"], o, d)
    np.testing.assert_allclose(g["zamo"], ut * (1 - om * b), rtol=1e-7)
    assert g["zamo"][0] > g["zamo"][1] > g["zamo"][2]       # measured 1.301, 1.225, 1.153
    np.testing.assert_allclose(g["static"], static_ut(chi, 6.0, math.pi / 2), rtol=1e-12)
    assert g["zamo"][2] < g["static"][0] < g["zamo"][0]      # static: 1.2247
    # far away: the closed form, 1 + M/r_o + O(M^2/r_o^2) (|b_z| <= r_o: Omega b_z
    # <= 2 chi M^2/r_o^2, the lapse 1.5 M^2/r_o^2), any direction
    field = core.fields.kerr(R_G, chi)
    for r_o in (1e2, 1e3, 1e4):
        oo = np.tile([[0.0, -r_o, 0.3 * r_o]], (2, 1))
        dd = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
        gf = field.frequency_shift(oo, core.trace(field, oo, dd))
        r_bl, th = bl_r_theta(field, oo)
        ut, om = zamo(chi, r_bl, th)
        np.testing.assert_allclose(gf, ut * (1 - om * b_at_camera(field, oo, dd)), rtol=1e-12)
        dist = np.linalg.norm(oo[0])
        assert np.all(np.abs(gf - 1 - M / dist) < (1.5 + 2 * chi) / dist ** 2), (r_o, gf)


def test_static_emitters_are_seen_through_the_closed_form_lapse_and_ergosphere_zamos():
    """chi = 0.9, a ball of Boyer-Lindquist r ~ 1.8-2 M around the hole (partly inside
    the ergosphere, r_E = 2M on the equator) seen by a static and by a ZAMO camera:
    static emitters give g = u^t_o (1 - Omega_o b_z) / u^t_static(r_e, theta_e), those
    inside the ergosphere g = u^t_o (1 - Omega_o b_z) / (u^t_Z (1 - Omega_Z b_z))."""
    chi = 0.9
    ball = core.paths.intersect.SphereIntersector((0.0, 0.0, 0.0), 2.0)
    rng = np.random.default_rng(2)
    o = np.tile([[0.5, -12.0, 4.0]], (24, 1))
    d = -o[0] / np.linalg.norm(o[0]) + 0.06 * rng.standard_normal((24, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    seen_ergo = False
    for obs in ("static", "zamo"):
        field = core.fields.kerr(R_G, chi, observer=obs, influence_radius=15 * R_G)
        res = core.trace(field, o, d, intersect=ball)
        hit = res.status == Status.HIT
        assert hit.sum() >= 16, res.counts()
        g = field.frequency_shift(o, res)[hit]
        q = res.position[hit]
        r_e, th_e = bl_r_theta(field, q)
        r_o, th_o = bl_r_theta(field, o[:1])
        b = b_at_camera(field, o, d)[hit]
        if obs == "zamo":
            ut_o, om_o = zamo(chi, r_o, th_o)
        else:
            ut_o, om_o = static_ut(chi, r_o, th_o), 0.0
        ergo = 1 - 2 * M * r_e / (r_e ** 2 + (chi * M * np.cos(th_e)) ** 2) <= 0
        with np.errstate(invalid="ignore"):
            ut_z, om_z = zamo(chi, r_e, th_e)
            emit = np.where(ergo, ut_z * (1 - om_z * b), static_ut(chi, r_e, th_e))
        np.testing.assert_allclose(g, ut_o * (1 - om_o * b) / emit, rtol=2e-6)
        assert ergo.any() and (~ergo).any(), ergo
        seen_ergo = True
    assert seen_ergo


def test_a_static_emitter_at_the_static_cameras_own_radius_is_seen_unshifted():
    """Equatorial static camera just inside a sphere of its own scene radius (r = 8M);
    equatorial rays dive in, turn and cross the sphere again at the same (r, theta):
    g = 1. (The same light seen by the ZAMO there is Doppler shifted: g != 1.)"""
    chi = 0.9
    rho = math.sqrt(64.0 + chi ** 2)
    ball = core.paths.intersect.SphereIntersector((0.0, 0.0, 0.0), rho)
    o = np.tile([[rho * (1 - 1e-9), 0.0, 0.0]], (2, 1))
    d = np.array([[-0.35, 1.0, 0.0], [-0.35, -1.0, 0.0]])
    d /= np.linalg.norm(d, axis=1)[:, None]
    field = core.fields.kerr(R_G, chi, observer="static", influence_radius=15 * R_G)
    res = core.trace(field, o, d, intersect=ball)
    assert np.all(res.status == Status.HIT), res.counts()
    np.testing.assert_allclose(np.abs(res.position[:, 2]), 0.0, atol=1e-9)
    np.testing.assert_allclose(field.frequency_shift(o, res), 1.0, atol=1e-8)
    zamo_field = core.fields.kerr(R_G, chi, influence_radius=15 * R_G)
    gz = zamo_field.frequency_shift(o, core.trace(zamo_field, o, d, intersect=ball))
    assert gz[0] > 1.0 + 1e-3 and gz[1] < 1.0 - 1e-3, gz       # prograde light ahead


def test_the_disks_shift_is_this_shift_with_the_gas_in_place_of_the_static_emitter():
    """The same camera (core.render.disk.observer_terms is this ZAMO) and, on the disk's hits,
    g_disk u^t_gas (1 - Omega_gas b_z) = g_static_emitter u^t_static (both = -k . u_o)."""
    chi = 0.9
    field = core.fields.kerr(R_G, chi, influence_radius=15 * R_G)
    disk = core.render.disk.AccretionDisk(R_G, spin=chi, outer=12 * R_G)
    rng = np.random.default_rng(5)
    o = np.tile([[0.0, -14.0, 2.5]], (24, 1))
    d = -o[0] / np.linalg.norm(o[0]) + 0.25 * rng.standard_normal((24, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    res = core.trace(field, o, d, intersect=disk.intersector())
    hit = res.status == Status.HIT
    assert hit.sum() >= 8, res.counts()
    ut_o, om_o = disk.observer_terms(field, o[:1])
    ut_f, om_f = field.killing_observer(o[:1])
    np.testing.assert_allclose([ut_o[0], om_o[0]], [ut_f[0], om_f[0]], rtol=1e-12)
    q, p = res.position[hit], res.momentum[hit]
    g_disk = disk.frequency_shift(q, p, field, o[hit])
    g_static = field.frequency_shift(o, res)[hit]
    r = disk.areal_radius(q)
    bz = disk.photon_lz(q, p)
    np.testing.assert_allclose(g_disk * disk.u_t(r) * (1 - disk.omega(r) * bz),
                               g_static * static_ut(chi, r, math.pi / 2), rtol=1e-10)
