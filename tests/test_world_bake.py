"""bridge.world_bake: world node set-ups evaluated by Cycles into an equirectangular map
(issue 13, item 3), its orientation against core.render.shading.equirectangular_uv, and that
the user's data is as it was after a bake."""
import math

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from symplectic_raytracing.bridge import scene_export, world_bake  # noqa: E402
from symplectic_raytracing.core.render.shading import World  # noqa: E402

pytestmark = pytest.mark.bpy


@pytest.fixture(autouse=True)
def empty_file():
    bpy.ops.wm.read_homefile(use_empty=True)
    yield


def direction_world(name="XYZ"):
    """A world whose colour is (max(x,0), max(y,0), max(z,0)) of the view direction:
    any mirror or rotation of the map changes some channel somewhere."""
    world = bpy.data.worlds.new(name)
    tree = world.node_tree
    coords = tree.nodes.new("ShaderNodeTexCoord")
    split = tree.nodes.new("ShaderNodeSeparateXYZ")
    combine = tree.nodes.new("ShaderNodeCombineColor")
    tree.links.new(coords.outputs["Generated"], split.inputs[0])
    for k, axis in enumerate("XYZ"):
        clamp = tree.nodes.new("ShaderNodeMath")
        clamp.operation = "MAXIMUM"
        clamp.inputs[1].default_value = 0.0
        tree.links.new(split.outputs[axis], clamp.inputs[0])
        tree.links.new(clamp.outputs[0], combine.inputs[k])
    tree.links.new(combine.outputs[0], tree.nodes["Background"].inputs["Color"])
    return world


def sky_world(name="Sky", elevation=math.radians(30), rotation=math.radians(60)):
    world = bpy.data.worlds.new(name)
    tree = world.node_tree
    sky = tree.nodes.new("ShaderNodeTexSky")
    sky.sun_elevation, sky.sun_rotation = elevation, rotation
    tree.links.new(sky.outputs["Color"], tree.nodes["Background"].inputs["Color"])
    return world


def export_of(world):
    """The world part of a SceneExport (the scene export's own reader)."""
    warnings = []
    flattened = []
    w = scene_export._world(world, scene_export._Converter(warnings), flattened)
    return w, warnings, flattened


def test_the_baked_map_has_equirectangular_uv_orientation():
    """Baked at 128 x 64, the map looked up through World.radiance gives the closed-form
    colour in directions along and between all six axes (asymmetric: a swapped, mirrored
    or rotated map fails by O(1)).

    Tolerance 0.01 where the component is at least sin 10 deg from its kink at 0: the
    texel is 2.8 deg (h = 0.049 rad); box averaging plus bilinear interpolation of a
    function with |f''| <= 1 errs by <= (1/24 + 1/8) h^2 = 4e-4, and Cycles' noise
    with 16 stratified samples per texel of a gradient of slope <= 1 is below
    h / sqrt(12 * 16) = 0.0035, averaged over 4 texels. On the kinks (an axis
    direction's other channels) and at the poles (the top row's centres are h/2 from
    the pole, all around it) the lookup averages max(x, 0) over up to h/2 of x:
    sin(h/2) = 0.025, plus the same noise."""
    world = direction_world()
    texture = world_bake.bake_world(world, width=128, height=64, samples=16)
    assert texture.shape == (64, 128, 4) and texture.dtype == np.float32
    sky = World(texture=texture, strength=1.0)
    dirs = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [-1, 0, 0], [0, -1, 0], [0, 0, -1],
                     [1, 2, 3], [-2, 1, 0.5], [3, -1, -2], [0.5, 0.6, -0.3], [-1, -1, 1]],
                    float)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    got, want = sky.radiance(dirs), np.maximum(dirs, 0.0)
    off_kink = np.abs(dirs) >= np.sin(np.radians(10))
    np.testing.assert_allclose(got[off_kink], want[off_kink], atol=0.01)
    np.testing.assert_allclose(got, want, atol=np.sin(np.pi / 128) + 0.004)


def test_a_sky_texture_bakes_without_warning_and_leaves_the_users_data_as_it_was():
    """A Sky Texture world through the render path's bake: no warning, the sun is the
    brightest texel at its elevation and azimuth, and afterwards scenes, objects,
    cameras, images, the window's scene and the frame are what they were."""
    scene = bpy.context.scene
    scene.world = sky_world()
    scene.frame_set(7)
    before = {kind: sorted(b.name for b in getattr(bpy.data, kind))
              for kind in ("scenes", "objects", "cameras", "images", "worlds")}
    users = scene.world.users
    _w, warnings, flattened = export_of(scene.world)
    assert flattened and flattened == warnings          # Sky Texture is not read exactly

    class Export:                                       # the fields bake_into uses
        pass
    exported = Export()
    exported.warnings = list(warnings)
    exported.world_flattened = list(flattened)
    exported.shading = type("S", (), {"world": None})()
    assert world_bake.bake_into(exported, scene, width=512, height=256, samples=8)
    assert exported.warnings == [] and exported.world_flattened == []
    world = exported.shading.world
    assert world.strength == 1.0 and world.texture.shape == (256, 512, 4)

    after = {kind: sorted(b.name for b in getattr(bpy.data, kind)) for kind in before}
    assert after == before
    assert scene.frame_current == 7 and scene.world.users == users
    assert bpy.context.window is None or bpy.context.window.scene == scene

    # The sun disc (0.545 deg, under a texel of 0.7 deg) is the brightest texel; its
    # direction is the sun's: elevation 30 deg, and Blender's azimuth convention
    # (rotation 0 = +Y, growing clockwise seen from above: +X at 90 deg).
    lum = world.texture[:, :, :3].sum(axis=2)
    j, i = np.unravel_index(np.argmax(lum), lum.shape)
    u, v = (i + 0.5) / 512, (j + 0.5) / 256
    elevation = (v - 0.5) * 180.0
    azimuth_ccw_from_x = (0.5 - u) * 360.0          # equirectangular_uv inverted
    texel = 360.0 / 512
    assert elevation == pytest.approx(30.0, abs=1.01 * texel)
    assert azimuth_ccw_from_x == pytest.approx(90.0 - 60.0, abs=1.01 * texel)
    # a sun thousands of times the sky: the disc is in the map, not blurred away
    assert lum[j, i] > 1e3 * np.median(lum)


def test_simple_worlds_take_the_exact_path_and_are_not_baked():
    """A colour, an equirectangular image and one through a Mapping node are read
    exactly: nothing is flattened, bake_into does nothing (no scene is made)."""
    world = bpy.data.worlds.new("Plain")
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.1, 0.2, 0.3, 1)
    w, warnings, flattened = export_of(world)
    assert flattened == [] and warnings == [] and w.texture is None
    np.testing.assert_allclose(w.color, (0.1, 0.2, 0.3), rtol=1e-6)

    image = bpy.data.images.new("Env", 4, 2, float_buffer=True)
    tree = world.node_tree
    env = tree.nodes.new("ShaderNodeTexEnvironment")
    env.image = image
    tree.links.new(env.outputs["Color"], tree.nodes["Background"].inputs["Color"])
    w, warnings, flattened = export_of(world)
    assert flattened == [] and w.texture.shape == (2, 4, 4)
    mapping = tree.nodes.new("ShaderNodeMapping")
    mapping.inputs["Rotation"].default_value = (0, 0, 0.5)
    tree.links.new(mapping.outputs["Vector"], env.inputs["Vector"])
    w, warnings, flattened = export_of(world)
    assert flattened == [] and w.texture_rotation_matrix is not None

    # a translated POINT mapping moves the point, not the direction: baked, not read
    mapping.inputs["Location"].default_value = (1, 0, 0)
    _w, warnings, flattened = export_of(world)
    assert len(flattened) == 1 and "Mapping" in flattened[0]

    scene = bpy.context.scene
    scene.world = bpy.data.worlds.new("Colour only")
    exported = type("E", (), {})()
    exported.world_flattened, exported.warnings = [], []
    n_scenes = len(bpy.data.scenes)
    assert world_bake.bake_into(exported, scene) is False and len(bpy.data.scenes) == n_scenes


def flattened_export(scene):
    """A stand-in for the SceneExport of ``scene``'s world as scene_export flattens it
    (its warnings and flattening notes; ``shading.world`` the string "flattened"), its
    warnings and its flattening notes."""
    _w, warnings, flattened = export_of(scene.world)
    exported = type("E", (), {})()
    exported.warnings, exported.world_flattened = list(warnings), list(flattened)
    exported.shading = type("S", (), {"world": "flattened"})()
    return exported, warnings, flattened


def test_a_failed_bake_keeps_the_flattened_world_and_says_why(monkeypatch):
    scene = bpy.context.scene
    scene.world = sky_world()
    exported, warnings, flattened = flattened_export(scene)

    def fail(*_args, **_kwargs):
        raise world_bake.WorldBakeError("no Cycles here")
    monkeypatch.setattr(world_bake, "bake_world", fail)
    assert world_bake.bake_into(exported, scene) is False
    assert exported.shading.world == "flattened"
    assert exported.warnings[:-1] == warnings
    assert "could not bake" in exported.warnings[-1] and "no Cycles here" in exported.warnings[-1]


@pytest.mark.parametrize("field, value", [("width", 1), ("height", 0), ("samples", 0),
                                          ("width", 2.5)])
def test_bad_bake_sizes_name_the_field(field, value):
    world = bpy.data.worlds.new("W")
    with pytest.raises(ValueError, match=field):
        world_bake.bake_world(world, **{field: value})


def gradient_world(name="Gradient"):
    """Gradient Texture (linear, on the view direction): colour clamp(x, 0, 1), times a
    Value node (keyframes can animate it)."""
    world = bpy.data.worlds.new(name)
    tree = world.node_tree
    coords = tree.nodes.new("ShaderNodeTexCoord")
    gradient = tree.nodes.new("ShaderNodeTexGradient")
    scale = tree.nodes.new("ShaderNodeValue")
    scale.outputs[0].default_value = 1.0
    tree.links.new(coords.outputs["Generated"], gradient.inputs["Vector"])
    tree.links.new(gradient.outputs["Color"], tree.nodes["Background"].inputs["Color"])
    tree.links.new(scale.outputs[0], tree.nodes["Background"].inputs["Strength"])
    return world, scale


def test_an_animated_world_is_baked_at_the_frame_asked_for():
    """A Strength keyframed 1 at frame 1 and 3 at frame 5: the bakes of frames 1 and 3
    differ by the keyframed factor (2 at frame 3: the Bezier between two keys is
    symmetric), texel for texel (same seed, same samples: the noise cancels in the
    ratio; rtol 1e-5 is float32 rounding)."""
    world, value = gradient_world()
    socket = value.outputs[0]
    socket.default_value = 1.0
    socket.keyframe_insert("default_value", frame=1)
    socket.default_value = 3.0
    socket.keyframe_insert("default_value", frame=5)
    one = world_bake.bake_world(world, frame=1, width=64, height=32, samples=4)
    three = world_bake.bake_world(world, frame=3, width=64, height=32, samples=4)
    lit = one[:, :, 0] > 0.05
    assert lit.sum() > 100
    np.testing.assert_allclose(three[:, :, :3][lit], 2.0 * one[:, :, :3][lit], rtol=1e-5)


@pytest.fixture
def ext(symplectic_extension):
    from conftest import EnabledPackage
    return EnabledPackage(symplectic_extension)


def test_the_sidebar_render_bakes_the_world_once_and_leaves_nothing_behind(ext, capfd,
                                                                           monkeypatch):
    """The sidebar Render of a camera looking along +X into a gradient world: one bake,
    no world warning, the centre pixel is clamp(x) = 1 of the gradient, and only the
    render's own image is new afterwards."""
    scene = bpy.context.scene
    scene.world, _value = gradient_world()
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(cam)
    cam.rotation_euler = (math.pi / 2, 0.0, -math.pi / 2)      # looks along +X
    scene.camera = cam
    scene.render.resolution_x = scene.render.resolution_y = 9
    scene.render.resolution_percentage = 100
    scene.symplectic.phenomenon = "NONE"
    module = ext.bridge.world_bake
    calls = []
    real = module._bake
    monkeypatch.setattr(module, "_bake", lambda *a: calls.append(a[1:3]) or real(*a))
    before = {kind: sorted(b.name for b in getattr(bpy.data, kind))
              for kind in ("scenes", "objects", "cameras", "images", "worlds")}
    capfd.readouterr()
    assert bpy.ops.symplectic.render() == {"FINISHED"}
    out = capfd.readouterr().out
    assert calls == [(scene.frame_current, 0.0)]
    assert "world '" not in out, out
    after = {kind: sorted(b.name for b in getattr(bpy.data, kind)) for kind in before}
    assert after.pop("images") == sorted(before.pop("images") + ["Symplectic Render"])
    assert after == before
    image = bpy.data.images["Symplectic Render"]
    px = np.empty(9 * 9 * 4, np.float32)
    image.pixels.foreach_get(px)
    # the centre pixel's rays are within 2.2 deg of +X: x >= cos(3.1 deg) = 0.9985; the
    # map's bilinear rounding of the gradient there is below 0.01 (a texel of 0.35 deg)
    assert px.reshape(9, 9, 4)[4, 4, 0] == pytest.approx(1.0, abs=0.01)


def test_f12_bakes_the_world_at_the_frame_rendered(ext, monkeypatch):
    """F12 through the Symplectic engine at frame 4: one bake, at frame 4, no world
    warning, and nothing of the bake's left (Blender's own Render Result aside)."""
    scene = bpy.context.scene
    scene.world, _value = gradient_world()
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    scene.render.engine = "SYMPLECTIC"
    scene.render.resolution_x = scene.render.resolution_y = 8
    scene.render.resolution_percentage = 100
    scene.symplectic.phenomenon = "NONE"
    scene.frame_set(4)
    module = ext.bridge.world_bake
    calls = []
    real = module._bake
    monkeypatch.setattr(module, "_bake", lambda *a: calls.append(a[1:3]) or real(*a))
    before = {kind: sorted(b.name for b in getattr(bpy.data, kind))
              for kind in ("scenes", "objects", "cameras", "worlds")}
    images = {b.name for b in bpy.data.images}
    assert bpy.ops.render.render() == {"FINISHED"}
    last = ext.operators.engine.LAST_RENDER
    assert last.get("ok"), last.get("error")
    assert calls == [(4, 0.0)]
    assert not [w for w in last["warnings"] if "world '" in w], last["warnings"]
    assert {kind: sorted(b.name for b in getattr(bpy.data, kind)) for kind in before} == before
    assert {b.name for b in bpy.data.images} - images <= {"Render Result"}
    assert scene.frame_current == 4


def _in_a_thread(call):
    """``call()`` in a thread of its own (as F12 in Blender's window runs the engine):
    its result, or the exception it raised."""
    import threading
    out = {}

    def run():
        try:
            out["value"] = call()
        except Exception as exc:            # handed back to the test
            out["error"] = exc
    worker = threading.Thread(target=run)
    worker.start()
    worker.join()
    if "error" in out:
        raise out["error"]
    return out["value"]


def test_off_the_main_thread_a_separate_blender_bakes_the_same_map():
    """F12 in Blender's window calls the engine from a render thread, where no nested
    render may start: a separate Blender bakes the world from a temporary .blend. Its
    map is the main thread's (same seed, samples and Cycles), and the user's session
    gains nothing, not even a Render Result."""
    scene = bpy.context.scene
    scene.world = sky_world()
    here = world_bake.bake_world(scene.world, width=64, height=32, samples=4)
    before = {kind: sorted(b.name for b in getattr(bpy.data, kind))
              for kind in ("scenes", "objects", "cameras", "images", "worlds")}
    children = []
    real_child = world_bake._bake_in_child

    def child(*args):
        children.append(args)
        return real_child(*args)
    world_bake._bake_in_child = child
    try:
        there = _in_a_thread(lambda: world_bake.bake_world(scene.world, width=64,
                                                           height=32, samples=4))
    finally:
        world_bake._bake_in_child = real_child
    assert len(children) == 1                               # the separate Blender baked it
    assert there.shape == here.shape == (32, 64, 4) and there.dtype == np.float32
    assert here[:, :, :3].max() > 0.05                     # a sky, not black
    np.testing.assert_allclose(there, here, rtol=1e-5, atol=1e-6)
    assert {kind: sorted(b.name for b in getattr(bpy.data, kind)) for kind in before} \
        == before
    # through bake_into, as the engine calls it: baked, the flattening warnings gone
    exported, warnings, flattened = flattened_export(scene)
    assert flattened and _in_a_thread(lambda: world_bake.bake_into(exported, scene))
    assert isinstance(exported.shading.world, World) and not exported.warnings


def test_a_failed_separate_bake_keeps_the_flattened_world_and_says_why(monkeypatch):
    scene = bpy.context.scene
    scene.world = sky_world()
    exported, warnings, flattened = flattened_export(scene)
    import sys
    monkeypatch.setattr(world_bake, "child_command", lambda script, args: [
        sys.executable, "-c", "import sys; print('no Cycles here', file=sys.stderr); "
                              "sys.exit(3)"])
    assert _in_a_thread(lambda: world_bake.bake_into(exported, scene)) is False
    assert exported.shading.world == "flattened"
    assert "separate Blender" in exported.warnings[-1] and "exit 3" in exported.warnings[-1]
    assert "no Cycles here" in exported.warnings[-1]



def test_a_render_threads_blend_write_is_handed_to_the_main_thread(monkeypatch):
    """With a window (not background), a render thread's .blend write is queued for the
    main thread's timer and waited for; an error there comes back as WorldBakeError,
    and a main thread that never gets to it is given up after MAIN_THREAD_TIMEOUT."""
    import sys
    import threading
    import types
    monkeypatch.setitem(sys.modules, "bpy", types.SimpleNamespace(
        app=types.SimpleNamespace(background=False)))      # as in Blender's window
    seen = {}

    def call():
        seen["thread"] = threading.current_thread()
        return 7

    def in_worker(fn, drain=True):
        out = {}

        def run():
            try:
                out["value"] = world_bake._on_main_thread(fn)
            except world_bake.WorldBakeError as exc:
                out["error"] = exc
        worker = threading.Thread(target=run)
        worker.start()
        while worker.is_alive():
            if drain:                 # the main thread's timer (no window in the tests)
                world_bake._run_queued()
            worker.join(0.01)
        return out
    assert in_worker(call) == {"value": 7} and seen["thread"] is threading.main_thread()

    def broken():
        raise OSError("disk full")
    assert "disk full" in str(in_worker(broken)["error"])
    monkeypatch.setattr(world_bake, "MAIN_THREAD_TIMEOUT", 0.05)
    assert "did not write" in str(in_worker(call, drain=False)["error"])
    world_bake._run_queued()          # the abandoned job runs harmlessly later
