"""Normal maps and alpha through bpy (issue 13): what the export reads from a Normal
Map + Image Texture and an Image Texture -> Alpha set-up, Blender's MikkTSpace
tangents against the analytic ones of a UV-mapped quad, the warnings for what is not
read, and one F12 render with each feature against its closed form."""
import math

import numpy as np
import pytest
from conftest import bump_term, f12  # noqa: E402


bpy = pytest.importorskip("bpy")

from symplectic_raytracing.bridge import scene_export  # noqa: E402

pytestmark = pytest.mark.bpy


@pytest.fixture(scope="module")
def ext(engine_ext):
    return engine_ext


@pytest.fixture(autouse=True)
def empty_file():
    bpy.ops.wm.read_homefile(use_empty=True)
    yield


def export():
    return scene_export.export_scene(bpy.context.evaluated_depsgraph_get())


def byte_image(name, rgba, colorspace):
    """A 2x2 byte image with the given (4,4) texel values (multiples of 1/255: stored
    exactly), in ``colorspace``."""
    img = bpy.data.images.new(name, 2, 2, alpha=True)
    img.colorspace_settings.name = colorspace
    img.pixels.foreach_set(np.asarray(rgba, np.float32).ravel())
    img.update()
    return img


def plane(location=(0, 0, 0), rotation=(0, 0, 0), size=2.0):
    bpy.ops.mesh.primitive_plane_add(size=size, location=location, rotation=rotation)
    return bpy.context.active_object


def principled(name, base=(1, 1, 1, 1)):
    mat = bpy.data.materials.new(name)
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = base
    # Lambert alone: the closed forms here are about the normal and alpha, not the
    # dielectric specular layer (core.render.principled, tests/test_principled.py)
    bsdf.inputs["Specular IOR Level"].default_value = 0.0
    return mat, mat.node_tree, bsdf


def normal_mapped(name, colour=(0.5, 0.5, 1.0, 1.0), strength=1.0, image=None, space="TANGENT"):
    mat, tree, bsdf = principled(name)
    nm = tree.nodes.new("ShaderNodeNormalMap")
    nm.space = space
    nm.inputs["Strength"].default_value = strength
    nm.inputs["Color"].default_value = colour
    if image is not None:
        tex = tree.nodes.new("ShaderNodeTexImage")
        tex.image = image
        tree.links.new(tex.outputs["Color"], nm.inputs["Color"])
    tree.links.new(nm.outputs["Normal"], bsdf.inputs["Normal"])
    return mat, nm


TEXELS = np.array([[51, 102, 204, 255], [128, 128, 255, 255],
                   [200, 90, 230, 255], [10, 240, 180, 255]]) / 255.0


def test_export_reads_a_normal_map_image_and_an_image_alpha_without_warnings():
    ob = plane()
    normal_image = byte_image("Normals", TEXELS, "Non-Color")
    mat, _nm = normal_mapped("Bumpy", strength=0.7, image=normal_image)
    tree, bsdf = mat.node_tree, mat.node_tree.nodes["Principled BSDF"]
    leaves = byte_image("Leaves", np.c_[np.full((4, 3), 0.5), [0.0, 1.0, 0.2, 1.0]], "sRGB")
    cut = tree.nodes.new("ShaderNodeTexImage")
    cut.image = leaves
    cut.interpolation = "Closest"
    tree.links.new(cut.outputs["Alpha"], bsdf.inputs["Alpha"])
    ob.data.materials.append(mat)
    out = export()
    assert out.warnings == []
    m = out.shading.materials[0]
    stored = np.empty(16, np.float32)
    normal_image.pixels.foreach_get(stored)
    # Non-Color: the stored values, not sRGB-decoded
    np.testing.assert_array_equal(m.normal_map, stored.reshape(2, 2, 4))
    assert m.normal_map_strength == pytest.approx(0.7) and m.normal_map_space == "TANGENT"
    np.testing.assert_allclose(m.alpha_texture[..., 3].ravel(), [0.0, 1.0, 0.2, 1.0],
                               atol=0.5 / 255)     # alpha is stored in 8 bits
    assert m.alpha_interpolation == "Closest" and m.alpha == 1.0
    assert out.shading.triangle_tangents is not None and out.shading.see_through
    # a plain value: read, no warning, no tangents computed
    bpy.ops.wm.read_homefile(use_empty=True)
    ob = plane()
    mat, _t, bsdf = principled("Glassy")
    bsdf.inputs["Alpha"].default_value = 0.4
    ob.data.materials.append(mat)
    out = export()
    assert out.warnings == [] and out.shading.materials[0].alpha == pytest.approx(0.4)
    assert out.shading.triangle_tangents is None


def test_a_procedural_bump_height_or_a_math_alpha_are_named_and_not_applied():
    ob = plane()
    mat, tree, bsdf = principled("Bumped")
    bump = tree.nodes.new("ShaderNodeBump")
    noise = tree.nodes.new("ShaderNodeTexNoise")
    tree.links.new(noise.outputs["Fac"], bump.inputs["Height"])
    tree.links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
    math_node = tree.nodes.new("ShaderNodeMath")
    tree.links.new(math_node.outputs["Value"], bsdf.inputs["Alpha"])
    ob.data.materials.append(mat)
    out = export()
    text = " | ".join(out.warnings)
    assert "'Noise Texture' feeding the Bump's Height" in text
    assert "'Math' (Value) feeding Alpha" in text
    assert all(m.normal_map is None and m.bump_map is None and m.alpha == 1.0
               and m.alpha_texture is None for m in out.shading.materials)
    assert out.shading.triangle_tangents is None and out.shading.triangle_corners is None


def test_a_bump_node_from_an_image_is_read():
    """Image Texture Color (or Alpha) -> Bump Height -> Principled Normal: the height
    texture, its channel, Strength, Distance and Invert reach the material, and the
    triangles' corners the shading scene; a Normal fed into the Bump is named."""
    ob = plane()
    mat, tree, bsdf = principled("Bumped")
    image = bpy.data.images.new("Height", 4, 2, float_buffer=True)
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image = image
    bump = tree.nodes.new("ShaderNodeBump")
    bump.inputs["Strength"].default_value = 0.6
    bump.inputs["Distance"].default_value = 0.25
    bump.invert = True
    tree.links.new(tex.outputs["Alpha"], bump.inputs["Height"])
    tree.links.new(bump.outputs["Normal"], bsdf.inputs["Normal"])
    ob.data.materials.append(mat)
    out = export()
    assert out.warnings == []
    m = next(m for m in out.shading.materials if m.name == "Bumped")
    assert m.bump_map.shape == (2, 4, 4) and m.bump_channel == "ALPHA"
    assert (m.bump_strength, m.bump_invert) == (pytest.approx(0.6), True)
    assert m.bump_distance == pytest.approx(0.25)
    np.testing.assert_array_equal(out.shading.triangle_corners, out.triangles)
    tree.links.new(tex.outputs["Color"], bump.inputs["Height"])
    normal_map = tree.nodes.new("ShaderNodeNormalMap")
    tree.links.new(normal_map.outputs["Normal"], bump.inputs["Normal"])
    out = export()
    m = next(m for m in out.shading.materials if m.name == "Bumped")
    assert m.bump_channel == "LUMINANCE"
    assert any("a Normal feeding the Bump node" in w for w in out.warnings)


def test_an_object_space_normal_map_is_read_with_each_instances_normal_matrix():
    from mathutils import Euler
    ob = plane(location=(0, 0, 1), rotation=(0.4, 0.0, 0.7))
    ob.scale = (1.0, 2.0, 1.0)
    mat, _nm = normal_mapped("Object", colour=(0.6, 0.5, 0.9, 1.0), space="OBJECT")
    ob.data.materials.append(mat)
    plane(location=(5, 0, 0))                              # no normal map: no tangents
    out = export()
    assert out.warnings == [] and out.shading.triangle_tangents is None
    m = out.shading.materials[0]
    assert m.normal_map_space == "OBJECT"
    linear = np.array(Euler((0.4, 0.0, 0.7), "XYZ").to_matrix()) @ np.diag([1.0, 2.0, 1.0])
    index = out.object_names.index(ob.name)
    np.testing.assert_allclose(out.shading.object_normal_matrices[index],
                               np.linalg.inv(linear).T, atol=1e-6)    # float32 matrix_world


def _set_uv(ob, fn):
    """UVs of every corner from its object-space vertex position: fn(x, y) -> (u, v)."""
    me = ob.data
    corner_vert = np.array([lp.vertex_index for lp in me.loops])
    co = np.array([v.co[:] for v in me.vertices])[corner_vert]
    uv = np.array([fn(x, y) for x, y, _z in co], np.float32)
    me.uv_layers.active.data.foreach_set("uv", uv.ravel())


@pytest.mark.parametrize("uv, tangent, sign", [
    (lambda x, y: (y, -x), (0, 1, 0), 1.0),        # UVs turned by -90 degrees
    (lambda x, y: (-x, y), (-1, 0, 0), -1.0),      # mirrored in u: B = -N x T
    (lambda x, y: (2 * x, 3 * y), (1, 0, 0), 1.0),
])
def test_mikktspace_tangents_of_a_uv_mapped_quad_match_the_analytic_ones(uv, tangent, sign):
    """T = dP/du normalised, sign such that sign N x T points along dP/dv; in world
    space through the object's rotation (a rotation keeps the sign)."""
    from mathutils import Euler
    rotation = (0.3, -0.4, 1.1)
    ob = plane(location=(1, 2, 3), rotation=rotation)
    _set_uv(ob, uv)
    mat, _nm = normal_mapped("Mapped")
    ob.data.materials.append(mat)
    out = export()
    r = np.array(Euler(rotation, "XYZ").to_matrix())
    t = out.shading.triangle_tangents.reshape(-1, 3)
    # float32 tangents from MikkTSpace on an exact square: to float32 rounding
    np.testing.assert_allclose(t, np.tile(r @ tangent, (len(t), 1)), atol=1e-6)
    np.testing.assert_array_equal(out.shading.triangle_tangent_sign, sign)
    # the mirror image of the object flips the sign (its bitangent turns over)
    ob.scale = (-1, 1, 1)
    out = export()
    np.testing.assert_array_equal(out.shading.triangle_tangent_sign, -sign)


# ----------------------------------------------------------------------- F12 renders

def top_view(width=24, height=18):
    scene = bpy.context.scene
    scene.render.engine = "SYMPLECTIC"
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(cam)
    cam.location = (0.0, 0.0, 4.0)
    scene.camera = cam
    scene.symplectic.phenomenon = 'NONE'
    scene.symplectic.use_denoising = False      # the estimate itself, not denoised
    return scene


CENTRE = (slice(6, 12), slice(8, 16))      # pixels that see the middle of the 2x2 plane


def test_f12_renders_a_normal_map_as_lambert_about_the_mapped_normal(ext):
    scene = top_view()
    scene.world = None                                     # black: no ambient
    ob = plane()
    colour = (0.7, 0.4, 0.9, 1.0)
    mat, _nm = normal_mapped("Tilted", colour=colour, strength=0.8)
    ob.data.materials.append(mat)
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy, sun.data.angle = 2.0, 0.0
    sun.rotation_euler = (0.9, 0.4, 0.0)
    scene.collection.objects.link(sun)
    last = f12(ext)
    assert not any("Tilted" in w for w in last["warnings"])
    from mathutils import Euler
    to_sun = np.array(Euler((0.9, 0.4, 0.0), "XYZ").to_matrix()) @ [0, 0, 1.0]
    c = 2 * (np.float32(colour[:3]).astype(float) - 0.5)
    x, y, z = 0.8 * c[0], 0.8 * c[1], 1 + (c[2] - 1) * 0.8   # Cycles' tangent strength
    n = np.array([x, y, z]) / np.linalg.norm([x, y, z])      # T = +X, B = +Y, N = +Z
    # Lambert about the mapped normal, with Cycles' bump shadowing term
    expected = 2.0 * max(n @ to_sun, 0.0) * bump_term((0, 0, 1), n, to_sun) / np.pi
    unmapped = 2.0 * to_sun[2] / np.pi
    assert abs(expected - unmapped) > 0.05                   # the map matters here
    rgba = last["rgba"]
    # float32 pixels: rounding only
    np.testing.assert_allclose(rgba[CENTRE][..., :3], expected, rtol=1e-5)


def test_f12_renders_alpha_over_the_world_with_film_transparent(ext):
    scene = top_view()
    world = bpy.data.worlds.new("Sky")
    background = next(n for n in world.node_tree.nodes if n.type == "BACKGROUND")
    background.inputs["Color"].default_value = (0.2, 0.3, 0.5, 1.0)
    scene.world = world
    ob = plane()
    mat, _t, bsdf = principled("Veil", base=(1, 0, 0, 1))
    bsdf.inputs["Alpha"].default_value = 0.4
    ob.data.materials.append(mat)
    sky = np.array([0.2, 0.3, 0.5])
    front = np.array([1.0, 0, 0]) * sky                     # albedo x ambient world
    last = f12(ext)
    np.testing.assert_allclose(last["rgba"][CENTRE][..., :3],
                               np.broadcast_to(0.4 * front + 0.6 * sky, (6, 8, 3)), rtol=1e-5)
    assert np.all(last["rgba"][..., 3] == 1.0)
    scene.render.film_transparent = True
    last = f12(ext)
    rgba = last["rgba"]
    np.testing.assert_allclose(rgba[CENTRE][..., :3], np.broadcast_to(0.4 * front, (6, 8, 3)),
                               rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(rgba[CENTRE][..., 3], 0.4, rtol=1e-6)
    assert np.all(rgba[0, 0] == 0.0)                         # the world itself
