"""The orbital-plane Schwarzschild tracer (core/paths/orbital_plane.py, issue 8) against exact
references: scipy orbit integrals, the static observer's shadow and Einstein rings
(references.md), exact hit points on far planes, and the general 3-D tracer at tight
steps."""
import math

import numpy as np
import pytest
from scipy import integrate, optimize

from symplectic_raytracing import core
from symplectic_raytracing.core.paths import orbital_plane
from symplectic_raytracing.core.paths.intersect import (PlaneIntersector, SphereIntersector,
                                                  TriangleIntersector)
from symplectic_raytracing.reference.schwarzschild import closest_approach, deflection
from symplectic_raytracing.reference.scenes import cube_triangles

FORMS = ("kerr_schild", "isotropic")
B_C = 1.5 * math.sqrt(3.0)
ESC, HIT, CAP = core.Status.ESCAPED, core.Status.HIT, core.Status.CAPTURED


# ------------------------------------------------------------------ exact references

def _w(u, b, r_g=1.0):
    return 1.0 / b ** 2 - u * u + r_g * u ** 3


def inner_angle(u_c, b, r_g=1.0):
    """int_0^u_c du / sqrt(W) by scipy (no turning point below u_c)."""
    if b > B_C * r_g:
        u0 = 1.0 / closest_approach(b, r_g)
        t_c = math.sqrt(max(1.0 - u_c / u0, 0.0))

        def f(t):
            u = u0 * (1.0 - t * t)
            return 2.0 * u0 * t / math.sqrt(max(_w(u, b, r_g), 1e-300))
        return integrate.quad(f, t_c, 1.0, epsabs=1e-14, epsrel=1e-14, limit=500)[0]
    return integrate.quad(lambda u: 1.0 / math.sqrt(_w(u, b, r_g)), 0.0, u_c,
                          epsabs=1e-14, epsrel=1e-14, limit=500)[0]


def total_angle(u_c, b, outgoing, r_g=1.0):
    """Exact polar angle swept from the camera to infinity (scipy)."""
    if outgoing:
        return inner_angle(u_c, b, r_g)
    return deflection(b, r_g) + math.pi - inner_angle(u_c, b, r_g)


def scene_radius(field, r):
    """Scene radius of areal radius r (independent of core: a root of r(rho))."""
    if field.form == "kerr_schild":
        return r
    m = 0.5 * field.r_g
    return optimize.brentq(lambda rho: rho * (1 + m / (2 * rho)) ** 2 - r, m / 2, r,
                           xtol=1e-15, rtol=1e-15)


def observer_rays(field, r_o, thetas):
    """Camera at areal radius r_o on +x, rays at angles theta from the hole direction
    (-x) towards +y: (origins, directions)."""
    s = scene_radius(field, r_o)
    th = np.asarray(thetas, float)
    d = np.stack([-np.cos(th), np.sin(th), np.zeros_like(th)], axis=1)
    return np.tile([s, 0.0, 0.0], (len(th), 1)), d


def angle_between(a, b):
    c = np.cross(a, b)
    return np.arctan2(np.linalg.norm(c, axis=1), np.einsum("ij,ij->i", a, b))


# ------------------------------------------------------------------ the sky

@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("accuracy,tol", [("default", 1e-6), ("high", 1e-9)])
def test_direction_at_infinity_is_exact_from_the_photon_sphere_to_1e4_rg(form, accuracy, tol):
    field = core.fields.schwarzschild(1.0, form=form)
    worst = 0.0
    for r_o in (1.52, 2.0, 3.0, 10.0, 39.0, 41.0, 120.0, 1000.0, 1e4):
        b_max = r_o / math.sqrt(1.0 - 1.0 / r_o)          # tangential ray of the observer
        bs = [f * B_C for f in (1.01, 1.03, 1.1, 1.5, 3.0, 10.0, 100.0, 3000.0)
              if f * B_C < 0.999 * b_max]
        sin_t = np.array(bs) / r_o * math.sqrt(1.0 - 1.0 / r_o)
        th = np.concatenate([np.arcsin(sin_t), math.pi - np.arcsin(sin_t)])  # in and out
        o, d = observer_rays(field, r_o, th)
        res = orbital_plane.trace_plane(field, o, d, accuracy=accuracy)
        b = field.impact_parameter(o, field.momentum(o, d))
        assert np.allclose(b, np.concatenate([bs, bs]), rtol=1e-9)
        assert (res.status == ESC).all()
        u_c = 1.0 / r_o
        for k in range(len(th)):
            phi = total_angle(u_c, b[k], outgoing=th[k] > math.pi / 2)
            exact = np.array([math.cos(phi), math.sin(phi), 0.0])
            err = float(angle_between(res.direction[k:k + 1], exact[None])[0])
            worst = max(worst, err)
            assert err < tol, (r_o, b[k] / B_C, th[k], err)
    print(f"{form} {accuracy}: worst direction error {worst:.2e} rad")


def test_rays_within_one_percent_of_b_c_and_inside_the_photon_sphere():
    field = core.fields.schwarzschild(1.0, form="kerr_schild")
    for r_o in (3.0, 10.0, 1e3):
        for f in (1.002, 1.005, 1.01, 0.99, 0.995):
            b = f * B_C
            th = math.asin(b / r_o * math.sqrt(1 - 1 / r_o))
            o, d = observer_rays(field, r_o, [th])
            res = orbital_plane.trace_plane(field, o, d)
            if f < 1:
                assert res.status[0] == CAP
                continue
            assert res.status[0] == ESC
            phi = total_angle(1 / r_o, b, False)
            err = angle_between(res.direction, np.array([[math.cos(phi), math.sin(phi), 0]]))
            assert err[0] < 1e-6 * (1 if f >= 1.01 else 50), (r_o, f, err)
    # a camera between the horizon and the photon sphere: outgoing rays with b < b_c
    # escape (no turning point), ingoing ones fall
    o, d = observer_rays(field, 1.3, [2.0, 2.6, 0.3])
    res = orbital_plane.trace_plane(field, o, d)
    b = field.impact_parameter(o, field.momentum(o, d))
    assert list(res.status) == [ESC, ESC, CAP]
    for k in range(2):
        phi = inner_angle(1 / 1.3, b[k])
        assert angle_between(res.direction[k:k + 1],
                             np.array([[math.cos(phi), math.sin(phi), 0]]))[0] < 1e-6


def _edge(field, r_o, lo, hi, fn, iters=60):
    """Bisection for the angle where fn(result, theta) changes sign in [lo, hi]."""
    lo, hi = float(lo), float(hi)
    flo = fn(lo)
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if (fn(mid) > 0) == (flo > 0):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("r_o,outer,second,shadow", [(10.0, 29.828318, 14.283091, 14.269027),
                                                     (30.0, 16.182512, 4.890112, 4.884474)])
def test_shadow_and_einstein_rings_of_a_static_observer(form, r_o, outer, second, shadow):
    field = core.fields.schwarzschild(1.0, form=form)

    def status(th):
        o, d = observer_rays(field, r_o, [th])
        return 1.0 if orbital_plane.trace_plane(field, o, d).status[0] == ESC else -1.0

    def ring(n):
        def f(th):
            o, d = observer_rays(field, r_o, [th])
            res = orbital_plane.trace_plane(field, o, d)
            # angle of the direction at infinity from +x, unwrapped: the source is at -x
            plane = orbital_plane.Plane(field, o, d)
            return plane.sky_angle([0])[0] - (2 * n + 1) * math.pi if res.status[0] == ESC else 1.0
        return f

    deg = math.radians
    edge = math.degrees(_edge(field, r_o, deg(shadow - 1), deg(shadow + 1), status))
    ring1 = math.degrees(_edge(field, r_o, deg(outer - 3), deg(outer + 3), ring(0)))
    ring2 = math.degrees(_edge(field, r_o, deg(second - 0.0099), deg(second + 0.2), ring(1)))
    assert abs(edge - shadow) < 2e-6
    assert abs(ring1 - outer) < 2e-6
    assert abs(ring2 - second) < 2e-6
    # the closed form of the shadow
    closed = math.degrees(math.asin(B_C / r_o * math.sqrt(1 - 1 / r_o)))
    assert abs(edge - closed) < 1e-9


@pytest.mark.parametrize("form", FORMS)
def test_shadow_radius_at_any_distance(form):
    field = core.fields.schwarzschild(1.0, form=form)
    for r_o in (1.6, 5.0, 40.0, 41.0, 300.0, 1e4):
        exact = math.asin(B_C / r_o * math.sqrt(1 - 1 / r_o))
        o, d = observer_rays(field, r_o, [exact * (1 - 1e-9), exact * (1 + 1e-9)])
        assert list(orbital_plane.trace_plane(field, o, d).status) == [CAP, ESC], r_o


def test_camera_at_1e4_rg_sees_the_exact_sky_where_the_3d_tracer_uses_straight_rays():
    """The general tracer is straight outside its 40 r_g ball; this one is not: at 1e3 r_g
    the difference is the bending outside the ball, and ours matches the exact value."""
    field = core.fields.schwarzschild(1.0, form="isotropic")
    r_o = 1e3
    th = np.radians(np.linspace(0.16, 3.0, 25))
    o, d = observer_rays(field, r_o, th)
    ours = orbital_plane.trace_plane(field, o, d)
    b = field.impact_parameter(o, field.momentum(o, d))
    exact = np.array([total_angle(1 / r_o, bb, False) for bb in b])
    ex = np.stack([np.cos(exact), np.sin(exact), 0 * exact], axis=1)
    err = angle_between(ours.direction, ex)
    assert err.max() < 1e-6, err.max()
    general = core.trace(field, o, d)
    assert angle_between(general.direction, ex).max() > 1e-3     # what issue 8 measured


# ------------------------------------------------------------------ hits

class _Scene:
    """A closed room, a ball next to the hole; records every segment it is given."""

    def __init__(self, h=8.0):
        self.room = TriangleIntersector(cube_triangles(h))
        self.ball = SphereIntersector([3.0, 1.0, 0.5], 1.0, geometry=1)
        self.bounds = np.array([[-h, -h, -h], [h, h, h]])
        self.segments = []

    def __call__(self, o, v, tmax):
        self.segments.append((o.copy(), v.copy(), np.array(tmax, float).copy()))
        return self.room(o, v, tmax).nearest(self.ball(o, v, tmax))


def _camera_rays(n, seed=1, origin=(0.5, -6.5, 0.7)):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d[:, 1] = np.abs(d[:, 1]) * 2.0
    d /= np.linalg.norm(d, axis=1)[:, None]
    return np.tile(origin, (n, 1)).astype(float), d


@pytest.mark.parametrize("rays,levels,refine", [
    (24, ("default",), 4),
    pytest.param(100, ("default", "high"), 8, marks=pytest.mark.slow)])
def test_hits_agree_with_the_general_tracer_at_tight_steps_isotropic(rays, levels, refine):
    field = core.fields.schwarzschild(1.0, form="isotropic")
    o, d = _camera_rays(rays)
    scene = _Scene()
    ref = core.trace(field, o, d, method="yoshida4", step=field.default_step / refine,
                     intersect=scene)
    errors = {}
    bounds = {"default": 1e-5, "high": 2e-6}        # (the reference's own error: ~6e-7)
    for acc, bound in ((a, bounds[a]) for a in levels):
        res = orbital_plane.trace_plane(field, o, d, intersect=_Scene(), bounds=scene.bounds,
                                        accuracy=acc)
        assert (res.status == ref.status).all()
        assert (res.hit.geometry == ref.hit.geometry).all()
        h = res.status == HIT
        assert h.sum() > 0.6 * rays
        err = np.linalg.norm(res.position[h] - ref.position[h], axis=1)
        errors[acc] = err.max()
        assert err.max() < bound, (acc, err.max())
        # the hit point is on the surface (refined, not the chord's)
        on_ball = h & (res.hit.geometry == 1)
        assert np.abs(np.linalg.norm(res.position[on_ball] - [3.0, 1.0, 0.5], axis=1)
                      - 1.0).max(initial=0.0) < 1e-9
        on_wall = h & (res.hit.geometry == 0)
        assert np.abs(np.abs(res.position[on_wall]).max(axis=1) - 8.0).max() < 1e-9
        # barycentrics belong to the refined point
        tri = cube_triangles(8.0)[res.hit.primitive[on_wall]]
        uu, vv = res.hit.u[on_wall], res.hit.v[on_wall]
        p = (1 - uu - vv)[:, None] * tri[:, 0] + uu[:, None] * tri[:, 1] + vv[:, None] * tri[:, 2]
        assert np.abs(p - res.position[on_wall]).max() < 1e-9
        # the momentum at the hit is a light-like momentum of the same orbit
        assert np.abs(field.physical(res.position[h], res.momentum[h])).max() < 1e-12
        b0 = field.impact_parameter(o, field.momentum(o, d))
        assert np.allclose(field.impact_parameter(res.position[h], res.momentum[h]), b0[h],
                           rtol=1e-6)
        # direction: the path's tangent at the hit; the reference reports its chord's
        # direction, which differs from the tangent by half the chord's turn (~1e-4)
        assert angle_between(res.direction[h], ref.direction[h]).max() < 5e-4
    print(f"hit position errors vs the 3-D tracer (step/{refine}):", errors)


@pytest.mark.slow
def test_hits_agree_with_the_general_tracer_at_tight_steps_kerr_schild():
    field = core.fields.schwarzschild(1.0, form="kerr_schild")
    o, d = _camera_rays(60, seed=3)
    scene = _Scene()
    ref = core.trace(field, o, d, step=field.default_step / 4, intersect=scene)
    res = orbital_plane.trace_plane(field, o, d, intersect=_Scene(), bounds=scene.bounds)
    assert (res.status == ref.status).all()
    h = res.status == HIT
    err = np.linalg.norm(res.position[h] - ref.position[h], axis=1)
    assert err.max() < 1e-4, err.max()
    # Kerr-Schild momenta at the hits: H = 0 and the same L
    assert np.abs(field.physical(res.position[h], res.momentum[h])).max() < 1e-10
    b0 = field.impact_parameter(o, field.momentum(o, d))
    assert np.allclose(field.impact_parameter(res.position[h], res.momentum[h]), b0[h],
                       rtol=1e-6)


@pytest.mark.parametrize("form", [
    "isotropic", pytest.param("kerr_schild", marks=pytest.mark.slow)])
def test_escapes_and_captures_inside_the_ball_agree_with_the_general_tracer(form):
    field = core.fields.schwarzschild(1.0, form=form)
    n = 80 if form == "isotropic" else 40
    rng = np.random.default_rng(4)
    d = np.stack([rng.uniform(-0.6, 0.6, n), np.ones(n), rng.uniform(-0.3, 0.3, n)], 1)
    d /= np.linalg.norm(d, axis=1)[:, None]
    o = np.tile([0.0, -12.0, 0.0], (n, 1))
    small = SphereIntersector([4.0, 2.0, 0.0], 1.5)
    box = np.array([[2.5, 0.5, -1.5], [5.5, 3.5, 1.5]])
    step = field.default_step / (8 if form == "isotropic" else 2)
    ref = core.trace(field, o, d, step=step, intersect=small)
    res = orbital_plane.trace_plane(field, o, d, intersect=small, bounds=box)
    assert (res.status == ref.status).all()
    esc = res.status == ESC
    assert angle_between(res.direction[esc], ref.direction[esc]).max() < 1e-5
    h = res.status == HIT
    assert h.any() and esc.any() and (res.status == CAP).any(), res.counts()
    assert np.linalg.norm(res.position[h] - ref.position[h], axis=1).max() < 1e-3


def _exact_plane_hit(b, r_c, x_plane, r_g=1.0):
    """Areal-radius point where the exact orbit of a camera ray (camera on +x, ingoing,
    moving towards +y) crosses the plane x = x_plane < 0 after its periapsis."""
    u_c = 1.0 / r_c
    u0 = 1.0 / closest_approach(b, r_g)
    phi_peri = deflection(b) / 2 + math.pi / 2 - inner_angle(u_c, b)

    def phi_out(u):               # angle at u on the way out
        return phi_peri + (deflection(b) / 2 + math.pi / 2 - inner_angle(u, b))

    def f(u):
        return math.cos(phi_out(u)) / u - x_plane
    us = np.geomspace(u0 * 0.999999, 1e-7, 120)
    vals = np.array([f(u) for u in us])
    k = np.flatnonzero(np.sign(vals[:-1]) != np.sign(vals[1:]))[0]
    u = optimize.brentq(f, us[k + 1], us[k], xtol=1e-18, rtol=1e-15)
    ph = phi_out(u)
    return np.array([math.cos(ph), math.sin(ph), 0.0]) / u


@pytest.mark.parametrize("bounded", [True, False])
@pytest.mark.parametrize("accuracy,tol", [("default", 5e-7), ("high", 1e-10)])
def test_far_camera_and_far_objects_hit_the_exact_point(bounded, accuracy, tol):
    """Camera at 1000 r_g, a wall 300 r_g behind the hole (both far outside the 40 r_g
    ball): hit points against the exact orbit (scipy)."""
    field = core.fields.schwarzschild(1.0, form="kerr_schild")
    r_c, x_wall = 1000.0, -300.0
    bs = np.array([5.0, 8.0, 12.0, 30.0, 80.0])
    sin_t = bs / r_c * math.sqrt(1 - 1 / r_c)
    o, d = observer_rays(field, r_c, np.arcsin(sin_t))
    wall = PlaneIntersector([1.0, 0.0, 0.0], x_wall)
    bounds = np.array([[x_wall, -1e4, -1e4], [x_wall, 1e4, 1e4]]) if bounded else None
    res = orbital_plane.trace_plane(field, o, d, intersect=wall, bounds=bounds,
                                    pixel_angle=1e-4, accuracy=accuracy)
    assert (res.status == HIT).all()
    for k, b in enumerate(bs):
        exact = _exact_plane_hit(b, r_c, x_wall)
        err = np.linalg.norm(res.position[k] - exact)
        dist = np.linalg.norm(exact - o[k])
        # seen from the camera: far below a pixel of 1e-4 rad
        assert err / dist < tol, (b, err, dist)


@pytest.mark.parametrize("form", FORMS)
def test_chords_follow_the_curve_within_the_sagitta_tolerance(form):
    """Every chord handed to the scene stays within the tolerance of the true orbit, as
    seen from the camera (quarter of a pixel at the default)."""
    field = core.fields.schwarzschild(1.0, form=form)
    rho = np.vectorize(lambda r: scene_radius(field, r))
    pixel = 2e-3
    th = np.radians([20.0, 25.0, 35.0, 60.0, 100.0])
    r_o = 7.0
    o, d = observer_rays(field, r_o, th)
    tol = orbital_plane.ACCURACY["default"]["sagitta"] * pixel
    worst = 0.0
    for k in range(len(th)):
        scene = _Scene(h=12.0)
        scene.ball = SphereIntersector([0.0, 0.0, 50.0], 0.1)       # out of the way
        res = orbital_plane.trace_plane(field, o[k:k + 1], d[k:k + 1], intersect=scene,
                                        bounds=scene.bounds, pixel_angle=pixel)
        assert res.status[0] in (HIT, CAP)
        b = field.impact_parameter(o[k:k + 1], field.momentum(o[k:k + 1], d[k:k + 1]))[0]
        # exact orbit u(phi) by a tight ODE solve of the Binet equation
        u_c = 1 / r_o
        sol = integrate.solve_ivp(lambda p, y: [y[1], -y[0] + 1.5 * y[0] ** 2], (0, 8),
                                  [u_c, math.copysign(math.sqrt(_w(u_c, b)),
                                                      math.pi / 2 - th[k])],
                                  rtol=1e-12, atol=1e-14,
                                  dense_output=True)
        chords = 0
        for so, sv, tm in scene.segments:
            if tm[0] != 1.0:
                continue
            p0, p1 = so[0], so[0] + sv[0]
            f0 = np.unwrap([0.0, math.atan2(p0[1], p0[0])])[1] % (2 * math.pi)
            f1 = f0 + (math.atan2(p1[1], p1[0]) - math.atan2(p0[1], p0[0]) + math.pi) \
                % (2 * math.pi) - math.pi
            if min(np.linalg.norm(p1), np.linalg.norm(p0)) < 1.02 * field.horizon_radius:
                continue                               # inside the horizon (captured)
            ph = np.linspace(f0, f1, 33)
            pts = np.stack([np.cos(ph), np.sin(ph)], 1) * rho(1 / sol.sol(ph)[0])[:, None]
            assert np.linalg.norm(pts[0] - p0[:2]) < 1e-4 * np.linalg.norm(p0)   # on the orbit
            dv = (p1 - p0)[:2]
            rel = pts - p0[:2]
            off = np.abs(rel[:, 0] * dv[1] - rel[:, 1] * dv[0]) / np.linalg.norm(dv)
            seen = np.linalg.norm(pts - o[k, :2], axis=1)
            worst = max(worst, np.max(off[1:-1] / seen[1:-1]))
            chords += 1
        assert chords >= 3
    print(f"worst chord deviation seen from the camera {worst:.2e} rad (tolerance {tol:.1e})")
    assert 0 < worst < tol, (worst, tol)


def test_radial_rays_and_flat_space():
    field = core.fields.schwarzschild(1.0, form="isotropic")
    scene = SphereIntersector([0.0, 0.0, 0.0], 3.0)
    o = np.array([[10.0, 0, 0], [10.0, 0, 0], [2.0, 0, 0]])
    d = np.array([[-1.0, 0, 0], [1.0, 0, 0], [-1.0, 0, 0]])
    res = orbital_plane.trace_plane(field, o, d, intersect=scene)
    assert list(res.status) == [HIT, ESC, CAP]
    assert np.allclose(res.position[0], [3.0, 0, 0])
    assert np.allclose(res.direction[1], [1.0, 0, 0])
    flat = core.fields.schwarzschild(0.0)
    res = orbital_plane.trace_plane(flat, o, d, intersect=scene)
    assert list(res.status) == [HIT, ESC, HIT]


# ------------------------------------------------------------------ the orbit map

def test_binet_map_is_sixth_order_and_exact_for_straight_rays():
    from symplectic_raytracing.core.paths.integrators import YOSHIDA4
    u0, w0 = np.array([0.1]), np.array([0.2])
    # r_g = 0: the rotation is the straight line, exact at any step
    u, w = u0, w0
    for _ in range(7):
        u, w = orbital_plane.binet_step(u, w, np.array([0.9]), 0.0)
    assert abs(u[0] - (0.1 * math.cos(6.3) + 0.2 * math.sin(6.3))) < 1e-14
    ref = integrate.solve_ivp(lambda p, y: [y[1], -y[0] + 1.5 * y[0] ** 2], (0, 2.0),
                              [0.3, 0.1], rtol=1e-13, atol=1e-15).y[:, -1]
    for weights, order, counts in ((orbital_plane.YOSHIDA6A, 6, (6, 9, 13)),
                                   (YOSHIDA4, 4, (10, 20, 40))):
        errs = []
        for n in counts:
            u, w = np.array([0.3]), np.array([0.1])
            for _ in range(n):
                u, w = orbital_plane.binet_step(u, w, np.full(1, 2.0 / n), 1.0,
                                                weights=weights)
            errs.append(abs(u[0] - ref[0]) + abs(w[0] - ref[1]))
        slope = np.polyfit(np.log(counts), np.log(errs), 1)[0]
        assert -order - 0.5 < slope < -order + 0.5, (order, errs)
    # the composed total rotation is the rotation by h
    h = np.array([0.37])
    _, _, c, s = orbital_plane.binet_step(u0, w0, h, 1.0, rotation=True)
    assert abs(c[0] - math.cos(0.37)) < 1e-15 and abs(s[0] - math.sin(0.37)) < 1e-15
    # the kick is the dual-number gradient of the potential -r_g u^3 / 2
    from symplectic_raytracing.core.paths import dual
    (x,) = dual.variables(np.array([0.37]))
    force = -dual.gradient(0.5 * x * x - 0.5 * x * x * x, 1, 1)[:, 0]
    assert abs(force[0] - (-0.37 + 1.5 * 0.37 ** 2)) < 1e-15


def test_hamiltonian_error_measures_the_orbit_integration():
    field = core.fields.schwarzschild(1.0, form="isotropic")
    o, d = _camera_rays(200)
    scene = _Scene()
    err = {}
    for acc in ("default", "high"):
        res = orbital_plane.trace_plane(field, o, d, intersect=scene, bounds=scene.bounds,
                                        accuracy=acc)
        integrated = res.steps > 0
        assert integrated.all()
        err[acc] = res.hamiltonian_error.max()
    assert 0 < err["high"] < 0.05 * err["default"] and err["default"] < 1e-6, err
    sky = orbital_plane.trace_plane(field, o, d)       # no geometry: nothing integrated
    assert (sky.steps == 0).all() and (sky.hamiltonian_error == 0).all()


def _demo_room_rays(w, h):
    """The Schwarzschild demo's camera (bridge/demo_scenes.py): at (1.3, -4.3, 0.9)
    looking at (-0.6, 0, 0.2), 16 mm lens, 36 mm sensor, +Z up."""
    loc = np.array([1.3, -4.3, 0.9])
    f = np.array([-0.6, 0.0, 0.2]) - loc
    f /= np.linalg.norm(f)
    y = np.array([0.0, 0.0, 1.0]) - f[2] * f
    y /= np.linalg.norm(y)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = np.cross(y, -f), y, -f, loc
    cam = core.render.camera.CameraModel(matrix_world=m, resolution_x=w, resolution_y=h, lens=16.0)
    o, d = cam.rays()
    return o, d, 36.0 / 16.0 / w


def _closed_room_checks(res, tris, tol):
    h = res.status == HIT
    assert not (res.status == ESC).any(), res.counts()       # the room is closed
    assert h.sum() > 0.8 * len(res.status)
    assert np.abs(np.abs(res.position[h]).max(axis=1) - 5.0).max() < tol
    t = tris[res.hit.primitive[h]]
    uu, vv = res.hit.u[h], res.hit.v[h]
    p = (1 - uu - vv)[:, None] * t[:, 0] + uu[:, None] * t[:, 1] + vv[:, None] * t[:, 2]
    assert np.linalg.norm(p - res.position[h], axis=1).max() < 10 * tol


def test_the_demo_room_every_hit_on_a_wall_even_at_edges_and_corners():
    """The demo's closed 10 m room around an r_g = 0.7 m hole: no ray leaves it, and
    every hit point lies on its wall with matching barycentrics, also where the chord
    and the path meet different walls (edges and corners of the room)."""
    field = core.fields.schwarzschild(0.7, form="isotropic")
    tris = cube_triangles(5.0)
    o, d, pixel = _demo_room_rays(120, 68)
    res = orbital_plane.trace_plane(field, o, d, intersect=TriangleIntersector(tris),
                                    bounds=[[-5.0] * 3, [5.0] * 3], pixel_angle=pixel)
    _closed_room_checks(res, tris, 1e-9)


def test_the_demo_room_through_embree():
    """The same through the Embree intersector the renderer uses (float32).

    (Fails while bridge/embree.py's chord fast path hands embreex its cached float32
    ``ones`` as ``dists``: embreex writes each hit's tfar into that array, so later
    chords of the same count are cut short and rays leak through the walls.)"""
    embree = pytest.importorskip("symplectic_raytracing.bridge.embree")
    pytest.importorskip("embreex")
    field = core.fields.schwarzschild(0.7, form="isotropic")
    tris = cube_triangles(5.0)
    o, d, pixel = _demo_room_rays(192, 108)
    res = orbital_plane.trace_plane(field, o, d, intersect=embree.EmbreeIntersector(tris),
                                    bounds=[[-5.0] * 3, [5.0] * 3], pixel_angle=pixel)
    _closed_room_checks(res, tris, 1e-5)


def test_an_empty_scene_needs_no_path():
    class Empty:
        triangle_count = 0

        def __call__(self, o, v, tmax):
            raise AssertionError("an empty scene is never intersected")
    field = core.fields.schwarzschild(1.0, form="isotropic")
    o, d = _camera_rays(50)
    res = orbital_plane.trace_plane(field, o, d, intersect=Empty())
    sky = orbital_plane.trace_plane(field, o, d)
    assert (res.steps == 0).all() and (res.status == sky.status).all()
    assert np.array_equal(res.direction, sky.direction)


def test_arguments_are_checked():
    field = core.fields.schwarzschild(1.0)
    o, d = np.array([[0.0, -10, 0]]), np.array([[0.0, 1, 0]])
    with pytest.raises(ValueError, match="schwarzschild"):
        orbital_plane.trace_plane(core.fields.flat(), o, d)
    with pytest.raises(ValueError, match="accuracy"):
        orbital_plane.trace_plane(field, o, d, accuracy="best")
    with pytest.raises(ValueError, match="bounds"):
        orbital_plane.trace_plane(field, o, d, intersect=SphereIntersector([0, 0, 0], 2),
                                  bounds=[[1, 1, 1], [0, 0, 0]])
    with pytest.raises(ValueError, match="pixel_angle"):
        orbital_plane.trace_plane(field, o, d, pixel_angle=0)
    with pytest.raises(ValueError, match="horizon"):
        orbital_plane.trace_plane(field, [[0.5, 0, 0]], d)


def test_camera_inside_the_photon_sphere_with_horizon_capture_agrees_with_the_3d_tracer():
    """A camera at r = 1.3 r_g (isotropic), rays followed to the horizon, a ball inside
    the photon sphere: statuses, hits and sky directions against the 3-D tracer."""
    field = core.fields.schwarzschild(1.0, form="isotropic", capture="horizon")
    rng = np.random.default_rng(6)
    d = rng.normal(size=(60, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    o = np.tile([scene_radius(field, 1.3), 0.0, 0.0], (60, 1))
    ball = SphereIntersector([0.0, 0.0, 0.0], 0.55)
    res = orbital_plane.trace_plane(field, o, d, intersect=ball)
    ref = core.trace(field, o, d, intersect=ball, step=field.default_step / 4)
    assert (res.status == ref.status).all()
    h, e = res.status == HIT, res.status == ESC
    assert h.sum() > 10 and e.sum() > 10
    assert np.linalg.norm(res.position[h] - ref.position[h], axis=1).max() < 1e-6
    assert angle_between(res.direction[e], ref.direction[e]).max() < 1e-6


def test_occlusion_options_stop_offset_and_chord_hits():
    """The options shadow rays use (core.render.indirect.BentShadows): ``stop_length`` ends a
    ray's path there (ESCAPED) and leaves the rays that hit first as they were;
    ``refine=False`` reports the chord hit, within the sagitta tolerance of the refined
    one and on the same wall; ``path_offset`` sizes chords as seen from farther away:
    fewer steps, the same walls, hits as far from the path as the larger footprint
    allows."""
    field = core.fields.schwarzschild(0.7, form="isotropic")
    tris = cube_triangles(5.0)
    o, d, pixel = _demo_room_rays(60, 34)
    wall = TriangleIntersector(tris)
    box = [[-5.0] * 3, [5.0] * 3]
    ref = orbital_plane.trace_plane(field, o, d, intersect=wall, bounds=box,
                                    pixel_angle=pixel)
    hit = ref.status == HIT
    stop = np.where(np.arange(len(o)) % 2 == 0, 0.5 * ref.path_length, np.inf)
    cut = orbital_plane.trace_plane(field, o, d, intersect=wall, bounds=box,
                                    pixel_angle=pixel, stop_length=stop)
    even = np.arange(len(o)) % 2 == 0
    assert np.all(cut.status[even & hit] == ESC)
    # stopped at the first step past the length asked for: no later
    assert np.all(cut.path_length[even & hit] >= stop[even & hit])
    assert np.all(cut.steps[even & hit] <= ref.steps[even & hit])
    assert cut.steps[even & hit].sum() < 0.8 * ref.steps[even & hit].sum()
    np.testing.assert_array_equal(cut.position[~even], ref.position[~even])
    chord = orbital_plane.trace_plane(field, o, d, intersect=wall, bounds=box,
                                      pixel_angle=pixel, refine=False)
    np.testing.assert_array_equal(chord.status, ref.status)
    # on the chord within the sagitta tolerance (ACCURACY sagitta x pixel angle x
    # distance from the camera, 10 m at most here), with the path's own hit
    tol = orbital_plane.ACCURACY["default"]["sagitta"] * pixel * 10.0
    assert np.linalg.norm(chord.position[hit] - ref.position[hit], axis=1).max() < 4 * tol
    far = orbital_plane.trace_plane(field, o, d, intersect=wall, bounds=box,
                                    pixel_angle=pixel, path_offset=20.0)
    np.testing.assert_array_equal(far.status, ref.status)
    assert far.steps[hit].sum() < ref.steps[hit].sum()
    tol_far = orbital_plane.ACCURACY["default"]["sagitta"] * pixel * 30.0
    assert np.linalg.norm(far.position[hit] - ref.position[hit], axis=1).max() < 4 * tol_far
    with pytest.raises(ValueError, match="path_offset"):
        orbital_plane.trace_plane(field, o, d, path_offset=-1.0)
    with pytest.raises(ValueError, match="stop_length"):
        orbital_plane.trace_plane(field, o, d, stop_length=0.0)
