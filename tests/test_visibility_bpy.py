"""Light settings and object ray visibility read from Blender and honoured by F12
(issue 13 item 2)."""
import math
import os

import numpy as np
import pytest


bpy = pytest.importorskip("bpy")

pytestmark = pytest.mark.bpy


@pytest.fixture(scope="module")
def ext(engine_ext):
    return engine_ext


@pytest.fixture(autouse=True)
def empty_file(ext):
    bpy.ops.wm.read_homefile(use_empty=True)
    yield


def export(ext):
    return ext.bridge.scene_export.export_scene(bpy.context.evaluated_depsgraph_get(),
                                                for_render=True)


def lamp(name, kind, **attrs):
    ob = bpy.data.objects.new(name, bpy.data.lights.new(name, kind))
    for key, value in attrs.items():
        setattr(ob.data, key, value)
    bpy.context.scene.collection.objects.link(ob)
    return ob


# ------------------------------------------------------------------------- lights

# Blender's blackbody fit (source/blender/imbuf/intern/colormanagement.cc,
# blackbody_table_r/g/b, Rec.709 = scene linear in the default configuration),
# transcribed here independently of the extension, which reads Blender's own value.
_R = ((1.61919106e+03, -2.05010916e-03, 5.02995757e+00),
      (2.48845471e+03, -1.11330907e-03, 3.22621544e+00),
      (3.34143193e+03, -4.86551192e-04, 1.76486769e+00),
      (4.09461742e+03, -1.27446582e-04, 7.25731635e-01),
      (4.67028036e+03, 2.91258199e-05, 1.26703442e-01),
      (4.59509185e+03, 2.87495649e-05, 1.50345020e-01),
      (3.78717450e+03, 9.35907826e-06, 3.99075871e-01))
_G = ((-4.88999748e+02, 6.04330754e-04, -7.55807526e-02),
      (-7.55994277e+02, 3.16730098e-04, 4.78306139e-01),
      (-1.02363977e+03, 1.20223470e-04, 9.36662319e-01),
      (-1.26571316e+03, 4.87340896e-06, 1.27054498e+00),
      (-1.42529332e+03, -4.01150431e-05, 1.43972784e+00),
      (-1.17554822e+03, -2.16378048e-05, 1.30408023e+00),
      (-5.00799571e+02, -4.59832026e-06, 1.09098763e+00))
_B = ((5.96945309e-11, -4.85742887e-08, -9.70622247e-05, -4.07936148e-03),
      (2.40430366e-11, 5.55021075e-08, -1.98503712e-04, 2.89312858e-02),
      (-1.40949732e-11, 1.89878968e-07, -3.56632824e-04, 9.10767778e-02),
      (-3.61460868e-11, 2.84822009e-07, -4.93211319e-04, 1.56723440e-01),
      (-1.97075738e-11, 1.75359352e-07, -2.50542825e-04, -2.22783266e-02),
      (-1.61997957e-13, -1.64216008e-08, 3.86216271e-04, -7.38077418e-01),
      (6.72650283e-13, -2.73078809e-08, 4.24098264e-04, -7.52335691e-01))


def _blackbody(t):
    if t >= 12000.0:
        return (0.8262954810464208, 0.9945080501520986, 1.566307710274283)
    if t < 800.0:
        return (5.413294490189271, -0.20319390035873933, -0.0822535242887164)
    i = sum(t >= edge for edge in (965.0, 1167.0, 1449.0, 1902.0, 3315.0, 6365.0))
    r, g, b = _R[i], _G[i], _B[i]
    return (r[0] / t + r[1] * t + r[2], g[0] / t + g[1] * t + g[2],
            ((b[0] * t + b[1]) * t + b[2]) * t + b[3])


def test_light_temperature_is_blenders_blackbody_times_the_colour(ext):
    temps = (800.0, 1000.0, 1800.0, 3000.0, 4500.0, 6500.0, 9000.0, 15000.0)
    for k, t in enumerate(temps):
        lamp(f"L{k}", "POINT", energy=100.0 + k, color=(0.5, 1.0, 0.25),
             use_temperature=True, temperature=t)
    lamp("Off", "POINT", energy=99.0, color=(0.5, 1.0, 0.25), use_temperature=False,
         temperature=2000.0)
    out = export(ext)
    lights = {round(light.power): light for light in out.shading.lights}
    for k, t in enumerate(temps):
        # Blender evaluates the fit in float32 (and clamps negatives to 0): 1e-5 relative
        want = np.maximum(_blackbody(t), 0.0) * np.array([0.5, 1.0, 0.25])
        np.testing.assert_allclose(lights[100 + k].color, want, rtol=2e-5, atol=1e-7)
    np.testing.assert_array_equal(lights[99].color, np.array([0.5, 1.0, 0.25], np.float32))
    assert not any("temperature" in w for w in out.warnings)


def test_light_temperature_matches_a_cycles_blackbody_emission(ext, tmp_path):
    """Cycles' own Blackbody node (what the light's temperature colour stands for),
    rendered as an emission plane filling a 4x4 image, read back from a float EXR."""
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    scene.render.resolution_x = scene.render.resolution_y = 4
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    bpy.ops.mesh.primitive_plane_add(size=50.0)
    plane = bpy.context.active_object
    mat = bpy.data.materials.new("BB")
    mat.use_nodes = True
    nodes = mat.node_tree.nodes
    nodes.remove(nodes["Principled BSDF"])
    emit = nodes.new("ShaderNodeEmission")
    bb = nodes.new("ShaderNodeBlackbody")
    bb.inputs["Temperature"].default_value = 3200.0
    mat.node_tree.links.new(bb.outputs["Color"], emit.inputs["Color"])
    mat.node_tree.links.new(emit.outputs["Emission"], nodes["Material Output"].inputs["Surface"])
    plane.data.materials.append(mat)
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(cam)
    cam.location = (0.0, 0.0, 5.0)
    scene.camera = cam
    scene.render.filepath = str(tmp_path / "bb.exr")
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    img = bpy.data.images.load(str(tmp_path / "bb.exr"))
    px = np.array(img.pixels[:], np.float32).reshape(4, 4, 4)
    lamp("Warm", "POINT", energy=10.0, use_temperature=True, temperature=3200.0)
    light = export(ext).shading.lights[0]
    # Cycles' node looks the colour up in a table: 0.5 % relative
    np.testing.assert_allclose(px[..., :3].reshape(-1, 3).mean(axis=0), light.color,
                               rtol=5e-3)


def test_spread_and_cast_shadow_are_exported(ext):
    lamp("A", "AREA", energy=40.0, size=1.0, spread=math.radians(30.0), use_shadow=False)
    lamp("B", "AREA", energy=41.0, size=1.0)
    lights = {round(light.power): light for light in export(ext).shading.lights}
    assert lights[40].spread == pytest.approx(math.radians(30.0)) and lights[40].has_spread
    assert not lights[40].cast_shadow
    assert lights[41].spread == math.pi and not lights[41].has_spread
    assert lights[41].cast_shadow


def test_a_light_off_for_diffuse_rays_lights_nothing(ext):
    lamp("On", "POINT", energy=10.0)
    lamp("Off", "POINT", energy=20.0).visible_diffuse = False
    assert [light.power for light in export(ext).shading.lights] == [10.0]


# ------------------------------------------------------------------ ray visibility

def test_ray_visibility_flags_are_exported_per_instance(ext):
    scene = bpy.context.scene
    bpy.ops.mesh.primitive_cube_add(location=(0, 0, 0))
    plain = bpy.context.active_object
    plain.name = "Plain"
    bpy.ops.mesh.primitive_cube_add(location=(5, 0, 0))
    ghost = bpy.context.active_object
    ghost.name = "Ghost"
    ghost.visible_camera = False
    ghost.visible_shadow = False
    ghost.is_shadow_catcher = True
    # an instance: its flags are the instanced object's and'ed with the instancer's
    coll = bpy.data.collections.new("Props")
    scene.collection.children.link(coll)
    bpy.ops.mesh.primitive_cube_add(location=(0, 0, 0))
    crate = bpy.context.active_object
    crate.name = "Crate"
    scene.collection.objects.unlink(crate)
    coll.objects.link(crate)
    crate.visible_glossy = False
    scene.view_layers[0].layer_collection.children["Props"].exclude = True
    inst = bpy.data.objects.new("Inst", None)
    inst.instance_type = "COLLECTION"
    inst.instance_collection = coll
    inst.location = (0, 9, 0)
    inst.visible_transmission = False
    scene.collection.objects.link(inst)
    bpy.context.view_layer.update()
    out = export(ext)
    vis = out.visibility
    rows = {name: k for k, name in enumerate(out.object_names)}
    assert set(rows) == {"Plain", "Ghost", "Inst/Crate"}

    def flags(name):
        return [bool(getattr(vis, r)[rows[name]]) for r in ext.core.paths.intersect.RAY_TYPES]

    # RAY_TYPES: camera, diffuse, glossy, transmission, shadow
    assert flags("Plain") == [True] * 5
    assert flags("Ghost") == [False, True, True, True, False]
    assert flags("Inst/Crate") == [True, True, False, False, True]
    assert any("Ghost" in w and "Shadow Catcher" in w for w in out.warnings)
    # one Embree scene per set of hidden objects, the full one where none is hidden
    full = out.intersector()
    rays = out.ray_intersectors(full)
    assert rays.diffuse is full and rays.camera is not full
    assert rays.camera.triangle_count == out.triangle_count - 12
    # a hit through a reduced scene names the whole scene's triangle and instance
    o = np.array([[5.0, 0.0, 5.0]])
    down = np.array([[0.0, 0.0, -1.0]])
    assert rays.camera(o, down, np.inf).geometry[0] == -1
    h = rays.glossy(o, down, np.inf)            # the Ghost is there for glossy rays
    assert h.geometry[0] == rows["Ghost"]
    assert out.triangle_geometry[h.primitive[0]] == rows["Ghost"]


def test_all_visible_exports_no_masks(ext):
    bpy.ops.mesh.primitive_cube_add()
    assert export(ext).visibility is None


def _lit_floor(width=24, height=24):
    """A white floor under a sun straight above and a red cube over its middle, seen from
    above: the floor shows S / pi = 1 where lit (a white Lambert surface, sun strength
    S), 0 in the cube's shadow; the cube's top (1, 0, 0). Direct light only (Indirect
    Light off): the bounce light would fill the shadow."""
    scene = bpy.context.scene
    scene.render.engine = "SYMPLECTIC"
    scene.symplectic.indirect_light = False
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = "Standard"
    scene.symplectic.phenomenon = "NONE"
    scene.symplectic.use_denoising = False      # the estimate itself, not denoised
    bpy.ops.mesh.primitive_plane_add(size=20.0)
    floor = bpy.context.active_object
    mat = bpy.data.materials.new("White")
    mat.use_nodes = True
    mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (1, 1, 1, 1)
    mat.node_tree.nodes["Principled BSDF"].inputs["Specular IOR Level"].default_value = 0.0
    floor.data.materials.append(mat)
    bpy.ops.mesh.primitive_cube_add(size=2.0, location=(0, 0, 1.5))
    cube = bpy.context.active_object
    red = bpy.data.materials.new("Red")
    red.use_nodes = True
    red.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (1, 0, 0, 1)
    red.node_tree.nodes["Principled BSDF"].inputs["Specular IOR Level"].default_value = 0.0
    cube.data.materials.append(red)
    lamp("Sun", "SUN", energy=math.pi, angle=0.0)       # white floor: radiance 1
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(cam)
    cam.location = (0.0, 0.0, 10.0)
    cam.data.lens = 50.0
    scene.camera = cam
    world = bpy.data.worlds.new("Black")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    scene.world = world
    return scene, cube


def _f12(ext):
    assert bpy.ops.render.render() == {"FINISHED"}
    last = ext.operators.engine.LAST_RENDER
    assert last.get("ok"), last.get("error")
    return last["rgba"][..., :3].astype(np.float64)


def test_f12_honours_camera_and_shadow_visibility(ext):
    scene, cube = _lit_floor()
    centre = (slice(10, 14), slice(10, 14))     # covered by the cube (it spans 7-17)
    red, white, black = (1.0, 0.0, 0.0), (1.0, 1.0, 1.0), (0.0, 0.0, 0.0)

    def centre_is(colour):
        # float32 images of exact values (1 = S / pi, 0 in shadow): 1e-6
        np.testing.assert_allclose(_f12(ext)[centre], np.broadcast_to(colour, (4, 4, 3)),
                                   atol=1e-6)

    centre_is(red)                              # the cube's lit top
    np.testing.assert_allclose(_f12(ext)[0:3, 0:3], 1.0, atol=1e-6)     # lit floor
    cube.visible_camera = False                 # not seen, still casts its shadow
    centre_is(black)
    cube.visible_shadow = False                 # not seen, no shadow: the lit floor
    centre_is(white)
    cube.visible_camera = True                  # seen again
    centre_is(red)
    cube.visible_camera = False
    cube.visible_shadow = True
    bpy.data.objects["Sun"].data.use_shadow = False     # Cast Shadow off: nothing blocks it
    centre_is(white)


def test_indirect_only_and_holdout_collections(ext):
    """A view layer's Indirect Only collection hides its objects from the camera only
    (Cycles); a Holdout one, or an object's own Holdout, marks its triangles as holdout
    (Shadow Catcher stays a warning)."""
    scene = bpy.context.scene
    for name in ("Indirect", "Held"):
        coll = bpy.data.collections.new(name)
        scene.collection.children.link(coll)
        bpy.ops.mesh.primitive_cube_add()
        ob = bpy.context.active_object
        ob.name = name + " Cube"
        scene.collection.objects.unlink(ob)
        coll.objects.link(ob)
    layer = scene.view_layers[0].layer_collection.children
    layer["Indirect"].indirect_only = True
    layer["Held"].holdout = True
    bpy.ops.mesh.primitive_cube_add()
    bpy.context.active_object.is_holdout = True
    bpy.context.active_object.name = "Own Holdout"
    bpy.context.view_layer.update()
    out = export(ext)
    rows = {name: k for k, name in enumerate(out.object_names)}
    assert not out.visibility.camera[rows["Indirect Cube"]]
    assert out.visibility.shadow[rows["Indirect Cube"]]
    assert out.visibility.camera[rows["Held Cube"]]
    assert not any("Holdout" in w for w in out.warnings)
    held = out.shading.triangle_holdout
    per_object = {name: set(held[out.triangle_geometry == k].tolist())
                  for name, k in rows.items()}
    assert per_object["Held Cube"] == {True} and per_object["Own Holdout"] == {True}
    assert per_object["Indirect Cube"] == {False}
    bpy.ops.mesh.primitive_plane_add()
    bpy.context.active_object.is_shadow_catcher = True
    bpy.context.active_object.name = "Catcher"
    bpy.context.view_layer.update()
    assert any("'Catcher'" in w and "Shadow Catcher" in w for w in export(ext).warnings)


def test_f12_renders_a_holdout_as_a_hole_in_the_image(ext):
    """A holdout cube over the lit floor (Cycles' Object > Visibility > Holdout): where
    the camera sees it the image is colour 0 and alpha 0, with Film Transparent on or
    off, and the floor keeps alpha 1; unticked, its red top is back."""
    scene, cube = _lit_floor()
    centre = (slice(10, 14), slice(10, 14))     # covered by the cube (it spans 7-17)
    cube.is_holdout = True
    for transparent in (False, True):
        scene.render.film_transparent = transparent
        assert bpy.ops.render.render() == {"FINISHED"}
        last = ext.operators.engine.LAST_RENDER
        assert last.get("ok"), last.get("error")
        rgba = last["rgba"].astype(np.float64)
        np.testing.assert_array_equal(rgba[centre], 0.0)            # colour and alpha 0
        np.testing.assert_allclose(rgba[0:3, 0:3, :3], 1.0, atol=1e-6)   # the lit floor
        np.testing.assert_array_equal(rgba[0:3, 0:3, 3], 1.0)
        assert not any("Holdout" in w for w in last.get("warnings", []))
    cube.is_holdout = False
    scene.render.film_transparent = False
    rgba = (bpy.ops.render.render(), ext.operators.engine.LAST_RENDER["rgba"])[1]
    np.testing.assert_allclose(rgba[centre][..., :3], np.broadcast_to((1, 0, 0), (4, 4, 3)),
                               atol=1e-6)                          # the red top again
    np.testing.assert_array_equal(rgba[centre][..., 3], 1.0)


def _exr(path):
    img = bpy.data.images.load(str(path))
    w, h = img.size
    px = np.array(img.pixels[:], np.float32).reshape(h, w, 4)
    bpy.data.images.remove(img)
    return px


@pytest.mark.parametrize("spread_deg", [60.0, 180.0])
def test_area_light_spread_matches_cycles(ext, tmp_path, spread_deg):
    """A 1 m square area light 1 m above a grey floor, seen straight down through an
    orthographic camera; Cycles with no bounces is the floor's direct light (area
    lights: radiance P / (pi A), Spread as area.h). Ours against it: the whole image's
    light within 2 % (the power kept), and 4x4-pixel blocks of the lit part within 8 %
    in 90 % of them (both are Monte Carlo estimates, Cycles 256 samples, ours 64: a
    pixel's own noise is ~10 % at 60 deg)."""
    scene = bpy.context.scene
    scene.render.resolution_x = scene.render.resolution_y = 24
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    bpy.ops.mesh.primitive_plane_add(size=10.0)
    floor = bpy.context.active_object
    mat = bpy.data.materials.new("Grey")
    mat.use_nodes = True
    nodes = mat.node_tree.nodes
    nodes.remove(nodes["Principled BSDF"])
    bsdf = nodes.new("ShaderNodeBsdfDiffuse")
    bsdf.inputs["Color"].default_value = (0.8, 0.8, 0.8, 1.0)
    mat.node_tree.links.new(bsdf.outputs["BSDF"], nodes["Material Output"].inputs["Surface"])
    floor.data.materials.append(mat)
    light = lamp("Box", "AREA", energy=100.0, size=1.0, spread=math.radians(spread_deg))
    bpy.data.objects["Box"].location = (0.0, 0.0, 1.0)
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    cam.data.type = "ORTHO"
    cam.data.ortho_scale = 4.0
    scene.collection.objects.link(cam)
    cam.location = (0.0, 0.0, 3.0)
    scene.camera = cam
    world = bpy.data.worlds.new("Black")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    scene.world = world
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 256
    scene.cycles.max_bounces = 0
    scene.cycles.use_denoising = False
    scene.cycles.filter_width = 0.01
    scene.cycles.seed = 1
    scene.render.filepath = str(tmp_path / "cycles.exr")
    assert bpy.ops.render.render(write_still=True) == {"FINISHED"}
    cycles = _exr(tmp_path / "cycles.exr")[..., 0].astype(np.float64)
    scene.render.engine = "SYMPLECTIC"
    scene.symplectic.phenomenon = "NONE"
    scene.symplectic.use_denoising = False      # the estimate itself, not denoised
    scene.symplectic.samples = 64
    assert light.data.spread == pytest.approx(math.radians(spread_deg))
    assert bpy.ops.render.render() == {"FINISHED"}
    last = ext.operators.engine.LAST_RENDER
    assert last.get("ok"), last.get("error")
    ours = np.asarray(last["rgba"], np.float64)[..., 0]
    assert ours.sum() == pytest.approx(cycles.sum(), rel=0.02)
    blocks_c = cycles.reshape(6, 4, 6, 4).sum(axis=(1, 3))
    blocks_o = ours.reshape(6, 4, 6, 4).sum(axis=(1, 3))
    lit = blocks_c > 0.2 * blocks_c.max()
    assert lit.sum() >= 4
    ratio = blocks_o[lit] / blocks_c[lit]
    assert np.percentile(np.abs(ratio - 1.0), 90) < 0.08


def test_a_light_whose_diffuse_and_glossy_visibility_differ_is_named(ext):
    """Issue 21: lamps light glossy lobes too (and show in mirrors); the Glossy flag is
    read as the Diffuse one, and a light where they differ is named."""
    lamp("Both", "POINT", energy=10.0)
    lamp("Matte", "POINT", energy=20.0).visible_glossy = False
    out = export(ext)
    assert sorted(light.power for light in out.shading.lights) == [10.0, 20.0]
    named = [w for w in out.warnings if "Ray Visibility Diffuse and Glossy" in w]
    assert len(named) == 1 and "'Matte" in named[0] and "everywhere" in named[0], named
