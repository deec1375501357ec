"""bridge.scene_export and bridge.demo_scenes inside bpy (Blender as a Python module)."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from symplectic_raytracing.bridge import demo_scenes, scene_export  # noqa: E402

pytestmark = pytest.mark.bpy


@pytest.fixture(autouse=True)
def empty_file():
    bpy.ops.wm.read_homefile(use_empty=True)
    yield


class _CaptureEngine(bpy.types.RenderEngine):
    """Runs ``callback(depsgraph)`` with the RENDER depsgraph Blender hands an engine."""

    bl_idname = "SYMPLECTIC_TEST_CAPTURE"
    bl_label = "Capture (tests)"
    callback = None
    error = None

    def render(self, depsgraph):
        try:
            type(self).result = type(self).callback(depsgraph)
        except Exception as exc:   # render() swallows exceptions: hand it to the test
            type(self).error = exc
        r = depsgraph.scene.render
        scale = r.resolution_percentage / 100
        result = self.begin_result(0, 0, int(r.resolution_x * scale), int(r.resolution_y * scale))
        self.end_result(result)


@pytest.fixture(scope="module", autouse=True)
def capture_engine():
    bpy.utils.register_class(_CaptureEngine)
    yield
    bpy.utils.unregister_class(_CaptureEngine)


def render_export(scene, **kwargs):
    """export_scene on the RENDER depsgraph of ``scene`` (via a tiny RenderEngine)."""
    if scene.camera is None:
        cam = bpy.data.objects.new("Test Camera", bpy.data.cameras.new("Test Camera"))
        scene.collection.objects.link(cam)
        scene.camera = cam
    scene.render.engine = _CaptureEngine.bl_idname
    scene.render.resolution_x = scene.render.resolution_y = 4
    _CaptureEngine.callback = staticmethod(lambda dg: scene_export.export_scene(dg, **kwargs))
    _CaptureEngine.error = _CaptureEngine.result = None
    bpy.ops.render.render(scene=scene.name)
    if _CaptureEngine.error is not None:
        raise _CaptureEngine.error
    return _CaptureEngine.result


def viewport_export(**kwargs):
    return scene_export.export_scene(bpy.context.evaluated_depsgraph_get(), **kwargs)


def add_cube(name, location=(0, 0, 0), size=2.0):
    bpy.ops.mesh.primitive_cube_add(size=size, location=location)
    ob = bpy.context.active_object
    ob.name = name
    return ob


def test_subdivision_modifier_gives_evaluated_triangles():
    cube = add_cube("Cube")
    mod = cube.modifiers.new("Subdivision", "SUBSURF")
    mod.levels, mod.render_levels = 2, 3
    viewport = viewport_export()
    assert viewport.triangle_count == 6 * 4 ** 2 * 2
    assert viewport.triangles.dtype == np.float32 and viewport.triangles.shape[1:] == (3, 3)
    render = render_export(bpy.context.scene)
    assert render.triangle_count == 6 * 4 ** 3 * 2
    assert render.object_names == ["Cube"]
    assert np.all(render.triangle_geometry == 0)


def test_collection_instance_appears_with_each_instance_matrix():
    scene = bpy.context.scene
    coll = bpy.data.collections.new("Props")
    scene.collection.children.link(coll)
    cube = add_cube("Crate", size=1.0)
    scene.collection.objects.unlink(cube)
    coll.objects.link(cube)
    scene.view_layers[0].layer_collection.children["Props"].exclude = True  # only instances
    for k, loc in enumerate(((10, 0, 0), (0, 20, 0))):
        inst = bpy.data.objects.new(f"Instance {k}", None)
        inst.instance_type = "COLLECTION"
        inst.instance_collection = coll
        inst.location = loc
        inst.rotation_euler = (0, 0, 0.5 * k)
        inst.scale = (1, 1, 2 + k)
        scene.collection.objects.link(inst)
    bpy.context.view_layer.update()
    export = viewport_export()
    assert export.triangle_count == 24
    assert sorted(export.object_names) == ["Instance 0/Crate", "Instance 1/Crate"]
    local = np.array([v.co for v in cube.data.vertices])
    for g, name in enumerate(export.object_names):
        inst = bpy.data.objects[name.split("/")[0]]
        m = np.array(inst.matrix_world)
        expect = local @ m[:3, :3].T + m[:3, 3]
        corners = export.triangles[export.triangle_geometry == g].reshape(-1, 3)
        # every exported corner is a transformed vertex, and all 8 vertices are used
        dist = np.linalg.norm(corners[:, None] - expect[None], axis=2).min(axis=1)
        assert dist.max() < 1e-5
        assert len(np.unique(np.round(corners, 4), axis=0)) == 8


def test_hidden_objects_are_left_out():
    scene = bpy.context.scene
    add_cube("Visible")
    add_cube("No Render", (5, 0, 0)).hide_render = True
    add_cube("Eye Hidden", (10, 0, 0)).hide_set(True)
    bpy.context.view_layer.update()
    assert sorted(render_export(scene).object_names) == ["Eye Hidden", "Visible"]
    assert sorted(viewport_export().object_names) == ["No Render", "Visible"]
    assert viewport_export(for_render=True).object_names == ["Visible"]


def _byte_texture():
    img = bpy.data.images.new("Tex", 2, 2, alpha=True, float_buffer=False)
    img.colorspace_settings.name = "sRGB"
    srgb = np.array([[[0.5, 0.0, 0.0, 1], [0.0, 1.0, 0.0, 1]],
                     [[0.0, 0.0, 0.25, 1], [1.0, 1.0, 1.0, 1]]], np.float32)
    img.pixels.foreach_set(srgb.ravel())
    return img, srgb


def test_materials_uvs_textures_lights_and_world():
    scene = bpy.context.scene
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    plane = bpy.context.active_object
    img, srgb = _byte_texture()
    textured = bpy.data.materials.new("Textured")
    tree = textured.node_tree
    bsdf = tree.nodes["Principled BSDF"]
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image = img
    tex.interpolation = "Closest"
    tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    glowing = bpy.data.materials.new("Glowing")
    g = glowing.node_tree.nodes["Principled BSDF"]
    g.inputs["Base Color"].default_value = (0.1, 0.2, 0.3, 1)
    g.inputs["Emission Color"].default_value = (1.0, 0.5, 0.0, 1)
    g.inputs["Emission Strength"].default_value = 4.0
    plane.data.materials.append(textured)
    plane.data.materials.append(glowing)
    plane.data.polygons[0].material_index = 1
    add_cube("Bare", (5, 0, 0))

    lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "SPOT"))
    lamp.data.energy, lamp.data.color = 250.0, (1.0, 0.5, 0.25)
    lamp.data.spot_size = 0.7
    lamp.location = (1, 2, 3)
    lamp.rotation_euler = (np.pi / 2, 0, 0)    # -Z turned to +Y
    scene.collection.objects.link(lamp)
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.energy = 3.0
    scene.collection.objects.link(sun)

    world = bpy.data.worlds.new("Sky")
    scene.world = world
    background = world.node_tree.nodes["Background"]
    background.inputs["Strength"].default_value = 2.0
    env = world.node_tree.nodes.new("ShaderNodeTexEnvironment")
    env.image = img
    mapping = world.node_tree.nodes.new("ShaderNodeMapping")
    mapping.inputs["Rotation"].default_value = (0, 0, np.pi / 2)
    world.node_tree.links.new(env.outputs["Color"], background.inputs["Color"])
    world.node_tree.links.new(mapping.outputs["Vector"], env.inputs["Vector"])
    bpy.context.view_layer.update()

    def plane_materials(export):
        rows = np.array(export.object_names)[export.triangle_geometry] == "Plane"
        return [export.shading.materials[k].name for k in export.triangle_material[rows]]

    assert plane_materials(viewport_export()) == ["Glowing", "Glowing"]   # slot 1
    plane.data.polygons[0].material_index = 0
    bpy.context.view_layer.update()
    export = viewport_export()
    shading = export.shading
    by_name = {m.name: m for m in shading.materials}
    tex_mat = by_name["Textured"]
    assert tex_mat.texture_interpolation == "Closest"
    linear = scene_export._srgb_to_linear(srgb[:, :, :3])
    np.testing.assert_allclose(tex_mat.texture[:, :, :3], linear, atol=2e-3)
    assert by_name[scene_export.DEFAULT_MATERIAL_NAME].base_color == pytest.approx([0.8] * 3)
    plane_rows = np.array(export.object_names)[export.triangle_geometry] == "Plane"
    assert plane_materials(export) == ["Textured", "Textured"]
    bare_rows = np.array(export.object_names)[export.triangle_geometry] == "Bare"
    assert {shading.materials[k].name for k in export.triangle_material[bare_rows]} == {
        scene_export.DEFAULT_MATERIAL_NAME}
    uv = export.triangle_uv[plane_rows]
    assert uv.min() == pytest.approx(0) and uv.max() == pytest.approx(1)
    # UV follows position on the default plane: u = (x + 1)/2, v = (y + 1)/2
    xy = export.triangles[plane_rows][:, :, :2]
    np.testing.assert_allclose(uv, (xy + 1) / 2, atol=1e-6)
    assert shading.triangle_normals.shape == (export.triangle_count, 3, 3)

    glow = scene_export._Converter([])._convert(glowing)
    np.testing.assert_allclose(glow.emission, [4.0, 2.0, 0.0])
    np.testing.assert_allclose(glow.base_color, [0.1, 0.2, 0.3], rtol=1e-6)

    kinds = {light.kind: light for light in shading.lights}
    assert set(kinds) == {"SPOT", "SUN"}
    spot = kinds["SPOT"]
    np.testing.assert_allclose(spot.position, [1, 2, 3], atol=1e-6)
    np.testing.assert_allclose(spot.direction, [0, 1, 0], atol=1e-6)
    np.testing.assert_allclose(spot.color, [1, 0.5, 0.25])
    assert spot.power == pytest.approx(250.0) and spot.spot_size == pytest.approx(0.7)
    np.testing.assert_allclose(kinds["SUN"].direction, [0, 0, -1], atol=1e-6)

    assert shading.world.strength == pytest.approx(2.0)
    assert shading.world.texture.shape == (2, 2, 4)
    rot = shading.world.texture_rotation_matrix
    np.testing.assert_allclose(rot @ [1, 0, 0], [0, 1, 0], atol=1e-6)


def test_float_image_pixels_stay_linear():
    img = bpy.data.images.new("Float", 3, 1, alpha=True, float_buffer=True)
    values = np.array([0.1, 0.5, 2.0, 1.0] * 3, np.float32)
    img.pixels.foreach_set(values)
    np.testing.assert_allclose(scene_export.image_pixels(img).ravel(), values)


def test_curve_and_text_objects_are_triangulated():
    bpy.ops.curve.primitive_bezier_circle_add()
    bpy.context.active_object.data.extrude = 0.2
    bpy.ops.object.text_add(location=(5, 0, 0))
    circle, text = bpy.data.objects[0], bpy.data.objects[1]
    export = viewport_export()
    assert sorted(export.object_names) == sorted([circle.name, text.name])   # once each
    counts = np.bincount(export.triangle_geometry)
    me = circle.evaluated_get(bpy.context.evaluated_depsgraph_get()).to_mesh()
    assert counts[export.object_names.index(circle.name)] == len(me.loop_triangles) > 20


def test_to_mesh_fallback_triangulates_a_curve():
    """Used only when Blender gives no mesh instance for a curve (older versions)."""
    bpy.ops.curve.primitive_bezier_circle_add()
    bpy.context.active_object.data.extrude = 0.2
    depsgraph = bpy.context.evaluated_depsgraph_get()
    arrays = scene_export._converted_mesh(bpy.context.active_object.evaluated_get(depsgraph))
    assert len(arrays.positions) > 20 and arrays.positions.dtype == np.float32


def test_empty_scene_exports_nothing():
    export = viewport_export()
    assert export.triangle_count == 0 and export.triangles.shape == (0, 3, 3)
    assert export.shading.world.strength == 0 and export.shading.lights == []


def test_camera_model_needs_a_camera():
    with pytest.raises(ValueError, match="no camera"):
        scene_export.camera_model(bpy.context.scene)


@pytest.mark.parametrize("name", demo_scenes.DEMO_NAMES)
def test_demo_scenes_build_and_export(name):
    user_scene = bpy.context.scene
    add_cube("User Cube")
    built = demo_scenes.build_demo_scene(name)
    scene = built["scene"]
    assert scene != user_scene and scene.name.startswith("Symplectic Demo")
    assert [o.name for o in user_scene.objects] == ["User Cube"]
    assert scene.camera is built["camera"] and scene.camera.type == "CAMERA"
    # usable at once, although the new scene has never been evaluated
    cam = built["camera"]
    assert np.linalg.norm(cam.location) > 0
    np.testing.assert_allclose(np.array(cam.matrix_world)[:3, 3], cam.location, atol=1e-6)
    export = render_export(scene)
    assert 0 < export.triangle_count < 50_000
    assert not export.warnings, export.warnings
    assert export.shading.lights
    model = scene_export.camera_model(scene)
    assert (model.width, model.height) == (scene.render.resolution_x,
                                           scene.render.resolution_y)
    if name in ("schwarzschild", "kerr_disk"):
        hole = built["black_hole"]
        assert hole.name == "Black Hole" and tuple(hole.location) == (0, 0, 0)
        if name == "schwarzschild":   # chequered walls; a mirror and a glass ball
            walls = [m for m in export.shading.materials if "Wall" in m.name]
            assert len(walls) == 6 and all(m.texture is not None for m in walls)
            by_name = {m.name: m for m in export.shading.materials}
            mirror = by_name["Symplectic Demo Mirror Ball"]
            glass = by_name["Symplectic Demo Glass Ball"]
            assert (mirror.metallic, glass.transmission, glass.ior) == \
                pytest.approx((1.0, 1.0, 1.45))
    else:
        assert built["black_hole"] is None
        assert export.shading.world.texture is not None
        if name == "heat_shimmer":    # textured road, verge and shoulders; glossy cars
            textured = {m.name for m in export.shading.materials if m.texture is not None}
            assert {"Symplectic Demo Asphalt", "Symplectic Demo Dry Grass",
                    "Symplectic Demo Gravel"} <= textured
            cars = [m for m in export.shading.materials if " Car " in m.name]
            assert cars and all(m.coat and m.roughness <= 0.25 for m in cars)


def test_demo_into_a_given_scene_and_bad_name():
    scene = bpy.data.scenes.new("Given")
    built = demo_scenes.build_demo_scene("paper_mirage", scene=scene)
    assert built["scene"] is scene and scene.camera is not None
    with pytest.raises(ValueError, match="demo name"):
        demo_scenes.build_demo_scene("wormhole")


def _straight_render(scene, export, width=48, height=36):
    """Flat-space render of a demo: camera rays -> Embree -> shade (no tracer)."""
    from types import SimpleNamespace

    from symplectic_raytracing.core.render.shading import ESCAPED, HIT, shade
    pytest.importorskip("embreex")
    scene.render.resolution_x, scene.render.resolution_y = width, height
    origins, directions = scene_export.camera_model(scene).rays(1, 0)
    intersect = export.intersector()
    hits = intersect(origins, directions, np.full(len(origins), np.inf))
    t = np.where(hits.hit, hits.t, 0.0)
    result = SimpleNamespace(position=origins + t[:, None] * directions, direction=directions,
                             status=np.where(hits.hit, HIT, ESCAPED).astype(np.uint8),
                             hit=hits)
    return shade(result, export.shading, intersect).reshape(height, width, 4), hits


def test_room_demo_renders_closed_walls():
    built = demo_scenes.build_demo_scene("schwarzschild")
    for ob in built["objects"]:          # the walls alone (the balls stand in front)
        ob.hide_render = "Ball" in ob.name
    export = render_export(built["scene"])
    rgba, hits = _straight_render(built["scene"], export)
    assert np.all(hits.hit)                      # a closed room: every ray hits a wall
    assert np.all(np.isfinite(rgba)) and rgba[..., :3].max() > 0.1
    # the middle of the frame looks at the +Y (blue) wall (its white specular layer,
    # Principled's default, reflects a grey world: 1.4, not the diffuse 2)
    centre = rgba[12:24, 16:32, :3].mean(axis=(0, 1))
    assert centre[2] > 1.4 * centre[0] and centre[2] > 1.4 * centre[1]


def test_heat_shimmer_demo_shows_sky_above_road():
    built = demo_scenes.build_demo_scene("heat_shimmer")
    export = render_export(built["scene"])
    rgba, hits = _straight_render(built["scene"], export)
    hit = hits.hit.reshape(36, 48)
    assert hit[0].all() and not hit[-1].all()    # row 0 = bottom: ground, top: sky
    assert rgba[-1, :, 2].mean() > rgba[0, :, 2].mean()


def _principled(name, **inputs):
    mat = bpy.data.materials.new(name)
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    for key, value in inputs.items():
        bsdf.inputs[key].default_value = value
    return mat, bsdf


def test_principled_metallic_roughness_transmission_and_ior_are_read():
    glass, _ = _principled("Glass", **{"Metallic": 0.25, "Roughness": 0.1,
                                       "Transmission Weight": 0.75, "IOR": 1.33})
    mat = scene_export._Converter([])._convert(glass)
    assert (mat.metallic, mat.transmission) == pytest.approx((0.25, 0.75))
    assert (mat.roughness, mat.ior) == pytest.approx((0.1, 1.33))
    warnings = []
    scene_export._Converter(warnings)._convert(glass)
    assert warnings == []                          # honoured inputs are not "unread" any more
    # a linked input is not evaluated: named in the warning, read as its neutral value
    rough, bsdf = _principled("Noisy", **{"Metallic": 1.0, "Sheen Weight": 0.5})
    noise = rough.node_tree.nodes.new("ShaderNodeTexNoise")
    rough.node_tree.links.new(noise.outputs["Fac"], bsdf.inputs["Roughness"])
    warnings = []
    mat = scene_export._Converter(warnings)._convert(rough)
    assert mat.metallic == 1.0 and mat.roughness == 0.5
    assert len(warnings) == 1 and "Roughness (linked)" in warnings[0] \
        and "Sheen Weight" in warnings[0] and "Metallic," not in warnings[0]
    # Blender's defaults give the diffuse material of before
    plain, _ = _principled("Plain")
    mat = scene_export._Converter([])._convert(plain)
    assert mat.metallic == 0.0 and mat.transmission == 0.0 and not mat.specular


def test_principled_specular_ior_level_tint_and_distribution_are_read():
    """The dielectric specular layer's inputs (core.render.principled): Blender's defaults give
    level 0.5 and a white tint with Multiscatter GGX; set values are read; a linked
    one is named and read as the default; the node's GGX turns the compensation off."""
    plain, _ = _principled("Default")
    mat = scene_export._Converter([])._convert(plain)
    assert mat.specular_ior_level == 0.5 and mat.coat and mat.specular_multiscatter
    assert mat.specular_tint.tolist() == [1.0, 1.0, 1.0]
    shiny, bsdf = _principled("Shiny", **{"Specular IOR Level": 0.8,
                                          "Specular Tint": (1.0, 0.5, 0.25, 1.0)})
    bsdf.distribution = "GGX"
    warnings = []
    mat = scene_export._Converter(warnings)._convert(shiny)
    assert warnings == []
    assert mat.specular_ior_level == pytest.approx(0.8)
    assert mat.specular_tint == pytest.approx([1.0, 0.5, 0.25])
    assert not mat.specular_multiscatter
    none, _ = _principled("Lambert", **{"Specular IOR Level": 0.0})
    assert not scene_export._Converter([])._convert(none).coat
    linked, bsdf = _principled("Linked", **{"Specular IOR Level": 0.9})
    noise = linked.node_tree.nodes.new("ShaderNodeTexNoise")
    linked.node_tree.links.new(noise.outputs["Fac"], bsdf.inputs["Specular IOR Level"])
    linked.node_tree.links.new(noise.outputs["Color"], bsdf.inputs["Specular Tint"])
    warnings = []
    mat = scene_export._Converter(warnings)._convert(linked)
    assert mat.specular_ior_level == 0.5 and mat.specular_tint.tolist() == [1.0, 1.0, 1.0]
    assert len(warnings) == 1 and "Specular IOR Level (linked)" in warnings[0] \
        and "Specular Tint (linked)" in warnings[0]
    # what would shape the layer further is named, not silently dropped
    odd, _ = _principled("Brushed", **{"Anisotropic": 0.5, "Thin Film Thickness": 300.0})
    warnings = []
    scene_export._Converter(warnings)._convert(odd)
    assert len(warnings) == 1 and "Anisotropic" in warnings[0] \
        and "Thin Film Thickness" in warnings[0]


def _operator_render(scene):
    assert bpy.ops.symplectic.render() == {'FINISHED'}
    image = bpy.data.images[scene.symplectic.image_name]
    w, h = image.size
    pixels = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(pixels)
    return pixels.reshape(h, w, 4)


def test_a_principled_metallic_floor_renders_the_mirror_image(symplectic_extension):
    """A mirror floor (Principled, Metallic 1, Roughness 0) under a glowing cube renders
    what the cube and its mirror image render without the floor."""
    scene = bpy.context.scene
    scene.world = None                                         # black
    scene.render.resolution_x, scene.render.resolution_y = 32, 24
    scene.render.resolution_percentage = 100
    scene.symplectic.phenomenon = 'NONE'
    scene.symplectic.use_denoising = False      # the estimate itself, not denoised
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.location = (0.0, -8.0, 3.0)
    cam.rotation_euler = (np.radians(80), 0.0, 0.0)
    glow, _ = _principled("Glow", **{"Base Color": (0, 0, 0, 1),
                                     "Emission Color": (1.0, 0.3, 0.1, 1),
                                     "Emission Strength": 2.0})
    for z in (1.5, -1.5):
        cube = add_cube(f"Cube {z}", (0.5, 0.0, z), size=1.6)
        cube.data.materials.append(glow)
    below = bpy.data.objects["Cube -1.5"]
    below.hide_render = True
    bpy.ops.mesh.primitive_plane_add(size=400.0)
    floor = bpy.context.active_object
    mirror, _ = _principled("Mirror", **{"Base Color": (1, 1, 1, 1), "Metallic": 1.0,
                                         "Roughness": 0.0})
    floor.data.materials.append(mirror)
    reflected = _operator_render(scene)
    floor.hide_render, below.hide_render = True, False
    direct = _operator_render(scene)
    lit = direct[..., 0] > 0.5
    assert lit.sum() > 20 and (reflected[..., 0] > 0.5).sum() > 20
    same = np.all(np.abs(reflected - direct) < 1e-3, axis=2)
    assert same.mean() > 0.98, f"{(~same).sum()} pixels differ"


def test_light_sizes_are_exported_for_soft_shadows():
    """Point/spot Radius, sun Angle and an area light's shape and world-space size reach
    the core Light (issue 13, soft shadows)."""
    scene = bpy.context.scene

    def lamp(name, kind, **attrs):
        ob = bpy.data.objects.new(name, bpy.data.lights.new(name, kind))
        for key, value in attrs.items():
            setattr(ob.data, key, value)
        scene.collection.objects.link(ob)
        return ob

    lamp("P", "POINT", shadow_soft_size=0.3, energy=10.0)
    lamp("S", "SUN", angle=np.radians(5.0), energy=2.0)
    rect = lamp("R", "AREA", shape="RECTANGLE", size=2.0, size_y=0.5, energy=50.0)
    rect.scale = (1.5, 2.0, 1.0)
    rect.rotation_euler = (0, 0, np.pi / 2)          # local X -> world +Y
    lamp("D", "AREA", shape="DISK", size=0.8, size_y=3.0, energy=60.0)
    bpy.context.view_layer.update()
    lights = {round(light.power): light for light in viewport_export().shading.lights}
    assert lights[10].kind == "POINT" and lights[10].radius == pytest.approx(0.3)
    assert lights[2].kind == "SUN" and lights[2].angle == pytest.approx(np.radians(5.0))
    areas = [light for light in lights.values() if light.kind == "AREA"]
    r = next(a for a in areas if a.shape == "RECTANGLE")
    d = next(a for a in areas if a.shape == "DISK")
    assert r.size == pytest.approx(3.0) and r.size_y == pytest.approx(1.0)
    np.testing.assert_allclose(r.axis, [0, 1, 0], atol=1e-6)
    assert r.area == pytest.approx(3.0) and r.sampled
    assert d.size == pytest.approx(0.8) and d.extent_y == pytest.approx(0.8)
    assert d.area == pytest.approx(np.pi * 0.4 ** 2)


def test_unrendered_volume_displacement_and_passes_are_named():
    """Issue 21.4: a linked material Volume / Displacement, a linked world Volume and the
    Mist / AO / Diffuse Color passes are each named in one warning line."""
    scene = bpy.context.scene
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    plane = bpy.context.active_object
    mat = bpy.data.materials.new("Foggy")
    tree = mat.node_tree
    out = next(n for n in tree.nodes if n.type == "OUTPUT_MATERIAL")
    tree.links.new(tree.nodes.new("ShaderNodeVolumePrincipled").outputs[0], out.inputs["Volume"])
    tree.links.new(tree.nodes.new("ShaderNodeDisplacement").outputs[0],
                   out.inputs["Displacement"])
    plane.data.materials.append(mat)
    world = bpy.data.worlds.new("Hazy")
    scene.world = world
    wout = next(n for n in world.node_tree.nodes if n.type == "OUTPUT_WORLD")
    world.node_tree.links.new(world.node_tree.nodes.new("ShaderNodeVolumeScatter").outputs[0],
                              wout.inputs["Volume"])
    layer = bpy.context.view_layer
    layer.use_pass_mist = layer.use_pass_ambient_occlusion = True
    layer.use_pass_diffuse_color = True
    warnings = render_export(scene).warnings
    for what in ("material 'Foggy': its Volume output", "material 'Foggy': its Displacement",
                 "world 'Hazy': its Volume output", "the Mist pass",
                 "the Ambient Occlusion pass", "the Diffuse Color pass"):
        lines = [w for w in warnings if what in w]
        assert len(lines) == 1 and "not rendered by the Symplectic engine" in lines[0], (
            what, warnings)
    # nothing linked, no pass: none of them
    for sock in ("Volume", "Displacement"):
        for link in list(out.inputs[sock].links):
            tree.links.remove(link)
    for link in list(wout.inputs["Volume"].links):
        world.node_tree.links.remove(link)
    layer.use_pass_mist = layer.use_pass_ambient_occlusion = False
    layer.use_pass_diffuse_color = False
    assert not [w for w in render_export(scene).warnings if "not rendered" in w]


@pytest.mark.parametrize("extension", ["REPEAT", "EXTEND", "CLIP", "MIRROR"])
@pytest.mark.parametrize("interpolation,read", [("Linear", "Linear"), ("Closest", "Closest"),
                                                ("Cubic", "Cubic"), ("Smart", "Cubic")])
def test_image_texture_extension_and_interpolation_are_read(extension, interpolation, read):
    """Issue 21: an Image Texture's Extension and Interpolation on the colour, the alpha,
    a normal map and a bump height (Smart as Cubic: Cycles' CPU kernel does)."""
    img, _ = _byte_texture()

    def material(into):
        mat = bpy.data.materials.new("Wrapped")
        tree = mat.node_tree
        bsdf = tree.nodes["Principled BSDF"]
        tex = tree.nodes.new("ShaderNodeTexImage")
        tex.image, tex.extension, tex.interpolation = img, extension, interpolation
        into(tree, bsdf, tex)
        warnings = []
        got = scene_export._Converter(warnings)._convert(mat)
        assert not warnings, warnings
        return got

    def colour_and_alpha(tree, bsdf, tex):
        tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
        tree.links.new(tex.outputs["Alpha"], bsdf.inputs["Alpha"])

    def normal_map(tree, bsdf, tex):
        tex.image.colorspace_settings.name = "Non-Color"
        nmap = tree.nodes.new("ShaderNodeNormalMap")
        tree.links.new(tex.outputs["Color"], nmap.inputs["Color"])
        tree.links.new(nmap.outputs["Normal"], bsdf.inputs["Normal"])

    def bump(tree, bsdf, tex):
        node = tree.nodes.new("ShaderNodeBump")
        node.inputs["Filter Width"].default_value = 0.1
        tree.links.new(tex.outputs["Color"], node.inputs["Height"])
        tree.links.new(node.outputs["Normal"], bsdf.inputs["Normal"])

    got = material(colour_and_alpha)
    assert got.texture is not None and got.alpha_texture is not None
    assert got.texture_extension == extension and got.texture_interpolation == read
    assert got.alpha_extension == extension and got.alpha_interpolation == read
    got = material(normal_map)
    assert got.normal_map is not None
    assert got.normal_map_extension == extension and got.normal_map_interpolation == read
    got = material(bump)
    assert got.bump_map is not None
    assert got.bump_extension == extension and got.bump_interpolation == read
