"""core.render.shading: lighting laws, shadows, textures, sky mapping and status colours."""
from types import SimpleNamespace

import numpy as np
import pytest

from symplectic_raytracing.core.paths.intersect import (Hits, PlaneIntersector, SphereIntersector,
                            TriangleIntersector, no_intersector)
from symplectic_raytracing.core.render.shading import (CAPTURED, ESCAPED, FAILED, HIT, MAX_STEPS, Light, Material,
                          ShadingScene, World, equirectangular_uv, sample_texture, shade)

BLACK_WORLD = World(color=(0, 0, 0), strength=0.0)


def straight_trace(intersect, origins, directions):
    """A fake TraceResult for straight rays: what core.trace gives in flat space."""
    origins = np.asarray(origins, float).reshape(-1, 3)
    directions = np.asarray(directions, float).reshape(-1, 3)
    directions = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    hits = intersect(origins, directions, np.full(len(origins), np.inf))
    hit = hits.hit
    t = np.where(hit, hits.t, 0.0)
    status = np.where(hit, HIT, ESCAPED).astype(np.uint8)
    return SimpleNamespace(position=origins + t[:, None] * directions, direction=directions,
                           status=status, hit=hits)


def plane_scene(lights, material=None, world=BLACK_WORLD):
    return ShadingScene(materials=[material or Material(base_color=(1, 1, 1))],
                        triangle_material=np.zeros(1, np.int32), lights=lights, world=world)


def test_lambert_cosine_law_for_a_sun():
    ground = PlaneIntersector((0, 0, 1), 0.0)
    result = straight_trace(ground, [(0, 0, 1)], [(0, 0, -1)])
    for theta in (0.0, 0.3, 1.0, 1.4):
        sun = Light(kind="SUN", direction=(-np.sin(theta), 0, -np.cos(theta)), power=2.0)
        rgba = shade(result, plane_scene([sun]), ground)
        np.testing.assert_allclose(rgba[0, :3], 2.0 * np.cos(theta) / np.pi, rtol=1e-6)
    behind = Light(kind="SUN", direction=(0, 0, 1), power=2.0)
    assert np.all(shade(result, plane_scene([behind]), ground)[0, :3] == 0)


def test_point_light_inverse_square_and_absolute_scale():
    ground = PlaneIntersector((0, 0, 1), 0.0)
    result = straight_trace(ground, [(0, 0, 1)], [(0, 0, -1)])
    values = []
    for d in (1.0, 2.0, 4.0):
        lamp = Light(kind="POINT", position=(0, 0, d), power=100.0, color=(1, 0.5, 0.25))
        values.append(shade(result, plane_scene([lamp]), ground)[0, :3])
    values = np.array(values)
    np.testing.assert_allclose(values[0], 100.0 / (4 * np.pi ** 2) * np.array([1, .5, .25]),
                               rtol=1e-6)
    np.testing.assert_allclose(values[1] / values[0], 0.25, rtol=1e-6)
    np.testing.assert_allclose(values[2] / values[0], 1 / 16, rtol=1e-6)


def test_spot_cone_and_blend():
    ground = PlaneIntersector((0, 0, 1), 0.0)
    xs = np.array([0.0, 0.5, 3.0])            # centre, inside, outside a 60 degree cone
    result = straight_trace(ground, np.c_[xs, np.zeros(3), np.ones(3)],
                            np.tile((0, 0, -1.0), (3, 1)))
    spot = Light(kind="SPOT", position=(0, 0, 2), direction=(0, 0, -1), power=100.0,
                 spot_size=np.radians(60), spot_blend=0.0)
    point = Light(kind="POINT", position=(0, 0, 2), power=100.0)
    s = shade(result, plane_scene([spot]), ground)[:, 0]
    p = shade(result, plane_scene([point]), ground)[:, 0]
    np.testing.assert_allclose(s[:2], p[:2], rtol=1e-6)
    assert s[2] == 0 and p[2] > 0
    blended = Light(kind="SPOT", position=(0, 0, 2), direction=(0, 0, -1), power=100.0,
                    spot_size=np.radians(60), spot_blend=1.0)
    b = shade(result, plane_scene([blended]), ground)[:, 0]
    assert b[0] == pytest.approx(p[0]) and 0 < b[1] < p[1]


def test_area_light_faces_its_direction():
    ground = PlaneIntersector((0, 0, 1), 0.0)
    result = straight_trace(ground, [(0, 0, 1)], [(0, 0, -1)])
    down = Light(kind="AREA", position=(0, 0, 2), direction=(0, 0, -1), power=40.0)
    up = Light(kind="AREA", position=(0, 0, 2), direction=(0, 0, 1), power=40.0)
    np.testing.assert_allclose(shade(result, plane_scene([down]), ground)[0, 0],
                               40.0 / np.pi / 4 / np.pi, rtol=1e-6)   # I = P / pi
    assert shade(result, plane_scene([up]), ground)[0, 0] == 0


def test_blocker_casts_a_shadow():
    ground = PlaneIntersector((0, 0, 1), 0.0, geometry=0)
    blocker = SphereIntersector((0, 0, 2), 0.5, geometry=1)

    def both(o, v, tmax):
        return ground(o, v, tmax).nearest(blocker(o, v, tmax))

    origins = [(0, 0, 0.1), (3, 0, 0.1)]       # under the blocker, and well aside
    result = straight_trace(ground, origins, [(0, 0, -1), (0, 0, -1)])
    scene = plane_scene([Light(kind="POINT", position=(0, 0, 4), power=1000.0)])
    lit = shade(result, scene, both, shadows=False)
    shadowed = shade(result, scene, both)
    assert lit[0, 0] > 0 and shadowed[0, 0] == 0
    assert shadowed[1, 0] == pytest.approx(lit[1, 0]) and lit[1, 0] > 0
    sun_scene = plane_scene([Light(kind="SUN", direction=(0, 0, -1), power=3.0)])
    sun = shade(result, sun_scene, both)
    assert sun[0, 0] == 0 and sun[1, 0] == pytest.approx(3.0 / np.pi)


def test_surface_lit_from_behind_is_two_sided():
    """A ray arriving from below sees the underside, lit by a lamp below."""
    ground = PlaneIntersector((0, 0, 1), 0.0)
    result = straight_trace(ground, [(0, 0, -1)], [(0, 0, 1)])
    below = Light(kind="POINT", position=(0, 0, -1), power=100.0)
    above = Light(kind="POINT", position=(0, 0, 1), power=100.0)
    assert shade(result, plane_scene([below]), ground)[0, 0] > 0
    assert shade(result, plane_scene([above]), ground)[0, 0] == 0


def test_texture_lookup_picks_the_texel_at_the_hit_uv():
    # One triangle covering the unit square's lower-left half, UV = (x, y).
    tri = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], float)
    tris = TriangleIntersector(tri)
    texture = np.zeros((2, 2, 4), np.float32)
    texture[0, 0] = (1, 0, 0, 1)   # bottom-left
    texture[0, 1] = (0, 1, 0, 1)   # bottom-right
    texture[1, 0] = (0, 0, 1, 1)   # top-left
    texture[1, 1] = (1, 1, 1, 1)   # top-right
    uv = tri[:, :, :2].astype(np.float32)
    points = np.array([(0.2, 0.2), (0.7, 0.2), (0.2, 0.7), (0.45, 0.45)])
    result = straight_trace(tris, np.c_[points, np.ones(4)], np.tile((0, 0, -1.0), (4, 1)))
    assert np.all(result.status == HIT)
    white = World(color=(1, 1, 1), strength=1.0)   # ambient = albedo exactly
    for interp in ("Closest", "Linear"):
        mat = Material(texture=texture, texture_interpolation=interp)
        scene = ShadingScene([mat], np.zeros(1, np.int32), uv, [], white)
        rgba = shade(result, scene, tris)
        if interp == "Closest":
            np.testing.assert_allclose(rgba[:, :3], texture[[0, 0, 1, 0], [0, 1, 0, 0], :3])
        else:  # at (0.2, 0.2) bilinear with repeat wrap mixes all four texels
            expect = sample_texture(texture, points[:, 0], points[:, 1], "Linear")[:, :3]
            np.testing.assert_allclose(rgba[:, :3], expect, rtol=1e-6)
    np.testing.assert_allclose(sample_texture(texture, [0.25], [0.25])[0], texture[0, 0])
    np.testing.assert_allclose(sample_texture(texture, [1.25], [-0.75])[0], texture[0, 0])


def test_per_triangle_materials_and_emission():
    tri = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]],
                    [[2, 0, 0], [3, 0, 0], [2, 1, 0]]], float)
    tris = TriangleIntersector(tri, geometry=[0, 1])
    result = straight_trace(tris, [(0.2, 0.2, 1), (2.2, 0.2, 1)], [(0, 0, -1)] * 2)
    mats = [Material(base_color=(1, 0, 0)), Material(base_color=(0, 0, 0), emission=(0, 5, 0))]
    scene = ShadingScene(mats, np.array([0, 1]), None, [], World(color=(0.5, 0.5, 0.5)))
    rgba = shade(result, scene, tris)
    np.testing.assert_allclose(rgba[:, :3], [[0.5, 0, 0], [0, 5, 0]])


def test_equirectangular_mapping_matches_cycles():
    dirs = np.array([(1, 0, 0), (0, 1, 0), (-1, 0, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)], float)
    u, v = equirectangular_uv(dirs)
    np.testing.assert_allclose(u[:2], [0.5, 0.25])
    assert u[2] % 1.0 in (0.0, pytest.approx(1.0))
    np.testing.assert_allclose(u[3], 0.75)
    np.testing.assert_allclose(v, [0.5, 0.5, 0.5, 0.5, 1.0, 0.0])


def _quadrant_sky():
    """4 columns (u quarters) x 2 rows: colour encodes which part of the sky."""
    tex = np.zeros((2, 4, 4), np.float32)
    tex[..., 3] = 1
    for i in range(4):
        tex[0, i, :3] = (i / 4, 0, 0)      # below horizon
        tex[1, i, :3] = (i / 4, 1, 0)      # above horizon
    return tex


def test_escaped_rays_sample_the_environment_along_their_direction():
    world = World(texture=_quadrant_sky(), strength=2.0)
    scene = ShadingScene([Material()], np.zeros(0, np.int32), None, [], world)
    # Directions at the centres of the four columns, 1 rad above the horizon: there
    # v = 0.5 + 1/pi lies above the upper row's centre, where rows clamp (no wrap in v).
    az = -(np.array([0.125, 0.375, 0.625, 0.875]) - 0.5) * 2 * np.pi
    dirs = np.c_[np.cos(az) * np.cos(1.0), np.sin(az) * np.cos(1.0), np.full(4, np.sin(1.0))]
    res = SimpleNamespace(position=np.zeros((4, 3)), direction=dirs,
                          status=np.full(4, ESCAPED, np.uint8), hit=Hits.misses(4))
    rgba = shade(res, scene, no_intersector)
    np.testing.assert_allclose(rgba[:, 0], 2.0 * np.arange(4) / 4, atol=1e-6)
    np.testing.assert_allclose(rgba[:, 1], 2.0, atol=1e-6)
    down = res.direction * np.array([1, 1, -1])
    res.direction = down
    np.testing.assert_allclose(shade(res, scene, no_intersector)[:, 1], 0.0, atol=1e-6)
    # ambient: solid-angle mean (both rows carry equal weight by symmetry)
    assert world.mean_radiance()[1] == pytest.approx(1.0)


def test_environment_rotation_is_applied_to_directions():
    rot = np.array([[0, 1, 0], [-1, 0, 0], [0, 0, 1]], float)   # maps +Y onto +X
    world = World(texture=_quadrant_sky(), texture_rotation_matrix=rot)
    plain = World(texture=_quadrant_sky())
    d = np.array([[0.0, 1.0, 0.3]])
    np.testing.assert_allclose(world.radiance(d), plain.radiance(np.array([[1.0, 0, 0.3]])))


def test_status_colours():
    world = World(color=(0.2, 0.4, 0.6), strength=0.5)
    scene = ShadingScene([Material()], np.zeros(0, np.int32), None, [], world)
    status = np.array([CAPTURED, ESCAPED, MAX_STEPS, FAILED, FAILED], np.uint8)
    dirs = np.array([(0, 0, 1)] * 4 + [(np.nan, 0, 0)], float)
    res = SimpleNamespace(position=np.zeros((5, 3)), direction=dirs, status=status,
                          hit=Hits.misses(5))
    rgba = shade(res, scene, no_intersector)
    assert rgba.dtype == np.float32 and rgba.shape == (5, 4)
    np.testing.assert_array_equal(rgba[0], [0, 0, 0, 1])
    np.testing.assert_allclose(rgba[1, :3], [0.1, 0.2, 0.3], rtol=1e-6)
    # rays that did not finish are never drawn as sky (issue 11): orange / magenta
    np.testing.assert_allclose(rgba[2, :3], [1.0, 0.35, 0.0], rtol=1e-7)
    np.testing.assert_array_equal(rgba[3:, :3], [[1.0, 0.0, 1.0]] * 2)
    assert np.all(rgba[:, 3] == 1) and np.all(np.isfinite(rgba))


def test_smooth_corner_normals_are_interpolated():
    tri = np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], float)
    tris = TriangleIntersector(tri)
    result = straight_trace(tris, [(0.5, 0.0001, 1)], [(0, 0, -1)])
    tilt = np.array([0.6, 0, 0.8])
    corners = np.array([[[0, 0, 1], tilt, [0, 0, 1]]], float)   # u ~ 0.5 -> halfway
    sun = Light(kind="SUN", direction=(0, 0, -1), power=np.pi)
    flat = ShadingScene([Material(base_color=(1, 1, 1))], [0], None, [sun], BLACK_WORLD)
    smooth = ShadingScene([Material(base_color=(1, 1, 1))], [0], None, [sun], BLACK_WORLD,
                          triangle_normals=corners)
    n = (np.array([0, 0, 1]) + tilt) / np.linalg.norm(np.array([0, 0, 1]) + tilt)
    assert shade(result, flat, tris)[0, 0] == pytest.approx(1.0)
    assert shade(result, smooth, tris)[0, 0] == pytest.approx(n[2], rel=1e-3)


def test_invalid_arguments_raise():
    with pytest.raises(ValueError, match="kind"):
        Light(kind="LASER")
    with pytest.raises(ValueError, match="texture"):
        Material(texture=np.zeros((4, 4)))
    with pytest.raises(ValueError, match="interpolation"):
        Material(texture_interpolation="Smart")   # Cubic is read since issue 21


def test_near_clip_looks_past_surfaces_nearer_than_clip_start():
    from symplectic_raytracing.core.paths.intersect import NearClip
    planes = [PlaneIntersector((0, 0, 1), 0.5, geometry=0), PlaneIntersector((0, 0, 1), 2.0, geometry=1)]

    def both(o, v, t):
        a, b = planes[0](o, v, t), planes[1](o, v, t)
        return a.nearest(b)
    clip = NearClip(both, eye=(0, 0, 0), near=1.0)
    o = np.zeros((2, 3))
    v = np.array([[0.0, 0.0, 3.0], [0.0, 0.0, 0.4]])
    hits = clip(o, v, np.ones(2))
    assert hits.geometry[0] == 1 and hits.t[0] == pytest.approx(2.0 / 3.0)
    assert not hits.hit[1]                    # only the near plane on that segment: dropped
    assert both(o, v, np.ones(2)).geometry[0] == 0


# ------------------------------------------------ frequency shift (issue 12, item 2)
def test_shift_colour_is_the_identity_at_g_1_and_moves_red_to_blue_when_g_grows():
    from symplectic_raytracing.core.render.shading import shift_colour
    rgb = np.array([[0.2, 0.5, 0.9], [1.0, 0.0, 0.0], [0.3, 0.3, 0.3]])
    np.testing.assert_allclose(shift_colour(rgb, np.ones(3)), rgb, rtol=1e-14)
    grey = shift_colour(rgb[2:], np.array([1.054]))
    np.testing.assert_allclose(grey, rgb[2:] * 1.054 ** 3, rtol=1e-12)   # flat spectrum
    red = shift_colour(rgb[1:2], np.array([1.1]))[0]
    assert red[1] > 0 and red[0] <= 1.1 ** 3 * (1 + 1e-12)    # red light moved into green


def test_a_static_camera_sees_the_sky_blueshifted_by_the_lapse():
    from symplectic_raytracing import core
    for r_o, g in ((10.0, 1.0 / np.sqrt(0.9)), (1.5, np.sqrt(3.0))):
        field = core.fields.schwarzschild(1.0, form="kerr_schild")
        res = SimpleNamespace(status=np.array([2, 1, 3], np.uint8),
                              position=np.array([[0, 0, 0], [r_o * 2, 0, 0], [0, 0, 0]], float))
        got = field.frequency_shift(np.array([[r_o, 0.0, 0.0]] * 3), res)
        np.testing.assert_allclose(got[0], g, rtol=1e-14)            # references.md: 1.054, 1.73
        np.testing.assert_allclose(got[1], np.sqrt(1 - 1 / (2 * r_o)) / np.sqrt(1 - 1 / r_o))
        assert got[2] == 1.0


def test_a_zero_shift_is_black_without_a_warning():
    """g = 0 (Kerr's captured rays) is black, silently: no log(0) warning in a render."""
    import warnings
    from symplectic_raytracing.core.render.shading import shift_colour
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = shift_colour(np.full((2, 3), 0.5), [0.0, 1.0])
    np.testing.assert_array_equal(out, [[0, 0, 0], [0.5, 0.5, 0.5]])


# ------------------------------------------------------------- soft shadows (issue 13)

from symplectic_raytracing.core.render.sampling import mix  # noqa: E402
from symplectic_raytracing.core.render.shading import light_sample  # noqa: E402

N_SOFT = 20000


def soft_keys(n, seed=1):
    return mix(np.arange(n, dtype=np.uint64) + np.uint64(seed) * np.uint64(1 << 40))


def ground_estimates(light, n=N_SOFT, point=(0.0, 0.0, 0.0), intersect=None, seed=1):
    """(n,) one-sample radiance estimates of a white ground point under ``light``."""
    ground = PlaneIntersector((0, 0, 1), 0.0)
    result = straight_trace(ground, np.tile(np.add(point, (0, 0, 1)), (n, 1)),
                            np.tile((0, 0, -1.0), (n, 1)))
    rgb = shade(result, plane_scene([light]), intersect or ground, keys=soft_keys(n, seed))
    return rgb[:, 0].astype(np.float64)


def within_noise(samples, expected, sigmas=4.0):
    mean = samples.mean()
    err = samples.std() / np.sqrt(len(samples))
    assert abs(mean - expected) < sigmas * err + 1e-12 * abs(expected), (mean, expected, err)


def test_lights_without_a_size_are_todays_hard_lights_bit_for_bit():
    for light in (Light(kind="POINT", position=(0.3, 0, 2), power=100.0),
                  Light(kind="SPOT", position=(0.3, 0, 2), power=100.0, spot_size=1.0),
                  Light(kind="SUN", direction=(-0.3, 0, -1), power=2.0),
                  Light(kind="AREA", position=(0, 0.2, 2), power=40.0, shape="DISK")):
        assert not light.sampled
        a = ground_estimates(light, 8, seed=1)
        b = ground_estimates(light, 8, seed=2)
        np.testing.assert_array_equal(a, b)          # no randomness: the old path
    sun = ground_estimates(Light(kind="SUN", direction=(0, 0, -1), power=2.0), 4)
    np.testing.assert_array_equal(sun, np.float32(2.0 / np.pi))


def test_disk_light_on_axis_irradiance_closed_form():
    # E = pi L R^2 / (R^2 + d^2), L = P / (pi A): radiance of a white ground E / pi
    R, d, P = 0.7, 1.5, 300.0
    disk = Light(kind="AREA", position=(0, 0, d), direction=(0, 0, -1), power=P,
                 shape="DISK", size=2 * R)
    L = P / (np.pi * np.pi * R * R)
    within_noise(ground_estimates(disk), L * R * R / (R * R + d * d))
    ellipse = Light(kind="AREA", position=(0, 0, d), power=P, shape="ELLIPSE",
                    size=2 * R, size_y=2 * R)              # an ellipse with equal axes
    within_noise(ground_estimates(ellipse), L * R * R / (R * R + d * d))


def test_square_light_on_axis_irradiance_closed_form():
    # E = 4 L X / sqrt(1 + X^2) atan(X / sqrt(1 + X^2)), X = a / (2 d)
    a, d, P = 1.2, 0.8, 200.0
    square = Light(kind="AREA", position=(0, 0, d), power=P, shape="SQUARE", size=a,
                   axis=(1, 1, 0))
    L = P / (np.pi * a * a)
    x = a / (2 * d)
    s = np.sqrt(1 + x * x)
    within_noise(ground_estimates(square), 4 * L * x / s * np.arctan(x / s) / np.pi)
    # a rectangle: the same formula per quadrant, X != Y
    rect = Light(kind="AREA", position=(0, 0, d), power=P, shape="RECTANGLE", size=a,
                 size_y=a / 3)
    X, Y = a / (2 * d), a / (6 * d)
    form = (X / np.sqrt(1 + X * X) * np.arctan(Y / np.sqrt(1 + X * X))
            + Y / np.sqrt(1 + Y * Y) * np.arctan(X / np.sqrt(1 + Y * Y))) / (2 * np.pi)
    within_noise(ground_estimates(rect), 4 * np.pi * P / (np.pi * a * a / 3) * form / np.pi)


def test_sphere_light_and_sun_cone_give_the_point_and_parallel_values():
    # a sphere above the horizon: the point light's I cos / d^2 times Cycles'
    # d^2 / (d^2 + r^2) (the facing disk it keeps the brightness of), I cos / (d^2 + r^2)
    c = np.array([1.0, 0.0, 2.0])
    P, r = 500.0, 0.5
    sphere = Light(kind="POINT", position=c, power=P, radius=r)
    dist = np.linalg.norm(c)
    exact = P / (4 * np.pi) * (c[2] / dist) / (dist ** 2 + r * r) / np.pi
    within_noise(ground_estimates(sphere), exact)
    spot = Light(kind="SPOT", position=c, direction=-c, power=P, radius=r, spot_size=0.5)
    within_noise(ground_estimates(spot), exact)
    # a sun of angular diameter 20 deg facing the surface gives exactly its strength
    sun = Light(kind="SUN", direction=(0, 0, -1), power=3.0, angle=np.radians(20))
    within_noise(ground_estimates(sun), 3.0 / np.pi)


class HalfPlane:
    """The occluder z = h, x < 0 (a straight edge along y)."""

    def __init__(self, h):
        self.h = h

    def __call__(self, origins, vectors, tmax):
        hits = Hits.misses(len(origins))
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (self.h - origins[:, 2]) / vectors[:, 2]
        x = origins[:, 0] + t * vectors[:, 0]
        ok = np.isfinite(t) & (t >= 0) & (t <= tmax) & (x < 0)
        hits.t[ok] = t[ok]
        hits.geometry[ok] = 1
        hits.primitive[ok] = 0
        hits.normal[ok] = (0, 0, 1)
        return hits


def test_penumbra_of_a_straight_edge_under_a_disk_light():
    """The visible fraction of a disk light (radius R, height H) behind the edge z = h,
    x < 0, seen from (x0, 0, 0): the disk segment beyond c = x0 (h - H) / h,
    (R^2 acos(c/R) - c sqrt(R^2 - c^2)) / (pi R^2); binomial noise sqrt(f(1-f)/N)."""
    R, H, h = 0.5, 2.0, 1.0
    disk = Light(kind="AREA", position=(0, 0, H), power=100.0, shape="DISK", size=2 * R)
    edge = HalfPlane(h)
    n = N_SOFT
    keys = soft_keys(n)
    from symplectic_raytracing.core.render.sampling import uniform
    u1, u2 = uniform(keys, 2), uniform(keys, 3)
    for x0 in (-0.6, -0.3, -0.1, 0.0, 0.2, 0.45):
        p = np.tile((x0, 0.0, 0.0), (n, 1))
        normals = np.tile((0.0, 0.0, 1.0), (n, 1))
        _, vec, tmax = light_sample(disk, p, p, normals, u1, u2)
        seen = (edge(p, vec, tmax).geometry < 0).mean()
        c = np.clip(x0 * (h - H) / h, -R, R)
        f = (R * R * np.arccos(c / R) - c * np.sqrt(R * R - c * c)) / (np.pi * R * R)
        assert abs(seen - f) <= 4 * np.sqrt(f * (1 - f) / n) + 1e-12, (x0, seen, f)

    def both(o, v, t):
        return PlaneIntersector((0, 0, 1), 0.0)(o, v, t).nearest(edge(o, v, t))
    # right under the edge half the disk is hidden, and by symmetry half its irradiance
    L = 100.0 / (np.pi * np.pi * R * R)           # P / (pi A)
    full = L * R * R / (R * R + H * H)
    within_noise(ground_estimates(disk, intersect=both), full / 2)
    assert np.all(ground_estimates(disk, 2000, point=(-2.0, 0, 0), intersect=both) == 0)


def test_sample_average_converges_as_one_over_sqrt_n():
    R, d = 0.7, 1.0
    disk = Light(kind="AREA", position=(0, 0, d), power=300.0, shape="DISK", size=2 * R)
    exact = 300.0 / (np.pi * np.pi * R * R) * R * R / (R * R + d * d)
    single = ground_estimates(disk, 25600)
    sigma = single.std()
    for n in (16, 64, 256):
        means = single[: 100 * n].reshape(100, n).mean(axis=1)
        rms = np.sqrt(np.mean((means - exact) ** 2))
        assert rms == pytest.approx(sigma / np.sqrt(n), rel=0.3), n


def test_soft_shadows_do_not_depend_on_slicing():
    sphere = Light(kind="POINT", position=(0.5, 0, 2), power=500.0, radius=0.4)
    ground = PlaneIntersector((0, 0, 1), 0.0)
    n = 64
    result = straight_trace(ground, np.c_[np.linspace(-1, 1, n), np.zeros(n), np.ones(n)],
                            np.tile((0, 0, -1.0), (n, 1)))
    keys = soft_keys(n)
    whole = shade(result, plane_scene([sphere]), ground, keys=keys)
    part = SimpleNamespace(position=result.position[20:40], direction=result.direction[20:40],
                           status=result.status[20:40], hit=result.hit.take(np.arange(20, 40)))
    np.testing.assert_array_equal(shade(part, plane_scene([sphere]), ground,
                                        keys=keys[20:40]), whole[20:40])


def test_invalid_light_sizes_raise():
    for kwargs, name in ((dict(radius=-0.1), "Light.radius"), (dict(angle=4.0), "Light.angle"),
                         (dict(shape="TRIANGLE"), "Light.shape"),
                         (dict(size=-1.0), "Light.size"), (dict(size_y=np.nan), "Light.size_y"),
                         (dict(kind="AREA", axis=(0, 0, 1)), "Light.axis")):
        with pytest.raises(ValueError, match=name):
            Light(**kwargs)


def test_a_sized_spot_masks_each_sample_as_cycles_does():
    """A spot of radius r whose cone edge (blend 0) passes through the shading point:
    Cycles masks each sampled point of the sphere (tests/test_cycles.py, the
    spot_sphere case), so about half the sphere lights the point. Masking along the
    centre line instead gave all or nothing there. The cone's edge is curved across the
    sphere's 2.9 deg (r/d = 0.05 at 30 deg off axis): the half is off by < 2 %."""
    r, d, beta = 0.1, 2.0, np.radians(30)
    direction = (np.sin(beta), 0.0, -np.cos(beta))      # the point (0,0,0) on the edge
    spot = Light(kind="SPOT", position=(0, 0, d), direction=direction, power=300.0,
                 radius=r, spot_size=2 * beta, spot_blend=0.0)
    full = 300.0 / (4 * np.pi) / (d * d + r * r) / np.pi    # the unmasked sphere
    est = ground_estimates(spot)
    assert abs(est.mean() / full - 0.5) < 0.02 * 0.5 + 4 * est.std() / np.sqrt(len(est)) / full


# ------------------------------------- Image Texture Extension and Cubic (issue 21)

from symplectic_raytracing.core.render.shading import (  # noqa: E402
    EXTENSIONS, cubic_bspline_weights, sample_texture, texel_index, texture_gradient)


def ramp_texture(w=4, h=2):
    """Texel (j, i) holds i + 10 j in every channel (alpha 1)."""
    jj, ii = np.mgrid[0:h, 0:w]
    tex = np.ones((h, w, 4), np.float32)
    tex[:, :, :3] = (ii + 10 * jj)[:, :, None]
    return tex


def test_texel_index_extensions_are_cycles_wraps():
    i = np.arange(-5, 9)
    assert texel_index(i, 4, "REPEAT")[0].tolist() == [3, 0, 1, 2, 3, 0, 1, 2, 3, 0, 1, 2, 3, 0]
    assert texel_index(i, 4, "EXTEND")[0].tolist() == [0] * 5 + [0, 1, 2, 3] + [3] * 5
    # Cycles' wrap_mirror: ... 1 0 | 0 1 2 3 | 3 2 1 0 | 0 ...
    assert texel_index(i, 4, "MIRROR")[0].tolist() == [3, 3, 2, 1, 0, 0, 1, 2, 3, 3, 2, 1, 0, 0]
    idx, inside = texel_index(i, 4, "CLIP")
    assert inside.tolist() == [False] * 5 + [True] * 4 + [False] * 5
    assert set(EXTENSIONS) == {"REPEAT", "EXTEND", "CLIP", "MIRROR"}


def test_closest_lookups_outside_the_image_per_extension():
    tex = ramp_texture()
    v = np.full(4, 0.25)                         # row 0
    u = np.array([-0.1, 0.1, 1.1, 1.3])          # texels -1, 0, 4, 5
    got = {e: sample_texture(tex, u, v, "Closest", extension=e)[:, 0] for e in EXTENSIONS}
    assert got["REPEAT"].tolist() == [3, 0, 0, 1]
    assert got["EXTEND"].tolist() == [0, 0, 3, 3]
    assert got["MIRROR"].tolist() == [0, 0, 3, 2]
    clip = sample_texture(tex, u, v, "Closest", extension="CLIP")
    assert clip[:, 0].tolist() == [0, 0, 0, 0] and clip[:, 3].tolist() == [0, 1, 0, 0]


def test_linear_clip_fades_to_transparent_black_over_half_a_texel():
    """Bilinear with CLIP reads 0 past the border: at the border itself half the edge
    texel, a quarter texel inside three quarters, a half texel outside nothing."""
    tex = np.ones((1, 4, 4), np.float32)
    u = np.array([0.5, 1.0, 1.0 - 0.25 / 4, 1.0 + 0.5 / 4, 1.5])
    got = sample_texture(tex, u, np.full(5, 0.5), "Linear", extension="CLIP")
    # (v = 0.5 is the single row's centre: its own tap alone, weight 1)
    np.testing.assert_allclose(got[:, 0], [1.0, 0.5, 0.75, 0.0, 0.0])
    inside = sample_texture(tex, u[:1], np.full(1, 0.5), "Linear", extension="EXTEND")
    assert inside[0, 0] == 1.0
    # Repeat Linear is the lookup of before, bit for bit
    rng = np.random.default_rng(0)
    big = rng.random((5, 7, 4)).astype(np.float32)
    uu, vv = rng.uniform(-2, 3, 200), rng.uniform(-2, 3, 200)
    x, y = uu * 7 - 0.5, vv * 5 - 0.5
    x0, y0 = np.floor(x), np.floor(y)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    i0, j0 = np.mod(x0.astype(int), 7), np.mod(y0.astype(int), 5)
    i1, j1 = np.mod(i0 + 1, 7), np.mod(j0 + 1, 5)
    t = big.astype(np.float64)
    ref = (t[j0, i0] * (1 - fx) + t[j0, i1] * fx) * (1 - fy) + (
        t[j1, i0] * (1 - fx) + t[j1, i1] * fx) * fy
    assert np.array_equal(sample_texture(big, uu, vv), ref)


def test_cubic_is_cycles_bspline():
    """Cycles' bicubic is the uniform cubic B-spline: weights sum to 1, a constant and
    a linear ramp are reproduced (away from the wrap), texels are smoothed
    (1 4 1)/6 at their centres, and the value matches the weights written out."""
    t = np.linspace(0, 1, 11)
    w = np.array(cubic_bspline_weights(t))
    np.testing.assert_allclose(w.sum(axis=0), 1.0, atol=1e-15)
    np.testing.assert_allclose(w[0], (1 - t) ** 3 / 6, atol=1e-15)
    np.testing.assert_allclose(w[3], t ** 3 / 6, atol=1e-15)
    w_, h_ = 16, 8
    jj, ii = np.mgrid[0:h_, 0:w_]
    tex = np.ones((h_, w_, 4), np.float32)
    tex[:, :, 0] = ii                         # a ramp in u
    tex[:, :, 1] = (ii % 2)                   # a checker of columns
    u = (np.array([5.5, 6.25, 7.9]) ) / w_
    v = np.full(3, 3.5 / h_)
    got = sample_texture(tex, u, v, "Cubic", extension="EXTEND")
    np.testing.assert_allclose(got[:, 0], u * w_ - 0.5, atol=1e-12)   # the ramp
    centre = sample_texture(tex, np.array([6.5 / w_]), np.array([3.5 / h_]), "Cubic")
    np.testing.assert_allclose(centre[0, 1], (1 + 0 * 4 + 1) / 6, atol=1e-12)
    # the linear one keeps the texel there
    assert sample_texture(tex, np.array([6.5 / w_]), np.array([3.5 / h_]))[0, 1] == 0.0


def test_cubic_and_extension_height_gradients_are_the_lookups_derivatives():
    """texture_gradient is the derivative of the lookup it names (finite differences)."""
    rng = np.random.default_rng(5)
    tex = rng.random((6, 9, 4)).astype(np.float32)
    u, v = rng.uniform(-0.3, 1.3, 50), rng.uniform(-0.3, 1.3, 50)
    lum = np.array([0.2126, 0.7152, 0.0722])
    for interp in ("Linear", "Cubic"):
        for ext in EXTENSIONS:
            du, dv = texture_gradient(tex, u, v, "LUMINANCE", interp, ext)
            e = 1e-6

            def hgt(a, b):
                return sample_texture(tex, a, b, interp, extension=ext)[:, :3] @ lum
            fd_u = (hgt(u + e, v) - hgt(u - e, v)) / (2 * e)
            fd_v = (hgt(u, v + e) - hgt(u, v - e)) / (2 * e)
            smooth = np.ones(50, bool)
            if interp == "Linear" or ext != "REPEAT":       # kinks at texel centres/edges
                xs, ys = u * 9 - 0.5, v * 6 - 0.5
                smooth = (np.abs(xs - np.round(xs)) > 1e-3) & (np.abs(ys - np.round(ys)) > 1e-3)
                smooth &= (np.abs(u * 9 - np.round(u * 9)) > 1e-3) & (
                    np.abs(v * 6 - np.round(v * 6)) > 1e-3)
            np.testing.assert_allclose(du[smooth], fd_u[smooth], rtol=1e-4, atol=1e-4)
            np.testing.assert_allclose(dv[smooth], fd_v[smooth], rtol=1e-4, atol=1e-4)


def test_materials_take_cubic_and_every_extension_and_refuse_others():
    for ext in EXTENSIONS:
        Material(texture_extension=ext, alpha_extension=ext, normal_map_extension=ext,
                 bump_extension=ext, texture_interpolation="Cubic")
    with pytest.raises(ValueError, match="texture_extension"):
        Material(texture_extension="WRAP")
    with pytest.raises(ValueError, match="bump_extension"):
        Material(bump_extension="CHECKER")
