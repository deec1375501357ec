"""The Rendered viewport's session (issue 21): progressive passes over the same
pipeline as F12, the view's own rays, a moving view that reuses the exported scene, and
errors shown in the viewport's text. (Blender's view_draw itself needs a window: it is
checked in a real one by ``scripts/screenshot_chroot.sh viewport``.)"""
import time
from types import SimpleNamespace

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from symplectic_raytracing.core.render.camera import CameraModel  # noqa: E402

pytestmark = [pytest.mark.bpy, pytest.mark.usefixtures("empty_engine_file")]

W, H = 80, 60


@pytest.fixture(scope="module")
def ext(engine_ext):
    return engine_ext


def lit_floor():
    scene = bpy.context.scene
    scene.render.engine = "SYMPLECTIC"
    scene.render.resolution_x, scene.render.resolution_y = W, H
    scene.render.resolution_percentage = 100
    bpy.ops.mesh.primitive_plane_add(size=40.0)
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0.3, 0.2, 0.5))
    lamp = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    scene.collection.objects.link(lamp)
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    cam.location = (0.0, 0.0, 5.0)
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.world = bpy.data.worlds.new("Sky")
    scene.symplectic.phenomenon = 'NONE'
    scene.symplectic.use_denoising = False
    return scene, cam


def through_camera(cam_object):
    """A RegionView3D stand-in looking through ``cam_object`` (the camera's frustum as
    Blender's window matrix is then)."""
    cam = CameraModel(matrix_world=np.array(cam_object.matrix_world), resolution_x=W,
                      resolution_y=H, clip_start=cam_object.data.clip_start)
    x0, x1, y0, y1 = cam.view_plane()
    n, f = cam_object.data.clip_start, cam_object.data.clip_end
    window = np.array([[2 / (x1 - x0), 0, (x1 + x0) / (x1 - x0), 0],
                       [0, 2 / (y1 - y0), (y1 + y0) / (y1 - y0), 0],
                       [0, 0, -(f + n) / (f - n), -2 * f * n / (f - n)],
                       [0, 0, -1.0, 0]])
    return SimpleNamespace(view_matrix=np.linalg.inv(cam.matrix_world), window_matrix=window)


def run(session, seconds=60.0):
    seen, deadline = [], time.monotonic() + seconds
    while session.poll():
        seen.append(session.message)
        assert time.monotonic() < deadline, "the viewport never finished"
        time.sleep(0.01)
    return seen


def test_the_viewport_traces_coarse_first_then_every_pixel(ext):
    scene, cam = lit_floor()
    session = ext.operators.viewport.ViewportSession()
    session.start(scene, bpy.context.evaluated_depsgraph_get(), through_camera(cam), W, H,
                  key="a")
    first = session._job
    assert (first.width, first.height) == (10, 8)          # one ray per 8 x 8 pixels
    messages = run(session)
    assert any("pass 1 of" in m for m in messages) and session.message == ""
    image = session.image
    assert image.shape == (H, W, 4) and np.all(np.isfinite(image))
    # looking through the camera, the finest pass is F12's image
    assert bpy.ops.render.render() == {'FINISHED'}
    np.testing.assert_allclose(image, ext.operators.engine.LAST_RENDER["rgba"], atol=1e-5)


def test_a_moving_view_reuses_the_exported_scene(ext, monkeypatch):
    scene, cam = lit_floor()
    exports = []
    real = ext.bridge.scene_export.export_scene
    monkeypatch.setattr(ext.bridge.scene_export, "export_scene",
                        lambda *a, **k: exports.append(1) or real(*a, **k))
    session = ext.operators.viewport.ViewportSession()
    depsgraph = bpy.context.evaluated_depsgraph_get()
    view = through_camera(cam)
    session.start(scene, depsgraph, view, W, H, key="a")
    run(session)
    before = session.image.copy()
    assert len(exports) == 1                   # every pass of one view: one export
    assert not session.needs_restart("a") and session.needs_restart("b")
    moved = SimpleNamespace(view_matrix=np.array(view.view_matrix),
                            window_matrix=view.window_matrix)
    moved.view_matrix[0, 3] += 0.5             # the view slides sideways
    session.start(scene, depsgraph, moved, W, H, key="b", scene_changed=False)
    run(session)
    assert len(exports) == 1 and not np.array_equal(session.image, before)
    session.start(scene, depsgraph, moved, W, H, key="b", scene_changed=True)
    run(session)
    assert len(exports) == 2                   # an edit of the scene exports it again


def test_a_view_inside_the_horizon_says_so_and_traces_nothing(ext):
    scene, cam = lit_floor()
    scene.symplectic.phenomenon = 'BLACK_HOLE'
    scene.symplectic.bh_radius = 20.0          # the view (5 from the centre) is inside
    session = ext.operators.viewport.ViewportSession()
    session.start(scene, bpy.context.evaluated_depsgraph_get(), through_camera(cam), W, H)
    assert not session.poll() and session.image is None
    assert session.message.startswith("Symplectic: ") and "horizon" in session.message
