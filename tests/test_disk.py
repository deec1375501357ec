"""The thin accretion disk (core/render/disk.py, issue 12 item 3) against exact references:
Bardeen-Press-Teukolsky ISCO radii, the Page-Thorne flux integral by scipy quadrature
(reference/disk.py), the frequency shift of circular orbits (closed form and the local
Doppler formula of a static observer at the emitter), the blackbody's self-similarity,
and images of the disk's inner edge against the scipy orbit integral."""
import math

import numpy as np
import pytest
from scipy import optimize

from symplectic_raytracing import core
from symplectic_raytracing.core.render import disk as cd
from symplectic_raytracing.core.paths.intersect import Hits, PlaneIntersector, union
from symplectic_raytracing.core.paths.orbital_plane import trace_plane
from symplectic_raytracing.reference import disk as rd

FORMS = ("kerr_schild", "isotropic")


def _rho(r, m=0.5):
    """Isotropic radius of areal r."""
    return 0.5 * (r - m + math.sqrt(r * r - 2.0 * m * r))


# ------------------------------------------------------------------ ISCO

def test_isco_radii_against_bardeen_limits_and_the_energy_minimum():
    m = 1.0
    assert cd.isco_radius(2.0) == pytest.approx(6.0 * m, rel=1e-15)
    assert cd.isco_radius(2.0, 0.0, prograde=False) == pytest.approx(6.0, rel=1e-15)
    # chi -> 1: M prograde (r - M ~ M (4 (1 - chi))^(1/3)), 9M retrograde
    assert cd.isco_radius(2.0, 1 - 1e-12, True) == pytest.approx(1.0, abs=2e-4)
    assert cd.isco_radius(2.0, 1 - 1e-12, False) == pytest.approx(9.0, abs=1e-8)
    for chi in (0.0, 0.3, 0.7, 0.9, 0.99):
        for pro in (True, False):
            assert cd.isco_radius(2.0, chi, pro) == pytest.approx(
                rd.isco_by_minimum(2.0, chi, pro), rel=1e-10)
    assert cd.isco_radius(1.0) == pytest.approx(3.0)           # r_g units: 3 r_g
    disk = cd.AccretionDisk(1.0, outer=10.0)
    assert disk.inner == disk.isco == pytest.approx(3.0)
    assert disk.photon_orbit == pytest.approx(1.5)


# ------------------------------------------------------------------ the flux

@pytest.mark.parametrize("chi,pro", [(0.0, True), (0.5, True), (0.9, True), (0.9, False),
                                     (0.99, True)])
def test_closed_form_flux_is_the_page_thorne_integral(chi, pro):
    """The closed form (x = sqrt(r/M), roots of x^3 - 3x + 2a) equals the quadrature of
    Page & Thorne's integral times 3 Mdot / (8 pi M^2): to 1e-11 from 1% beyond the ISCO
    (measured ~1e-13), 1e-8 at 0.05% beyond it (measured 1.1e-9: the bracket cancels as
    (x - x0)^2 there)."""
    r_in = cd.isco_radius(2.0, chi, pro)
    r = r_in * np.array([1.0005, 1.01, 1.3, 2.0, 5.0, 20.0, 300.0])
    quad = rd.page_thorne_quadrature(r, 2.0, chi, pro)
    closed = cd.page_thorne_flux(r, 2.0, chi, pro) * 3.0 / (8.0 * math.pi)
    np.testing.assert_allclose(closed[0], quad[0], rtol=1e-8)
    np.testing.assert_allclose(closed[1:], quad[1:], rtol=1e-11)


def test_flux_vanishes_at_the_isco_peaks_where_the_quadrature_does_and_falls_as_r3():
    disk = cd.AccretionDisk(1.0, outer=10.0)
    m = 0.5
    assert disk.temperature(np.array([disk.isco]))[0] == 0.0
    assert np.all(disk.temperature(np.array([0.5, 2.0, 2.999])) == 0.0)
    # just outside: F grows from 0 as (r - r_isco)^2 (T as (r - r_isco)^(1/2))
    dr = np.array([1e-4, 1e-3])
    f = cd.page_thorne_flux(3.0 * (1 + dr), 1.0)
    assert 0 < f[0] < f[1] and math.log(f[1] / f[0]) / math.log(10.0) == pytest.approx(2.0, abs=0.01)
    assert disk.temperature(np.array([3.003]))[0] < 0.1 * disk.peak_temperature
    # the maximum: scipy maximises the quadrature itself
    best = optimize.minimize_scalar(lambda r: -rd.page_thorne_quadrature([r], 1.0)[0],
                                    bounds=(3.1, 8.0), method="bounded",
                                    options={"xatol": 1e-9})
    assert disk.peak_radius == pytest.approx(best.x, rel=1e-6)
    assert disk.peak_radius == pytest.approx(4.7755, abs=1e-4)          # 9.551 M
    assert disk.temperature(np.array([disk.peak_radius]))[0] == pytest.approx(1e4, rel=1e-12)
    assert np.all(disk.temperature(np.linspace(3.0, 40.0, 2000)) <= 1e4 * (1 + 1e-12))
    # far out: F (r/M)^3 -> 1 (units 3 Mdot / 8 pi M^2), d ln F / d ln r -> -3
    r = np.array([1e8, 1.1e8]) * m
    f = cd.page_thorne_flux(r, 1.0)
    assert f[0] * (r[0] / m) ** 3 == pytest.approx(1.0, abs=1e-3)
    assert math.log(f[1] / f[0]) / math.log(1.1) == pytest.approx(-3.0, abs=2e-3)
    tt = disk.temperature(r)
    assert math.log(tt[1] / tt[0]) / math.log(1.1) == pytest.approx(-0.75, abs=1e-3)


# ------------------------------------------------------------------ intersector

@pytest.mark.parametrize("form", FORMS)
def test_intersector_hits_the_annulus_between_areal_radii(form):
    axis = np.array([0.3, -0.2, 1.0])
    axis /= np.linalg.norm(axis)
    c = np.array([1.0, 2.0, -0.5])
    disk = cd.AccretionDisk(1.0, center=c, axis=axis, outer=8.0, form=form)
    e1, e2 = disk.e1, disk.e2
    r = np.array([2.9, 3.0 + 1e-9, 5.0, 8.0 - 1e-9, 8.1])
    phi = np.array([0.1, 1.0, 2.0, 4.0, 6.0])
    s = np.array([(_rho(x) if form == "isotropic" else x) for x in r])
    pts = c + s[:, None] * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    o = pts + 2.0 * axis + 0.3 * e1
    v = pts - o
    h = disk.intersector(7)(o, v, np.ones(len(o)))
    assert list(h.hit) == [False, True, True, True, False]
    np.testing.assert_allclose(h.t[h.hit], 1.0, atol=1e-12)
    np.testing.assert_allclose(h.u[h.hit], (r[1:4] - 3.0) / 5.0, atol=1e-9)
    np.testing.assert_allclose(h.v[h.hit], phi[1:4] / (2 * math.pi), atol=1e-12)
    assert np.all(h.geometry[h.hit] == 7) and np.all(h.primitive[h.hit] == 0)
    np.testing.assert_allclose(h.normal[h.hit], np.tile(axis, (3, 1)))
    np.testing.assert_allclose(disk.areal_radius(pts[1:4]), r[1:4], rtol=1e-12)
    # segments that stop short, or run parallel, miss
    assert not disk.intersector(7)(o, v, np.full(len(o), 0.99)).hit.any()
    assert not disk.intersector(7)(o, np.tile(e1, (5, 1)), np.ones(5)).hit.any()
    # union with another intersector: the nearer hit wins
    plane = PlaneIntersector(axis, axis @ c + 1.0, geometry=2)
    both = union(plane, disk.intersector(7))
    hb = both(o, v, np.ones(len(o)))
    assert np.all(hb.geometry == 2) and both.triangle_count is None
    below = union(PlaneIntersector(axis, axis @ c - 1.0, geometry=2), disk.intersector(7))
    hb = below(o, 2.0 * v, np.ones(len(o)))             # now the disk is nearer
    assert list(hb.geometry) == [2, 7, 7, 7, 2]


def test_union_of_no_intersectors_is_refused_and_keeps_counts():
    with pytest.raises(ValueError, match="union"):
        union()

    def empty(o, v, t):
        return Hits.misses(len(o))
    empty.triangle_count = 0
    assert union(empty, empty).triangle_count == 0


# ------------------------------------------------------------------ frequency shift

def _local_doppler_g(disk, point, direction_traced, r_o):
    """Independent g for Schwarzschild: the gas moves through the static frame at the
    emitter with v = sqrt(M / (r - 2M)) along +/- phi-hat; the light leaves along
    -direction_traced (isotropic: coordinate angles are local angles); special-
    relativistic Doppler 1 / (gamma (1 - v cos a)) times the static observers' redshift
    sqrt(1 - 2M/r_e) / sqrt(1 - 2M/r_o)."""
    m = disk.M
    rel = point - disk.center
    r_e = disk.areal_radius(point[None])[0]
    phat = np.cross(disk.axis, rel)
    phat /= np.linalg.norm(phat)
    v = math.sqrt(m / (r_e - 2 * m)) * (1 if disk.prograde else -1)
    cos_a = float(-direction_traced @ phat)
    gamma = 1 / math.sqrt(1 - v * v)
    return (1 / (gamma * (1 - v * cos_a))) * math.sqrt(1 - 2 * m / r_e) / math.sqrt(1 - 2 * m / r_o)


@pytest.mark.parametrize("pro", [True, False])
def test_g_of_circular_orbits_against_closed_form_and_local_doppler(pro):
    """Isotropic field: light at disk points in many directions (momenta from the
    field's own camera convention, E = 1) against the closed form and the local Doppler
    formula; approaching gas g > 1, receding g < 1, b_z = 0 gives sqrt(1 - 3M/r)."""
    f = core.fields.schwarzschild(1.0, form="isotropic")
    disk = cd.AccretionDisk(1.0, outer=20.0, form="isotropic", prograde=pro)
    rng = np.random.default_rng(3)
    r_e = rng.uniform(3.0, 20.0, 40)
    phi = rng.uniform(0, 2 * math.pi, 40)
    rho = np.array([_rho(x) for x in r_e])
    pts = np.stack([rho * np.cos(phi), rho * np.sin(phi), np.zeros(40)], axis=1)
    d = rng.normal(size=(40, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    p = f.momentum(pts, d)
    r_o = 25.0
    cam = np.array([0.0, -_rho(r_o), 0.0])
    g = disk.frequency_shift(pts, p, f, cam)
    m = 0.5
    bz = -np.cross(pts, p)[:, 2]
    om = (1 if pro else -1) * np.sqrt(m / r_e ** 3)
    closed = np.sqrt(1 - 3 * m / r_e) / (1 - om * bz) / math.sqrt(1 - 2 * m / r_o)
    np.testing.assert_allclose(g, closed, rtol=1e-12)
    local = [_local_doppler_g(disk, pts[i], d[i], r_o) for i in range(40)]
    np.testing.assert_allclose(g, local, rtol=1e-11)
    # transverse: light leaving radially / along the axis (b_z = 0)
    for dd in ([0, 0, 1.0], None):
        dir_ = np.tile(dd, (40, 1)) if dd is not None else -pts / rho[:, None]
        g0 = disk.frequency_shift(pts, f.momentum(pts, dir_), f, cam)
        np.testing.assert_allclose(g0 * math.sqrt(1 - 2 * m / r_o), np.sqrt(1 - 3 * m / r_e),
                                   rtol=1e-12)
    # gas moving towards the light's direction of travel (-d) blueshifts it
    toward = (np.cross([0, 0, 1.0], pts) @ np.eye(3)) * (1 if pro else -1)
    cosang = np.einsum("ij,ij->i", -d, toward) / np.linalg.norm(toward, axis=1)
    gl = g * math.sqrt(1 - 2 * m / r_o)                 # without the camera's blueshift
    assert np.all(gl[cosang > 0.5] > 1) and np.all(gl[cosang < -0.2] < 1)


def test_g_is_the_same_in_both_forms_and_both_tracers_for_the_same_ray():
    """A scene ray from a camera 10 degrees above the disk, traced with trace_plane in
    both forms and with core.trace (isotropic, ninestage4 and Kerr-Schild split9, at a
    quarter of their default steps): the same hit radius and g. Measured: trace_plane's
    two forms agree to 4e-13 in g; core.trace isotropic 7e-7; core.trace Kerr-Schild
    3.8e-4 in g (1.7e-7 in r): its momentum at a hit is off the light cone by |H| ~ 1e-4
    and its L by ~1e-3 (the hit's interpolated state), which g inherits."""
    ro, eps = 30.0, math.radians(10)
    out = []
    dirs = None
    for form, tracer in (("kerr_schild", "plane"), ("isotropic", "plane"),
                         ("isotropic", "trace"), ("kerr_schild", "trace")):
        f = core.fields.schwarzschild(1.0, form=form)
        s = ro if form == "kerr_schild" else _rho(ro)
        o = np.array([0.0, -math.cos(eps), math.sin(eps)]) * s
        if dirs is None:
            fwd = -o / s
            right = np.array([1.0, 0, 0])
            up = np.cross(right, fwd)
            a = np.array([[-0.15, -0.06], [0.15, -0.06], [0.12, 0.1], [-0.05, 0.12],
                          [0.0, -0.115]])
            dirs = fwd + a[:, :1] * right + a[:, 1:] * up
            dirs /= np.linalg.norm(dirs, axis=1)[:, None]
        disk = cd.AccretionDisk(1.0, outer=10.0, form=form)
        if tracer == "plane":
            res = trace_plane(f, o, dirs, intersect=disk.intersector(1), bounds=disk.bounds,
                              accuracy="high")
        else:
            method = "ninestage4" if form == "isotropic" else "split9"
            res = core.trace(f, np.broadcast_to(o, dirs.shape), dirs, method=method,
                             step=f.step_for(method) / 4, intersect=disk.intersector(1))
        assert np.all(res.status == core.Status.HIT), (form, tracer, res.counts())
        g = disk.frequency_shift(res.position, res.momentum, f, o)
        out.append((disk.areal_radius(res.position), g))
    r0, g0 = out[0]
    assert g0[0] > 1.0 > g0[1]                   # left (approaching) and right sides
    for r, g in out[1:2]:
        np.testing.assert_allclose(r, r0, rtol=1e-6)
        np.testing.assert_allclose(g, g0, rtol=1e-6)
    for r, g in out[2:]:
        np.testing.assert_allclose(r, r0, rtol=2e-3)
        np.testing.assert_allclose(g, g0, rtol=1e-3)


def test_kerr_field_g_reduces_to_schwarzschild_and_matches_the_kerr_closed_form():
    f0 = core.fields.kerr(1.0, 0.0)
    fs = core.fields.schwarzschild(1.0)
    d0 = cd.AccretionDisk(1.0, outer=10.0)
    rng = np.random.default_rng(5)
    pts = np.c_[rng.uniform(-8, 8, (20, 2)), np.zeros(20)]
    pts = pts[np.linalg.norm(pts, axis=1) > 3.2]
    dd = rng.normal(size=pts.shape)
    dd /= np.linalg.norm(dd, axis=1)[:, None]
    p = fs.momentum(pts, dd)
    cam = np.array([0.0, -20.0, 3.0])
    np.testing.assert_allclose(d0.frequency_shift(pts, p, f0, cam),
                               d0.frequency_shift(pts, p, fs, cam), rtol=1e-12)
    # chi = 0.9: b_z = 0 light from a prograde orbit to a ZAMO camera: g = u^t_obs / u^t
    chi, m = 0.9, 0.5
    fk = core.fields.kerr(1.0, chi)
    dk = cd.AccretionDisk(1.0, spin=chi, outer=10.0)
    r = np.array([dk.isco * 1.01, 3.0, 7.0])
    a = chi * m
    q = np.c_[np.sqrt(r * r + a * a), np.zeros(3), np.zeros(3)]
    pz = np.tile([0.0, 0.0, 0.3], (3, 1))                    # L_z = 0: no phi component
    u, _ = fk.observer_frame(cam[None])
    ut = (r ** 1.5 + a * m ** 0.5) / (r ** 0.75 * np.sqrt(r ** 1.5 - 3 * m * r ** 0.5
                                                           + 2 * a * m ** 0.5))
    np.testing.assert_allclose(dk.frequency_shift(q, pz, fk, cam), u[0, 0] / ut, rtol=1e-12)
    # and with L_z: g = u^t_obs (1 - w b) / (u^t (1 - Omega b)), Omega = sqrt(M)/(r^1.5 + a sqrt(M))
    pl = np.tile([0.0, -0.7, 0.1], (3, 1))                   # b_z = -(q x p)_z = 0.7 x
    bz = 0.7 * q[:, 0]
    om = m ** 0.5 / (r ** 1.5 + a * m ** 0.5)
    kv = np.cross([0, 0, 1.0], cam)
    w = (u[0, 1:] @ kv) / (kv @ kv) / u[0, 0]
    np.testing.assert_allclose(dk.frequency_shift(q, pl, fk, cam),
                               u[0, 0] * (1 - w * bz) / (ut * (1 - om * bz)), rtol=1e-12)
    with pytest.raises(ValueError, match="field must be the disk's hole"):
        d0.frequency_shift(q, pz, fk, cam)
    with pytest.raises(ValueError, match="form"):
        cd.AccretionDisk(1.0, outer=10.0, form="isotropic").frequency_shift(q, pz, fk, cam)


# ------------------------------------------------------------------ emission

def test_blackbody_self_similarity_exposure_and_colour():
    nu = np.array(cd.CHANNEL_HZ)
    for t in (3000.0, 6500.0, 2e4):
        for g in (0.3, 0.8, 1.0, 1.7, 3.0):
            np.testing.assert_allclose(g ** 3 * cd.planck(nu / g, t), cd.planck(nu, g * t),
                                       rtol=1e-13)
    disk = cd.AccretionDisk(1.0, outer=10.0, peak_temperature=7000.0)
    rp = np.array([disk.peak_radius])
    lum = disk.emission(rp, np.array([1.0])) @ np.array(cd.LUMINANCE)
    assert lum[0] == pytest.approx(1.0, rel=1e-12)
    # the observed channels are B_nu(nu_c, g T(r)) x exposure
    r = np.array([3.5, 5.0, 9.0])
    g = np.array([0.6, 1.0, 1.4])
    e = disk.emission(r, g)
    ref = cd.planck(nu[None], (disk.temperature(r) * g)[:, None])
    np.testing.assert_allclose(e / ref, e[1, 1] / ref[1, 1], rtol=1e-12)
    # bluer with g (blueshift) and with temperature; brighter too
    gs = np.linspace(0.5, 2.0, 7)
    c = disk.emission(np.full(7, 5.0), gs)
    assert np.all(np.diff(c[:, 2] / c[:, 0]) > 0) and np.all(np.diff(c.sum(1)) > 0)
    hot = cd.AccretionDisk(1.0, outer=10.0, peak_temperature=2e4).emission(rp, np.ones(1))
    cool = disk.emission(rp, np.ones(1))
    assert hot[0, 2] / hot[0, 0] > cool[0, 2] / cool[0, 0]
    assert np.all(disk.emission(np.array([2.5, 3.0]), np.ones(2)) == 0)
    # brightness scales, texture modulates within [1 - A, 1 + A], deterministic per seed
    bright = cd.AccretionDisk(1.0, outer=10.0, peak_temperature=7000.0,
                                look=cd.DiskLook(brightness=2.5))
    np.testing.assert_allclose(bright.emission(r, g), 2.5 * e, rtol=1e-14)
    tex = cd.AccretionDisk(1.0, outer=10.0, look=cd.DiskLook(texture=0.4, texture_seed=11))
    rr, pp = np.meshgrid(np.linspace(3, 10, 50), np.linspace(0, 2 * math.pi, 60))
    s = tex.structure(rr, pp)
    assert s.min() >= 0.6 - 1e-12 and s.max() <= 1.4 + 1e-12 and s.std() > 0.05
    np.testing.assert_array_equal(s, cd.AccretionDisk(1.0, outer=10.0, look=cd.DiskLook(
                                                      texture=0.4, texture_seed=11)).structure(rr, pp))
    assert not np.array_equal(s, cd.AccretionDisk(1.0, outer=10.0, look=cd.DiskLook(
                                                  texture=0.4, texture_seed=12)).structure(rr, pp))
    assert np.all(disk.structure(rr, pp) == 1.0)


def test_bad_input_raises_value_error_naming_the_argument():
    cases = [
        (dict(r_g=0.0), "r_g"), (dict(spin=1.0), "spin"), (dict(spin=-0.1), "spin"),
        (dict(inner=2.0), "inner"), (dict(outer=2.5), "outer"),
        (dict(peak_temperature=0.0), "peak_temperature"), (dict(axis=(0, 0, 0)), "axis"),
        (dict(peak_temperature=5.0), "peak_temperature must be >= 100 K"),
        (dict(form="cartesian"), "form"), (dict(form="isotropic", spin=0.5), "isotropic"),
        (dict(texture=1.0), "texture"), (dict(texture_seed=-1), "texture_seed"),
        (dict(texture_arms=0), "texture_arms"), (dict(brightness=-1.0), "brightness"),
        (dict(prograde="yes"), "prograde"), (dict(center=(0, 0)), "center"),
    ]
    for kw, name in cases:
        args = dict(r_g=1.0, outer=10.0)
        looks = {k: v for k, v in kw.items() if k in cd.DiskLook.__dataclass_fields__}
        args.update({k: v for k, v in kw.items() if k not in looks})
        if looks:
            args["look"] = cd.DiskLook(**looks)
        with pytest.raises(ValueError, match=name):
            cd.AccretionDisk(**args)
    with pytest.raises(ValueError, match="geometry"):
        cd.AccretionDisk(1.0, outer=10.0).intersector(-1)
    with pytest.raises(ValueError, match="spin"):
        cd.isco_radius(1.0, 1.2)
    with pytest.raises(ValueError, match="field"):
        cd.AccretionDisk(1.0, outer=10.0).frequency_shift(
            np.zeros((1, 3)), np.zeros((1, 3)), core.fields.flat(), np.zeros(3))


# ------------------------------------------------------------------ images

RO, EPS = 30.0, math.radians(10.0)


def _camera(form, w, h, fov):
    s = RO if form == "kerr_schild" else _rho(RO)
    o = np.array([0.0, -math.cos(EPS), math.sin(EPS)]) * s
    fwd = -o / s
    right = np.array([1.0, 0.0, 0.0])
    up = np.cross(right, fwd)
    t = math.tan(0.5 * fov)
    xs = ((np.arange(w) + 0.5) / w * 2 - 1) * t
    ys = ((np.arange(h) + 0.5) / h * 2 - 1) * t * h / w
    x, y = np.meshgrid(xs, ys)
    d = fwd + x[..., None] * right + y[..., None] * up
    d = d.reshape(-1, 3)
    return o, d / np.linalg.norm(d, axis=1)[:, None], fwd, up


def test_rendered_disk_image_has_the_lensed_far_side_and_the_doppler_asymmetry():
    """96x54 image, camera at r = 30 r_g 10 degrees above the disk (3-10 r_g), through
    trace_plane (Kerr-Schild) and core.trace (isotropic, every 3rd pixel): the far side
    is seen above the shadow (rays over the hole) and, as a thin secondary ring, below
    it (rays under the hole); the approaching (left, x < 0) side is blueshifted; the
    two tracers and forms agree pixel for pixel."""
    w, h = 96, 54
    o, d, fwd, up = _camera("kerr_schild", w, h, math.radians(40))
    f = core.fields.schwarzschild(1.0)
    disk = cd.AccretionDisk(1.0, outer=10.0, peak_temperature=8000.0)
    res = trace_plane(f, o, d, intersect=union(disk.intersector(5)), bounds=disk.bounds)
    rgb, mask = disk.radiance(res, f, o, geometry=5)
    assert np.all(np.isfinite(rgb)) and np.all(rgb[~mask] == 0) and np.all(rgb[mask].sum(1) > 0)
    img = mask.reshape(h, w)
    far = (res.position[:, 1] > 0).reshape(h, w) & img
    col = slice(w // 2 - 1, w // 2 + 1)                     # the two central columns
    rows_far = np.flatnonzero(far[:, col].any(axis=1))
    rows_cap = np.flatnonzero((res.status == core.Status.CAPTURED).reshape(h, w)[:, col]
                              .any(axis=1))
    assert rows_far.max() > rows_cap.max()                 # far side above the shadow
    assert rows_far.min() < rows_cap.min()                 # and its secondary image below
    g = np.full(len(d), np.nan)
    g[mask] = disk.frequency_shift(res.position[mask], res.momentum[mask], f, o)
    left = mask & (res.position[:, 0] < -1) & (res.position[:, 1] < 0)
    right = mask & (res.position[:, 0] > 1) & (res.position[:, 1] < 0)
    assert np.median(g[left]) > 1.1 and np.median(g[right]) < 0.9
    assert 1.3 < np.nanmax(g) < 1.45 and 0.4 < np.nanmin(g) < 0.6
    lum = rgb @ np.array(cd.LUMINANCE)
    assert lum[left].mean() > 3 * lum[right].mean()        # the lopsided glow
    # the isotropic form through the general tracer, every 3rd pixel
    oi, di, _, _ = _camera("isotropic", w, h, math.radians(40))
    fi = core.fields.schwarzschild(1.0, form="isotropic")
    diski = cd.AccretionDisk(1.0, outer=10.0, peak_temperature=8000.0, form="isotropic")
    sub = slice(None, None, 3)
    ri = core.trace(fi, np.broadcast_to(oi, di[sub].shape), di[sub], method="ninestage4",
                    intersect=diski.intersector(5))
    rgbi, maski = diski.radiance(ri, fi, oi, geometry=5)
    assert np.mean(maski == mask[sub]) > 0.995
    both = maski & mask[sub]
    np.testing.assert_allclose(rgbi[both], rgb[sub][both], rtol=5e-3, atol=1e-6)


@pytest.mark.parametrize("side,target,bracket", [
    ("near", EPS, (1e-6, 0.05)),                    # primary image, below the centre
    ("far", math.pi - EPS, (0.06, 0.2)),            # primary image, over the hole
    ("far, under", math.pi + EPS, (0.06, 0.2)),     # secondary image, under the hole
])
def test_image_of_the_inner_edge_against_the_orbit_integral(side, target, bracket):
    """Rays in the camera's vertical plane (through the centre): the camera angle at
    which they meet the inner edge r = 3 r_g on the near side, the far side over the
    hole and the far side's underside under the hole, against scipy's orbit integral
    (reference.disk.edge_angle); and the hit radius of every ray of a fan there against
    the exact crossing radius. Measured: edge within 1e-7 rad (1e-5 px at 96 px over
    40 degrees)."""
    theta_ref = rd.edge_angle(3.0, target, RO, lo=bracket[0], hi=bracket[1])
    f = core.fields.schwarzschild(1.0)
    # the near side blocks the secondary image unless it is cut at 8 r_g
    disk = cd.AccretionDisk(1.0, outer=8.0 if side == "far, under" else 40.0)
    o, _, fwd, up = _camera("kerr_schild", 2, 2, 0.1)
    sign = -1.0 if side in ("near", "far, under") else 1.0
    th = theta_ref + np.linspace(-2e-3, 8e-3, 201)
    d = np.cos(th)[:, None] * fwd + sign * np.sin(th)[:, None] * up
    res = trace_plane(f, o, d, intersect=disk.intersector(0), bounds=disk.bounds,
                      accuracy="high")
    hit = res.status == core.Status.HIT
    far_side = res.position[:, 1] > 0
    hit &= far_side if side != "near" else ~far_side
    k = np.flatnonzero(hit)
    assert len(k) > 20 and np.all(th[k] >= theta_ref - 1e-6)
    # extrapolate the hit radius r(theta) to r = 3 from the first hits (cubic fit)
    kk = k[:8]
    r = disk.areal_radius(res.position[kk])
    poly = np.polyfit(r - 3.0, th[kk], 3)
    assert np.polyval(poly, 0.0) == pytest.approx(theta_ref, abs=2e-7)
    # hit radii against the exact crossing radius of each ray's impact parameter
    for i in k[::10]:
        b = rd.impact_of_angle(th[i], RO)
        r_ref = rd.radius_at_angle(b, target, RO)
        assert disk.areal_radius(res.position[i:i + 1])[0] == pytest.approx(r_ref, rel=2e-6)
