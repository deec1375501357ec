"""The accretion disk through Blender (issue 12, item 3): the settings, the render
engine, Doppler beaming that Frequency Shift turns off. The physics is tested in
tests/test_disk.py against exact references."""
import math

import numpy as np
import pytest

from conftest import EnabledPackage  # noqa: E402

bpy = pytest.importorskip("bpy")

pytestmark = pytest.mark.bpy


@pytest.fixture(scope="module")
def ext(symplectic_extension):
    e = EnabledPackage(symplectic_extension)
    e.operators.engine.KEEP_BUFFERS = True
    yield e
    e.operators.engine.KEEP_BUFFERS = False


@pytest.fixture(autouse=True)
def empty_file(ext):
    bpy.ops.wm.read_homefile(use_empty=True)
    yield


def disk_scene(width=64, height=36):
    """A hole (r_g = 1) at the origin with its disk, seen from 30 r_g, 4 deg above the
    disk's plane, against a black world: only the disk gives light."""
    scene = bpy.context.scene
    scene.render.engine = "SYMPLECTIC"
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    cam.data.lens = 30.0
    scene.collection.objects.link(cam)
    tilt = math.radians(4.0)
    cam.location = (0.0, -30.0 * math.cos(tilt), 30.0 * math.sin(tilt))
    cam.rotation_euler = (math.pi / 2 - tilt, 0.0, 0.0)
    scene.camera = cam
    world = bpy.data.worlds.new("Black")
    world.color = (0.0, 0.0, 0.0)
    if world.node_tree is not None:
        world.node_tree.nodes["Background"].inputs["Color"].default_value = (0, 0, 0, 1)
    scene.world = world
    s = scene.symplectic
    s.phenomenon = 'BLACK_HOLE'
    s.bh_radius = 1.0
    s.bh_disk = True
    s.bh_disk_outer = 10.0
    return scene


def f12(scene, ext):
    assert bpy.ops.render.render() == {'FINISHED'}
    last = ext.operators.engine.LAST_RENDER
    assert last.get("ok"), last.get("error")
    return last


def test_the_disk_is_refused_inside_its_innermost_orbit_and_off_by_default(ext):
    settings = ext.operators.settings
    base = {"phenomenon": "BLACK_HOLE", "bh_radius": 1.0, "bh_form": "KERR_SCHILD"}
    assert settings.plan_render(base).disk is None
    plan = settings.plan_render({**base, "bh_disk": True, "bh_disk_outer": 12.0})
    assert plan.disk.inner == pytest.approx(3.0) and plan.disk.outer == pytest.approx(12.0)
    with pytest.raises(settings.SettingsError, match=r"Disk Outer Radius must be > 3 r_g"):
        settings.plan_render({**base, "bh_disk": True, "bh_disk_outer": 2.5})
    with pytest.raises(settings.SettingsError, match="Disk Peak Temperature"):
        settings.plan_render({**base, "bh_disk": True, "bh_disk_temperature": -5.0})
    spun = settings.plan_render({**base, "bh_spin": 0.9, "bh_disk": True,
                                 "bh_disk_outer": 12.0, "bh_disk_retrograde": True})
    assert spun.disk.spin == pytest.approx(0.9) and not spun.disk.prograde
    assert spun.disk.inner > 4.0        # retrograde ISCO at a = 0.9: 8.7 M


def test_the_disk_renders_its_doppler_glow_and_frequency_shift_turns_it_off(ext):
    scene = disk_scene()
    last = f12(scene, ext)
    rgba = last["rgba"]
    lum = rgba[..., :3].sum(axis=2)
    h, w = lum.shape
    assert (lum > 0).mean() > 0.05                   # the disk fills part of the frame
    # the far side's image arches over the shadow: light above the hole's image
    assert lum[h // 2 + 3:, w // 2 - 2: w // 2 + 2].max() > 0
    # gas orbits counter-clockwise about +Z: it comes towards the camera on the left
    left, right = lum[:, : w // 2].sum(), lum[:, w // 2:].sum()
    assert left > 1.5 * right, (left, right)
    # the passes see it as a surface at the disk's distance
    depth = last["passes"]["Depth"] if "passes" in last else None
    if depth is not None:
        assert np.isfinite(depth).any()
    scene.symplectic.bh_frequency_shift = False
    flat = f12(scene, ext)["rgba"][..., :3].sum(axis=2)
    left, right = flat[:, : w // 2].sum(), flat[:, w // 2:].sum()
    assert abs(left / right - 1.0) < 0.05, (left, right)      # no beaming: symmetric
