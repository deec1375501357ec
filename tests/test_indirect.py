"""core/render/indirect.py: diffuse bounces against closed forms, the straight criterion on
both sides, bent shadow rays against an independent geodesic integration."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from symplectic_raytracing import core
from symplectic_raytracing.core.render import indirect, shading
from symplectic_raytracing.core.paths.intersect import (PlaneIntersector, SphereIntersector,
                                                  union)
from symplectic_raytracing.core.render.secondary import SecondaryRays
from symplectic_raytracing.core.paths.tracer import Tracing
from symplectic_raytracing.core.render.records import Frame, PathState, Scene, Transport


def looking_down(n, height=0.5, tilt=0.3):
    o = np.tile([0.0, 0.0, height], (n, 1))
    d = np.tile([tilt, 0.0, -1.0], (n, 1))
    return o, d / np.linalg.norm(d, axis=1, keepdims=True)


def one_material_scene(albedo, emission=(0, 0, 0), world=None, lights=()):
    return shading.ShadingScene([shading.Material(base_color=albedo, emission=emission)],
                                np.zeros(1, np.int32), lights=list(lights),
                                world=world or shading.World(color=(0, 0, 0)))


def radiance(field, origins, directions, scene, isect, **transport):
    res = core.trace(field, origins, directions, intersect=isect)
    sec = SecondaryRays(Tracing(field), isect, Transport(**transport))
    return shading.radiance(res, scene, isect, secondary=sec,
                            path=PathState(keys=sec.keys(len(res))))


# ----------------------------------------------------------------- sampling
def test_cosine_directions_have_the_cosine_density():
    n = 200_000
    rng = np.random.default_rng(1)
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    d = indirect.cosine_directions(normals, rng.random(n), rng.random(n))
    c = np.einsum("ij,ij->i", d, normals)
    assert np.all(c >= 0) and np.allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    # density cos/pi: E[cos] = 2/3, E[cos^2] = 1/2 (closed forms), 4 standard errors
    for power, exact in ((1, 2 / 3), (2, 0.5)):
        x = c ** power
        assert abs(x.mean() - exact) < 4 * x.std() / math.sqrt(n)


# ------------------------------------------------------- against closed forms
def test_plane_under_a_uniform_world_is_albedo_times_its_radiance():
    """Every bounce ray escapes to a uniform world of radiance L: each sample is exactly
    albedo * L (no variance), the value of the old unoccluded ambient term, at any bounce
    count (rounding only)."""
    o, d = looking_down(500)
    albedo = np.array([0.5, 0.6, 0.7])
    world = shading.World(color=(1.0, 0.5, 0.25), strength=2.0)
    scene = one_material_scene(albedo, world=world)
    floor = PlaneIntersector((0, 0, 1), 0.0)
    for bounces in (0, 1, 3):
        rgb = radiance(core.fields.flat(), o, d, scene, floor, diffuse_bounces=bounces)
        np.testing.assert_allclose(rgb, np.tile(albedo * [2.0, 1.0, 0.5], (500, 1)),
                                   rtol=1e-12)


def test_plane_under_a_graded_sky_sees_the_cosine_weighted_world():
    """World radiance a + b z (z: the direction's height): a floor facing up receives
    (1/pi) int (a + b z) z dw = a + 2b/3 per unit albedo, where the old ambient term
    (the sphere's mean) gave a. 4 standard errors of the sample mean."""
    a, b, albedo = 0.4, 0.9, 0.5
    rows = 1024     # linear interpolation between rows: error (pi/1024)^2/8 b < 1e-6
    lat = ((np.arange(rows) + 0.5) / rows - 0.5) * np.pi
    tex = np.ones((rows, 8, 4), np.float32)
    tex[:, :, :3] = (a + b * np.sin(lat))[:, None, None]
    scene = one_material_scene((albedo,) * 3, world=shading.World(texture=tex))
    n = 40_000
    o, d = looking_down(n)
    rgb = radiance(core.fields.flat(), o, d, scene, PlaneIntersector((0, 0, 1), 0.0),
                   diffuse_bounces=0)[:, 0]
    exact = albedo * (a + 2 * b / 3)
    assert abs(rgb.mean() - exact) < 4 * rgb.std() / math.sqrt(n)
    assert abs(rgb.mean() - albedo * a) > 20 * rgb.std() / math.sqrt(n)   # not the old one


@pytest.mark.parametrize("bounces", [0, 1, 2, 5, 8])
def test_two_emitting_planes_sum_the_geometric_series(bounces):
    """Floor and ceiling (infinite, albedo a, emission E): every ray between them hits
    the other plane, so with k bounces a camera ray sees E (1 + a + ... + a^(k+1)):
    the hit after the last bounce adds only its emission (Cycles' counting). Exact per
    sample; branches whose throughput a^j falls to MIN_WEIGHT = 1/256 (j = 8) stop."""
    a, e = 0.5, 0.75
    isect = union(PlaneIntersector((0, 0, 1), 0.0), PlaneIntersector((0, 0, 1), 1.0, 1))
    scene = one_material_scene((a, a, a), emission=(e, e, e))
    o, d = looking_down(200)
    rgb = radiance(core.fields.flat(), o, d, scene, isect, diffuse_bounces=bounces)
    terms = min(bounces + 2, 8)        # a^8 = 1/256 is not above MIN_WEIGHT
    np.testing.assert_allclose(rgb, e * (1 - a ** terms) / (1 - a), rtol=1e-12)
    old = radiance(core.fields.flat(), o, d, scene, isect)       # None: ambient of black
    np.testing.assert_array_equal(old, e)


def test_zero_bounces_is_the_occluded_world_and_none_the_ambient_of_before():
    """Under an infinite grey roof a floor sees no sky: 0 bounces gives black (Cycles:
    the world is occluded), and so does the ambient term of ``None`` (Indirect Light
    off, occluded since issue 21). ``None`` (and no pixel angle) takes the old code
    path: bit for bit the image of SecondaryRays without bounces."""
    isect = union(PlaneIntersector((0, 0, 1), 0.0), PlaneIntersector((0, 0, 1), 1.0, 1))
    scene = one_material_scene((0.5, 0.5, 0.5), world=shading.World(color=(1, 1, 1)))
    o, d = looking_down(100)
    zero = radiance(core.fields.flat(), o, d, scene, isect, diffuse_bounces=0)
    np.testing.assert_array_equal(zero, 0.0)
    res = core.trace(core.fields.flat(), o, d, intersect=isect)
    sec = SecondaryRays(Tracing(core.fields.flat()), isect)
    assert not sec.active
    np.testing.assert_array_equal(shading.shade(res, scene, isect, secondary=sec),
                                  shading.shade(res, scene, isect))
    # Indirect Light off (issue 21): the ambient world is occluded too, by one
    # cosine-weighted ray per point, and the roof blocks every one (it was albedo * L)
    np.testing.assert_array_equal(shading.shade(res, scene, isect)[:, :3], 0.0)


def test_bounces_are_checked():
    for bad in (-1, 17, 1.5, True):
        with pytest.raises(ValueError, match="diffuse_bounces must be an integer in"):
            SecondaryRays(Tracing(core.fields.flat()), None, Transport(diffuse_bounces=bad))
    with pytest.raises(ValueError, match="pixel_angle"):
        SecondaryRays(Tracing(core.fields.flat()), pixel_angle=0.0)


# ------------------------------------------------------- deviation bounds
@pytest.mark.parametrize("form", ["kerr_schild", "isotropic"])
def test_hole_deviation_bounds_the_traced_stray(form):
    """Rays along +x from x = -30 at heights y = 10..40 r_g: where they cross the plane
    x = 30 (traced) they have strayed from their chords by less than the bound, and the
    bound (1.5 x 2 r_g L / b) is no more than 6x the stray: conservative, not vacuous."""
    field = core.fields.schwarzschild(1.0, form=form, influence_radius=1e4)
    y = np.linspace(10.0, 40.0, 7)
    o = np.stack([np.full(7, -30.0), y, np.zeros(7)], axis=1)
    d = np.tile([1.0, 0.0, 0.0], (7, 1))
    res = core.trace_plane(field, o, d, intersect=PlaneIntersector((1, 0, 0), 30.0))
    assert np.all(res.status == core.Status.HIT)
    ends = o + [60.0, 0.0, 0.0]
    stray = np.linalg.norm(res.position - ends, axis=1)
    bound = field.path_deviation(o, ends)
    assert np.all(stray < bound) and np.all(bound < 6 * stray)
    assert np.all(np.isinf(field.path_deviation(o * [1, 0.2, 1], ends * [1, 0.2, 1])))


def test_kerr_deviation_bounds_the_traced_stray():
    field = core.fields.kerr(1.0, 0.9)
    y = np.array([12.0, 20.0])
    o = np.stack([np.full(2, -30.0), y, np.zeros(2)], axis=1)
    res = core.trace(field, o, np.tile([1.0, 0.0, 0.0], (2, 1)), method="rk4",
                     intersect=PlaneIntersector((1, 0, 0), 30.0))
    ends = o + [60.0, 0.0, 0.0]
    stray = np.linalg.norm(res.position - ends, axis=1)
    assert np.all(res.status == core.Status.HIT)
    assert np.all(stray < field.path_deviation(o, ends))


def test_medium_deviation_bounds_the_traced_stray():
    """n = 1 + g z: a ray along x curves at g / n, strays by g L^2 / (2 n) to first
    order; the bound is twice that (DEVIATION_FACTOR)."""
    g = 1e-3
    field = core.fields.medium(core.paths.profiles.expression(f"1 + {g} * z"))
    o = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 2.0]])
    res = core.trace(field, o, np.tile([1.0, 0.0, 0.0], (2, 1)), step=0.05,
                     intersect=PlaneIntersector((1, 0, 0), 20.0))
    ends = o + [20.0, 0.0, 0.0]
    stray = np.linalg.norm(res.position - ends, axis=1)
    bound = field.path_deviation(o, ends)
    np.testing.assert_allclose(stray, g * 400 / (2 * (1 + g * o[:, 2])), rtol=0.01)
    np.testing.assert_allclose(bound, 2 * g / (1 + g * o[:, 2]) * 400 / 2, rtol=1e-9)
    assert np.all(core.fields.flat().path_deviation(o, ends) == 0)


# ------------------------------------------------------- the criterion, both sides
def lit_floor_scene():
    light = shading.Light("POINT", position=(0.3, 0.2, 2.0), power=500.0, radius=0.1)
    box = SphereIntersector((0.0, 0.0, 0.8), 0.3, geometry=1)
    isect = union(PlaneIntersector((0, 0, 1), 0.0), box)
    scene = one_material_scene((0.8, 0.8, 0.8), lights=[light],
                               world=shading.World(color=(0.1, 0.1, 0.1)))
    return scene, isect


def test_straight_side_far_hole_gives_todays_shadows_bit_for_bit():
    """A hole of r_g = 1e-6 a kilometre away bends the shadow segments of a lit floor
    by < 1e-11, far below the pixel footprint (1e-3 rad x 2 m): they stay straight
    (none is traced) and the image is today's, bit for bit."""
    scene, isect = lit_floor_scene()
    field = core.fields.schwarzschild(1e-6, center=(1000.0, 0, 0))
    n = 2000
    rng = np.random.default_rng(3)
    o = np.tile([0.0, -2.0, 1.5], (n, 1))
    d = np.stack([rng.uniform(-0.4, 0.4, n), np.ones(n), rng.uniform(-1.2, -0.5, n)], 1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    res = core.trace_plane(field, o, d, intersect=isect)
    plain = SecondaryRays(Tracing(field, core.trace_plane), isect)
    bent = SecondaryRays(Tracing(field, core.trace_plane), isect, pixel_angle=1e-3)
    assert bent.active and not plain.active
    keys = plain.keys(n)
    a = shading.shade(res, scene, isect, secondary=plain, keys=keys)
    b = shading.shade(res, scene, isect, secondary=bent, keys=keys)
    np.testing.assert_array_equal(a, b)
    assert 0.1 < np.mean(a[:, 0] < 0.2) < 0.9         # the sphere's shadow is there
    hits = np.flatnonzero(res.status == core.Status.HIT)
    pts = res.position[hits]
    router = indirect.BentShadows(field, core.trace_plane, {}, isect,
                                  1e-3 * res.path_length[hits])
    vec = scene.lights[0].position - pts
    router(np.arange(len(pts)), pts + 1e-4 * np.array([0, 0, 1.0]), vec,
           np.full(len(pts), 1 - 1e-4))
    assert router.traced == 0


def reference_path(field, x, d, r_g, length):
    """(M,3) points of the null geodesic leaving the static observer at ``x`` along the
    local unit direction ``d`` (Kerr-Schild: scene radius = areal r), up to scene path
    length ``length``, from Binet's equation u'' = -u + 1.5 r_g u^2 (scipy, rtol 1e-11):
    an integration independent of the tracers."""
    r0 = np.linalg.norm(x)
    e1 = x / r0
    tang = d - (d @ e1) * e1
    e2 = tang / np.linalg.norm(tang)
    sin_psi = np.linalg.norm(tang)
    b = r0 * sin_psi / math.sqrt(1 - r_g / r0)
    u0 = 1 / r0
    w0 = math.sqrt(max(1 / b ** 2 - u0 ** 2 + r_g * u0 ** 3, 0.0))
    w0 = w0 if d @ e1 < 0 else -w0           # moving in: u grows with phi

    def rhs(phi, y):
        return [y[1], -y[0] + 1.5 * r_g * y[0] ** 2]

    def fell(phi, y):
        return y[0] - 1 / r_g
    fell.terminal = True

    def gone(phi, y):
        return y[0] - 1 / (5 * length)
    gone.terminal = True
    sol = solve_ivp(rhs, (0, 4 * math.pi), [u0, w0], events=(fell, gone), rtol=1e-11,
                    atol=1e-13, dense_output=True, max_step=1e-2)
    phi = np.linspace(0, sol.t[-1], 20001)
    r = 1 / sol.sol(phi)[0]
    pts = r[:, None] * (np.cos(phi)[:, None] * e1 + np.sin(phi)[:, None] * e2)
    s = np.concatenate([[0], np.cumsum(np.linalg.norm(np.diff(pts, axis=0), axis=1))])
    keep = s <= length
    return pts[keep], bool(sol.status == 1 and len(sol.t_events[0]) and s[-1] <= length)


def test_bent_side_near_a_hole_matches_the_geodesic():
    """Shading points at x = -8, heights -4..12 r_g, a point light at (8, 4, 0) beyond a
    hole of r_g = 1, a ball of radius 0.5 at (5, 1.5, 0) off every chord: straight
    shadow rays see the light from everywhere; the bent ones are blocked exactly where
    the geodesic along the chord (an independent Binet integration) meets the ball
    before reaching the light's distance, or falls into the hole. Points whose geodesic
    passes within 0.02 of the ball's surface are left out (the tracer's chords and the
    reference's polyline differ by ~1e-3 there)."""
    r_g = 1.0
    field = core.fields.schwarzschild(r_g)
    ball = SphereIntersector((5.0, 1.5, 0.0), 0.5, geometry=0)
    heights = np.linspace(-4.0, 12.0, 81)
    x = np.stack([np.full(len(heights), -8.0), heights, np.zeros(len(heights))], axis=1)
    vec = np.array([8.0, 4.0, 0.0]) - x
    router = indirect.BentShadows(field, core.trace_plane, {}, ball, np.full(len(x), 1e-3))
    got = router(np.arange(len(x)), x, vec, np.ones(len(x)))
    assert router.traced == len(x)           # inf bound within 10 r_g: all traced
    assert not (np.asarray(ball(x, vec, np.ones(len(x))).geometry) >= 0).any()
    gap, captured = [], []
    for xi, vi in zip(x, vec):
        length = np.linalg.norm(vi)
        pts, fell = reference_path(field, xi, vi / length, r_g, length)
        gap.append(np.min(np.linalg.norm(pts - ball.center, axis=1)) - ball.radius)
        captured.append(fell)
    gap, captured = np.array(gap), np.array(captured)
    expect = captured | (gap < 0)
    sure = captured | (np.abs(gap) > 0.02)
    assert sure.sum() >= 75
    assert captured.sum() >= 5 and (~captured & (gap < 0) & sure).sum() >= 5
    assert (~expect[sure]).sum() >= 30
    np.testing.assert_array_equal(got[sure], expect[sure])


def test_sun_aim_leaves_towards_the_sun():
    """A fixed-point and a secant step on the start direction: the path's direction at
    infinity comes within 5 % of the uncorrected deflection of the sun's direction
    (0.1 % to 4.5 % for deflections of 0.1 to 0.5 rad; one fixed-point step alone leaves 10-30 %)."""
    field = core.fields.schwarzschild(1.0)
    x = np.array([[-6.0, 5.0, 0.0], [-6.0, 8.0, 0.0], [-3.0, 12.0, 1.0]])
    sun = np.tile([1.0, 0.0, 0.0], (3, 1))
    router = indirect.BentShadows(field, core.trace_plane, {}, None, np.ones(3))
    aimed, captured = router.aim_at_infinity(x, sun)
    assert not captured.any()
    before = core.trace_plane(field, x, sun).direction
    after = core.trace_plane(field, x, aimed).direction
    err0 = np.arccos(np.clip(np.einsum("ij,ij->i", before, sun), -1, 1))
    err1 = np.arccos(np.clip(np.einsum("ij,ij->i", after, sun), -1, 1))
    assert np.all(err0 > 0.1) and np.all(err1 < 0.05 * err0)


def test_rays_start_only_where_an_observer_can_stand():
    """Bent segments need a static observer at their start: n > 0 in a medium, outside
    the horizon of a hole (here off the origin, in both forms); the rest stay straight."""
    medium = core.fields.medium(core.paths.profiles.expression("1 + z"))
    pts = np.array([[0.0, 0.0, -2.0], [0.0, 0.0, 0.5]])
    np.testing.assert_array_equal(indirect.startable(medium, pts), [False, True])
    for form in ("kerr_schild", "isotropic"):
        hole = core.fields.schwarzschild(1.0, form=form, center=(10.0, 0.0, 0.0))
        pts = np.array([[10.1, 0.0, 0.0], [0.0, 0.0, 0.0], [13.0, 0.0, 0.0]])
        np.testing.assert_array_equal(indirect.startable(hole, pts), [False, True, True])


def test_bounces_are_the_same_however_the_image_is_sliced():
    """Bounce directions come from each image ray's own stream: a job traced in slices
    of 5 rays gives the image of one slice, bit for bit, with bounces and bent shadows
    (a hole beside the floor)."""
    from symplectic_raytracing.core.render.camera import CameraModel
    from symplectic_raytracing.pipeline.job import RenderJob
    m = np.eye(4)
    m[2, 3] = 1.0
    cam = CameraModel(matrix_world=m, resolution_x=8, resolution_y=6)
    origins, directions = cam.rays(2, seed=0)
    scene, isect = lit_floor_scene()
    field = core.fields.schwarzschild(0.05, center=(0.6, 0.0, 0.4))
    images = []
    for slice_rays in (None, 5):
        job = RenderJob(Tracing(field, core.trace_plane, {}), Scene(scene, isect), Frame((origins, directions), 8, 6, samples=2, pixel_angle=cam.pixel_angle(), slice_rays=slice_rays), Transport(diffuse_bounces=1))
        job.run()
        images.append(job.image())
    assert job.secondary.active and job.total > 1
    np.testing.assert_array_equal(images[0], images[1])


@pytest.mark.parametrize("field", [core.fields.flat(), core.fields.schwarzschild(1.0),
                                   core.fields.schwarzschild(1.0, form="isotropic"),
                                   core.fields.kerr(1.0, 0.5),
                                   core.fields.medium(core.paths.profiles.expression("1 + 0.01*z"))],
                         ids=lambda f: f.name)
def test_every_field_bounds_its_deviation(field):
    """path_deviation: one non-negative number (or inf) per segment, 0 for a point."""
    a = np.array([[20.0, 0.0, 1.0], [30.0, 5.0, 1.0], [2.0, 0.0, 1.0]])
    b = a + [[0.0, 10.0, 0.0], [0.0, 0.0, 0.0], [1.0, 1.0, 0.0]]
    dev = field.path_deviation(a, b)
    assert dev.shape == (3,) and np.all(dev >= 0) and dev[1] == 0


# ------------------------------------------- bounces with the other ray features
def test_a_bounce_to_the_sky_chains_the_frequency_shifts():
    """A white floor far from a hole (50 r_g, facing away from it) under a uniform world,
    Indirect Light on, Frequency Shift on: the bounce ray's sky is shifted for the floor
    (1/sqrt(1 - r_g/r_f)) and the floor's light for the camera (static emitter), so the
    pixel is albedo L (1/sqrt(1 - r_g/r_o))^3: the sky's own shift at the camera (flat
    spectrum: I_nu scales as g^3), to rounding."""
    from symplectic_raytracing.pipeline.job import RenderJob
    r_g, x_f = 1.0, 50.0
    field = core.fields.schwarzschild(r_g, form="kerr_schild")
    n = 64
    o = np.tile([x_f + 3.0, 0.0, 0.0], (n, 1))           # camera outside the floor
    rng = np.random.default_rng(2)
    d = np.column_stack([-np.ones(n), 0.05 * rng.standard_normal((n, 2))])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    floor = PlaneIntersector((1.0, 0.0, 0.0), x_f)          # faces +x: away from the hole
    scene = one_material_scene((0.5, 0.5, 0.5),
                               world=shading.World(color=(1.0, 1.0, 1.0), strength=1.0))
    job = RenderJob(Tracing(field, None, {}), Scene(scene, floor), Frame((o, d), n, 1, samples=1, pixel_angle=1e-3), Transport(diffuse_bounces=1, frequency_shift=True))
    job.run()
    rgb = job.image()[0, :, :3]
    expected = 0.5 * (1.0 / math.sqrt(1.0 - r_g / (x_f + 3.0))) ** 3
    np.testing.assert_allclose(rgb, expected, rtol=1e-5)   # float32 image


def test_a_bounce_ray_sees_only_what_diffuse_rays_may_see():
    """A roof hidden from diffuse rays (Ray Visibility > Diffuse off) lets a floor's
    bounce rays reach the uniform world: the floor shows albedo * L, as with no roof,
    while with the roof visible the floor is black (0 bounces: the occluded world)."""
    from symplectic_raytracing.core.paths.intersect import RayIntersectors, RayVisibility
    from symplectic_raytracing.pipeline.job import RenderJob
    o, d = looking_down(40, height=0.5, tilt=0.0)
    floor = PlaneIntersector((0, 0, 1), 0.0, geometry=0)
    roof = PlaneIntersector((0, 0, 1), 2.0, geometry=1)
    both = union(floor, roof)
    scene = one_material_scene((0.5, 0.5, 0.5),
                               world=shading.World(color=(1.0, 1.0, 1.0), strength=1.0))
    flat = core.fields.flat()
    seen = {}
    for hidden in (False, True):
        vis = RayVisibility(camera=[True, True], diffuse=[True, not hidden],
                            glossy=[True, True], transmission=[True, True],
                            shadow=[True, True])
        rays = RayIntersectors.build(both, vis)
        job = RenderJob(Tracing(flat, None, {}), Scene(scene, both, views=rays, shadow=rays.shadow), Frame((o, d), 40, 1, samples=1, pixel_angle=1e-3), Transport(diffuse_bounces=0))
        job.run()
        seen[hidden] = job.image()[0, :, :3]
    np.testing.assert_array_equal(seen[False], 0.0)
    np.testing.assert_allclose(seen[True], 0.5, rtol=1e-6)


@pytest.mark.parametrize("roughness,straight", [(0.8, True), (0.0, False)])
def test_the_specular_layers_reflection_is_straight_where_its_lobe_hides_the_bend(
        roughness, straight):
    """A coated floor in a weakly stratified medium (n = 1 + 1e-4 z), Specular
    Reflections on: at roughness 0.8 the layer's rays sample a lobe 0.64 rad wide, and
    the medium bends them less than alpha L / sqrt(S 64), so none is traced (the
    tracer sees no layer ray; a diffuse bounce is absent here); at roughness 0 the
    mirror direction's stray exceeds the pixel footprint and every one is traced."""
    field = core.fields.medium(core.paths.profiles.expression("1 + 0.0001 * z"))
    mat = shading.Material(base_color=(0.5, 0.5, 0.5), roughness=roughness,
                           specular_ior_level=0.5)
    scene = shading.ShadingScene([mat], np.zeros(1, np.int32),
                                 world=shading.World(color=(1.0, 1.0, 1.0)))
    isect = PlaneIntersector((0, 0, 1), 0.0)
    n = 400
    o = np.tile([0.0, -2.0, 1.0], (n, 1))
    d = np.stack([np.linspace(-0.3, 0.3, n), np.ones(n), np.full(n, -0.3)], 1)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    res = core.trace(field, o, d, intersect=isect)
    calls = []

    def counting_trace(f, origins, directions, **options):
        calls.append(len(origins))
        return core.trace(f, origins, directions, **options)
    sec = SecondaryRays(Tracing(field, counting_trace), isect, Transport(coat_reflections=True), pixel_angle=1e-4, bounds=np.array([[-50.0, -50.0, -1.0], [50.0, 50.0, 30.0]]))
    rgb = shading.shade(res, scene, isect, secondary=sec, keys=sec.keys(n))[:, :3]
    assert np.all(np.isfinite(rgb)) and rgb.mean() > 0.3
    if straight:
        assert sum(calls) == 0
    else:
        assert sum(calls) > n / 2           # view cosine 0.29: the roulette picks most
