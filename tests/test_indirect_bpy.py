"""Diffuse Bounces through bpy: the setting reaches the render job and lights a room."""
import numpy as np
import pytest

from conftest import EnabledPackage  # noqa: E402

bpy = pytest.importorskip("bpy")

pytestmark = pytest.mark.bpy


@pytest.fixture(scope="module")
def ext(symplectic_extension):
    return EnabledPackage(symplectic_extension)


@pytest.fixture(autouse=True)
def empty_file(ext):
    bpy.ops.wm.read_homefile(use_empty=True)
    yield


def closed_room():
    """Inside a 4 m white cube (albedo 0.8) lit by one point light, a bright world
    outside that no ray inside can see."""
    scene = bpy.context.scene
    scene.render.engine = "SYMPLECTIC"
    scene.render.resolution_x, scene.render.resolution_y = 24, 16
    scene.render.resolution_percentage = 100
    bpy.ops.mesh.primitive_cube_add(size=4.0, location=(0.0, 0.0, 0.0))
    room = bpy.context.active_object
    mat = bpy.data.materials.new("White")
    mat.use_nodes = True
    mat.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (
        0.8, 0.8, 0.8, 1)
    room.data.materials.append(mat)
    light = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", 'POINT'))
    light.data.energy = 300.0
    light.data.shadow_soft_size = 0.0
    light.location = (0.5, 0.5, 1.5)
    scene.collection.objects.link(light)
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(cam)
    cam.location = (0.0, -1.8, 0.0)
    cam.rotation_euler = (np.pi / 2, 0.0, 0.0)
    scene.camera = cam
    world = bpy.data.worlds.new("Bright")
    world.color = (1.0, 1.0, 1.0)
    scene.world = world
    scene.symplectic.phenomenon = 'NONE'
    scene.symplectic.samples = 4
    return scene


def render_mean(ext, scene):
    job, _warnings = ext.pipeline.build.build_job(
        scene, bpy.context.evaluated_depsgraph_get(), engine=True)
    assert job.secondary.diffuse_bounces == scene.symplectic.diffuse_bounces
    assert job.secondary.pixel_angle > 0
    job.run()
    return job, float(job.image()[..., :3].mean())


def test_the_defaults_are_cores_and_checked(ext):
    s = bpy.context.scene.symplectic
    assert s.diffuse_bounces == ext.core.render.indirect.DEFAULT_DIFFUSE_BOUNCES == 4
    assert s.indirect_light == ext.core.render.indirect.DEFAULT_INDIRECT_LIGHT is True
    settings = ext.pipeline.settings
    assert settings.check_settings({"diffuse_bounces": 17}) == (
        "Diffuse Bounces must be >= 0 and <= 16, got 17")
    scene = closed_room()
    scene.symplectic.indirect_light = False
    scene.symplectic.diffuse_bounces = 2          # set, but Indirect Light is off
    job, warnings = ext.pipeline.build.build_job(
        scene, bpy.context.evaluated_depsgraph_get(), engine=True)
    assert job.secondary.diffuse_bounces is None
    assert any(w.startswith("Diffuse Bounces: not used while Indirect Light is off")
               for w in warnings)


def test_bounces_light_a_closed_room(ext):
    """0 bounces: the lamp's direct light only (the bright world is occluded, as in
    Cycles); 2 bounces add the walls' light: with albedo 0.8 the series 1 + 0.8 +
    0.64 of the wall-to-wall light at least 1.5x brighter (4 samples x 384 pixels:
    the mean's noise is a few percent)."""
    scene = closed_room()
    scene.symplectic.indirect_light = True
    scene.symplectic.diffuse_bounces = 0
    _job, zero = render_mean(ext, scene)
    scene.symplectic.diffuse_bounces = 2
    _job, two = render_mean(ext, scene)
    assert zero > 0 and two > 1.5 * zero


def test_files_saved_before_the_new_defaults_render_as_they_did(ext, tmp_path):
    """Indirect Light and Specular Reflections, then Denoise became on by default. A file saved
    before then that used this renderer and left them alone meant "off" (Blender stores
    only the values a user set): loading it keeps them off. A file that never used the
    renderer, and a file saved now (stamped on save), keep the new defaults."""
    props = ext.properties
    old = bpy.context.scene
    # loading stamps nothing (issue 23: opening a file must not modify it); saving does
    old.symplectic.pop(props._STAMP, None)         # as a scene of an older file
    old.render.engine = "SYMPLECTIC"
    old.symplectic.samples = 4                       # touched: this file used it
    untouched = bpy.data.scenes.new("Never Rendered Here")
    for scene in (old, untouched):
        assert "indirect_light" not in scene.symplectic.keys()
    assert props.keep_old_defaults(untouched) == []          # never used: new defaults
    assert untouched.symplectic.indirect_light is True
    assert sorted(props.keep_old_defaults(old)) == ["coat_reflections", "indirect_light",
                                                    "use_denoising"]
    assert old.symplectic.indirect_light is False and old.symplectic.coat_reflections is False
    assert old.symplectic.use_denoising is False
    assert props.keep_old_defaults(old) == []                 # stamped: done once
    # a file stamped 2 (Indirect Light on by default already) keeps only Denoise off
    two = bpy.data.scenes.new("Saved At Version 2")
    two.render.engine = "SYMPLECTIC"
    two.symplectic[props._STAMP] = 2
    assert props.keep_old_defaults(two) == ["use_denoising"]
    assert two.symplectic.use_denoising is False and two.symplectic.indirect_light is True
    # saved now and loaded again: the stamp keeps the defaults it was saved with
    fresh = bpy.data.scenes.new("Made Now")
    fresh.render.engine = "SYMPLECTIC"
    fresh.symplectic.samples = 2
    path = str(tmp_path / "now.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path, copy=True)
    bpy.ops.wm.open_mainfile(filepath=path)
    loaded = bpy.data.scenes["Made Now"].symplectic
    assert loaded.indirect_light is True and loaded.coat_reflections is True
    # a file saved before (no stamp), loaded: the handler keeps its old meaning
    scene = bpy.data.scenes["Made Now"]
    del scene.symplectic[props._STAMP]
    for s in bpy.data.scenes:
        s.symplectic.pop(props._STAMP, None)
    old_path = str(tmp_path / "old.blend")
    handlers = bpy.app.handlers.save_pre
    saved = list(handlers)
    handlers.clear()                                         # save as an older version
    try:
        bpy.ops.wm.save_as_mainfile(filepath=old_path, copy=True)
    finally:
        handlers.extend(saved)
    bpy.ops.wm.open_mainfile(filepath=old_path)
    loaded = bpy.data.scenes["Made Now"].symplectic
    assert loaded.indirect_light is False and loaded.coat_reflections is False
    assert loaded.samples == 2
