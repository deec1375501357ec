"""core/render/relativity.py: emitter geometries and frequency shifts at every generation of rays,
moving emitters (issue 12). No bpy; the Blender side is in tests/test_engine.py."""
import math

import numpy as np
import pytest

from symplectic_raytracing import core
from symplectic_raytracing.core.render import disk as cd
from symplectic_raytracing.core.paths.intersect import PlaneIntersector, TriangleIntersector, union
from symplectic_raytracing.core.paths.orbital_plane import trace_plane
from symplectic_raytracing.core.render.relativity import Relativity, RigidMotion, doppler
from symplectic_raytracing.core.render.shading import (SHADOW_EPSILON, Material, ShadingScene, World,
                                                 radiance, shade, shift_colour)
from symplectic_raytracing.pipeline.job import RenderJob
from symplectic_raytracing.core.paths.tracer import Tracing
from symplectic_raytracing.core.render.records import Frame, PathState, Scene, Transport

DISK_ID = 5
MIRROR_Z = 8.0


def _fan(origin, target, w, h, fov):
    """Unit pinhole directions (w*h, 3) from ``origin`` centred on ``target``."""
    fwd = np.subtract(target, origin, dtype=float)
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, fwd)
    t = math.tan(0.5 * fov)
    xs = ((np.arange(w) + 0.5) / w * 2 - 1) * t
    ys = ((np.arange(h) + 0.5) / h * 2 - 1) * t * h / w
    x, y = np.meshgrid(xs, ys)
    d = (fwd + x[..., None] * right + y[..., None] * up).reshape(-1, 3)
    return d / np.linalg.norm(d, axis=1)[:, None]


def _mirror_scene(metallic=1.0):
    """A horizontal square at z = 8 facing down onto a disk (3-10 r_g) of a hole with
    r_g = 1; the camera at r ~ 25 below the mirror's edge looks up at it. The mirror is
    white metal of roughness 0: its reflection weight is Schlick(F0 = 1) = 1 exactly."""
    field = core.fields.schwarzschild(1.0)
    disk = cd.AccretionDisk(1.0, outer=10.0, peak_temperature=8000.0)
    s = 14.0
    tri = np.array([[[-s, -s, MIRROR_Z], [s, -s, MIRROR_Z], [s, s, MIRROR_Z]],
                    [[-s, -s, MIRROR_Z], [s, s, MIRROR_Z], [-s, s, MIRROR_Z]]])
    mirror = TriangleIntersector(tri, geometry=[0, 0])
    scene = union(mirror, disk.intersector(DISK_ID))
    mat = Material(name="Mirror", base_color=(1, 1, 1), metallic=metallic, roughness=0.0)
    shading = ShadingScene(materials=[mat], triangle_material=[0, 0],
                           world=World(color=(1.0, 1.0, 1.0)),
                           triangle_normals=np.array([[0, 0, 1.0], [0, 0, 1.0]]))
    bounds = np.array([[-s, -s, -1.0], [s, s, MIRROR_Z + 1]])
    origin = np.array([0.0, -24.0, 2.0])
    return field, disk, scene, shading, bounds, origin


def _mirror_job(shift, w=32, h=24):
    field, disk, scene, shading, bounds, origin = _mirror_scene()
    d = _fan(origin, (0.0, -2.0, MIRROR_Z), w, h, math.radians(70))
    o = np.broadcast_to(origin, d.shape).copy()
    job = RenderJob(Tracing(field, trace_plane, {"bounds": bounds}), Scene(shading, scene, shadow=scene, disk=disk, disk_geometry=DISK_ID), Frame((o, d), w, h, samples=1), Transport(frequency_shift=shift))
    job.run()
    return job, field, disk, scene, bounds, o, d


def _reflected(field, scene, bounds, o, d):
    """The camera rays and, computed here by hand, their mirror images: rays that hit the
    mirror are reflected about its normal (z -> -z) from the hit point, offset towards the
    camera by the shading's SHADOW_EPSILON, and traced with the same tracer."""
    cam = trace_plane(field, o, d, intersect=scene, bounds=bounds)
    on_mirror = (cam.status == core.Status.HIT) & (cam.hit.geometry == 0)
    q = cam.position[on_mirror]
    dr = cam.direction[on_mirror] / np.linalg.norm(cam.direction[on_mirror], axis=1)[:, None]
    dr[:, 2] *= -1.0
    eps = SHADOW_EPSILON * (1.0 + np.max(np.abs(q), axis=1))
    start = q - eps[:, None] * np.array([0.0, 0.0, 1.0])
    sec = trace_plane(field, start, dr, intersect=scene, bounds=bounds)
    return cam, on_mirror, start, dr, sec


@pytest.mark.parametrize("shift", [False, True])
def test_a_mirror_facing_the_disk_shows_the_disks_emission(shift):
    """Pixels whose mirror image ends on the disk show the disk's light at the mirrored
    hit: Frequency Shift off, its emission at g = 1; on, its blackbody at g of the gas
    seen from the static mirror (AccretionDisk.frequency_shift with the mirror points as
    observers), then shifted to the camera as the mirror's own light
    (sqrt(1 - r_g/r_m)/sqrt(1 - r_g/r_o), field.frequency_shift). Tolerance: the image is
    float32 (relative 1e-6); the reference is computed in float64 from the same traces."""
    job, field, disk, scene, bounds, o, d = _mirror_job(shift)
    cam, on_mirror, start, dr, sec = _reflected(field, scene, bounds, o, d)
    to_disk = (sec.status == core.Status.HIT) & (sec.hit.geometry == DISK_ID)
    assert to_disk.sum() > 20                                     # the disk is in the mirror
    q = sec.position[to_disk]
    if shift:
        g_m = disk.frequency_shift(q, sec.momentum[to_disk], field, start[to_disk])
        light = disk.emission(disk.areal_radius(q), g_m, disk.azimuth(q))
        g_c = field.frequency_shift(o, cam)[on_mirror][to_disk]
        light = shift_colour(light, g_c)
    else:
        light = disk.emission(disk.areal_radius(q), np.ones(len(q)), disk.azimuth(q))
    pixels = job.rgba[np.flatnonzero(on_mirror)[to_disk], :3]
    assert np.all(light.sum(axis=1) > 0)
    np.testing.assert_allclose(pixels, light, rtol=1e-6, atol=1e-9)


def test_the_sky_in_a_static_mirror_is_shifted_by_the_chain_of_static_observers():
    """A white sky seen in the white mirror at areal radius r_m by the static camera at
    r_o: at the mirror it is blueshifted by 1/sqrt(1 - r_g/r_m) (radiance of the reflected
    rays, float64, 1e-12: the g^3 of a flat spectrum), and the camera sees the mirror's
    light shifted by sqrt(1 - r_g/r_m)/sqrt(1 - r_g/r_o): in all (1/sqrt(1 - r_g/r_o))^3,
    the sky's own shift (float32 image: 1e-6) - not the (sqrt(1 - r_g/r_m)/
    sqrt(1 - r_g/r_o))^3 the mirror would show unshifted at its own point."""
    job, field, disk, scene, bounds, o, d = _mirror_job(True)
    cam, on_mirror, start, dr, sec = _reflected(field, scene, bounds, o, d)
    sky = sec.status == core.Status.ESCAPED
    assert sky.sum() > 20
    r_m = np.linalg.norm(cam.position[on_mirror], axis=1)    # the camera ray's hit
    r_s = np.linalg.norm(start, axis=1)                       # the reflected ray's start
    r_o = np.linalg.norm(o[0])
    at_mirror = radiance(sec, job.shading_scene,
                         path=PathState(depth=1, origins=start, directions=dr))
    np.testing.assert_allclose(at_mirror[sky], (1.0 / np.sqrt(1 - 1.0 / r_s[sky])[:, None])
                               ** 3 * np.ones(3), rtol=1e-12)
    chain = (1.0 / np.sqrt(1 - 1.0 / r_s)) * (np.sqrt(1 - 1.0 / r_m) / np.sqrt(1 - 1.0 / r_o))
    pixels = job.rgba[np.flatnonzero(on_mirror)[sky], :3]
    np.testing.assert_allclose(pixels, (chain[sky] ** 3)[:, None] * np.ones(3), rtol=1e-6)
    # r_s - r_m is the SHADOW_EPSILON offset, 1e-4 (1 + |q|) ~ 3e-3: the lapses differ by
    # r_g (r_s - r_m) / (2 r^2) ~ 1e-5 relative, 3e-5 cubed
    np.testing.assert_allclose(pixels, (1 - 1.0 / r_o) ** -1.5, rtol=1e-4)
    wrong = (np.sqrt(1 - 1.0 / r_m[sky]) / np.sqrt(1 - 1.0 / r_o)) ** 3
    assert np.all(np.abs(pixels[:, 0] / wrong - 1) > 0.05)


def _before(job, origins, directions):
    """The job's camera rays shaded the way pipeline/job.py did before the emitter hook:
    disk hits flipped to ESCAPED for shade(), the whole colour shifted by
    field.frequency_shift, then the disk's rays painted with its light."""
    res = job.trace(job.field, origins, directions, intersect=job.intersect,
                    **job.trace_options)
    keys = job.secondary.keys(len(res), first=0)
    on = (res.status == core.Status.HIT) & (res.hit.geometry == job.disk_geometry)
    if job.disk is None:
        on[:] = False
    res.status[on] = core.Status.ESCAPED
    scene = ShadingScene(**{k: getattr(job.shading_scene, k) for k in (
        "materials", "triangle_material", "triangle_uv", "lights", "world",
        "triangle_normals")})
    colour = np.asarray(shade(res, scene, job.shadow_intersect, secondary=job.secondary,
                              keys=keys), np.float32)
    res.status[on] = core.Status.HIT
    if job.frequency_shift:
        g = job.field.frequency_shift(origins, res)
        colour[:, :3] = shift_colour(colour[:, :3], g)
    if job.disk is None:
        return colour
    q = res.position[on]
    if job.disk_shift:
        g = job.disk.frequency_shift(q, res.momentum[on], job.field, origins[on])
        g = np.where(np.isfinite(g), g, 0.0)
    else:
        g = np.ones(len(q))
    colour[on, :3] = job.disk.emission(job.disk.areal_radius(q), g, job.disk.azimuth(q))
    return colour


@pytest.mark.parametrize("shift", [False, True])
def test_a_disk_scene_without_mirrors_renders_as_before_bit_for_bit(shift):
    """A diffuse (grey) version of the mirror scene with the disk: the image through the
    emitter hook equals the old job's algorithm (_before) exactly, Frequency Shift on and
    off."""
    field, disk, scene, _shading, bounds, origin = _mirror_scene()
    shading = ShadingScene(materials=[Material(name="Grey", base_color=(0.4, 0.5, 0.6))],
                           triangle_material=[0, 0], world=World(color=(0.2, 0.3, 0.9)))
    w, h = 20, 14
    d = _fan(origin, (0.0, 0.0, 0.0), w, h, math.radians(80))
    o = np.broadcast_to(origin, d.shape).copy()
    job = RenderJob(Tracing(field, trace_plane, {"bounds": bounds}), Scene(shading, scene, shadow=scene, disk=disk, disk_geometry=DISK_ID), Frame((o, d), w, h, samples=1), Transport(frequency_shift=shift))
    job.run()
    before = _before(job, o, d)
    assert np.sum(job.rgba[:, 0] != job.rgba[0, 0]) > 10
    assert np.array_equal(job.rgba, before)


def test_frequency_shift_without_disk_or_mirrors_renders_as_before_bit_for_bit():
    """Frequency Shift on, a diffuse scene lit by a point lamp, no disk: the job (which now
    builds a Relativity) equals the old algorithm (shade, then field.frequency_shift)
    exactly."""
    field, _disk, _scene, _shading, bounds, origin = _mirror_scene()
    floor = union(PlaneIntersector((0, 0, 1), -1.0, geometry=0))
    shading = ShadingScene(materials=[Material(name="Grey", base_color=(0.4, 0.5, 0.6))],
                           triangle_material=[0], world=World(color=(0.2, 0.3, 0.9)),
                           lights=[core.render.shading.Light(position=(0.0, -10.0, 6.0))])
    w, h = 16, 12
    d = _fan(origin, (0.0, 0.0, -1.0), w, h, math.radians(80))
    o = np.broadcast_to(origin, d.shape).copy()
    job = RenderJob(Tracing(field, trace_plane, {"bounds": bounds}), Scene(shading, floor), Frame((o, d), w, h, samples=1), Transport(frequency_shift=True))
    assert job.relativity is not None
    job.run()
    assert job.status_counts[core.Status.HIT] > 50 and job.status_counts[core.Status.ESCAPED] > 0
    assert np.array_equal(job.rgba, _before(job, o, d))


def test_the_disk_casts_shadows_on_the_scene():
    """The disk is opaque: a floor point under the annulus lit by a sun straight above is
    in the disk's shadow (only the ambient world light), one beyond its outer edge is lit
    (ambient + albedo S / pi)."""
    disk = cd.AccretionDisk(1.0, outer=10.0)
    floor = PlaneIntersector((0, 0, 1), -2.0, geometry=0)
    scene = ShadingScene(materials=[Material(base_color=(1, 1, 1))], triangle_material=[0],
                         world=World(color=(0.1, 0.1, 0.1)),
                         lights=[core.render.shading.Light(kind="SUN", direction=(0, 0, -1),
                                                    power=math.pi)])
    pts = np.array([[6.0, 0.0, 0.5], [15.0, 0.0, 0.5]])
    down = np.array([[0.0, 0.0, -1.0]] * 2)
    hits = floor(pts, down, np.full(2, 10.0))
    both = union(floor, disk.intersector(DISK_ID))
    rgb = core.render.shading.shade_hits(pts + 2.5 * down, down, hits, scene, both)
    np.testing.assert_allclose(rgb, [[0.1] * 3, [1.1] * 3], rtol=1e-12)


# ---------------------------------------------------------------- moving emitters

C = 10.0     # an artistic light speed (scene units per second)


def _moving(velocity, geometries=1, moving=0):
    off = np.zeros((geometries, 3))
    off[moving] = velocity
    return RigidMotion(np.zeros((geometries, 3, 3)), off, C)


def _plane_hits(field, origin, d, x=5.0, **options):
    """Rays from ``origin`` along ``d`` to the plane x = ``x`` (geometry 0)."""
    o = np.broadcast_to(origin, d.shape).copy()
    res = core.trace(field, o, d, intersect=PlaneIntersector((1, 0, 0), x), **options)
    assert np.all(res.status == core.Status.HIT)
    return o, res


def test_special_relativistic_doppler_of_a_moving_surface_in_flat_space():
    """Flat space, a plane moving with beta = 0.6 in a skew direction: the camera sees
    g = 1/(gamma (1 - beta cos theta)), theta between the velocity and the light's path
    from the surface to the camera (-d): the closed form, to 1e-10 (double rounding)."""
    rng = np.random.default_rng(4)
    d = np.column_stack([np.ones(40), rng.uniform(-1, 1, 40), rng.uniform(-1, 1, 40)])
    d /= np.linalg.norm(d, axis=1)[:, None]
    o, res = _plane_hits(core.fields.flat(), np.zeros(3), d, method="strang")
    v_hat = np.array([-0.48, 0.6, 0.64])
    beta = 0.6
    rel = Relativity(core.fields.flat(), motion=_moving(beta * C * v_hat))
    g = rel.camera_shift(o, res)
    cos_t = -d @ v_hat
    np.testing.assert_allclose(g, np.sqrt(1 - beta ** 2) / (1 - beta * cos_t), rtol=1e-10)
    # towards the camera along the line of sight: sqrt((1 + beta)/(1 - beta))
    head_on = Relativity(core.fields.flat(), motion=_moving((-beta * C, 0, 0)))
    axis = np.array([[1.0, 0.0, 0.0]])
    o1, r1 = _plane_hits(core.fields.flat(), np.zeros(3), axis, method="strang")
    assert head_on.camera_shift(o1, r1)[0] == pytest.approx(math.sqrt(1.6 / 0.4), rel=1e-14)


def test_doppler_in_a_medium_uses_the_index_and_a_far_black_hole_tends_to_flat():
    """In a medium at rest of index n the light's momentum over its energy is n (unit
    direction): g = 1/(gamma (1 - n beta cos theta)) (to 1e-10). Far from a hole
    (r ~ 1e8 r_g) both Schwarzschild forms and Kerr give the flat value up to the
    gravitational corrections ~ r_g / r = 1e-8 (asserted 1e-7)."""
    d = np.array([[1.0, 0.3, -0.2], [1.0, -0.5, 0.1], [1.0, 0.0, 0.0]])
    d /= np.linalg.norm(d, axis=1)[:, None]
    beta = np.array([0.3, -0.2, 0.1])
    motion = _moving(beta * C)
    field = core.fields.medium(core.paths.profiles.expression("1.5"))
    o, res = _plane_hits(field, np.zeros(3), d, method="strang", step=0.5)
    g = Relativity(field, motion=motion).camera_shift(o, res)
    gamma = 1 / math.sqrt(1 - beta @ beta)
    np.testing.assert_allclose(g, 1 / (gamma * (1 - 1.5 * (-d @ beta))), rtol=1e-10)
    flat = 1 / (gamma * (1 - (-d @ beta)))
    far = np.array([2e8, 0.0, 0.0])
    for field in (core.fields.schwarzschild(1.0), core.fields.schwarzschild(1.0, form="isotropic"),
                  core.fields.kerr(1.0, 0.9)):
        o, res = _plane_hits(field, far, d, x=far[0] + 5.0)
        g = Relativity(field, gravity=True, motion=motion).camera_shift(o, res)
        np.testing.assert_allclose(g, flat, rtol=1e-7)


@pytest.mark.parametrize("form", ["kerr_schild", "isotropic"])
def test_radial_and_transverse_doppler_next_to_a_schwarzschild_hole(form):
    """A radial ray from a static camera at r_o = 12 r_g to a plane at r_e = 4 r_g: moving
    along the ray towards the camera with beta, g = sqrt(1 - r_g/r_e)/sqrt(1 - r_g/r_o)
    sqrt((1 + beta)/(1 - beta)); moving across it, the transverse Doppler 1/gamma times
    the static g (closed forms, 1e-12: the ray stays exactly radial)."""
    field = core.fields.schwarzschild(1.0, form=form)
    iso = form == "isotropic"
    rho = (lambda r: 0.5 * (r - 0.5 + math.sqrt(r * r - r))) if iso else (lambda r: r)
    r_o, r_e, beta = 12.0, 4.0, 0.4
    o, res = _plane_hits(field, np.array([rho(r_o), 0, 0]), np.array([[-1.0, 0, 0]]),
                         x=rho(r_e), method="ninestage4" if iso else "split9")
    static = math.sqrt(1 - 1 / r_e) / math.sqrt(1 - 1 / r_o)
    towards = Relativity(field, gravity=True, motion=_moving((beta * C, 0, 0)))
    across = Relativity(field, gravity=True, motion=_moving((0, beta * C, 0)))
    assert towards.camera_shift(o, res)[0] == pytest.approx(
        static * math.sqrt((1 + beta) / (1 - beta)), rel=1e-12)
    assert across.camera_shift(o, res)[0] == pytest.approx(
        static * math.sqrt(1 - beta ** 2), rel=1e-12)


def test_a_static_object_gets_todays_g_exactly_and_the_frames_agree():
    """With a moving geometry in the scene, the rays to a static one (and to the sky) keep
    field.frequency_shift's g bit for bit; Kerr at spin 0 and the Schwarzschild
    Kerr-Schild form give the same rest-frame light direction (independent formulas,
    1e-12) and Kerr's rest frame is orthonormal, static outside the ergosphere, the ZAMO
    inside (1e-12)."""
    field = core.fields.schwarzschild(1.0)
    rng = np.random.default_rng(1)
    d = np.column_stack([-np.ones(30), rng.uniform(-0.6, 0.6, 30), rng.uniform(-0.6, 0.6, 30)])
    d /= np.linalg.norm(d, axis=1)[:, None]
    o = np.broadcast_to([15.0, 0, 0], d.shape).copy()
    planes = union(PlaneIntersector((1, 0, 0), 6.0, geometry=0),
                   PlaneIntersector((0, 1, 0), 3.0, geometry=1))
    res = trace_plane(field, o, d, intersect=planes, bounds=np.array([[-20.0] * 3, [20.0] * 3]))
    assert {0, 1} <= set(res.hit.geometry.tolist())
    rel = Relativity(field, gravity=True, motion=_moving((0, 0.3 * C, 0), 2, moving=1))
    g, g0 = rel.camera_shift(o, res), field.frequency_shift(o, res)
    rest = res.hit.geometry != 1
    assert np.array_equal(g[rest], g0[rest]) and not np.any(g[~rest] == g0[~rest])
    kerr0 = core.fields.kerr(1.0, 0.0)
    q = rng.uniform(-6, 6, (20, 3))
    q = q[np.linalg.norm(q, axis=1) > 2.0]
    look = rng.normal(size=q.shape)
    look /= np.linalg.norm(look, axis=1)[:, None]
    p = field.momentum(q, look)                       # light seen along ``look``
    np.testing.assert_allclose(field.rest_direction(q, p), -look, rtol=0, atol=1e-12)
    np.testing.assert_allclose(kerr0.rest_direction(q, p), -look, rtol=0, atol=1e-12)
    kerr = core.fields.kerr(1.0, 0.9)
    pts = np.array([[0.9, 0.0, 0.1], [3.0, 1.0, 2.0]])    # in the ergosphere; outside it
    u, e = kerr.rest_frame(pts)
    gm = kerr.metric(pts)
    basis = np.concatenate([u[:, None], e], axis=1)
    np.testing.assert_allclose(np.einsum("nai,nij,nbj->nab", basis, gm, basis),
                               np.broadcast_to(np.diag([-1.0, 1, 1, 1]), (2, 4, 4)), atol=1e-12)
    ut_s, _ = kerr.killing_observer(pts[1:], zamo=False)
    ut_z, om_z = kerr.killing_observer(pts[:1], zamo=True)
    assert u[1, 0] == pytest.approx(ut_s[0], rel=1e-12) and np.allclose(u[1, 1:], 0)
    assert u[0, 0] == pytest.approx(ut_z[0], rel=1e-12)
    # -k . u of the observers at rest for light of b_z = 0: u^t (static; the ZAMO inside)
    e_rest = kerr.observer_energy(pts, pts, np.zeros((2, 3)), observer="rest")
    assert e_rest[1] == pytest.approx(ut_s[0], rel=1e-12)
    assert e_rest[0] == pytest.approx(ut_z[0], rel=1e-12)


def test_a_mirror_moving_along_its_normal_shows_the_double_doppler_shift():
    """Flat space, a white sky in a white mirror receding or approaching along its normal
    with beta: the camera on the normal sees the sky shifted by (1 + beta)/(1 - beta)
    (approaching; Einstein's mirror), g^3 in brightness; off the normal, at angle theta,
    (1 + beta cos theta)/(1 - beta cos theta) (the reflection is taken in the scene's
    frame: the aberration of the reflected direction, O(beta), is left out). The image is
    float32 (1e-6)."""
    w, h = 5, 3
    d = _fan(np.zeros(3), (1.0, 0, 0), w, h, math.radians(40))
    o = np.zeros_like(d)
    mat = Material(name="Mirror", base_color=(1, 1, 1), metallic=1.0, roughness=0.0)
    shading = ShadingScene(materials=[mat], triangle_material=[0],
                           world=World(color=(1.0, 1.0, 1.0)))
    for beta in (0.3, -0.5):              # approaching, receding
        motion = _moving((-beta * C, 0, 0))
        job = RenderJob(Tracing(core.fields.flat(), None, {"method": "strang"}), Scene(shading, PlaneIntersector((1, 0, 0), 5.0), motion=motion), Frame((o, d), w, h, samples=1))
        job.run()
        cos_t = d[:, 0]
        g = (1 + beta * cos_t) / (1 - beta * cos_t)
        np.testing.assert_allclose(job.rgba[:, :3], (g ** 3)[:, None] * np.ones(3), rtol=1e-6)
    centre = (h // 2) * w + w // 2
    assert d[centre, 0] == pytest.approx(1.0)


def test_moving_emitters_refuse_bad_input_and_light_speed_objects():
    with pytest.raises(ValueError, match="light_speed"):
        RigidMotion(np.zeros((1, 3, 3)), np.zeros((1, 3)), 0.0)
    with pytest.raises(ValueError, match="one entry per geometry"):
        RigidMotion(np.zeros((2, 3, 3)), np.zeros((1, 3)), 1.0)
    with pytest.raises(ValueError, match="finite"):
        RigidMotion(np.zeros((1, 3, 3)), np.full((1, 3), np.nan), 1.0)
    fast = RigidMotion(np.zeros((1, 3, 3)), [[2.0, 0, 0]], 1.0)
    with pytest.raises(ValueError, match="slower than light"):
        fast.beta(np.zeros((1, 3)), [0])
    # a spinning object (v = omega x r) is fastest at its farthest vertex
    spin = RigidMotion([[[0, -1.0, 0], [1.0, 0, 0], [0, 0, 0]]], [[0, 0, 0]], 10.0)
    assert spin.max_speed([[1.0, 0, 0], [0, 3.0, 4.0]], [0, 0])[0] == pytest.approx(3.0)
    assert np.array_equal(doppler(np.zeros((2, 3)), np.ones((2, 3))), [1.0, 1.0])


# ---------------------------------------------------------------- settings
def _settings(**changes):
    s = {"phenomenon": "NONE", "samples": 1, "seed": 0, "integrator": "AUTO", "step": 0.0,
         "max_steps": 0, "center": (0.0, 0.0, 0.0), "time": 0.0}
    s.update(changes)
    return s


def test_light_speed_and_emitter_velocity_settings():
    """Light Speed 0 is the physical c through the Unit Scale; negative is refused naming
    it; a Light Speed with emitters at rest and moving emitters under a hole whose
    Frequency Shift is off are named in the warnings (and not used)."""
    from symplectic_raytracing.pipeline import settings as st
    assert st.light_speed(_settings()) == 299792458.0
    assert st.light_speed(_settings(unit_scale=0.01)) == pytest.approx(2.99792458e10)
    assert st.light_speed(_settings(light_speed=12.5)) == 12.5
    with pytest.raises(st.SettingsError, match="Light Speed must be >= 0"):
        st.plan_render(_settings(light_speed=-1.0))
    with pytest.raises(st.SettingsError, match="Unknown emitter velocity"):
        st.plan_render(_settings(emitter_velocity="FAST"))
    plan = st.plan_render(_settings(emitter_velocity="OBJECT", light_speed=3.0))
    assert plan.moving_emitters and plan.light_speed == 3.0 and not plan.warnings
    plan = st.plan_render(_settings(light_speed=3.0))
    assert not plan.moving_emitters
    assert plan.warnings == ["Light Speed: used only with Emitter Velocity: Object Motion "
                             "(every emitter is at rest)"]
    hole = _settings(phenomenon="BLACK_HOLE", bh_radius=1.0, bh_form="KERR_SCHILD",
                     bh_influence=0.0, emitter_velocity="OBJECT", bh_frequency_shift=False)
    plan = st.plan_render(hole)
    assert not plan.moving_emitters and any("Frequency Shift is off" in w for w in plan.warnings)
    plan = st.plan_render(dict(hole, bh_frequency_shift=True))
    assert plan.moving_emitters and plan.light_speed == 299792458.0


def test_the_sky_in_a_static_mirror_next_to_a_kerr_hole_and_the_plain_job():
    """Kerr a/M = 0.9, the ZAMO camera at 14 r_g, a white mirror (x = 5) at rest: the
    reflected rays' observer is the static one at their start, so the white sky in the
    mirror is (u^t_cam (1 - omega_cam b_z) u^t_s(start) / u^t_s(hit))^3 (the camera's
    sky factor times the static observers' ratio across the SHADOW_EPSILON offset;
    closed forms from Kerr.killing_observer, float32 image: 1e-6). A job with neither
    disk, Frequency Shift nor motion has no Relativity (the code of before)."""
    field = core.fields.kerr(1.0, 0.9)
    mat = Material(name="Mirror", base_color=(1, 1, 1), metallic=1.0, roughness=0.0)
    shading = ShadingScene(materials=[mat], triangle_material=[0],
                           world=World(color=(1.0, 1.0, 1.0)))
    w, h = 4, 3
    origin = np.array([14.0, 0.0, 2.0])
    d = _fan(origin, (5.0, 1.0, 0.0), w, h, math.radians(20))
    o = np.broadcast_to(origin, d.shape).copy()
    mirror = PlaneIntersector((1, 0, 0), 5.0)
    job = RenderJob(Tracing(field, None, {"method": "rk4"}), Scene(shading, mirror), Frame((o, d), w, h, samples=1), Transport(frequency_shift=True))
    job.run()
    cam = core.trace(field, o, d, intersect=mirror, method="rk4")
    assert np.all(cam.status == core.Status.HIT)
    start = cam.position + SHADOW_EPSILON * (1 + np.max(np.abs(cam.position), 1))[:, None] \
        * np.array([1.0, 0, 0])
    bz = -np.cross(cam.position - field.center, cam.momentum) @ field.axis
    ut_c, om_c = field.killing_observer(o, zamo=True)
    ut_hit, _ = field.killing_observer(cam.position, zamo=False)
    ut_start, _ = field.killing_observer(start, zamo=False)
    g = ut_c * (1 - om_c * bz) * ut_start / ut_hit
    np.testing.assert_allclose(job.rgba[:, :3], (g ** 3)[:, None] * np.ones(3), rtol=1e-6)
    plain = RenderJob(Tracing(field, None, {"method": "rk4"}), Scene(shading, mirror), Frame((o, d), w, h, samples=1))
    assert plain.relativity is None and plain.shading_scene is shading


def test_the_disk_in_a_moving_mirror_chains_both_doppler_factors():
    """The mirror of the disk test rising at beta = 0.3 (Light Speed 10): a mirrored disk
    pixel is the disk's blackbody at g_m D_obs (D_obs = gamma (1 + beta . dr): the light
    the mirror receives travels against the reflected ray dr, which is the local
    direction at the mirror), shifted to the camera by g_c / D_em (D_em = gamma (1 -
    beta . n_e), n_e the rest-frame direction of the light leaving the mirror, checked
    against the camera frame in test_a_static_object_...). float32 image: 1e-6."""
    beta = np.array([0.0, 0.0, 0.3])
    motion = RigidMotion(np.zeros((1, 3, 3)), [beta * C], C)
    field, disk, scene, shading, bounds, origin = _mirror_scene()
    w, h = 32, 24
    d = _fan(origin, (0.0, -2.0, MIRROR_Z), w, h, math.radians(70))
    o = np.broadcast_to(origin, d.shape).copy()
    job = RenderJob(Tracing(field, trace_plane, {"bounds": bounds}), Scene(shading, scene, shadow=scene, disk=disk, disk_geometry=DISK_ID, motion=motion), Frame((o, d), w, h, samples=1), Transport(frequency_shift=True))
    job.run()
    cam, on_mirror, start, dr, sec = _reflected(field, scene, bounds, o, d)
    to_disk = (sec.status == core.Status.HIT) & (sec.hit.geometry == DISK_ID)
    assert to_disk.sum() > 20
    gamma = 1 / math.sqrt(1 - beta @ beta)
    d_obs = gamma * (1 + dr[to_disk] @ beta)
    q = sec.position[to_disk]
    g_m = disk.frequency_shift(q, sec.momentum[to_disk], field, start[to_disk]) * d_obs
    light = disk.emission(disk.areal_radius(q), g_m, disk.azimuth(q))
    hit_q, hit_p = cam.position[on_mirror][to_disk], cam.momentum[on_mirror][to_disk]
    d_em = gamma * (1 - field.rest_direction(hit_q, hit_p) @ beta)
    g_c = field.frequency_shift(o, cam)[on_mirror][to_disk] / d_em
    pixels = job.rgba[np.flatnonzero(on_mirror)[to_disk], :3]
    np.testing.assert_allclose(pixels, shift_colour(light, g_c), rtol=1e-6, atol=1e-9)
    assert np.all(np.abs(d_obs / d_em - 1) > 0.05)              # a real change
