"""Denoise through Blender (issue 21): F12 and the sidebar render denoise the finished
image when Denoise is on (Cycles' default), write the Denoising Data passes when asked,
and say in one line when Open Image Denoise cannot be used."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from conftest import f12  # noqa: E402

pytestmark = [pytest.mark.bpy, pytest.mark.usefixtures("empty_engine_file")]


@pytest.fixture(scope="module")
def ext(engine_ext):
    return engine_ext


def lit_floor(width=48, height=32):
    """A red floor and a grey cube under a sized point lamp (soft shadows: noise)."""
    scene = bpy.context.scene
    scene.render.engine = "SYMPLECTIC"
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    bpy.ops.mesh.primitive_plane_add(size=8.0)
    floor = bpy.context.active_object
    red = bpy.data.materials.new("Red")
    red.use_nodes = True
    red.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (1, 0, 0, 1)
    floor.data.materials.append(red)
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0.0, 0.0, 0.5))
    lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
    lamp.data.energy, lamp.data.shadow_soft_size = 300.0, 1.0
    lamp.location = (1.0, -1.0, 3.0)
    scene.collection.objects.link(lamp)
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    cam.location = (0.0, 0.0, 6.0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.world = bpy.data.worlds.new("Dark")
    scene.world.color = (0.05, 0.05, 0.05)
    scene.symplectic.phenomenon = 'NONE'
    return scene


def test_denoise_is_on_by_default_as_in_cycles(ext):
    s = bpy.context.scene.symplectic
    assert s.use_denoising is True
    assert (s.denoising_input_passes, s.denoising_prefilter, s.denoising_quality) == \
        ("RGB_ALBEDO_NORMAL", "ACCURATE", "HIGH")
    assert s.denoising_store_passes is False
    assert hasattr(bpy.types, "SYMPLECTIC_RENDER_PT_denoise")


def test_f12_denoises_the_finished_frame_and_writes_the_guides_when_asked(ext):
    scene = lit_floor()
    scene.symplectic.use_denoising = False
    noisy = f12(ext)
    assert noisy["stats"]["denoised"] is False and "Denoising Albedo" not in noisy["passes"]
    noisy_rgba = noisy["rgba"].copy()
    scene.symplectic.use_denoising = True
    scene.symplectic.denoising_store_passes = True
    last = f12(ext)
    assert last["stats"]["denoised"] is True
    rgba = last["rgba"]
    assert np.all(np.isfinite(rgba)) and not np.array_equal(rgba, noisy_rgba)
    np.testing.assert_array_equal(rgba[..., 3], noisy_rgba[..., 3])
    # smoother: the pixel-to-pixel differences of the floor shrink
    rough = lambda img: np.mean(np.abs(np.diff(img[..., 0], axis=1)))  # noqa: E731
    assert rough(rgba) < rough(noisy_rgba)
    albedo = last["passes"]["Denoising Albedo"]
    normal = last["passes"]["Denoising Normal"]
    np.testing.assert_allclose(albedo[1, 1], [1.0, 0.0, 0.0], atol=1e-6)   # the red floor
    np.testing.assert_allclose(normal[1, 1], [0.0, 0.0, 1.0], atol=1e-6)
    layer = scene.view_layers[0]
    assert {"Denoising Albedo", "Denoising Normal"} <= set(
        ext.operators.engine.enabled_passes(scene, layer))


def test_the_sidebar_render_is_denoised_too(ext):
    scene = lit_floor(24, 16)
    assert bpy.ops.symplectic.render() == {'FINISHED'}
    image = bpy.data.images[scene.symplectic.image_name]
    assert image["symplectic_denoised"] in (True, 1)


def test_without_open_image_denoise_the_render_says_so_and_is_not_denoised(ext, monkeypatch):
    lit_floor(24, 16)
    why = "Denoise: Open Image Denoise was not found in this Blender"
    monkeypatch.setattr(ext.bridge.denoise, "available", lambda: (False, why))
    last = f12(ext)
    assert why in last["warnings"] and last["stats"]["denoised"] is False
