"""Straight rays against Cycles: same scene, same camera, same materials (issue 13,
item 4). The harness is tests/cycles_compare.py (its docstring says how a case reads);
each case states its Cycles light paths, sample counts and systematic allowance."""
import math

import numpy as np
import pytest

from conftest import EnabledPackage  # noqa: E402

bpy = pytest.importorskip("bpy")

import cycles_compare as cc  # noqa: E402

pytestmark = pytest.mark.bpy


@pytest.fixture(scope="module")
def ext(symplectic_extension):
    e = EnabledPackage(symplectic_extension)
    yield e
    e.operators.engine.KEEP_BUFFERS = False


def floor_and_ball(colour=(0.8, 0.8, 0.8), ball=(0.7, 0.3, 0.2)):
    scene = cc.new_scene()
    cc.add_plane(scene, size=8, material=cc.diffuse("Floor", colour), pass_index=1)
    cc.add_sphere(scene, radius=0.8, location=(0.3, 0.4, 0.8),
                  material=cc.diffuse("Ball", ball), pass_index=2)
    return scene


LIGHTS = {
    "point": dict(kind="POINT", location=(-1.5, -1.0, 3.0), power=600.0),
    "sun": dict(kind="SUN", location=(0, 0, 5), power=3.0,
                rotation=(math.radians(35), 0.0, math.radians(-30))),
    "spot": dict(kind="SPOT", location=(-1.0, -1.5, 3.5), power=900.0,
                 rotation=(math.radians(25), 0.0, math.radians(-20)),
                 spot_size=math.radians(50), spot_blend=0.3),
    "area": dict(kind="AREA", location=(-1.0, -0.5, 3.0), power=500.0,
                 rotation=(math.radians(15), 0.0, 0.0), size=0.5, shape="SQUARE"),
    # lights with a size: a sphere light (Radius), a wide sun (Angle 10 deg), a
    # rectangle turned about its normal
    "sphere": dict(kind="POINT", location=(-1.5, -1.0, 3.0), power=600.0,
                   shadow_soft_size=0.5),
    "spot_sphere": dict(kind="SPOT", location=(-1.0, -1.5, 3.5), power=900.0,
                        rotation=(math.radians(25), 0.0, math.radians(-20)),
                        spot_size=math.radians(50), spot_blend=0.3, shadow_soft_size=0.4),
    "sun_angle": dict(kind="SUN", location=(0, 0, 5), power=3.0, angle=math.radians(10),
                      rotation=(math.radians(35), 0.0, math.radians(-30))),
    "rectangle": dict(kind="AREA", location=(-0.5, -0.5, 2.8), power=500.0,
                      rotation=(math.radians(10), 0.0, math.radians(30)), size=1.2,
                      size_y=0.4, shape="RECTANGLE"),
    # Normalize off: the power is per square metre of the light
    "disk_unnormalised": dict(kind="AREA", location=(-1.0, -0.5, 3.0), power=900.0,
                              rotation=(math.radians(15), 0.0, 0.0), size=0.7,
                              shape="DISK", normalize=False),
}


#: stated allowances (fraction of the region mean) beyond 4.5 standard errors: none.
#: Found by these cases and fixed in core/render/shading.py: area lights were 4/pi too dark
#: (radiance P / (4 A) instead of Cycles' P / (pi A)), sphere lights 2-5 % too bright
#: (Cycles' d^2 / (d^2 + r^2) normalisation).
SYSTEMATIC_DIRECT = dict.fromkeys(LIGHTS, 0.0)


@pytest.mark.parametrize("light", sorted(LIGHTS))
def test_direct_light(ext, light):
    """Diffuse floor and ball under one light, Cycles at 0 bounces."""
    scene = floor_and_ball()
    cc.add_light(scene, **LIGHTS[light])
    report = cc.compare(scene, ext, cycles_samples=64, samples=16, bounces=cc.DIRECT)
    print(light, report.labels(), report.mask_mismatches, report.worst())
    report.check(systematic=SYSTEMATIC_DIRECT[light])



def emissive_room(scene):
    """Three emitting planes of different colours around the origin (below, behind,
    left): an asymmetric surround that mirrors and glass show, lit by nothing."""
    cc.add_plane(scene, size=10, location=(0, 0, -1.2),
                 material=cc.emission("Below", (0.2, 0.5, 1.0), 1.0), pass_index=1)
    cc.add_plane(scene, size=10, location=(0, 4, 2), rotation=(math.pi / 2, 0, 0),
                 material=cc.emission("Behind", (1.0, 0.6, 0.2), 2.0), pass_index=3)
    cc.add_plane(scene, size=6, location=(-3, 0, 1), rotation=(0, math.pi / 2, 0),
                 material=cc.emission("Left", (0.3, 1.0, 0.3), 3.0), pass_index=4)


def test_mirror_sphere(ext):
    """A metallic 1, roughness 0 sphere (tinted) among emitters: Cycles' glossy bounces
    4. Ours: Schlick's Fresnel with F0 = the base colour; Cycles' metal uses the F82
    tint model (white tint): they differ by a few % only at grazing angles, on the
    silhouette's edge pixels, which the comparison leaves out: no allowance."""
    scene = cc.new_scene(camera=(0.0, -6.0, 1.5), target=(0.0, 0.0, 0.6))
    emissive_room(scene)
    cc.add_sphere(scene, radius=1.0, location=(0.0, 0.0, 0.6), pass_index=2,
                  material=cc.principled("Mirror", (0.9, 0.7, 0.5), Metallic=1.0,
                                         Roughness=0.0))
    report = cc.compare(scene, ext, cycles_samples=256, samples=16, bounces=cc.MIRROR)
    print("mirror", report.labels(), report.mask_mismatches, report.worst({2}))
    print("\n".join(report.failures(labels={2})))

    report.check(systematic=0.0)


#: ours leaves out branches whose throughput falls below core.render.secondary.MIN_WEIGHT
#: (1/256 = 0.39 %): measured 0.43 % darker in blue (the internal reflections that see
#: the blue floor), 5.8 standard errors; the allowance is that cut-off, rounded up
GLASS_CUTOFF = 0.005


def test_glass_sphere(ext):
    """A transmission 1, IOR 1.45, roughness 0 sphere among emitters: Cycles' glossy and
    transmission bounces 4, ours 4 generations of secondary rays."""
    scene = cc.new_scene(camera=(0.0, -6.0, 1.5), target=(0.0, 0.0, 0.6))
    emissive_room(scene)
    cc.add_sphere(scene, radius=1.0, location=(0.0, 0.0, 0.6), pass_index=2,
                  material=cc.principled("Glass", (1.0, 1.0, 1.0), Transmission_Weight=1.0,
                                         IOR=1.45, Roughness=0.0, Specular_IOR_Level=0.5))
    report = cc.compare(scene, ext, cycles_samples=256, samples=16, bounces=cc.GLASS)
    print("glass", report.labels(), report.mask_mismatches, report.worst({2}))
    report.check(systematic=GLASS_CUTOFF)


def test_image_textured_plane(ext):
    """A float image (a smooth pattern and a checker) on a diffuse plane under a point
    light: UVs, bilinear lookups and the light as Cycles has them."""
    scene = cc.new_scene(camera=(0.0, -4.0, 3.0), target=(0.0, 0.0, 0.0))
    w = h = 16
    image = bpy.data.images.new("Compare Texture", w, h, float_buffer=True)
    jj, ii = np.mgrid[0:h, 0:w]
    px = np.ones((h, w, 4), np.float32)
    px[:, :, 0] = 0.2 + 0.7 * ii / (w - 1)
    px[:, :, 1] = 0.2 + 0.7 * jj / (h - 1)
    px[:, :, 2] = np.where((ii // 4 + jj // 4) % 2 == 0, 0.9, 0.1)
    image.pixels.foreach_set(px.ravel())
    mat = cc.diffuse("Textured")
    tree = mat.node_tree
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image = image
    tree.links.new(tex.outputs["Color"], tree.nodes["Principled BSDF"].inputs["Base Color"])
    cc.add_plane(scene, size=4, material=mat, pass_index=1)
    cc.add_light(scene, "POINT", (0.5, -1.0, 2.5), power=500.0)
    report = cc.compare(scene, ext, cycles_samples=64, samples=4, bounces=cc.DIRECT)
    print("texture", report.labels(), report.mask_mismatches, report.worst())
    report.check(systematic=0.0)


@pytest.mark.parametrize("extension,interpolation", [("CLIP", "Linear"),
                                                     ("MIRROR", "Cubic"),
                                                     ("EXTEND", "Linear"),
                                                     ("REPEAT", "Cubic")])
def test_image_texture_extension_and_cubic(ext, extension, interpolation):
    """An 8 x 8 float image on a plane whose UVs run from -0.5 to 1.5 (so three
    quarters of it lies outside the image), under a point light at 0 bounces: Cycles'
    Extension (Clip transparent black, Mirror, Extend, Repeat) and its bicubic
    B-spline against ours (core.render.shading.sample_texture). (Closest is left out:
    its hard texel edges sat about 0.1 pixel off Cycles' in one region crossed by an
    edge, 70 SE there, every other region within 3 SE; docs/cycles.md.)"""
    scene = cc.new_scene(camera=(0.0, -4.0, 3.0), target=(0.0, 0.0, 0.0))
    w = h = 8
    image = bpy.data.images.new("Extension Texture", w, h, float_buffer=True)
    jj, ii = np.mgrid[0:h, 0:w]
    px = np.ones((h, w, 4), np.float32)
    px[:, :, 0] = 0.1 + 0.8 * ii / (w - 1)
    px[:, :, 1] = 0.1 + 0.8 * jj / (h - 1)
    px[:, :, 2] = np.where((ii // 2 + jj // 2) % 2 == 0, 0.9, 0.1)
    image.pixels.foreach_set(px.ravel())
    mat = cc.diffuse("Extended")
    tree = mat.node_tree
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image = image
    tex.extension, tex.interpolation = extension, interpolation
    tree.links.new(tex.outputs["Color"], tree.nodes["Principled BSDF"].inputs["Base Color"])
    plane = cc.add_plane(scene, size=4, material=mat, pass_index=1)
    uv = plane.data.uv_layers.active.data
    for loop in uv:
        loop.uv = (2.0 * loop.uv[0] - 0.5, 2.0 * loop.uv[1] - 0.5)
    cc.add_light(scene, "POINT", (0.5, -1.0, 2.5), power=500.0)
    report = cc.compare(scene, ext, cycles_samples=64, samples=4, bounces=cc.DIRECT)
    assert not report.warnings, report.warnings
    print("extension", extension, interpolation, report.labels(), report.mask_mismatches,
          report.worst())
    print("\n".join(report.failures()))
    report.check(systematic=0.0)


def test_soft_shadows_from_an_area_light(ext):
    """A 1.5 m disk light close above the ball: a wide penumbra on the floor."""
    scene = floor_and_ball()
    cc.add_light(scene, "AREA", (0.0, 0.5, 2.6), power=400.0, shape="DISK", size=1.5)
    report = cc.compare(scene, ext, cycles_samples=128, samples=16, bounces=cc.DIRECT)
    print("soft", report.labels(), report.mask_mismatches, report.worst())
    report.check(systematic=0.0)


@pytest.mark.slow
def test_sky_texture_world_seen_directly(ext):
    """A Sky Texture world (not read exactly: baked by Cycles at 1024 x 512) seen by the
    camera from 7 to 43 deg above the horizon: the sky pixels against Cycles' own
    evaluation. Systematic 1 %: the bilinear lookup of a 0.35 deg texel map against
    the exact sky. (At the horizon the Nishita sky drops to its dark ground: that step
    is blurred over a texel in the map, 2-3 % in pixels straddling it.)"""
    scene = cc.new_scene(camera=(0.0, -6.0, 1.0), target=(0.0, 0.0, 1.0 + 6 * math.tan(
        math.radians(25))))
    world = scene.world
    tree = world.node_tree
    sky = tree.nodes.new("ShaderNodeTexSky")
    sky.sun_elevation, sky.sun_rotation = math.radians(50), math.radians(200)
    tree.links.new(sky.outputs["Color"], tree.nodes["Background"].inputs["Color"])
    cc.add_sphere(scene, radius=0.5, location=(1.5, 0.0, 3.2), pass_index=1,
                  material=cc.diffuse("Ball"))
    report = cc.compare(scene, ext, cycles_samples=32, samples=4, bounces=cc.DIRECT)
    assert not [w for w in report.warnings if "world" in w], report.warnings
    print("sky", report.labels(), report.mask_mismatches, report.worst({0}))
    report.check(systematic=0.01, labels={0})


#: the default Principled BSDF's dielectric specular layer (Specular IOR Level 0.5, IOR
#: 1.5: F0 = 0.04) over the diffuse base (core.render.principled), under a hard point light and
#: a 0.5 m square area light, at two roughnesses
COAT_LIGHTS = {"point": LIGHTS["point"], "area": LIGHTS["area"]}


@pytest.mark.parametrize("roughness", [0.5, 0.2])
@pytest.mark.parametrize("light", sorted(COAT_LIGHTS))
def test_default_principled_specular_layer(ext, light, roughness):
    """Floor and ball with Cycles' default Principled (Specular IOR Level 0.5) at
    ``roughness``: highlight, Fresnel-darkened base and multiple-scattering
    compensation against Cycles at 0 bounces."""
    scene = cc.new_scene()
    cc.add_plane(scene, size=8, pass_index=1,
                 material=cc.principled("Floor", (0.8, 0.8, 0.8), Roughness=roughness,
                                        Specular_IOR_Level=0.5))
    cc.add_sphere(scene, radius=0.8, location=(0.3, 0.4, 0.8), pass_index=2,
                  material=cc.principled("Ball", (0.7, 0.3, 0.2), Roughness=roughness,
                                         Specular_IOR_Level=0.5))
    cc.add_light(scene, **COAT_LIGHTS[light])
    report = cc.compare(scene, ext, cycles_samples=128, samples=16, bounces=cc.DIRECT)
    assert not report.warnings, report.warnings
    print("coat", light, roughness, report.labels(), report.mask_mismatches,
          report.worst())
    print("\n".join(report.failures()))
    report.check(systematic=0.0)


def normal_map_material(name: str, strength: float = 1.0, size: int = 32):
    """A diffuse material whose Normal comes from a tangent-space normal map (a Non-Color
    float image of ridges along U and dimples: n = normalize(-a cos(k u), -b sin(k v), 1)
    encoded as (n + 1) / 2) through a Normal Map node of ``strength``."""
    w = h = size
    v, u = (np.mgrid[0:h, 0:w] + 0.5) / size
    nx = -0.8 * np.cos(2 * np.pi * 3 * u)
    ny = -0.5 * np.sin(2 * np.pi * 2 * v)
    n = np.stack([nx, ny, np.ones_like(nx)], axis=-1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    mat, tree, tex = cc.non_color_texture(name, f"{name} Normals", (n + 1.0) / 2.0)
    nmap = tree.nodes.new("ShaderNodeNormalMap")
    nmap.space = "TANGENT"
    nmap.inputs["Strength"].default_value = strength
    tree.links.new(tex.outputs["Color"], nmap.inputs["Color"])
    tree.links.new(nmap.outputs["Normal"], tree.nodes["Principled BSDF"].inputs["Normal"])
    return mat


@pytest.mark.parametrize("strength", [1.0, 0.5])
def test_normal_mapped_plane(ext, strength):
    """A tangent-space normal map (ridges and dimples, Non-Color float image) on a
    diffuse plane under a point light: the MikkTSpace tangent frame, the map's decoding
    and the Normal Map node's Strength as Cycles has them, at 0 bounces."""
    scene = cc.new_scene(camera=(0.0, -4.0, 3.0), target=(0.0, 0.0, 0.0))
    cc.add_plane(scene, size=4, rotation=(0.0, 0.0, math.radians(30)), pass_index=1,
                 material=normal_map_material("Normal Mapped", strength))
    cc.add_light(scene, "POINT", (1.5, -0.5, 1.2), power=400.0)
    report = cc.compare(scene, ext, cycles_samples=64, samples=4, bounces=cc.DIRECT)
    assert not report.warnings, report.warnings
    print("normal map", strength, report.labels(), report.mask_mismatches, report.worst())
    print("\n".join(report.failures()))
    report.check(systematic=0.0)


def red_corner():
    """A grey floor and a red wall meeting it, a grey ball in the corner, a point light:
    the floor beside the wall is lit red by the wall's bounce, the wall grey by the
    floor's."""
    scene = cc.new_scene(camera=(1.5, -5.5, 2.5), target=(0.0, 0.5, 0.6))
    cc.add_plane(scene, size=8, material=cc.diffuse("Floor", (0.8, 0.8, 0.8)), pass_index=1)
    cc.add_plane(scene, size=8, location=(0.0, 1.5, 4.0), rotation=(math.pi / 2, 0.0, 0.0),
                 material=cc.diffuse("Red Wall", (0.8, 0.1, 0.1)), pass_index=3)
    cc.add_sphere(scene, radius=0.6, location=(-0.6, 0.6, 0.6), pass_index=2,
                  material=cc.diffuse("Ball", (0.7, 0.7, 0.7)))
    return scene


def test_one_diffuse_bounce(ext):
    """Indirect Light with Diffuse Bounces 1 (cc.compare sets ours to Cycles' bounce
    count) against Cycles' Max Bounces 1 (diffuse 1):
    the floor reddened by the wall, the ball's dark side lit by both, the shadow filled
    in. Ours: one cosine-weighted bounce ray per sample through the same tracer, with
    the lamp's direct light where it lands."""
    scene = red_corner()
    cc.add_light(scene, "POINT", (1.5, -1.5, 2.5), power=800.0, shadow_soft_size=0.2)
    report = cc.compare(scene, ext, cycles_samples=256, samples=64, bounces=cc.ONE_DIFFUSE,
                        tile=16)
    assert not report.warnings, report.warnings
    print("bounce", report.labels(), report.mask_mismatches, report.worst())
    print("\n".join(report.failures()))
    report.check(systematic=0.0)


def test_world_light_occluded_at_zero_bounces(ext):
    """A uniform grey world and no lamp, Indirect Light with Diffuse Bounces 0 against
    Cycles at 0 bounces: the world light each surface sees, occluded by the ball and
    the wall (the unoccluded ambient without Indirect Light would not darken the
    corner or the ball's contact shadow)."""
    scene = red_corner()
    scene.world.node_tree.nodes["Background"].inputs["Color"].default_value = (
        0.6, 0.6, 0.6, 1.0)
    report = cc.compare(scene, ext, cycles_samples=128, samples=32, bounces=cc.DIRECT,
                        tile=16)
    assert not report.warnings, report.warnings
    print("world", report.labels(), report.mask_mismatches, report.worst())
    print("\n".join(report.failures()))
    report.check(systematic=0.0)


def test_world_light_occluded_with_indirect_light_off(ext):
    """The same corner and grey world with Indirect Light off (issue 21): the ambient
    world is occluded by one cosine-weighted ray per sample (before, an unoccluded
    ambient term, 9-32 % too bright in the contact shadows), against Cycles at 0
    bounces."""
    scene = red_corner()
    scene.world.node_tree.nodes["Background"].inputs["Color"].default_value = (
        0.6, 0.6, 0.6, 1.0)
    report = cc.compare(scene, ext, cycles_samples=128, samples=128, bounces=cc.DIRECT,
                        tile=16, indirect_light=False)
    assert not report.warnings, report.warnings
    print("world, indirect off", report.labels(), report.mask_mismatches, report.worst())
    print("\n".join(report.failures()))
    report.check(systematic=0.0)


@pytest.mark.parametrize("roughness", [0.0, 0.3])
def test_default_principled_reflects_the_room_in_its_specular_layer(ext, roughness):
    """A default Principled ball (Specular IOR Level 0.5, IOR 1.5) among emitters, at
    roughness 0 and 0.3: its dielectric layer reflects the emitting walls (Cycles'
    glossy bounces 4; ours Specular Reflections on, the layer's reflection traced with
    Russian roulette). Without it the layer would show only the world's mean (black
    here) and the ball would be too dark wherever it mirrors a wall."""
    scene = cc.new_scene(camera=(0.0, -6.0, 1.5), target=(0.0, 0.0, 0.6))
    emissive_room(scene)
    cc.add_sphere(scene, radius=1.0, location=(0.0, 0.0, 0.6), pass_index=2,
                  material=cc.principled("Coated", (0.7, 0.3, 0.2), Roughness=roughness,
                                         Specular_IOR_Level=0.5))
    assert scene.symplectic.coat_reflections is True          # the default
    report = cc.compare(scene, ext, cycles_samples=256, samples=32, bounces=cc.MIRROR)
    assert not report.warnings, report.warnings
    print("coat reflection", roughness, report.labels(), report.mask_mismatches,
          report.worst({2}))
    print("\n".join(report.failures(labels={2})))
    report.check(systematic=0.0)


FILTER_WIDTH = 0.01


def bump_material(name: str, strength: float, distance: float = 0.1, size: int = 32,
                  invert: bool = False):
    """A diffuse material whose Normal comes from a Bump node, its Height the Color of
    a Non-Color float image of ridges along U and bumps along V (smooth over many
    pixels, where Cycles' finite differences are the height's derivative)."""
    w = h = size
    v, u = (np.mgrid[0:h, 0:w] + 0.5) / size
    height = 0.5 + 0.3 * np.sin(2 * np.pi * 2 * u) + 0.2 * np.cos(2 * np.pi * 1 * v)
    mat, tree, tex = cc.non_color_texture(name, f"{name} Height",
                                          np.repeat(height[:, :, None], 3, axis=2))
    bump = tree.nodes.new("ShaderNodeBump")
    bump.inputs["Strength"].default_value = strength
    bump.inputs["Distance"].default_value = distance
    bump.inputs["Filter Width"].default_value = FILTER_WIDTH
    bump.invert = invert
    tree.links.new(tex.outputs["Color"], bump.inputs["Height"])
    tree.links.new(bump.outputs["Normal"], tree.nodes["Principled BSDF"].inputs["Normal"])
    return mat


@pytest.mark.parametrize("strength,invert", [(1.0, False), (0.5, True)])
def test_bump_mapped_plane(ext, strength, invert):
    """A Bump node fed by an image's height on a turned diffuse plane under a point
    light, at 0 bounces: the surface derivatives, Distance, Strength and Invert as
    Cycles' svm_node_set_bump has them, with its bump shadowing term. Filter Width
    0.01: Cycles' finite differences then are the height's derivative, which ours is."""
    scene = cc.new_scene(camera=(0.0, -4.0, 3.0), target=(0.0, 0.0, 0.0))
    cc.add_plane(scene, size=4, rotation=(0.0, 0.0, math.radians(30)), pass_index=1,
                 material=bump_material("Bumped", strength, invert=invert))
    cc.add_light(scene, "POINT", (1.5, -0.5, 1.2), power=400.0)
    report = cc.compare(scene, ext, cycles_samples=64, samples=4, bounces=cc.DIRECT)
    # Cycles' differences over 0.01 pixel: the derivative ours takes (at the default 0.1
    # pixel they differ at texel boundaries: max 4.5 SE, 0.3 %)
    assert report.warnings == ["material 'Bumped': the Bump's Filter Width is not used "
                               "(the height's exact derivative is: Filter Width -> 0)"]
    print("bump", strength, invert, report.labels(), report.mask_mismatches,
          report.worst())
    print("\n".join(report.failures()))
    report.check(systematic=0.0)


def test_the_bump_cases_light_differs_from_a_flat_planes():
    """The bump cases above are not passed by a flat plane: with Distance 0 (no bump)
    the same scene's Cycles render differs from the bumped one by far more than the
    tolerance in most regions (so the comparison sees the bump)."""
    scene = cc.new_scene(camera=(0.0, -4.0, 3.0), target=(0.0, 0.0, 0.0))
    cc.add_plane(scene, size=4, rotation=(0.0, 0.0, math.radians(30)), pass_index=1,
                 material=bump_material("Bumped", 1.0))
    cc.add_light(scene, "POINT", (1.5, -0.5, 1.2), power=400.0)
    bumped = cc.cycles_render(scene, 16, 0, cc.DIRECT)[:, :, :3]
    bpy.data.materials["Bumped"].node_tree.nodes["Bump"].inputs["Distance"].default_value = 0
    flat = cc.cycles_render(scene, 16, 0, cc.DIRECT)[:, :, :3]
    lit = flat > 0.02
    rel = np.abs(bumped - flat)[lit] / flat[lit]
    assert np.median(rel) > 0.03, np.median(rel)          # the tolerance was ~0.3 %


# ------------------------------------ lamps on metal and glass (issue 21 item 4, NEE)

def metal_floor(roughness, ball=True):
    """A rough gold-ish metallic floor (Principled, Multiscatter GGX, the default) and,
    for the shadow, a diffuse ball; the highlight of the lamp lies in view."""
    scene = cc.new_scene()
    cc.add_plane(scene, size=8, pass_index=1,
                 material=cc.principled("Metal", (0.9, 0.6, 0.3), Metallic=1.0,
                                        Roughness=roughness))
    if ball:
        cc.add_sphere(scene, radius=0.6, location=(1.2, 0.6, 0.6), pass_index=2,
                      material=cc.diffuse("Ball", (0.7, 0.3, 0.2)))
    return scene


@pytest.mark.parametrize("roughness", [0.3, 0.6])
def test_area_light_highlight_on_rough_metal(ext, roughness):
    """A 1 m square area light over a rough metal floor at 0 bounces: the lamp reaches
    a metal only by next-event estimation (core.render.glossy: GGX, Schlick F0 = base
    colour, Cycles' multiscatter factor), through the same light samples and shadow
    rays as the diffuse path (before it, ours was 0.80 of Cycles')."""
    scene = metal_floor(roughness)
    cc.add_light(scene, "AREA", (0.0, 1.5, 2.0), power=300.0, size=1.0, shape="SQUARE")
    report = cc.compare(scene, ext, cycles_samples=128, samples=16, bounces=cc.DIRECT)
    assert not report.warnings, report.warnings
    print("metal area", roughness, report.labels(), report.mask_mismatches, report.worst())
    print("\n".join(report.failures()))
    report.check(systematic=0.0)


def test_sun_highlight_on_rough_metal(ext):
    """A sun mirrored towards the camera by a roughness-0.3 metal floor, 0 bounces."""
    scene = metal_floor(0.3)
    cc.add_light(scene, "SUN", (0, 0, 5), power=2.0, rotation=(math.radians(-55), 0.0,
                                                               math.radians(10)))
    report = cc.compare(scene, ext, cycles_samples=128, samples=16, bounces=cc.DIRECT)
    assert not report.warnings, report.warnings
    print("metal sun", report.labels(), report.mask_mismatches, report.worst())
    print("\n".join(report.failures()))
    report.check(systematic=0.0)


def test_sun_glint_on_rough_glass(ext):
    """A rough glass sphere (transmission 1, IOR 1.45, roughness 0.25, GGX: single
    scattering) under a sun from above the camera, black world, Cycles' glossy and
    transmission bounces 4: the reflected glint is the lamp's NEE on the dielectric
    reflection lobe (exact Fresnel)."""
    scene = cc.new_scene(camera=(0.0, -6.0, 1.5), target=(0.0, 0.0, 0.6))
    mat = cc.principled("Rough Glass", (1.0, 1.0, 1.0), Transmission_Weight=1.0, IOR=1.45,
                        Roughness=0.25, Specular_IOR_Level=0.5)
    mat.node_tree.nodes["Principled BSDF"].distribution = "GGX"
    cc.add_sphere(scene, radius=1.0, location=(0.0, 0.0, 0.6), pass_index=2, material=mat)
    cc.add_light(scene, "SUN", (0, 0, 5), power=4.0, rotation=(math.radians(40), 0.0,
                                                               math.radians(-25)))
    report = cc.compare(scene, ext, cycles_samples=256, samples=32, bounces=cc.GLASS)
    assert not report.warnings, report.warnings
    print("glass sun", report.labels(), report.mask_mismatches, report.worst({2}))
    print("\n".join(report.failures(labels={2})))
    report.check(systematic=GLASS_CUTOFF, labels={2})


def test_sized_lamps_in_a_perfect_mirror(ext):
    """A roughness-0 metal floor under a 1 m square area light, a sphere light (Radius
    0.3) and a 6 deg sun, Cycles' glossy bounces 4: Cycles' mirror rays see lamps with
    a size (their glossy visibility, by MIS); ours: the mirror ray meets the lamp's
    shape in flat space and takes its radiance (core.render.shading.lamps_seen), as the
    light's own sampling has it."""
    scene = metal_floor(0.0)
    cc.add_light(scene, "AREA", (0.0, 1.5, 2.0), power=300.0, size=1.0, shape="SQUARE")
    cc.add_light(scene, "POINT", (-1.2, 1.0, 1.5), power=200.0, shadow_soft_size=0.3)
    cc.add_light(scene, "SUN", (0, 0, 5), power=2.0, angle=math.radians(6),
                 rotation=(math.radians(-65), 0.0, 0.0))
    report = cc.compare(scene, ext, cycles_samples=128, samples=16, bounces=cc.MIRROR)
    assert not report.warnings, report.warnings
    print("mirror lamps", report.labels(), report.mask_mismatches, report.worst())
    print("\n".join(report.failures()))
    report.check(systematic=0.0)
