"""Refractive media: physical heat shimmer, the paper's mirage, user profiles."""
import math

import numpy as np
import pytest

from symplectic_raytracing import core
from symplectic_raytracing.core import Status
from symplectic_raytracing.core.paths.intersect import PlaneIntersector


def test_heat_shimmer_index_follows_gladstone_dale():
    prof = core.paths.profiles.heat_shimmer(ground_celsius=50.0, air_celsius=20.0, layer_height=0.1)
    n_ground = prof(0.0, 0.0, np.array([0.0]), 0.0)
    n_air = prof(0.0, 0.0, np.array([5.0]), 0.0)
    np.testing.assert_allclose(n_ground - 1, 2.93e-4 * 273.15 / 323.15, rtol=1e-12)
    np.testing.assert_allclose(n_air - 1, 2.93e-4 * 273.15 / 293.15, rtol=1e-6)
    # critical angle a fraction of a degree (references.md: 0.2-0.4 deg for 10-30 K)
    assert 0.2 < math.degrees(prof.critical_angle) < 0.45


def test_mirage_turns_rays_below_the_critical_angle_back_up():
    prof = core.paths.profiles.heat_shimmer(ground_celsius=55.0, air_celsius=25.0, layer_height=0.15)
    field = core.fields.medium(prof)
    ground = PlaneIntersector([0, 0, 1], 0.0)
    crit = prof.critical_angle
    # rays launched horizontally at 5 cm along x, tilted down by fractions of the
    # critical angle (relative to the air far above): shallow ones turn back up
    angles = np.array([0.3, 0.6, 1.3, 2.0]) * crit
    d = np.stack([np.cos(angles), 0 * angles, -np.sin(angles)], axis=1)
    o = np.tile([[0.0, 0.0, 1.5]], (len(angles), 1))
    # start high above the layer so the ray crosses the whole gradient
    o[:, 0] = -1.5 / np.tan(angles)
    res = core.trace(field, o, d, intersect=ground)
    assert res.status[0] == Status.ESCAPED and res.status[1] == Status.ESCAPED
    assert res.status[2] == Status.HIT and res.status[3] == Status.HIT
    # escaped rays leave upward, mirrored: a mirage of the sky
    assert np.all(res.direction[:2, 2] > 0)


def test_turbulence_drifts_with_time_and_stays_differentiable():
    prof = core.paths.profiles.heat_shimmer(turbulence_kelvin=2.0, turbulence_scale=0.3, wind=(2.0, 0.0))
    z = np.array([0.05])
    a = prof(np.array([0.0]), 0.0, z, 0.0)
    b = prof(np.array([0.0]), 0.0, z, 0.5)
    c = prof(np.array([1.0]), 0.0, z, 0.5 + 0.5)   # moved with the wind by 1 m in 0.5 s
    assert abs(a - b) > 1e-8
    np.testing.assert_allclose(prof(np.array([-1.0]), 0.0, z, 0.0), c, rtol=0, atol=1e-15)
    field = core.fields.medium(prof, time=0.3)
    q = np.array([[0.1, 0.2, 0.05]])
    g = field.grad_q(q, np.array([[1.0, 0, 0]]))
    # against the generic formula differentiated by dual numbers (exact) and against
    # central differences (steps suited to the scales: 1e-3 m across the metre-scale waves,
    # 1e-5 m up through the centimetre sheets). The turbulence is summed with float32
    # sinusoids (issue 9: 2x instead of 16x the cost of still air), good to ~1e-13 in n;
    # the sideways components (~5e-6) are sums of cancelling terms, so the accuracy is
    # stated against the gradient's magnitude: 1e-5 of |grad| (measured ~1e-6)
    from symplectic_raytracing.core.paths.fields.base import gradient
    generic = gradient(lambda c: -0.5 * prof.index_generic(c[0], c[1], c[2], 0.3) ** 2, q)[1]
    # (the differences of the float64 generic formula: the traced values use float32
    # sinusoids too, whose ~1e-13 noise over 2e-5 m would swamp the check)
    def potential(x):
        return -0.5 * prof.index_generic(*x, 0.3) ** 2

    num = np.array([(potential(q[0] + eps * e) - potential(q[0] - eps * e)) / (2 * eps)
                    for e, eps in zip(np.eye(3), (1e-3, 1e-3, 1e-5))])
    for ref in (generic[0], num):
        assert np.linalg.norm(g[0] - ref) <= 1e-5 * np.linalg.norm(ref), (g[0], ref)
    np.testing.assert_allclose(g[0, 2], generic[0, 2], rtol=1e-5)   # the dominant one


def test_paper_mirage_is_eq_18_as_an_index():
    prof = core.paths.profiles.paper_mirage(camera_height=1.0)
    x, z = np.array([0.2]), np.array([0.4])   # z' = z - 1 = -0.6
    m = 0.85 - 0.3 * (-0.6) ** 3 + 0.03 * np.cos(3 * np.pi * 0.2)
    np.testing.assert_allclose(prof(x, 0.0, z, 0.0), m ** -0.5, rtol=1e-14)


def test_expression_profile_traces_like_the_same_callable():
    text = "1 + a*exp(-z/h)"
    e = core.fields.medium(core.paths.profiles.expression(text, a=0.0003, h=0.2), top=3.0)
    c = core.fields.medium(core.paths.profiles.from_callable(
        lambda x, y, z, t: 1 + 0.0003 * np.exp(-z / 0.2), top=3.0))
    o = np.array([[0.0, 0.0, 1.0]])
    d = np.array([[1.0, 0.0, -0.01]])
    ground = PlaneIntersector([0, 0, 1], 0.0)
    ra = core.trace(e, o, d, intersect=ground, step=0.5)
    rb = core.trace(c, o, d, intersect=ground, step=0.5)
    np.testing.assert_allclose(ra.position, rb.position, rtol=0, atol=1e-12)
    assert ra.status[0] == rb.status[0]


def test_broken_expression_is_reported_with_position():
    with pytest.raises(ValueError, match="column"):
        core.paths.profiles.expression("1 + 0.0003*exp(-z/0.2")
    with pytest.raises(ValueError):
        core.paths.profiles.expression("__import__('os').system('true')")


@pytest.mark.parametrize("kwargs, word", [
    (dict(layer_height=0.0), "layer_height must be >"),
    (dict(ground_celsius=1e4), "ground_celsius must be <="),
    (dict(pressure_hpa=-3), "pressure_hpa must be >="),
    (dict(wind=(1.0,)), "wind must be two"),
])
def test_bad_heat_shimmer_arguments(kwargs, word):
    with pytest.raises(ValueError, match=word):
        core.paths.profiles.heat_shimmer(**kwargs)


def test_camera_in_a_nonsense_medium_is_refused():
    field = core.fields.medium(core.paths.profiles.expression("-1 + 0*z"))
    with pytest.raises(ValueError, match="refractive index must be finite and > 0"):
        core.trace(field, [[0.0, 0, 0]], [[1.0, 0, 0]])


# ------------------------------------------- region exits to the method's order (issue 9)
def _snell_exit_error(step, method="yoshida4", n=lambda z: np.sqrt(1 + 0.02 * z),
                      text="sqrt(1 + 0.02*z)"):
    """Stratified n(z) below top = 1: n cos(elevation) is conserved (references.md), so a
    ray leaving through the top has an exact direction whatever the profile."""
    top = 1.0
    field = core.fields.medium(core.paths.profiles.expression(text), top=top)
    elev0 = np.radians([2.0, 5.0, 10.0, 20.0])
    d = np.stack([np.cos(elev0), np.zeros(4), np.sin(elev0)], axis=1)
    res = core.trace(field, np.zeros((4, 3)), d, method=method, step=step, max_steps=4000)
    assert (res.status == Status.ESCAPED).all()
    assert np.abs(res.position[:, 2] - top).max() < 1e-12       # exits on the boundary
    cos_top = n(0.0) * np.cos(elev0) / n(top)
    exact = np.stack([cos_top, np.zeros(4), np.sqrt(1 - cos_top ** 2)], axis=1)
    return np.max(np.linalg.norm(res.direction - exact, axis=1))   # = angle, no arccos floor


def test_a_ray_leaving_through_the_top_gets_the_exact_snell_direction():
    # n^2 linear in z: the force is constant and every splitting of order >= 2 is exact,
    # so what is left is the exit itself (a whole-step exit was off by 3.6e-3 rad at 0.4)
    for method in ("strang", "yoshida4", "ninestage4"):
        assert max(_snell_exit_error(h, method) for h in (0.4, 0.2, 0.1)) < 1e-12, method


@pytest.mark.parametrize("method, order", [("strang", 2), ("yoshida4", 4)])
def test_exit_directions_converge_at_the_methods_order(method, order):
    n = lambda z: 1 + 0.05 * z * z  # noqa: E731
    errs = [_snell_exit_error(h, method, n, "1 + 0.05*z*z") for h in (0.4, 0.2, 0.1)]
    slope = np.polyfit(np.log([0.4, 0.2, 0.1]), np.log(errs), 1)[0]
    assert abs(slope - order) < 0.35, (slope, errs)


@pytest.mark.slow
def test_paper_mirage_escaped_directions_within_a_tenth_of_a_pixel():
    """Issue 9: the paper-mirage demo's escaped directions were off by up to 2.2 px
    (the region exit was first order); measured 0.02 px at 960x540 at the default step
    (0.05) against ninestage4 at 0.0025 (here: 8x tighter, 4096x below its error)."""
    from symplectic_raytracing.core.render.camera import CameraModel
    field = core.fields.medium(core.paths.profiles.paper_mirage(camera_height=0.5, ground_z=0.0))
    eye, pitch = np.array([0.0, 0.0, 0.5]), np.radians(-12.0)
    fwd = np.array([0.0, np.cos(pitch), np.sin(pitch)])
    right = np.array([1.0, 0.0, 0.0])
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, np.cross(right, fwd), -fwd, eye
    cam = CameraModel(matrix_world=m, lens=35.0, resolution_x=960, resolution_y=540)
    o, d = cam.rays(1, 0)
    o, d = o[::401], d[::401]
    ground = PlaneIntersector((0, 0, 1), 0.0)
    h = field.step_for("yoshida4")
    ref = core.trace(field, o, d, step=h / 8, intersect=ground, max_steps=200000)
    res = core.trace(field, o, d, intersect=ground)
    assert np.array_equal(ref.status, res.status)
    esc = res.status == Status.ESCAPED
    assert esc.sum() > 300
    px = np.linalg.norm(res.direction[esc] - ref.direction[esc], axis=1) / cam.pixel_angle()
    assert px.max() < 0.1, px.max()
    # and the hit points (the paving) as seen from the camera: chord hits moved onto the
    # path (core.paths.dense_output); on the chords they were off by up to 0.3 px at 0.02
    hit = res.status == Status.HIT
    assert hit.sum() > 300
    dist = np.linalg.norm(ref.position[hit] - eye, axis=1)
    px_hit = np.linalg.norm(res.position[hit] - ref.position[hit], axis=1) / dist \
        / cam.pixel_angle()
    assert px_hit.max() < 0.1, px_hit.max()


@pytest.mark.parametrize("turbulence", [0.0, 2.0])
def test_rays_finished_over_the_scene_get_snells_direction_at_infinity(turbulence):
    """Rays that leave the scene's box upwards are finished there (trace(bounds=)); above
    the heat layer's waves the medium is stratified, so their direction at infinity is
    Snell's: the same as tracing them through the whole layer, where taking them as
    straight from the box would be off by ~1e-6 / angle rad (0.4 px of the demo at
    0.15 deg)."""
    prof = core.paths.profiles.heat_shimmer(turbulence_kelvin=turbulence, turbulence_scale=2.7,
                                      wind=(3.0, 0.0))
    field = core.fields.medium(prof)
    elev = np.radians(np.array([0.02, 0.05, 0.15, 0.5]))
    d = np.stack([np.zeros_like(elev), np.cos(elev), np.sin(elev)], axis=1)
    o = np.tile([0.0, 0.0, 1.0], (len(d), 1))
    box = np.array([[-10.0, -10.0, 0.0], [10.0, 10.0, 1.2]])
    ref = core.trace(field, o, d, method="yoshida4", step=0.1, max_steps=200000)
    r = core.trace(field, o, d, bounds=box)
    assert np.all(ref.status == Status.ESCAPED) and np.all(r.status == Status.ESCAPED)
    assert np.all(r.position[:, 2] < 1.3) and np.all(ref.position[:, 2] > 1.79)
    err = np.linalg.norm(r.direction - ref.direction, axis=1)
    straight = np.linalg.norm(r.momentum / np.linalg.norm(r.momentum, axis=1)[:, None]
                              - ref.direction, axis=1)
    assert err.max() < 1e-8, err
    assert straight[0] > 1e-5 and np.all(straight > 100 * err), (straight, err)
