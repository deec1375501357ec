"""Normal maps and alpha (issue 13): closed forms in core, then through bpy.

References: Lambert's law about the normal the Normal Map node makes (Cycles' tangent-
space formula, Strength included), the law of reflection about that normal, Cycles'
alpha mix alpha * surface + (1 - alpha) * what lies behind, transparent shadows
(1 - alpha per layer), and analytic MikkTSpace tangents of a UV-mapped quad.
"""
import numpy as np
import pytest
from conftest import bump_term

from symplectic_raytracing import core
from symplectic_raytracing.core.render import secondary as sec
from symplectic_raytracing.core.render import shading
from symplectic_raytracing.core.paths.intersect import TriangleIntersector
from symplectic_raytracing.core.render.shading import Light, Material, ShadingScene, World, shade
from symplectic_raytracing.core.paths.tracer import Tracing
from symplectic_raytracing.core.render.records import Transport

BLACK = World(color=(0, 0, 0), strength=0.0)
FLAT = core.fields.flat()


def unit(v):
    v = np.asarray(v, float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def quad(z=0.0, x0=-4.0, x1=4.0, y0=-4.0, y1=4.0):
    """Two triangles of the rectangle [x0, x1] x [y0, y1] at height z, with UVs
    u = (x - x0) / (x1 - x0), v = (y - y0) / (y1 - y0) (tangent +X, bitangent +Y)."""
    a, b, c, d = (x0, y0, z), (x1, y0, z), (x1, y1, z), (x0, y1, z)
    tris = np.array([[a, b, c], [a, c, d]], float)
    uv = np.array([[(0, 0), (1, 0), (1, 1)], [(0, 0), (1, 1), (0, 1)]], float)
    return tris, uv


def scene_of(quads, materials, lights=(), world=BLACK, tangent=(1, 0, 0), sign=1.0):
    """A ShadingScene of quads (quad k gets material k), with corner normals +Z and
    the given corner tangents / signs."""
    tris = np.concatenate([q[0] for q in quads])
    uv = np.concatenate([q[1] for q in quads])
    n = len(tris)
    scene = ShadingScene(materials=list(materials),
                         triangle_material=np.repeat(np.arange(len(quads)), 2),
                         triangle_uv=uv, lights=list(lights), world=world,
                         triangle_normals=np.tile([0.0, 0.0, 1.0], (n, 3, 1)),
                         triangle_tangents=np.tile(np.asarray(tangent, float), (n, 3, 1)),
                         triangle_tangent_sign=np.full((n, 3), sign))
    return scene, TriangleIntersector(tris)


def constant(rgb):
    """A 1x1 float32 texture (the Normal Map node's Color as one texel)."""
    return np.array([[list(rgb) + [1.0]]], np.float32)


def down_rays(points, height=5.0):
    points = np.asarray(points, float).reshape(-1, 3)
    origins = points + [0.0, 0.0, height]
    return origins, np.tile([0.0, 0.0, -1.0], (len(points), 1))


def lit(n, to_light, smooth=(0.0, 0.0, 1.0)):
    """Lambert's cosine about the mapped normal ``n`` times Cycles' bump shadowing term
    (the light a normal-mapped diffuse surface takes from a unit direction)."""
    return max(np.dot(n, to_light), 0.0) * bump_term(smooth, n, to_light)


def mapped_normal(colour, strength=1.0, t=(1, 0, 0), n=(0, 0, 1), sign=1.0):
    """Cycles' tangent-space Normal Map node, written out from its definition."""
    c = 2.0 * (np.asarray(colour, np.float32).astype(float) - 0.5)
    x, y = c[0] * strength, c[1] * strength
    z = 1.0 + (c[2] - 1.0) * min(max(strength, 0.0), 1.0)
    t, n = np.asarray(t, float), np.asarray(n, float)
    b = sign * np.cross(n, t)
    return unit(x * t + y * b + z * n)


SUNS = [Light(kind="SUN", direction=unit(d), power=3.0)
        for d in ([0, 0, -1], [-1, 0, -1], [1, 0.5, -1], [0.3, -1, -0.8])]
POINTS = [(0.3, -0.2, 0.0), (-1.7, 2.1, 0.0), (2.9, 0.4, 0.0)]


# ------------------------------------------------------------------- normal maps

def test_a_flat_normal_map_changes_nothing():
    plain = Material(base_color=(0.8, 0.6, 0.4))
    flat = Material(base_color=(0.8, 0.6, 0.4), normal_map=constant((0.5, 0.5, 1.0)))
    o, d = down_rays(POINTS)
    for sun in SUNS:
        a, tris = scene_of([quad()], [plain], [sun])
        b, _ = scene_of([quad()], [flat], [sun])
        res = core.trace(FLAT, o, d, intersect=tris)
        # (0.5, 0.5, 1) -> (0, 0, 1): the interpolated unit normal itself, exactly
        np.testing.assert_array_equal(shade(res, a, tris), shade(res, b, tris))


@pytest.mark.parametrize("strength", [1.0, 0.0, 0.4, 2.5])
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_tilted_normal_map_is_lambert_about_the_tilted_normal(strength, sign):
    colour = (0.5 + 0.5 * np.sin(0.5), 0.5 - 0.5 * 0.3, 0.5 + 0.5 * 0.8)
    mat = Material(base_color=(1, 1, 1), normal_map=constant(colour),
                   normal_map_strength=strength)
    o, d = down_rays(POINTS)
    n = mapped_normal(colour, strength, sign=sign)
    if strength == 0.0:
        np.testing.assert_array_equal(n, [0, 0, 1])       # strength 0: no map
    for sun in SUNS:
        scene, tris = scene_of([quad()], [mat], [sun], sign=sign)
        res = core.trace(FLAT, o, d, intersect=tris)
        expected = 3.0 * lit(n, -sun.direction) / np.pi
        # float64 shading of the same formula: only rounding differs
        np.testing.assert_allclose(shade(res, scene, tris)[:, :3], expected, rtol=1e-6,
                                   atol=1e-7)


def test_a_normal_map_turns_with_the_tangent_and_to_the_side_seen_from():
    colour = (0.8, 0.5, 0.7)
    mat = Material(base_color=(1, 1, 1), normal_map=constant(colour))
    sun = Light(kind="SUN", direction=unit([-1, -1, -1]), power=np.pi)
    o, d = down_rays(POINTS)
    # tangent +Y: the map's x leans towards +Y (B = N x T = -X)
    scene, tris = scene_of([quad()], [mat], [sun], tangent=(0, 1, 0))
    res = core.trace(FLAT, o, d, intersect=tris)
    n = mapped_normal(colour, t=(0, 1, 0))
    np.testing.assert_allclose(shade(res, scene, tris)[:, 0], lit(n, -sun.direction),
                               rtol=1e-6)
    # seen from below (rays going up), the mapped normal is turned down with the face
    below = Light(kind="SUN", direction=unit([1, 1, 1]), power=np.pi)
    scene, tris = scene_of([quad()], [mat], [below], tangent=(0, 1, 0))
    res = core.trace(FLAT, o - [0, 0, 10.0], -d, intersect=tris)
    np.testing.assert_allclose(shade(res, scene, tris)[:, 0], lit(-n, -below.direction, (0, 0, -1)),
                               rtol=1e-6)


def test_world_space_normal_map_and_its_strength_blend():
    colour = (0.7, 0.45, 0.9)
    sun = Light(kind="SUN", direction=unit([-0.5, 0.2, -1]), power=np.pi)
    o, d = down_rays(POINTS)
    for space, flip in (("WORLD", 1.0), ("BLENDER_WORLD", -1.0)):
        for strength in (1.0, 0.3):
            mat = Material(base_color=(1, 1, 1), normal_map=constant(colour),
                           normal_map_space=space, normal_map_strength=strength)
            scene, tris = scene_of([quad()], [mat], [sun])
            res = core.trace(FLAT, o, d, intersect=tris)
            c = 2 * (np.asarray(colour, np.float32).astype(float) - 0.5)
            c[1:] *= flip
            n = unit(c)
            n = unit([0, 0, 1] + (n - [0, 0, 1]) * strength)   # Cycles' linear blend
            np.testing.assert_allclose(shade(res, scene, tris)[:, 0],
                                       lit(n, -sun.direction), rtol=1e-6)


def test_object_space_normal_map_goes_through_the_instances_normal_matrix():
    colour = (0.62, 0.41, 0.93)
    sun = Light(kind="SUN", direction=unit([-0.5, 0.3, -1]), power=np.pi)
    o, d = down_rays(POINTS)
    angle = 0.3                                  # the instance is turned about Z
    turn = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0],
                     [0, 0, 1.0]])
    normal_matrix = np.linalg.inv(turn @ np.diag([1.0, 2.0, 1.0])).T
    for space, flip in (("OBJECT", 1.0), ("BLENDER_OBJECT", -1.0)):
        mat = Material(base_color=(1, 1, 1), normal_map=constant(colour),
                       normal_map_space=space)
        scene, tris = scene_of([quad()], [mat], [sun])
        scene.object_normal_matrices = normal_matrix[None]
        res = core.trace(FLAT, o, d, intersect=tris)
        c = 2 * (np.asarray(colour, np.float32).astype(float) - 0.5)
        c[1:] *= flip
        n = unit(normal_matrix @ c)
        np.testing.assert_allclose(shade(res, scene, tris)[:, 0], lit(n, -sun.direction),
                                   rtol=1e-6)
        # no matrix for the instance: the normal is left as it is
        scene.object_normal_matrices = None
        np.testing.assert_allclose(shade(res, scene, tris)[:, 0], -sun.direction[2],
                                   rtol=1e-6)


def test_a_mirror_with_a_tilted_normal_map_reflects_about_the_tilted_normal():
    colour = (0.5 + 0.5 * 0.25, 0.5 - 0.5 * 0.1, 0.5 + 0.5 * 0.95)
    mirror = Material(base_color=(1, 1, 1), metallic=1.0, roughness=0.0,
                      normal_map=constant(colour))
    scene, tris = scene_of([quad()], [mirror])
    o, d = down_rays(POINTS)
    d = unit(d + [0.1, 0.05, 0.0])
    bounces = sec.SecondaryRays(Tracing(FLAT), tris)
    res = core.trace(FLAT, o, d, intersect=tris)
    rays = bounces.spawn(res.position, res.direction, res.hit, scene, bounces.keys(len(res)))
    n = mapped_normal(colour)
    reflected = rays.directions[rays.kind == 0]
    np.testing.assert_allclose(reflected, d - 2 * (d @ n)[:, None] * n, atol=1e-12)
    # the geometric normal still places the ray: it starts above the plane
    assert np.all(rays.origins[rays.kind == 0][:, 2] > 0)


# ------------------------------------------------------------------------- alpha

def emitter(rgb, alpha=1.0, **kw):
    return Material(base_color=(0, 0, 0), emission=rgb, alpha=alpha, **kw)


def test_an_alpha_plane_mixes_alpha_front_with_one_minus_alpha_behind():
    front, behind = np.array([1.0, 0.2, 0.1]), np.array([0.1, 0.5, 2.0])
    scene, tris = scene_of([quad(1.0), quad(0.0)], [emitter(front, 0.3), emitter(behind)])
    o, d = down_rays(POINTS)
    res = core.trace(FLAT, o, d, intersect=tris)
    bounces = sec.SecondaryRays(Tracing(FLAT), tris)
    # float64 radiance (shade rounds to float32): the mix, to rounding
    np.testing.assert_allclose(shading.radiance(res, scene, tris, secondary=bounces),
                               np.tile(0.3 * front + 0.7 * behind, (len(o), 1)), rtol=1e-12)
    # a lit diffuse plane behind: 0.7 of its Lambert colour (no light from the front
    # plane's shadow here: the sun is beside it)
    sun = Light(kind="SUN", direction=(0, 0, -1), power=np.pi)
    lit, tris = scene_of([quad(1.0, -4, 0), quad(0.0)],
                         [emitter(front, 0.3), Material(base_color=(0.5, 0.5, 0.5))],
                         [sun])
    pts = [(-1.0, 0.5, 0.0), (-3.0, -2.0, 0.0)]
    o, d = down_rays(pts)
    res = core.trace(FLAT, o, d, intersect=tris)
    tilt = Light(kind="SUN", direction=unit([-1, 0, -0.01]), power=np.pi)  # not through it
    lit.lights = [tilt]
    e = 0.5 * max(unit([1, 0, 0.01]) @ [0, 0, 1], 0)
    np.testing.assert_allclose(shading.radiance(res, lit, tris, secondary=bounces),
                               np.tile(0.3 * front + 0.7 * e, (2, 1)), rtol=1e-12)


def test_a_shadow_through_an_alpha_plane_is_one_minus_alpha_of_the_light():
    to_sun = unit([2.0, 0.0, 1.0])          # from (-1, y, 0) it crosses z = 1 at x = 1
    sun = Light(kind="SUN", direction=-to_sun, power=2.0)
    o, d = down_rays([(-1.0, 0.3, 0.0), (-1.5, -0.4, 0.0)])
    white = Material(base_color=(1, 1, 1))
    full = 2.0 * to_sun[2] / np.pi
    for alphas in ([0.3], [1.0], [0.0], [0.25, 0.6]):
        quads = [quad(1.0 + 0.2 * k, 0.0, 4.0) for k in range(len(alphas))] + [quad(0.0)]
        mats = [Material(base_color=(1, 1, 1), alpha=a) for a in alphas] + [white]
        scene, tris = scene_of(quads, mats, [sun])
        res = core.trace(FLAT, o, d, intersect=tris)
        assert np.all(res.hit.primitive >= 2 * len(alphas))       # the camera sees the floor
        np.testing.assert_allclose(shading.radiance(res, scene, tris)[:, 0],
                                   full * np.prod(1 - np.array(alphas)), rtol=1e-12,
                                   atol=1e-15)
    # past TRANSPARENT_MAX_BOUNCES layers a shadow ray counts as blocked (as Cycles)
    layers = [Material(alpha=0.0)] * 2
    scene, tris = scene_of([quad(1.0, 0, 4), quad(1.2, 0, 4)], layers)
    orig = np.array([[-1.0, 0.3, 1e-3]])
    assert shading.shadow_transmittance(scene, tris, orig, to_sun[None], [np.inf])[0] == 1.0
    assert shading.shadow_transmittance(scene, tris, orig, to_sun[None], [np.inf],
                                        max_bounces=1)[0] == 0.0


def test_alpha_from_a_texture_alpha_channel_cuts_out_the_mask():
    front, behind = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
    mask = np.zeros((1, 2, 4), np.float32)
    mask[0, 1, 3] = 1.0                      # left half (u < 0.5) cut out, right opaque
    cut = emitter(front, alpha_texture=mask, alpha_interpolation="Closest")
    scene, tris = scene_of([quad(1.0), quad(0.0)], [cut, emitter(behind)])
    xs = np.array([-3.0, -1.0, -0.1, 0.1, 1.0, 3.5])
    o, d = down_rays(np.stack([xs, np.full(6, 0.3), np.zeros(6)], axis=1))
    res = core.trace(FLAT, o, d, intersect=tris)
    out = shade(res, scene, tris, secondary=sec.SecondaryRays(Tracing(FLAT), tris))
    np.testing.assert_array_equal(out[:, :3], np.where((xs < 0)[:, None], behind, front))


def test_film_transparent_carries_what_is_seen_of_the_world_through_alpha():
    front, behind = np.array([1.0, 0.2, 0.1]), np.array([0.1, 0.5, 2.0])
    sky = World(color=(0.2, 0.3, 0.4), strength=1.0)
    # front plane over the world only where x < 0, over an opaque plane elsewhere
    scene, tris = scene_of([quad(1.0), quad(0.0, 0.0, 4.0)],
                           [emitter(front, 0.3), emitter(behind)], world=sky)
    o, d = down_rays([(-2.0, 0.0, 0.0), (2.0, 0.0, 0.0), (6.0, 0.0, 0.0)])
    res = core.trace(FLAT, o, d, intersect=tris)
    bounces = sec.SecondaryRays(Tracing(FLAT), tris)
    out = shade(res, scene, tris, secondary=bounces, film_transparent=True)
    np.testing.assert_allclose(out[0], list(0.3 * front) + [0.3], rtol=1e-6)  # float32
    np.testing.assert_allclose(out[1], list(0.3 * front + 0.7 * behind) + [1.0], rtol=1e-6)
    np.testing.assert_array_equal(out[2], [0, 0, 0, 0])          # the world itself
    # without Film Transparent the world shows through and alpha is 1
    opaque = shade(res, scene, tris, secondary=bounces)
    np.testing.assert_allclose(opaque[0, :3], 0.3 * front + 0.7 * sky.color, rtol=1e-6)
    assert np.all(opaque[:, 3] == 1)


def test_transparent_depth_limits_the_layers_a_ray_passes():
    layers = [emitter((0.1 * k, 0, 0), 0.5) for k in range(1, 4)] + [emitter((0, 0, 1))]
    scene, tris = scene_of([quad(3.0 - k) for k in range(4)], layers)
    o, d = down_rays([(0.5, 0.5, 0.0)])
    res = core.trace(FLAT, o, d, intersect=tris)
    for depth in (0, 1, 2, 3):
        bounces = sec.SecondaryRays(Tracing(FLAT), tris, Transport(transparent_depth=depth))
        want = sum(0.5 ** (k + 1) * 0.1 * (k + 1) for k in range(min(depth + 1, 3)))
        blue = 0.5 ** 3 if depth >= 3 else 0.0
        np.testing.assert_allclose(shading.radiance(res, scene, tris, secondary=bounces)[0],
                                   [want, 0, blue], rtol=1e-12)
    with pytest.raises(ValueError, match="transparent_depth"):
        sec.SecondaryRays(Tracing(FLAT), None, Transport(transparent_depth=-1))


def test_opaque_scenes_make_no_extra_intersector_calls():
    """alpha 1 and no normal map: one shadow call per light and chunk, as before."""
    calls = []

    class Counting(TriangleIntersector):
        def __call__(self, o, v, t):
            calls.append(len(o))
            return super().__call__(o, v, t)

    tris = np.concatenate([quad(1.0, 0, 4)[0], quad(0.0)[0]])
    counting = Counting(tris)
    scene, _ = scene_of([quad(1.0, 0, 4), quad(0.0)],
                        [Material(), Material(metallic=0.0)], SUNS[:2])
    o, d = down_rays(POINTS)
    res = core.trace(FLAT, o, d, intersect=counting)
    calls.clear()
    shade(res, scene, counting, secondary=sec.SecondaryRays(Tracing(FLAT), counting))
    assert calls == [len(POINTS)] * 2
    assert not scene.see_through


def test_bad_alpha_and_normal_map_values_are_refused_with_the_field_named():
    for kwargs, field in (({"alpha": 1.5}, "Material.alpha"),
                          ({"normal_map_strength": -1}, "normal_map_strength"),
                          ({"normal_map_space": "CAMERA"}, "normal_map_space"),
                          ({"normal_map": np.zeros((2, 2))}, "Material.normal_map"),
                          ({"alpha_interpolation": "Smart"}, "alpha_interpolation")):
        with pytest.raises(ValueError, match=field):
            Material(**kwargs)
    with pytest.raises(ValueError, match="triangle_tangent_sign"):
        ShadingScene(materials=[Material()], triangle_material=[0],
                     triangle_tangents=np.zeros((1, 3, 3)))


def test_bump_shadowing_is_cycles_term_and_darkens_bumps_past_the_terminator():
    """core.render.shading.bump_shadowing against the term written out from Cycles' source
    (conftest.bump_term), over random tilts and light directions; 0 for light from
    behind the smooth surface that the bump faces, 1 where the map changes nothing; and what it means: a bump
    tilted towards a grazing sun is lit less than Lambert about the bump says."""
    rng = np.random.default_rng(7)
    smooth = np.tile([0.0, 0.0, 1.0], (400, 1))
    mapped = np.column_stack([rng.normal(0, 0.6, (400, 2)), np.ones(400)])
    mapped /= np.linalg.norm(mapped, axis=1, keepdims=True)
    light = rng.normal(size=(400, 3))
    light /= np.linalg.norm(light, axis=1, keepdims=True)
    got = shading.bump_shadowing(smooth, mapped, light)
    want = [bump_term(s, m, w) for s, m, w in zip(smooth, mapped, light)]
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
    # from behind the smooth surface but in front of the bump: no light leaks through
    leak = (light[:, 2] < 0) & (np.einsum("ij,ij->i", mapped, light) > 0)
    assert leak.sum() > 5 and np.all(got[leak] == 0.0)
    front = light[:, 2] > 0
    assert np.any(got[front] < 1.0) and np.all(got[front] <= 1.0)  # a smoothing, in [0, 1]
    assert np.all(shading.bump_shadowing(smooth, smooth, light) == 1.0)
    # the specular layer takes only the validity test: 0 or 1
    valid = shading.bump_shadowing(smooth, mapped, light, diffuse=False)
    assert set(np.unique(valid)) <= {0.0, 1.0}
    # a grazing sun (5 deg up) on a bump tilted 30 deg towards it
    n = unit([np.sin(0.52), 0.0, np.cos(0.52)])
    to_sun = unit([np.cos(0.087), 0.0, np.sin(0.087)])
    g = shading.bump_shadowing(smooth[:1], n[None], to_sun[None])[0]
    assert 0.5 < g < 0.95


def test_a_normal_mapped_floors_bounce_rays_take_the_bump_term():
    """The diffuse bounce ray off a normal-mapped floor under a uniform world carries
    Cycles' bump term at its sampled direction (bsdf_sample multiplies it in): the
    floor gets albedo * L * E[bump term] (cosine-weighted about the mapped normal), not
    albedo * L as an unmapped floor does."""
    colour = (0.5 + 0.5 * np.sin(0.6), 0.5, 0.5 + 0.5 * np.cos(0.6))
    world = World(color=(1.0, 1.0, 1.0))
    o, d = down_rays([(0.1 * k, -0.05 * k, 0.0) for k in range(-20, 20)])
    o, d = np.repeat(o, 64, axis=0), np.repeat(d, 64, axis=0)
    keys = np.arange(len(o), dtype=np.uint64) * np.uint64(7919)
    out = {}
    for label, nm in (("plain", None), ("mapped", constant(colour))):
        mat = Material(base_color=(0.5, 0.5, 0.5), normal_map=nm)
        scene, tris = scene_of([quad()], [mat], world=world)
        res = core.trace(FLAT, o, d, intersect=tris)
        rays = sec.SecondaryRays(Tracing(FLAT), None, Transport(diffuse_bounces=0))
        out[label] = shade(res, scene, tris, secondary=rays, keys=keys)[:, 0].astype(float)
    np.testing.assert_allclose(out["plain"], 0.5, rtol=1e-6)
    n = mapped_normal(colour)
    # E over the cosine lobe about n of the term, with the part below the floor cut
    # (those bounce rays start into the floor: weight 0), by quadrature
    th, ph = np.meshgrid((np.arange(200) + 0.5) / 200 * np.pi / 2,
                         (np.arange(400) + 0.5) / 400 * 2 * np.pi, indexing="ij")
    t1 = unit(np.cross(n, [0.0, 1.0, 0.0]))
    t2 = np.cross(n, t1)
    w = (np.sin(th) * np.cos(ph))[..., None] * t1 + (np.sin(th) * np.sin(ph))[..., None] \
        * t2 + np.cos(th)[..., None] * n
    pdf_w = np.cos(th) * np.sin(th) / np.pi * (np.pi / 2 / 200) * (2 * np.pi / 400)
    terms = np.array([[bump_term((0, 0, 1), n, v) if v[2] > 0 else 0.0 for v in row]
                      for row in w])
    expected = 0.5 * float(np.sum(terms * pdf_w))
    assert expected < 0.49                                   # the term matters here
    mean = out["mapped"].mean()
    se = out["mapped"].std() / np.sqrt(len(out["mapped"]))
    assert abs(mean - expected) < 4.5 * se + 1e-3, (mean, expected, se)


# ------------------------------------------------------------------- holdout

def test_a_holdout_is_a_hole_for_camera_rays_only():
    """Cycles' Holdout: a camera ray that ends on a holdout quad gives colour 0 and
    alpha 0 (Film Transparent or not); behind an alpha quad of alpha a the image keeps
    alpha a; the holdout still casts its shadow; seen in a mirror it shades as its
    material (only camera rays and their continuations make holes)."""
    white = Material(base_color=(1, 1, 1))
    held = Material(base_color=(0.2, 0.9, 0.2))
    sun = Light(kind="SUN", direction=(0.0, 0.0, -1.0), power=np.pi)
    floor, roof = quad(z=0.0), quad(z=1.0, x0=-1.0, x1=1.0, y0=-1.0, y1=1.0)
    scene, tris = scene_of([floor, roof], [white, held], [sun],
                           world=World(color=(0.3, 0.3, 0.3)))
    scene.triangle_holdout = np.array([False, False, True, True])
    o, d = down_rays([(0.0, 0.0, 0.0), (3.0, 3.0, 0.0)])
    res = core.trace(FLAT, o, d, intersect=tris)
    for transparent in (False, True):
        rgba = shade(res, scene, tris, film_transparent=transparent)
        np.testing.assert_array_equal(rgba[0], 0.0)          # the hole
        # beside it: the lit floor (sun S/pi = 1, plus the ambient 0.3 where its one
        # occlusion ray sees the world: issue 21, the roof may block it), alpha 1
        assert any(np.allclose(rgba[1], [c, c, c, 1.0], rtol=1e-6) for c in (1.0, 1.3))
    # the floor under the roof, seen from the side below the roof: in its shadow
    side = core.trace(FLAT, [[0.0, -6.0, 0.5]], [unit([0.0, 6.0, -0.5])], intersect=tris)
    shadowed = shade(side, scene, tris)[0]       # the ambient 0.3 where its ray sees the world
    assert any(np.allclose(shadowed, [c, c, c, 1.0], rtol=1e-6) for c in (0.0, 0.3))
    # behind an alpha quad of alpha 0.25: alpha 0.25 remains, colour 0.25 of the glass's
    glass = Material(base_color=(1, 1, 1), alpha=0.25, emission=(0.8, 0.8, 0.8))
    veil = quad(z=2.0, x0=-1.0, x1=1.0, y0=-1.0, y1=1.0)
    scene2, tris2 = scene_of([floor, roof, veil], [white, held, glass], [sun],
                             world=World(color=(0.3, 0.3, 0.3)))
    scene2.triangle_holdout = np.array([False, False, True, True, False, False])
    res2 = core.trace(FLAT, o[:1], d[:1], intersect=tris2)
    rgba2 = shade(res2, scene2, tris2, secondary=sec.SecondaryRays(Tracing(FLAT), tris2))
    assert rgba2[0, 3] == np.float32(0.25)
    opaque, opaque_tris = scene_of([veil], [Material(base_color=(1, 1, 1),
                                                     emission=(0.8, 0.8, 0.8))], [sun],
                                   world=World(color=(0.3, 0.3, 0.3)))
    veil_alone = shade(core.trace(FLAT, o[:1], d[:1], intersect=opaque_tris), opaque,
                       opaque_tris)[0, :3]
    # the veil's quarter, nothing from behind it
    np.testing.assert_allclose(rgba2[0, :3], 0.25 * veil_alone, rtol=1e-6)
    # seen in a mirror: the holdout shades as its material (the camera ray ends on the
    # mirror floor at x = 1, its reflection meets the holdout roof from below at x = 0)
    mirror = Material(base_color=(1, 1, 1), metallic=1.0, roughness=0.0)
    scene3, tris3 = scene_of([floor, roof], [mirror, held], [sun],
                             world=World(color=(0.3, 0.3, 0.3)))
    scene3.triangle_holdout = np.array([False, False, True, True])
    ray = core.trace(FLAT, [[1.5, 0.0, 0.5]], [unit([-1.0, 0.0, -1.0])], intersect=tris3)
    seen = shade(ray, scene3, tris3, secondary=sec.SecondaryRays(Tracing(FLAT), tris3))
    # the roof's underside: no sun, the ambient world times its green albedo
    # (where its occlusion ray sees the world past the floor: issue 21; the floor below
    # blocks most of the underside's hemisphere)
    assert np.allclose(seen[0], [0.06, 0.27, 0.06, 1.0], rtol=1e-6) or np.allclose(
        seen[0], [0.0, 0.0, 0.0, 1.0])


# ------------------------------------------------------------------- bump node

@pytest.mark.parametrize("strength,invert", [(1.0, False), (0.4, False), (1.0, True)])
def test_a_bump_ramp_tilts_the_normal_by_distance_times_the_height_gradient(strength,
                                                                           invert):
    """A height that grows linearly along u (a 16 x 1 ramp texture, read between texel
    centres) on the 8 m quad (u = (x + 4) / 8): dh/dx = c / 8, so Cycles' bump gives
    n' = normalize(N - Distance (c / 8) X) (Invert: + Distance), mixed with N by
    Strength; the sun's light is Lambert about n' times the bump shadowing term."""
    c, dist = 2.0, 0.9
    ramp = np.ones((1, 16, 4), np.float32)
    ramp[0, :, :3] = (c * (np.arange(16) + 0.5) / 16)[:, None]
    mat = Material(base_color=(1, 1, 1), bump_map=ramp, bump_distance=dist,
                   bump_strength=strength, bump_invert=invert)
    sun = Light(kind="SUN", direction=unit([-0.6, 0.2, -1.0]), power=np.pi)
    scene, tris = scene_of([quad()], [mat], [sun])
    scene.triangle_corners = np.concatenate([quad()[0]]).astype(np.float32)
    o, d = down_rays([(-1.5, 0.3, 0.0), (0.4, -2.0, 0.0), (2.2, 1.1, 0.0)])
    res = core.trace(FLAT, o, d, intersect=tris)
    k = (-1.0 if invert else 1.0) * dist * c / 8.0
    n = unit(np.array([0.0, 0.0, 1.0]) - k * np.array([1.0, 0.0, 0.0]))
    n = unit(strength * n + (1 - strength) * np.array([0.0, 0.0, 1.0]))
    to_sun = -sun.direction
    expected = max(n @ to_sun, 0.0) * bump_term((0, 0, 1), n, to_sun)
    np.testing.assert_allclose(shade(res, scene, tris)[:, 0], expected, rtol=1e-6)
    flat = max(to_sun[2], 0.0)
    assert abs(expected - flat) > 0.02                       # the bump matters here


def test_bump_settings_are_checked():
    with pytest.raises(ValueError, match="bump_channel must be one of"):
        Material(bump_channel="RED")
    with pytest.raises(ValueError, match="bump_strength must be in"):
        Material(bump_strength=1.5)
    with pytest.raises(ValueError, match="bump_invert must be True or False"):
        Material(bump_invert="yes")
