"""Blender-exact primary rays (core.render.camera), pure numpy and against bpy."""
import math
import os
import tempfile

import numpy as np
import pytest

# bpy is only imported inside the bpy tests; make sure Blender writes nowhere in $HOME
# even when this module runs without the shared conftest.
os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="srt-blender-"))
os.environ.setdefault("XDG_CACHE_HOME", tempfile.mkdtemp(prefix="srt-cache-"))

from symplectic_raytracing.core.render.camera import CameraModel  # noqa: E402


def euler_matrix(rx, ry, rz, location=(0.0, 0.0, 0.0), scale=(1.0, 1.0, 1.0)):
    """Blender XYZ Euler rotation (R = Rz Ry Rx), location and scale as a 4x4."""
    cx, sx = math.cos(rx), math.sin(rx)
    cy, sy = math.cos(ry), math.sin(ry)
    cz, sz = math.cos(rz), math.sin(rz)
    rot_x = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    rot_y = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rot_z = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    m = np.eye(4)
    m[:3, :3] = rot_z @ rot_y @ rot_x @ np.diag(scale)
    m[:3, 3] = location
    return m


def small(**kw):
    base = dict(resolution_x=8, resolution_y=6)
    base.update(kw)
    return CameraModel(**base)


# --------------------------------------------------------------------------- pure numpy

def test_defaults_and_size():
    cam = CameraModel()
    assert (cam.width, cam.height) == (1920, 1080)
    cam = CameraModel(resolution_x=1920, resolution_y=1080, resolution_percentage=37)
    assert (cam.width, cam.height) == (710, 399)       # int(res * pct / 100)
    cam = CameraModel(resolution_x=101, resolution_y=33, resolution_percentage=150)
    assert (cam.width, cam.height) == (151, 49)


def test_centre_pixel_looks_down_minus_z():
    cam = small(resolution_x=9, resolution_y=7)
    origins, directions = cam.rays()
    centre = 3 * 9 + 4
    np.testing.assert_allclose(directions[centre], (0, 0, -1), atol=1e-15)
    np.testing.assert_allclose(origins, 0.0)
    np.testing.assert_allclose(np.linalg.norm(directions, axis=1), 1.0, rtol=1e-15)


def test_centre_pixel_follows_matrix_world():
    m = euler_matrix(0.3, -0.7, 1.9, location=(1.0, -2.0, 3.0))
    cam = small(resolution_x=9, resolution_y=7, matrix_world=m)
    origins, directions = cam.rays()
    np.testing.assert_allclose(directions[3 * 9 + 4], -m[:3, 2], atol=1e-15)
    np.testing.assert_allclose(origins, np.broadcast_to((1.0, -2.0, 3.0), origins.shape))


def test_corners_symmetric_and_bottom_row_first():
    cam = small(resolution_x=8, resolution_y=6, lens=35.0)
    _, d = cam.rays()
    W, H = 8, 6
    k = lambda i, j: j * W + i          # noqa: E731
    bl, br, tl, tr = d[k(0, 0)], d[k(W - 1, 0)], d[k(0, H - 1)], d[k(W - 1, H - 1)]
    assert bl[0] < 0 and bl[1] < 0        # row 0 is the bottom row, column 0 the left
    assert tr[0] > 0 and tr[1] > 0
    np.testing.assert_allclose(br, bl * (-1, 1, 1), atol=1e-15)
    np.testing.assert_allclose(tl, bl * (1, -1, 1), atol=1e-15)
    np.testing.assert_allclose(tr, bl * (-1, -1, 1), atol=1e-15)
    # pixel centre (i + 0.5) across the sensor width at distance 1
    half_width = 0.5 * 36.0 / 35.0
    x = d[:, 0] / -d[:, 2]
    np.testing.assert_allclose(x[k(0, 0)], -half_width * (1 - 1 / W), rtol=1e-14)
    y = d[:, 1] / -d[:, 2]
    np.testing.assert_allclose(y[k(0, H - 1)], half_width * H / W * (1 - 1 / H), rtol=1e-14)


def test_view_plane_matches_field_of_view():
    cam = CameraModel(lens=50.0, sensor_width=36.0, resolution_x=1920, resolution_y=1080)
    x0, x1, y0, y1 = cam.view_plane()
    assert 2 * math.degrees(math.atan(x1)) == pytest.approx(39.5977, abs=1e-4)
    assert (x0, y0) == (-x1, -y1)
    assert y1 / x1 == pytest.approx(1080 / 1920)


def test_ortho_origins_span_ortho_scale():
    m = euler_matrix(0.4, 0.1, -0.6, location=(2.0, 1.0, -1.0), scale=(2.0, 2.0, 2.0))
    cam = small(type="ORTHO", ortho_scale=4.0, resolution_x=10, resolution_y=5,
                matrix_world=m, clip_start=0.25)
    origins, directions = cam.rays()
    rot = m[:3, :3] / 2.0
    local = (origins - m[:3, 3]) @ rot        # back to camera space
    np.testing.assert_allclose(local[:, 2], -0.25, atol=1e-14)   # near clip plane
    np.testing.assert_allclose(directions, np.broadcast_to(-rot[:, 2], directions.shape),
                               atol=1e-15)
    # pixel centres: span is ortho_scale minus one pixel, centred
    assert local[:, 0].max() - local[:, 0].min() == pytest.approx(4.0 * (1 - 1 / 10))
    assert local[:, 1].max() - local[:, 1].min() == pytest.approx(2.0 * (1 - 1 / 5))
    x0, x1, y0, y1 = cam.view_plane()
    assert (x1 - x0, y1 - y0) == pytest.approx((4.0, 2.0))


def test_ortho_portrait_uses_height_fit():
    cam = small(type="ORTHO", ortho_scale=3.0, resolution_x=4, resolution_y=8)
    x0, x1, y0, y1 = cam.view_plane()
    assert not cam.horizontal_fit
    assert (x1 - x0, y1 - y0) == pytest.approx((1.5, 3.0))


@pytest.mark.parametrize("fit, res, aspect, horizontal, span", [
    # span: (view plane width, height) at distance 1, sensor 36 x 24, lens 36
    ("AUTO", (200, 100), (1, 1), True, (1.0, 0.5)),
    ("AUTO", (100, 200), (1, 1), False, (0.5, 1.0)),
    ("AUTO", (100, 90), (1, 2), False, (1.0 * 100 / 180, 1.0)),  # x 100 < y 90*2
    ("HORIZONTAL", (100, 200), (1, 1), True, (1.0, 2.0)),
    ("VERTICAL", (200, 100), (1, 1), False, (2 * 24 / 36, 24 / 36)),
    ("VERTICAL", (100, 200), (1, 1), False, (0.5 * 24 / 36, 24 / 36)),
])
def test_sensor_fit_switches(fit, res, aspect, horizontal, span):
    cam = CameraModel(lens=36.0, sensor_width=36.0, sensor_height=24.0, sensor_fit=fit,
                      resolution_x=res[0], resolution_y=res[1],
                      pixel_aspect_x=aspect[0], pixel_aspect_y=aspect[1])
    assert cam.horizontal_fit is horizontal
    x0, x1, y0, y1 = cam.view_plane()
    assert (x1 - x0, y1 - y0) == pytest.approx(span, rel=1e-14)


def test_pixel_aspect_stretches_vertically():
    plain = CameraModel(resolution_x=100, resolution_y=50)
    tall = CameraModel(resolution_x=100, resolution_y=50, pixel_aspect_y=2.0)
    assert plain.view_plane()[:2] == tall.view_plane()[:2]
    assert tall.view_plane()[3] == pytest.approx(2 * plain.view_plane()[3])


def test_shift_moves_view_plane_by_largest_dimension():
    base = CameraModel(resolution_x=100, resolution_y=50, lens=36.0)
    shifted = CameraModel(resolution_x=100, resolution_y=50, lens=36.0, shift_x=0.25,
                          shift_y=-0.1)
    b, s = np.array(base.view_plane()), np.array(shifted.view_plane())
    np.testing.assert_allclose(s - b, [0.25, 0.25, -0.1, -0.1], atol=1e-15)


def test_scale_is_dropped():
    m = euler_matrix(0.2, 0.3, 0.4, location=(1, 2, 3))
    ms = euler_matrix(0.2, 0.3, 0.4, location=(1, 2, 3), scale=(3.0, 0.5, 2.0))
    a = small(matrix_world=m).rays()
    b = small(matrix_world=ms).rays()
    np.testing.assert_allclose(a[0], b[0], atol=1e-15)
    np.testing.assert_allclose(a[1], b[1], atol=1e-15)


def test_ordering_and_samples():
    cam = small(resolution_x=5, resolution_y=3)
    o1, d1 = cam.rays()
    assert o1.shape == d1.shape == (15, 3)
    S = 4
    o4, d4 = cam.rays(samples=S, seed=7)
    assert o4.shape == d4.shape == (15 * S, 3)
    np.testing.assert_allclose(np.linalg.norm(d4, axis=1), 1.0, rtol=1e-15)
    px, py = cam.raster_positions(samples=S, seed=7)
    j, i = np.divmod(np.arange(15), 5)
    # sample s of pixel k lies inside that pixel
    assert np.all(np.floor(px).reshape(15, S) == i[:, None])
    assert np.all(np.floor(py).reshape(15, S) == j[:, None])
    # stratified: one sample per column and per row stratum of the S x S grid
    fx = np.floor((px % 1) * S).reshape(15, S)
    fy = np.floor((py % 1) * S).reshape(15, S)
    assert np.all(np.sort(fx, axis=1) == np.arange(S))
    assert np.all(np.sort(fy, axis=1) == np.arange(S))
    # reproducible per seed, different across seeds
    np.testing.assert_array_equal(cam.rays(samples=S, seed=7)[1], d4)
    assert not np.array_equal(cam.rays(samples=S, seed=8)[1], d4)
    # the mean of many jittered samples approaches the pixel centre ray
    px, py = cam.raster_positions(samples=400, seed=1)
    np.testing.assert_allclose(px.reshape(15, 400).mean(axis=1), i + 0.5, atol=0.01)


def test_samples_one_is_exact_centres():
    cam = small()
    px, py = cam.raster_positions()
    assert np.all(px % 1 == 0.5) and np.all(py % 1 == 0.5)


def test_rays_at_matches_rays():
    m = euler_matrix(1.1, 0.0, 0.6, location=(0, -5, 1))
    cam = small(matrix_world=m, shift_x=0.1)
    px, py = cam.raster_positions()
    o, d = cam.rays_at(px, py)
    o2, d2 = cam.rays()
    np.testing.assert_array_equal(d, d2)
    np.testing.assert_array_equal(o, o2)


@pytest.mark.parametrize("field, value, words", [
    ("lens", 0.0, ["lens", "(0, inf)"]),
    ("lens", -5.0, ["lens", "(0, inf)"]),
    ("lens", float("nan"), ["lens"]),
    ("sensor_width", 0.0, ["sensor_width"]),
    ("sensor_height", -1.0, ["sensor_height"]),
    ("ortho_scale", 0.0, ["ortho_scale"]),
    ("pixel_aspect_x", 0.0, ["pixel_aspect_x"]),
    ("pixel_aspect_y", float("inf"), ["pixel_aspect_y"]),
    ("clip_start", 0.0, ["clip_start"]),
    ("shift_x", float("nan"), ["shift_x", "finite"]),
    ("type", "PANO", ["type", "'PERSP'", "'ORTHO'"]),
    ("sensor_fit", "WIDE", ["sensor_fit", "'AUTO'", "'HORIZONTAL'", "'VERTICAL'"]),
    ("resolution_x", 0, ["resolution_x", "1..65536"]),
    ("resolution_y", 70000, ["resolution_y", "1..65536"]),
    ("resolution_x", 10.5, ["resolution_x", "integer"]),
    ("resolution_percentage", 0, ["resolution_percentage", "1..32767"]),
    ("resolution_percentage", 1, ["width", "1..65536"]),          # 8 * 1 // 100 = 0
    ("matrix_world", np.eye(3), ["matrix_world", "4x4"]),
    ("matrix_world", np.diag([1.0, 0.0, 1.0, 1.0]), ["matrix_world", "scale"]),
    ("matrix_world", np.full((4, 4), np.nan), ["matrix_world", "finite"]),
    ("matrix_world", np.ones((4, 4)), ["matrix_world", "last row"]),
])
def test_validation_messages(field, value, words):
    with pytest.raises(ValueError) as info:
        small(**{field: value})
    for word in words:
        assert word in str(info.value)


def test_resolution_after_percentage_limit():
    with pytest.raises(ValueError, match="65536"):
        CameraModel(resolution_x=60000, resolution_y=100, resolution_percentage=200)


@pytest.mark.parametrize("samples", [0, -1, 2.5, True])
def test_samples_validated(samples):
    with pytest.raises(ValueError, match="samples"):
        small().rays(samples=samples)


def test_from_blender_reads_attributes_only():
    class Obj:
        pass
    data, render, ob, scene = Obj(), Obj(), Obj(), Obj()
    vars(data).update(type="ORTHO", lens=35.0, sensor_width=30.0, sensor_height=20.0,
                      sensor_fit="VERTICAL", shift_x=0.1, shift_y=-0.2, ortho_scale=5.0,
                      clip_start=0.5)
    vars(render).update(resolution_x=640, resolution_y=480, resolution_percentage=50,
                        pixel_aspect_x=1.0, pixel_aspect_y=1.5)
    ob.type, ob.data = "CAMERA", data
    ob.matrix_world = [list(r) for r in euler_matrix(0.1, 0.2, 0.3, (1, 2, 3))]
    scene.render = render
    cam = CameraModel.from_blender(ob, scene)
    assert (cam.type, cam.sensor_fit, cam.width, cam.height) == ("ORTHO", "VERTICAL", 320, 240)
    assert cam.pixel_aspect_y == 1.5 and cam.clip_start == 0.5
    ob.type = "MESH"
    with pytest.raises(ValueError, match="camera"):
        CameraModel.from_blender(ob, scene)


def test_module_imports_numpy_only():
    import ast
    from symplectic_raytracing.core.render import camera as module
    tree = ast.parse(open(module.__file__, encoding="utf-8").read())
    imported = {alias.name.split(".")[0] for node in ast.walk(tree)
                if isinstance(node, (ast.Import, ast.ImportFrom))
                for alias in node.names}
    imported |= {node.module.split(".")[0] for node in ast.walk(tree)
                 if isinstance(node, ast.ImportFrom) and node.module}
    assert imported <= {"__future__", "annotations", "math", "dataclasses", "field",
                        "dataclass", "numpy"}


# --------------------------------------------------------------------------- bpy

@pytest.fixture
def blender_scene():
    bpy = pytest.importorskip("bpy")
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    data = bpy.data.cameras.new("TestCamera")
    cam = bpy.data.objects.new("TestCamera", data)
    scene.collection.objects.link(cam)
    scene.camera = cam
    cam.location = (0.7, -1.3, 0.4)
    cam.rotation_euler = (1.2, 0.15, 0.5)
    scene.render.resolution_x = 64
    scene.render.resolution_y = 48
    scene.render.resolution_percentage = 100
    yield bpy, scene, cam
    bpy.ops.wm.read_homefile(use_empty=True)


CONFIGS = {
    "default": {},
    "auto-portrait": {"render": {"resolution_x": 40, "resolution_y": 70}},
    "horizontal-portrait": {"data": {"sensor_fit": "HORIZONTAL"},
                            "render": {"resolution_x": 40, "resolution_y": 70}},
    "vertical": {"data": {"sensor_fit": "VERTICAL", "sensor_height": 18.0}},
    "vertical-portrait": {"data": {"sensor_fit": "VERTICAL"},
                          "render": {"resolution_x": 40, "resolution_y": 70}},
    "shift": {"data": {"shift_x": 0.31, "shift_y": -0.17}},
    "shift-vertical": {"data": {"shift_x": -0.2, "shift_y": 0.4, "sensor_fit": "VERTICAL"}},
    "pixel-aspect-x": {"render": {"pixel_aspect_x": 2.0}},
    "pixel-aspect-y": {"render": {"pixel_aspect_y": 1.7}},
    "pixel-aspect-auto-switch": {"render": {"pixel_aspect_y": 1.5, "resolution_x": 60,
                                            "resolution_y": 48}},
    "percentage": {"render": {"resolution_percentage": 50, "resolution_x": 128,
                              "resolution_y": 90}},
    "percentage-up": {"render": {"resolution_percentage": 150}},
    "lens-sensor": {"data": {"lens": 23.0, "sensor_width": 24.0}},
    "scaled-object": {"object": {"scale": (2.0, 0.5, 3.0)}},
    "ortho": {"data": {"type": "ORTHO", "ortho_scale": 3.3}},
    "ortho-portrait-shift": {"data": {"type": "ORTHO", "ortho_scale": 2.0, "shift_x": 0.2},
                             "render": {"resolution_x": 30, "resolution_y": 50}},
    "ortho-vertical-aspect": {"data": {"type": "ORTHO", "sensor_fit": "VERTICAL"},
                              "render": {"pixel_aspect_x": 1.3}},
    "ortho-percentage": {"data": {"type": "ORTHO", "clip_start": 0.5},
                         "render": {"resolution_percentage": 25, "resolution_x": 256,
                                    "resolution_y": 128}},
}


def configure(bpy, scene, cam, config):
    for key, value in config.get("data", {}).items():
        setattr(cam.data, key, value)
    for key, value in config.get("render", {}).items():
        setattr(scene.render, key, value)
    for key, value in config.get("object", {}).items():
        setattr(cam, key, value)
    bpy.context.view_layer.update()


@pytest.mark.bpy
@pytest.mark.parametrize("name", list(CONFIGS))
def test_view_frame_matches_blender(blender_scene, name):
    bpy, scene, cam = blender_scene
    configure(bpy, scene, cam, CONFIGS[name])
    model = CameraModel.from_blender(cam, scene)
    frame = np.array([tuple(v) for v in cam.data.view_frame(scene=scene)], dtype=float)
    # Blender's order: top-right, bottom-right, bottom-left, top-left
    x0, x1, y0, y1 = model.view_plane()
    ours = np.array([[x1, y1], [x1, y0], [x0, y0], [x0, y1]])
    if model.type == "PERSP":
        frame = frame[:, :2] / -frame[:, 2:3]      # onto the plane at distance 1
    else:
        frame = frame[:, :2]
    scale = np.abs(ours).max()
    np.testing.assert_allclose(frame, ours, atol=2e-7 * max(scale, 1.0))


@pytest.mark.bpy
@pytest.mark.parametrize("name", list(CONFIGS))
def test_pixel_centres_project_with_world_to_camera_view(blender_scene, name):
    from bpy_extras.object_utils import world_to_camera_view
    from mathutils import Vector

    bpy, scene, cam = blender_scene
    configure(bpy, scene, cam, CONFIGS[name])
    model = CameraModel.from_blender(cam, scene)
    W, H = model.width, model.height
    assert (W, H) == (scene.render.resolution_x * scene.render.resolution_percentage // 100,
                      scene.render.resolution_y * scene.render.resolution_percentage // 100)
    origins, directions = model.rays()
    rng = np.random.default_rng(3)
    corners = [0, W - 1, (H - 1) * W, H * W - 1]
    picks = np.concatenate([corners, rng.choice(W * H, 40, replace=False)])
    for k in picks:
        j, i = divmod(int(k), W)
        for distance in (1.5, 4.0):
            point = origins[k] + distance * directions[k]
            ndc = world_to_camera_view(scene, cam, Vector(point))
            assert ndc.x * W == pytest.approx(i + 0.5, abs=2e-4)
            assert ndc.y * H == pytest.approx(j + 0.5, abs=2e-4)
            if model.type == "PERSP":
                # depth along the view axis, as Blender reports it
                forward = -model.rotation[:, 2]
                assert ndc.z == pytest.approx(distance * directions[k] @ forward, rel=1e-5)


@pytest.mark.bpy
def test_from_blender_reads_the_camera(blender_scene):
    bpy, scene, cam = blender_scene
    configure(bpy, scene, cam, {"data": {"lens": 28.0, "sensor_fit": "VERTICAL",
                                         "shift_y": 0.05, "clip_start": 0.2},
                                "render": {"pixel_aspect_x": 1.25}})
    model = CameraModel.from_blender(cam, scene)
    assert model.lens == pytest.approx(28.0)
    assert model.sensor_fit == "VERTICAL"
    assert model.shift_y == pytest.approx(0.05)
    assert model.clip_start == pytest.approx(0.2)
    assert model.pixel_aspect_x == pytest.approx(1.25)
    np.testing.assert_allclose(model.location, tuple(cam.matrix_world.translation),
                               atol=1e-6)
    np.testing.assert_allclose(model.rotation,
                               np.array(cam.matrix_world.normalized())[:3, :3], atol=1e-6)
