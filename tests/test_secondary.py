"""core.render.secondary: mirrors, glass and glossy lobes, traced through the same field (issue 13).

Exact references: the law of reflection on a plane, Snell's law through a slab and a
sphere (closed forms), the Fresnel equations (normal incidence ((n-1)/(n+1))^2 and the
s/p amplitudes at any angle), the critical angle, energy never created, and in a
stratified medium the mirror symmetry of the field (a vertical mirror's reflection is
the mirror image of the ray continued through the mirror).
"""
import pickle

import numpy as np
import pytest

from symplectic_raytracing import core
from symplectic_raytracing.core.render import microfacet
from symplectic_raytracing.core.render import secondary as sec
from symplectic_raytracing.core.paths.intersect import Hits, PlaneIntersector, SphereIntersector
from symplectic_raytracing.core.render.shading import Light, Material, ShadingScene, World, shade
from symplectic_raytracing.pipeline.job import RenderJob
from symplectic_raytracing.core.paths.tracer import Tracing
from symplectic_raytracing.core.render.records import Frame, Scene, Transport

BLACK = World(color=(0, 0, 0), strength=0.0)


class Union:
    """Nearest hit of several analytic shapes; the primitive is the shape's index (so a
    ShadingScene gives each shape its own material)."""

    def __init__(self, *shapes):
        self.shapes = shapes

    def __call__(self, origins, vectors, tmax):
        best = Hits.misses(len(origins))
        for k, shape in enumerate(self.shapes):
            h = shape(origins, vectors, tmax)
            h.primitive[h.hit] = k
            best = best.nearest(h)
        return best


def scene_of(*materials, world=BLACK, lights=()):
    return ShadingScene(materials=list(materials),
                        triangle_material=np.arange(len(materials), dtype=np.int32),
                        lights=list(lights), world=world)


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def first_bounce(bounces, scene, origins, directions, intersect):
    """Camera rays traced, their hits' secondary rays spawned and traced."""
    res = bounces.trace(bounces.field, origins, directions, intersect=intersect,
                        **bounces.trace_options)
    assert np.all(res.status == core.Status.HIT)
    rays = bounces.spawn(res.position, res.direction, res.hit, scene,
                         bounces.keys(len(res)))
    return res, rays, bounces.trace_rays(rays, intersect)


MIRROR = Material(name="mirror", base_color=(1, 1, 1), metallic=1.0, roughness=0.0)
GLASS = Material(name="glass", base_color=(1, 1, 1), transmission=1.0, roughness=0.0,
                 ior=1.5)
GLOW = Material(name="glow", base_color=(0, 0, 0), emission=(1.0, 0.5, 0.25))


# --------------------------------------------------------------------- closed forms

def test_fresnel_at_normal_incidence_and_against_the_s_p_amplitudes():
    for n in (1.33, 1.5, 2.4):
        assert microfacet.fresnel_dielectric(np.array([1.0]), n)[0] == pytest.approx(
            ((n - 1) / (n + 1)) ** 2, rel=1e-12)
    theta = np.linspace(0.0, 1.5, 16)
    n = 1.5
    ci = np.cos(theta)
    ct = np.sqrt(1 - (np.sin(theta) / n) ** 2)
    rs = (ci - n * ct) / (ci + n * ct)
    rp = (n * ci - ct) / (n * ci + ct)
    np.testing.assert_allclose(microfacet.fresnel_dielectric(ci, n), (rs ** 2 + rp ** 2) / 2,
                               rtol=1e-12, atol=1e-15)
    # leaving glass: total beyond the critical angle, the same law below it
    crit = np.arcsin(1 / n)
    assert np.all(microfacet.fresnel_dielectric(np.cos([crit + 1e-6, 1.2]), 1 / n) == 1.0)
    assert microfacet.fresnel_dielectric(np.cos([crit - 0.05]), 1 / n)[0] < 1.0
    assert microfacet.fresnel_dielectric(np.array([0.7]), 1.0)[0] == 0.0   # no interface


def test_snell_and_total_internal_reflection_directions():
    theta = np.array([0.0, 0.3, 0.7, 1.2])
    d = np.stack([np.sin(theta), np.zeros(4), -np.cos(theta)], axis=1)
    up = np.tile([0.0, 0.0, 1.0], (4, 1))
    t, tir = microfacet.refract(d, up, 1.5)
    assert not tir.any()
    np.testing.assert_allclose(t[:, 0], np.sin(theta) / 1.5, atol=1e-15)   # sin law
    np.testing.assert_allclose(np.linalg.norm(t, axis=1), 1.0, atol=1e-15)
    assert np.all(t[:, 2] < 0)
    _, tir = microfacet.refract(d, up, 1 / 1.5)
    np.testing.assert_array_equal(tir, np.sin(theta) > 1 / 1.5)
    np.testing.assert_allclose(microfacet.reflect(d, up), d * [1, 1, -1], atol=1e-15)


# ------------------------------------------------------------------ mirror, flat space

def mirror_and_wall():
    """A mirror floor z = 0 and a glowing wall x = 5."""
    return Union(PlaneIntersector((0, 0, 1), 0.0, 0), PlaneIntersector((-1, 0, 0), -5.0, 1))


def test_a_mirror_plane_reflects_exactly_where_geometry_says():
    intersect = mirror_and_wall()
    bounces = sec.SecondaryRays(Tracing(core.fields.flat(), core.trace, {}), intersect)
    scene = scene_of(MIRROR, GLOW)
    res, rays, out = first_bounce(bounces, scene, [[0, 0, 1]], [unit([1, 0, -1])], intersect)
    np.testing.assert_allclose(res.position, [[1, 0, 0]], atol=1e-12)
    assert len(rays) == 1 and rays.kind[0] == 0
    np.testing.assert_allclose(rays.directions, [unit([1, 0, 1])], atol=1e-15)
    eps = core.render.shading.SHADOW_EPSILON * 2.0            # off the surface by eps (1 + |p|)
    np.testing.assert_allclose(out.position, [[5, 0, 4 + eps]], atol=1e-12)
    assert out.status[0] == core.Status.HIT and out.hit.primitive[0] == 1
    np.testing.assert_allclose(rays.weight, [[1, 1, 1]])   # white metal: F0 = 1
    colour = shade(res, scene, intersect, secondary=bounces)
    np.testing.assert_allclose(colour[0, :3], [1.0, 0.5, 0.25], rtol=1e-7)
    # a coloured metal: Schlick's Fresnel with F0 = the base colour at 45 degrees
    tinted = scene_of(Material(base_color=(0.5, 0.2, 0.9), metallic=1.0, roughness=0.0), GLOW)
    f = np.array([0.5, 0.2, 0.9]) + (1 - np.array([0.5, 0.2, 0.9])) * (1 - 2 ** -0.5) ** 5
    np.testing.assert_allclose(shade(res, tinted, intersect, secondary=bounces)[0, :3],
                               f * [1.0, 0.5, 0.25], rtol=1e-6)
    # a half-metallic one mixes its diffuse layer (lit by nothing here) with the mirror
    half = scene_of(Material(base_color=(1, 1, 1), metallic=0.5, roughness=0.0), GLOW)
    np.testing.assert_allclose(shade(res, half, intersect, secondary=bounces)[0, :3],
                               [0.5, 0.25, 0.125], rtol=1e-6)
    # max_depth 0: nothing is traced, the mirror shows nothing
    none = sec.SecondaryRays(Tracing(core.fields.flat(), core.trace, {}), intersect, Transport(max_depth=0))
    assert np.all(shade(res, scene, intersect, secondary=none)[0, :3] == 0)


def test_mirror_facing_the_sky_shows_the_world_along_the_reflection():
    sky = World(color=(0.2, 0.4, 0.6), strength=2.0)
    intersect = PlaneIntersector((0, 0, 1), 0.0)
    scene = scene_of(MIRROR, world=sky)
    bounces = sec.SecondaryRays(Tracing(core.fields.flat()), intersect)
    res = core.trace(core.fields.flat(), [[0, 0, 1]], [unit([0.3, 0.1, -1])],
                     intersect=intersect)
    np.testing.assert_allclose(shade(res, scene, intersect, secondary=bounces)[0, :3],
                               [0.4, 0.8, 1.2], rtol=1e-7)


# ----------------------------------------------------------------------------- glass

def test_glass_slab_refracts_by_snell_and_leaves_parallel():
    top = PlaneIntersector((0, 0, 1), 0.0, 0)
    bottom = PlaneIntersector((0, 0, -1), 1.0, 1)      # z = -1, outward normal -z
    intersect = Union(top, bottom)
    scene = scene_of(GLASS, GLASS)
    bounces = sec.SecondaryRays(Tracing(core.fields.flat(), core.trace, {}), intersect)
    theta = np.array([0.0, 0.4, 0.9])
    d0 = np.stack([np.sin(theta), np.zeros(3), -np.cos(theta)], axis=1)
    origins = -d0 + [0, 0, 0]                           # one unit before the entry point
    res, rays, inside = first_bounce(bounces, scene, origins, d0, intersect)
    refr = rays.kind == 1
    sin_t = np.sin(theta) / 1.5
    np.testing.assert_allclose(rays.directions[refr][:, 0], sin_t, atol=1e-15)
    r_normal = ((1.5 - 1) / 2.5) ** 2
    np.testing.assert_allclose(rays.weight[~refr][0], r_normal, rtol=1e-12)   # theta = 0
    np.testing.assert_allclose(rays.weight[refr][0], 1 - r_normal, rtol=1e-12)
    np.testing.assert_allclose(rays.weight[refr] + rays.weight[~refr], 1.0, rtol=1e-12)
    # the refracted rays reach the bottom where tan(theta_t) says, then leave parallel
    assert np.all(inside.status[refr] == core.Status.HIT)
    cos_t = np.sqrt(1 - sin_t ** 2)
    np.testing.assert_allclose(inside.position[refr][:, 0], sin_t / cos_t, atol=1e-3)
    out = bounces.spawn(inside.position[refr], inside.direction[refr], inside.hit.take(
        np.flatnonzero(refr)), scene, rays.keys[refr])
    leaving = out.kind == 1
    np.testing.assert_allclose(out.directions[leaving], d0, atol=1e-12)


def test_glass_sphere_deviates_rays_by_twice_the_refraction_angle():
    radius, n = 1.0, 1.5
    intersect = SphereIntersector((0, 0, 0), radius)
    scene = scene_of(Material(base_color=(1, 1, 1), transmission=1.0, roughness=0.0, ior=n))
    bounces = sec.SecondaryRays(Tracing(core.fields.flat(), core.trace, {}), intersect)
    b = np.array([0.0, 0.3, 0.6, 0.9])
    origins = np.stack([b, np.zeros(4), np.full(4, 5.0)], axis=1)
    d0 = np.tile([0.0, 0.0, -1.0], (4, 1))
    res, rays, inside = first_bounce(bounces, scene, origins, d0, intersect)
    refr = np.flatnonzero(rays.kind == 1)
    assert np.all(inside.status[refr] == core.Status.HIT)
    out = bounces.spawn(inside.position[refr], inside.direction[refr],
                        inside.hit.take(refr), scene, rays.keys[refr])
    leaving = out.kind == 1
    assert leaving.sum() == 4                            # no TIR for rays from outside
    theta_i = np.arcsin(b / radius)
    theta_t = np.arcsin(b / (n * radius))
    deviation = 2 * (theta_i - theta_t)
    expect = np.stack([-np.sin(deviation), np.zeros(4), -np.cos(deviation)], axis=1)
    # each crossing starts eps = SHADOW_EPSILON (1 + |p|) off the surface (2e-4 here),
    # which moves the inside chord by that much: the exit direction follows within ~eps
    eps = core.render.shading.SHADOW_EPSILON * 2.0
    np.testing.assert_allclose(out.directions[leaving], expect, atol=1.5 * eps)
    # the sphere in a white furnace: close to the sky's radiance, never above it
    furnace = scene_of(scene.materials[0], world=World(color=(1, 1, 1), strength=1.0))
    colour = shade(res, furnace, intersect, secondary=bounces)[:, :3]
    assert np.all(colour <= 1.0 + 1e-12) and np.all(colour > 0.99)


def test_total_internal_reflection_beyond_the_critical_angle():
    n = 1.5
    crit = np.arcsin(1 / n)
    sphere = SphereIntersector((0, 0, 0), 1.0)
    scene = scene_of(Material(base_color=(1, 1, 1), transmission=1.0, roughness=0.0, ior=n))
    bounces = sec.SecondaryRays(Tracing(core.fields.flat()), sphere)
    # from the centre's side inside the sphere, hitting the surface at a chosen angle
    angles = np.array([crit - 0.02, crit + 0.02, 1.2])
    p = np.tile([0.0, 0.0, 1.0], (3, 1))                  # the hit point (north pole)
    d = np.stack([np.sin(angles), np.zeros(3), np.cos(angles)], axis=1)
    hit = Hits(np.ones(3), np.zeros(3, np.int32), np.zeros(3, np.int32), np.zeros(3),
               np.zeros(3), p.copy())
    rays = bounces.spawn(p, d, hit, scene, bounces.keys(3))
    refracted = rays.parent[rays.kind == 1]
    np.testing.assert_array_equal(refracted, [0])         # only below the critical angle
    reflected = rays.kind == 0
    np.testing.assert_allclose(rays.weight[reflected][1:], 1.0)   # total
    np.testing.assert_allclose(rays.directions[reflected], d * [1, 1, -1], atol=1e-15)
    assert np.all(rays.origins[reflected, 2] < 1.0)      # offset to the side they go to
    assert np.all(rays.origins[~reflected, 2] > 1.0)


def test_energy_is_never_created():
    rng = np.random.default_rng(3)
    m = 400
    mats = [Material(base_color=rng.uniform(0, 1, 3), metallic=rng.choice([0, rng.uniform()]),
                     transmission=rng.choice([0, rng.uniform(), 1]),
                     roughness=rng.choice([0, rng.uniform()]), ior=rng.uniform(1.0, 2.5))
            for _ in range(m)]
    scene = ShadingScene(materials=mats, triangle_material=np.arange(m, dtype=np.int32),
                         world=BLACK)
    normal = unit(rng.normal(size=(m, 3)))
    d = unit(rng.normal(size=(m, 3)))
    d[np.einsum("ij,ij->i", d, normal) > 0] *= -1          # half enter, half leave
    d[::2] *= -1
    hit = Hits(np.ones(m), np.zeros(m, np.int32), np.arange(m, dtype=np.int32),
               np.zeros(m), np.zeros(m), normal)
    bounces = sec.SecondaryRays(Tracing(core.fields.flat()), None, Transport(min_weight=0.0))
    rays = bounces.spawn(np.zeros((m, 3)), d, hit, scene, bounces.keys(m))
    assert np.all(rays.weight >= 0) and np.all(rays.weight <= 1 + 1e-12)
    total = np.zeros((m, 3))
    np.add.at(total, rays.parent, rays.weight)
    metallic = np.array([x.metallic for x in mats])
    transmission = np.array([x.transmission for x in mats])
    diffuse = ((1 - metallic) * (1 - transmission))[:, None] * np.array(
        [x.base_color for x in mats])
    assert np.all(total + diffuse <= 1 + 1e-12)


# ------------------------------------------------------------------------ roughness

def test_rough_metal_samples_a_glossy_lobe_seeded_per_ray():
    floor = PlaneIntersector((0, 0, 1), 0.0)
    n = 4000
    d = np.tile(unit([1, 0, -1]), (n, 1))
    origins = np.tile([-1.0, 0.0, 1.0], (n, 1))
    res = core.trace(core.fields.flat(), origins, d, intersect=floor)
    mirror = unit([1, 0, 1])
    spreads = []
    for roughness in (0.1, 0.3, 0.6):
        scene = scene_of(Material(base_color=(1, 1, 1), metallic=1.0, roughness=roughness))
        bounces = sec.SecondaryRays(Tracing(core.fields.flat()), floor, seed=7)
        rays = bounces.spawn(res.position, res.direction, res.hit, scene, bounces.keys(n))
        assert np.all(rays.directions[:, 2] > 0)         # never below the surface
        cos = rays.directions @ mirror
        spreads.append(np.degrees(np.arccos(np.clip(np.median(cos), -1, 1))))
        mean = unit((rays.weight[:, :1] * rays.directions).mean(axis=0))
        assert np.degrees(np.arccos(mean @ mirror)) < 2 + 40 * roughness ** 2
        again = bounces.spawn(res.position, res.direction, res.hit, scene, bounces.keys(n))
        np.testing.assert_array_equal(again.directions, rays.directions)   # seeded
        other = sec.SecondaryRays(Tracing(core.fields.flat()), floor, seed=8)
        assert not np.array_equal(other.spawn(res.position, res.direction, res.hit, scene,
                                              other.keys(n)).directions, rays.directions)
    assert spreads[0] < spreads[1] < spreads[2]            # wider lobes for rougher metal
    # the random streams belong to the ray's index in the image, not to the slice
    keys = bounces.keys(n)
    np.testing.assert_array_equal(np.concatenate([bounces.keys(1000), bounces.keys(
        n - 1000, first=1000)]), keys)


# ----------------------------------------------------- unused: exactly today's colours

def test_metallic_0_transmission_0_gives_exactly_todays_colours():
    ground = PlaneIntersector((0, 0, 1), 0.0, 0)
    ball = SphereIntersector((0, 0, 1), 0.5, 1)
    intersect = Union(ground, ball)
    tex = np.random.default_rng(0).uniform(0, 1, (4, 4, 4)).astype(np.float32)
    lights = [Light(kind="POINT", position=(2, -1, 3), power=500.0),
              Light(kind="SUN", direction=(0.3, 0.2, -1), power=2.0)]
    world = World(color=(0.1, 0.2, 0.3))
    plain = [Material(base_color=(0.7, 0.6, 0.5), emission=(0.1, 0, 0)),
             Material(texture=tex, roughness=0.2, ior=1.33)]
    rng = np.random.default_rng(1)
    d = unit(np.c_[rng.uniform(-0.5, 0.5, (300, 2)), -np.ones(300)])
    res = core.trace(core.fields.flat(), np.tile([0.0, 0.0, 4.0], (300, 1)), d,
                     intersect=intersect)
    assert set(np.unique(res.hit.primitive)) == {0, 1}
    today = shade(res, scene_of(*plain, world=world, lights=lights), intersect)
    bounces = sec.SecondaryRays(Tracing(core.fields.flat()), intersect)
    same = shade(res, scene_of(*plain, world=world, lights=lights), intersect,
                 secondary=bounces)
    np.testing.assert_array_equal(same, today)
    # the secondary path itself (one material specular) leaves the others' pixels alone
    mixed = scene_of(plain[0], Material(base_color=(1, 1, 1), metallic=1.0, roughness=0.0),
                     world=world, lights=lights)
    out = shade(res, mixed, intersect, secondary=bounces)
    ground_rows = res.hit.primitive == 0
    np.testing.assert_array_equal(out[ground_rows], today[ground_rows])
    assert not np.allclose(out[~ground_rows], today[~ground_rows])


def test_bad_material_and_settings_are_refused_with_a_message():
    for kwargs, text in [({"metallic": 1.5}, "metallic"), ({"roughness": -0.1}, "roughness"),
                         ({"transmission": "a"}, "transmission"), ({"ior": 0.0}, "ior"),
                         ({"ior": np.nan}, "ior")]:
        with pytest.raises(ValueError, match=text):
            Material(**kwargs)
    for make, text in [(lambda: Transport(max_depth=-1), "max_depth"),
                       (lambda: Transport(max_depth=2.5), "max_depth"),
                       (lambda: sec.SecondaryRays(Tracing(core.fields.flat()), seed=0.5), "seed"),
                       (lambda: Transport(min_weight=1.0), "min_weight"),
                       (lambda: Tracing(core.fields.flat(), trace=3), "trace"),
                       (lambda: sec.SecondaryRays(Tracing(core.fields.flat()), 3), "intersect")]:
        with pytest.raises(ValueError, match=text):
            make()


# ------------------------------------------------------- curved space: lensed mirrors

def test_a_mirror_in_a_stratified_medium_reflects_a_bent_ray():
    """n = 1 + g z is symmetric under x -> -x, so the reflection in the mirror x = 0 is
    the mirror image of the camera ray continued through it: traced the same way."""
    g = 0.01
    field = core.fields.medium(core.paths.profiles.expression("1 + g*z", g=g))
    wall = 6.0
    mirror = PlaneIntersector((1, 0, 0), 0.0, 0)
    intersect = Union(mirror, PlaneIntersector((-1, 0, 0), -wall, 1))
    options = {"step": 0.02}
    bounces = sec.SecondaryRays(Tracing(field, core.trace, options), intersect)
    scene = scene_of(MIRROR, GLOW)
    camera = np.array([[3.0, 0.0, 1.0], [3.0, 0.5, 1.2]])
    d0 = unit([[-1.0, 0.0, 0.0], [-1.0, 0.1, -0.05]])
    res, rays, out = first_bounce(bounces, scene, camera, d0, intersect)
    assert np.all(out.status == core.Status.HIT) and np.all(out.hit.primitive == 1)
    through = core.trace(field, camera, d0, intersect=PlaneIntersector((1, 0, 0), -wall),
                         **options)
    image = through.position * [-1, 1, 1]
    np.testing.assert_allclose(out.position, image, atol=1e-4)   # eps off the mirror
    # and it is bent: the straight line along the reflected tangent lands lower by the
    # sagitta of a ray of curvature g / n over the reflected leg, g s^2 / (2 n)
    straight = res.position + (wall - res.position[:, :1]) / rays.directions[:, :1] \
        * rays.directions
    sag = out.position[:, 2] - straight[:, 2]
    leg = wall * np.hypot(d0[:, 0], d0[:, 1]) / np.abs(d0[:, 0])
    expect = g / (1 + g * res.position[:, 2]) * leg ** 2 / 2
    assert np.all(sag > 0.1)
    np.testing.assert_allclose(sag, expect, rtol=0.01)
    # the mirror shows the wall, not the sky a straight reflection would miss it for
    assert np.allclose(shade(res, scene, intersect, secondary=bounces)[:, :3],
                       [1.0, 0.5, 0.25])


def test_reflections_near_a_black_hole_go_through_the_orbital_plane_tracer():
    field = core.fields.schwarzschild(r_g=1.0, form="isotropic")
    mirror = PlaneIntersector((0, 1, 0), -6.0)            # the plane y = -6, facing +y
    scene = scene_of(MIRROR, world=World(color=(1, 1, 1)))
    camera = np.array([[0.0, 0.0, 12.0], [1.0, 0.0, 12.0]])
    d0 = unit([[0.0, -6.0, -12.0], [0.5, -6.0, -12.0]])
    results = {}
    for name, trace, opts in [("plane", core.paths.orbital_plane.trace_plane, {}),
                              ("general", core.trace, {"step": 0.05, "max_steps": 200000})]:
        bounces = sec.SecondaryRays(Tracing(field, trace, opts), mirror)
        res, rays, out = first_bounce(bounces, scene, camera, d0, mirror)
        assert np.all(out.status == core.Status.ESCAPED)
        results[name] = (res, rays, out)
    (rp, sp, op), (rg, sg, og) = results["plane"], results["general"]
    np.testing.assert_allclose(rp.position, rg.position, atol=1e-3)
    np.testing.assert_allclose(op.direction, og.direction, atol=1e-5)   # two tracers agree
    bend = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", op.direction,
                                                  sp.directions), -1, 1)))
    assert np.all(bend > 0.3)              # lensed by far more than the tracers differ


# --------------------------------------------------------------------- the render job

def test_render_job_renders_a_mirror_and_stays_picklable():
    intersect = mirror_and_wall()
    scene = scene_of(MIRROR, GLOW)
    w = h = 4
    origins = np.tile([0.0, 0.0, 1.0], (w * h * 2, 1))
    rng = np.random.default_rng(2)
    d = unit(np.c_[np.ones(w * h * 2), rng.uniform(-0.2, 0.2, w * h * 2),
                   rng.uniform(-1.2, -0.8, w * h * 2)])
    job = RenderJob(Tracing(core.fields.flat(), None, {}), Scene(scene, intersect), Frame((origins, d), w, h, samples=2, slice_rays=8))
    job.run()
    np.testing.assert_allclose(job.image()[..., :3].reshape(-1, 3), [[1.0, 0.5, 0.25]] * 16,
                               rtol=1e-6)
    again = pickle.loads(pickle.dumps(job))
    assert again.secondary.max_depth == sec.DEFAULT_MAX_DEPTH
    one = RenderJob(Tracing(core.fields.flat(), None, {}), Scene(scene, intersect), Frame((origins, d), w, h, samples=2))
    one.run()
    np.testing.assert_array_equal(one.rgba, job.rgba)    # slicing changes nothing


def test_rays_that_cannot_start_in_the_medium_go_on_straight():
    """A mirror 3 m above the paper mirage's camera height, where its index formula has
    no real value (m < 0 above z' = 1.4; the preset bends nothing above z' = 0.5): the
    reflected rays cannot start in the field, so they are traced straight, as a diffuse
    bounce from there is, and the mirror shows the sky along its mirror direction
    (the render used to stop with "refractive index must be finite")."""
    field = core.fields.medium(core.paths.profiles.paper_mirage(camera_height=1.0))
    from symplectic_raytracing.core.render import indirect
    assert not indirect.startable(field, [[0.0, 0.0, 3.0 - 1e-6]])[0]
    sky = World(color=(0.2, 0.4, 0.6), strength=2.0)
    intersect = PlaneIntersector((0, 0, -1), -3.0)          # facing down, at z = 3
    scene = scene_of(MIRROR, world=sky)
    origins, directions = [[0.0, 0.0, 1.0]] * 3, unit([[0.3, 0.1, 1], [0, 0, 1],
                                                       [-0.2, 0.4, 1]])
    flat = core.fields.flat()
    res = core.trace(flat, origins, directions, intersect=intersect)
    bounces = sec.SecondaryRays(Tracing(field), intersect)
    rgb = shade(res, scene, intersect, secondary=bounces)[:, :3]
    # the reflection points down, into the sky-less scene below: the plane z = 3 seen
    # from its back, i.e. the world in the mirrored direction (no other geometry)
    np.testing.assert_allclose(rgb, np.tile([0.4, 0.8, 1.2], (3, 1)), rtol=1e-7)
