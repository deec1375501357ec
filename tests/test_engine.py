"""The "Symplectic" render engine through bpy: F12, animations, passes, the scene's
settings, and the sidebar image that survives save and reopen (issue 10)."""
import math
import os
import sys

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


def floor_scene(width=40, height=30, height_above=4.0, pass_index=7):
    """A grey floor (z = 0) seen straight down from ``height_above``, under a sky."""
    scene = bpy.context.scene
    scene.render.engine = "SYMPLECTIC"
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    bpy.ops.mesh.primitive_plane_add(size=2.0, location=(0.0, 0.0, 0.0))
    floor = bpy.context.active_object
    floor.pass_index = pass_index
    red = bpy.data.materials.new("Red")
    red.use_nodes = True
    red.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (1, 0, 0, 1)
    floor.data.materials.append(red)
    cam_data = bpy.data.cameras.new("Cam")
    cam = bpy.data.objects.new("Cam", cam_data)
    scene.collection.objects.link(cam)
    cam.location = (0.0, 0.0, height_above)
    scene.camera = cam
    world = bpy.data.worlds.new("Sky")
    world.color = (0.2, 0.3, 0.5)
    scene.world = world
    scene.symplectic.phenomenon = 'NONE'
    scene.symplectic.use_denoising = False      # the estimate itself, not denoised
    return scene, floor, cam


def f12(scene, ext, tmp_path=None, name="still.png"):
    if tmp_path is not None:
        scene.render.filepath = str(tmp_path / name)
    result = bpy.ops.render.render(write_still=tmp_path is not None)
    assert result == {'FINISHED'}
    last = ext.operators.engine.LAST_RENDER
    assert last.get("ok"), last.get("error")
    return last


def engine_demo(name, width, height, balls=True):
    """Demo ``name`` built as a new scene, rendered by the engine at width x height
    (``balls=False``: the room without its mirror and glass balls)."""
    bpy.ops.symplectic.add_demo_scene(demo=name)
    scene = bpy.context.window.scene if bpy.context.window else bpy.context.scene
    for ob in scene.objects:
        if "Ball" in ob.name:
            ob.hide_render = not balls
    scene.render.engine = "SYMPLECTIC"
    scene.symplectic.use_denoising = False      # the estimate itself, not denoised
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    return scene


def load_pixels(path):
    image = bpy.data.images.load(str(path), check_existing=False)
    w, h = image.size
    buf = np.empty(w * h * image.channels, np.float32)
    image.pixels.foreach_get(buf)
    bpy.data.images.remove(image)
    return buf.reshape(h, w, -1)


def test_the_engine_is_in_the_render_engine_menu(ext):
    scene = bpy.context.scene
    scene.render.engine = "SYMPLECTIC"          # a TypeError if Blender did not list it
    assert scene.render.engine == "SYMPLECTIC"
    assert bpy.types.RenderEngine.bl_rna_get_subclass_py("SYMPLECTIC") is not None
    for panel in ("SYMPLECTIC_RENDER_PT_phenomenon", "SYMPLECTIC_RENDER_PT_integrator",
                  "SYMPLECTIC_RENDER_PT_sampling", "SYMPLECTIC_RENDER_PT_film"):
        assert hasattr(bpy.types, panel), panel
    assert "SYMPLECTIC" in bpy.types.RENDER_PT_color_management.COMPAT_ENGINES


def test_f12_writes_the_output_file(ext, tmp_path):
    scene, _floor, _cam = floor_scene()
    scene.render.image_settings.file_format = 'PNG'
    last = f12(scene, ext, tmp_path)
    assert os.path.exists(tmp_path / "still.png")
    pixels = load_pixels(tmp_path / "still.png")
    assert pixels.shape[:2] == (30, 40)
    assert last["stats"]["rays"] == 40 * 30 and last["stats"]["complete"]


def test_depth_normal_and_index_passes(ext):
    scene, floor, cam = floor_scene(height_above=4.0, pass_index=7)
    layer = scene.view_layers[0]
    layer.use_pass_z = layer.use_pass_normal = layer.use_pass_object_index = True
    last = f12(scene, ext)
    passes = last["passes"]
    model = ext.core.render.camera.CameraModel.from_blender(cam, scene)
    _o, d = model.rays(1, 0)
    d = d.reshape(30, 40, 3)
    t = 4.0 / -d[..., 2]
    hit = (np.abs(t * d[..., 0]) < 0.999) & (np.abs(t * d[..., 1]) < 0.999)
    edge = (np.abs(t * d[..., 0]) < 1.001) & (np.abs(t * d[..., 1]) < 1.001) & ~hit
    assert 0.3 < hit.mean() < 1.0
    hit_pass = passes["Depth"][..., 0] != ext.pipeline.job.NO_DEPTH
    assert np.all(hit_pass[hit]) and not np.any(hit_pass[~hit & ~edge])
    # straight rays: depth is the distance along the ray to the floor
    np.testing.assert_allclose(passes["Depth"][..., 0][hit], t[hit], rtol=1e-5)
    np.testing.assert_allclose(passes["Normal"][hit], np.broadcast_to([0, 0, 1], (hit.sum(), 3)),
                               atol=1e-6)
    assert np.all(passes["IndexOB"][..., 0][hit] == 7)
    assert np.all(passes["IndexOB"][..., 0][~hit & ~edge] == 0)


def test_the_compositor_sees_the_diagnostic_passes(ext):
    scene, _floor, _cam = floor_scene()
    scene.symplectic.diagnostics = True
    scene.view_layers[0].use_pass_z = True
    tree = bpy.data.node_groups.new("Compositing", "CompositorNodeTree")
    scene.compositing_node_group = tree
    layers = tree.nodes.new("CompositorNodeRLayers")
    layers.scene = scene
    names = [o.name for o in layers.outputs if o.enabled]
    for name in ("Image", "Depth", "Steps", "Hamiltonian Error", "Termination"):
        assert name in names, names


def test_film_transparent_gives_alpha_zero_where_rays_escape(ext):
    scene, _floor, _cam = floor_scene()
    last = f12(scene, ext)
    opaque = last["rgba"]
    assert np.all(opaque[..., 3] == 1.0)
    scene.render.film_transparent = True
    last = f12(scene, ext)
    rgba = last["rgba"]
    sky = last["passes"]["Depth"][..., 0] == ext.pipeline.job.NO_DEPTH
    assert sky.any() and (~sky).any()
    assert np.all(rgba[sky] == 0.0)
    np.testing.assert_array_equal(rgba[~sky], opaque[~sky])


def test_view_transform_changes_the_png_but_not_the_exr(ext, tmp_path):
    scene, _floor, _cam = floor_scene()
    files = {}
    for view in ("Standard", "AgX"):
        scene.view_settings.view_transform = view
        scene.view_settings.exposure = 0.0 if view == "Standard" else 1.5
        for fmt, ext_ in (("PNG", "png"), ("OPEN_EXR", "exr")):
            scene.render.image_settings.file_format = fmt
            scene.render.image_settings.color_depth = "32" if fmt == "OPEN_EXR" else "16"
            name = f"{view}.{ext_}"
            f12(scene, ext, tmp_path, name)
            files[name] = load_pixels(tmp_path / name)
    assert np.abs(files["Standard.png"] - files["AgX.png"]).max() > 0.02
    np.testing.assert_allclose(files["Standard.exr"], files["AgX.exr"], atol=1e-6)


def test_animation_writes_a_frame_per_file_that_follow_the_scene(ext, tmp_path):
    scene, floor, _cam = floor_scene()
    scene.frame_start, scene.frame_end = 1, 3
    for frame, x in ((1, -0.6), (3, 0.6)):
        floor.location.x = x
        floor.keyframe_insert("location", index=0, frame=frame)
    scene.render.image_settings.file_format = 'PNG'
    scene.render.filepath = str(tmp_path / "frame_")
    assert bpy.ops.render.render(animation=True) == {'FINISHED'}
    frames = [load_pixels(tmp_path / f"frame_{f:04d}.png") for f in (1, 2, 3)]
    assert np.abs(frames[0] - frames[1]).max() > 0.02
    assert np.abs(frames[1] - frames[2]).max() > 0.02
    # the floor moved +x: its red pixels move right in the image
    def centre(img):
        red = img[..., 0] > img[..., 2] + 0.01
        return np.nonzero(red)[1].mean()
    assert centre(frames[0]) + 2 < centre(frames[1]) < centre(frames[2]) - 2


def test_unsupported_settings_are_named_in_a_warning(ext):
    scene, _floor, _cam = floor_scene()
    scene.render.use_motion_blur = True
    last = f12(scene, ext)
    assert any("Motion blur is not supported" in w for w in last["warnings"])


def test_border_renders_only_the_border(ext):
    scene, _floor, _cam = floor_scene()
    scene.render.use_border = True
    scene.render.border_min_x, scene.render.border_max_x = 0.25, 0.75
    scene.render.border_min_y, scene.render.border_max_y = 0.5, 1.0
    last = f12(scene, ext)
    assert last["box"] == (10, 15, 30, 30)
    assert last["rgba"].shape == (15, 20, 4) and last["stats"]["rays"] == 300


def test_many_samples_on_a_wide_row_render_as_row_segments(ext, tmp_path):
    """Issue 23.3: a row of 64 px at 512 samples (32k rays) exceeds a slice (8192
    rays): the engine traces it as segments of 16 px and writes each as a rectangle;
    the file holds exactly the job's image (no segment lost or misplaced)."""
    scene, _floor, _cam = floor_scene(64, 6)
    scene.symplectic.samples = 512
    scene.render.image_settings.file_format = 'OPEN_EXR'
    scene.render.image_settings.color_depth = "32"
    last = f12(scene, ext, tmp_path, "segments.exr")
    assert last["stats"]["slices_total"] == 6 * 4
    np.testing.assert_allclose(load_pixels(tmp_path / "segments.exr"), last["rgba"],
                               atol=1e-6)


def test_a_settings_error_is_reported_and_flagged(ext):
    scene, _floor, _cam = floor_scene()
    scene.symplectic.phenomenon = 'BLACK_HOLE'
    scene.symplectic.use_denoising = False      # the estimate itself, not denoised
    scene.symplectic.bh_form = 'KERR_SCHILD'
    scene.symplectic.bh_radius = 5.0              # the camera (4 from it) is inside the horizon
    with pytest.raises(RuntimeError, match="inside the black hole's horizon"):
        bpy.ops.render.render()             # the engine's error_set is the operator's error
    last = ext.operators.engine.LAST_RENDER
    assert not last["ok"] and "inside the black hole's horizon" in last["error"]


# ------------------------------------------------------ the sidebar image persists
def test_the_sidebar_image_survives_save_and_reopen(ext, tmp_path):
    scene, _floor, _cam = floor_scene(16, 12)
    assert bpy.ops.symplectic.render() == {'FINISHED'}
    image = bpy.data.images[scene.symplectic.image_name]
    before = np.empty(16 * 12 * 4, np.float32)
    image.pixels.foreach_get(before)
    assert image.packed_file is not None and image.use_view_as_render
    path = str(tmp_path / "kept.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=path)
    image = bpy.data.images[bpy.context.scene.symplectic.image_name]
    after = np.empty(16 * 12 * 4, np.float32)
    image.pixels.foreach_get(after)
    np.testing.assert_array_equal(after, before)
    assert image["symplectic_rays"] == 16 * 12
    # rendering again into the reopened (packed) image works and repacks
    bpy.context.scene.symplectic.samples = 2
    assert bpy.ops.symplectic.render() == {'FINISHED'}
    assert bpy.data.images[bpy.context.scene.symplectic.image_name]["symplectic_rays"] == 16 * 12 * 2


def test_a_failed_render_keeps_the_previous_image(ext, monkeypatch):
    scene, _floor, _cam = floor_scene(16, 12)
    assert bpy.ops.symplectic.render() == {'FINISHED'}
    image = bpy.data.images[scene.symplectic.image_name]
    good = np.empty(16 * 12 * 4, np.float32)
    image.pixels.foreach_get(good)

    def broken(*_args, **_kwargs):
        raise RuntimeError("numerics bug")
    monkeypatch.setattr(ext.pipeline.job.RenderJob, "trace_slice", broken)
    with pytest.raises(RuntimeError, match="previous image is kept"):
        bpy.ops.symplectic.render()
    now = np.empty(16 * 12 * 4, np.float32)
    bpy.data.images[scene.symplectic.image_name].pixels.foreach_get(now)
    np.testing.assert_array_equal(now, good)


class _HangGuard:
    """Fail (an exception inside the render loop) instead of hanging past ``seconds``."""

    def __init__(self, seconds):
        self.seconds = seconds

    def __enter__(self):
        import signal

        def expire(*_args):
            raise TimeoutError("the render did not end: a lost slice is waited for")
        self.before = signal.signal(signal.SIGALRM, expire)
        signal.setitimer(signal.ITIMER_REAL, self.seconds)

    def __exit__(self, *_exc):
        import signal
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, self.before)


def kill_a_worker(ext, monkeypatch, victim=2):
    """Six slices on two workers, and the worker that takes slice ``victim`` is killed
    by SIGKILL (what the OOM killer sends)."""
    import signal
    monkeypatch.setattr(ext.pipeline.job, "SLICE_RAYS", 32)     # 16 wide: 2 rows a slice
    parent = os.getpid()
    trace_slice = ext.pipeline.job.RenderJob.trace_slice

    def dying(job, k):
        if k == victim and os.getpid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)
        return trace_slice(job, k)
    monkeypatch.setattr(ext.pipeline.job.RenderJob, "trace_slice", dying)


LOST = r"worker \d+ for slice 2 was killed by signal 9 \(SIGKILL: out of memory\?\)"


def test_a_killed_worker_fails_f12_in_one_line_and_shows_the_finished_tiles(ext, monkeypatch):
    scene, _floor, _cam = floor_scene(16, 12)
    scene.render.threads_mode = 'FIXED'
    scene.render.threads = 2
    kill_a_worker(ext, monkeypatch)
    engine = ext.operators.engine.SymplecticRenderEngine
    write_tiles = engine._write_tiles
    seen = {}

    def recording(self, job, layer, passes, written):
        write_tiles(self, job, layer, passes, written)
        seen.update(stored=set(np.flatnonzero(job.stored)), written=set(written),
                    total=job.total)
    monkeypatch.setattr(engine, "_write_tiles", recording)
    with _HangGuard(60):
        with pytest.raises(RuntimeError, match=LOST):
            bpy.ops.render.render()          # error_set: Blender reports it (and -b -f)
    last = ext.operators.engine.LAST_RENDER
    assert not last["ok"] and "\n" not in last["error"]
    assert last["error"].startswith("Render failed: worker ")
    assert seen["total"] == 6 and 2 not in seen["stored"]
    assert seen["written"] == seen["stored"]     # every slice that came is in the result


def test_a_killed_worker_fails_the_sidebar_render_and_the_script(ext, monkeypatch, capsys):
    import importlib.util
    from types import SimpleNamespace
    scene, _floor, _cam = floor_scene(16, 12)
    scene.render.threads_mode = 'FIXED'
    scene.render.threads = 2
    kill_a_worker(ext, monkeypatch)
    with _HangGuard(60):
        with pytest.raises(RuntimeError, match="previous image is kept\\): " + LOST):
            bpy.ops.symplectic.render()
    assert scene.symplectic.image_name not in bpy.data.images   # nothing half written
    spec = importlib.util.spec_from_file_location(
        "render_script_under_test", os.path.join(os.path.dirname(os.path.dirname(
            os.path.abspath(__file__))), "scripts", "render.py"))
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    capsys.readouterr()
    with _HangGuard(60):
        ok = script.render_one(SimpleNamespace(package=ext), scene, None, "lost")
    err = capsys.readouterr().err
    assert ok is False                       # main() exits with status 1
    assert err.startswith("lost: FAILED: ") and "killed by signal 9" in err
    assert "Traceback" not in err and err.count("\n") == 1


def test_clip_and_lens_settings_reach_the_camera_model(ext):
    scene, _floor, cam = floor_scene()
    cam.data.lens = 35.0
    model = ext.bridge.scene_export.camera_model(scene)
    assert model.lens == 35.0
    assert math.isclose(model.clip_start, cam.data.clip_start)


def test_clip_start_and_end_hide_what_cycles_hides(ext):
    scene, floor, cam = floor_scene()
    last = f12(scene, ext)
    seen = last["passes"]["Depth"][..., 0] != ext.pipeline.job.NO_DEPTH
    assert seen.any()
    cam.data.clip_end = 3.5                       # the floor is 4 below: beyond Clip End
    last = f12(scene, ext)
    assert not np.any(last["passes"]["Depth"][..., 0] != ext.pipeline.job.NO_DEPTH)
    cam.data.clip_end = 100.0
    cam.data.clip_start = 4.5                     # nearer than Clip Start: not seen either
    last = f12(scene, ext)
    depth = last["passes"]["Depth"][..., 0]
    assert np.all(depth[seen] == ext.pipeline.job.NO_DEPTH)


def test_unread_material_inputs_are_named(ext):
    scene, floor, _cam = floor_scene()
    bsdf = floor.data.materials[0].node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Sheen Weight"].default_value = 0.5
    bsdf.inputs["Coat Weight"].default_value = 0.5
    bsdf.inputs["Metallic"].default_value = 1.0          # honoured (core.render.secondary)
    bsdf.inputs["Alpha"].default_value = 0.5             # honoured (alpha, issue 13)
    last = f12(scene, ext)
    line = next(w for w in last["warnings"] if "material 'Red'" in w)
    assert "Sheen Weight" in line and "Coat Weight" in line and "Metallic" not in line
    assert "Alpha" not in line


def test_renders_that_cannot_fit_are_refused_before_allocating(ext):
    render = ext.pipeline.build
    # 16k x 16k streams: the colour buffer (4.3 GB), the Image block with its save copy
    # and packed file (12.9 GB) and one slice are kept, which fits 24 GB
    render.check_memory((0, 0, 16384, 16384), 4, False, False, available=24e9)
    # 14.0 GB of per-ray diagnostics, its images and a slice (issue 23: those counted)
    with pytest.raises(render.RenderError, match="needs about 14.1 GB"):
        render.check_memory((0, 0, 512, 512), 4096, False, True, available=8e9)
    # the operator refuses it with that message and leaves the scene alone
    scene, _floor, _cam = floor_scene(512, 512)
    scene.symplectic.samples = 4096
    scene.symplectic.diagnostics = True
    free = render.check_memory.__defaults__
    with pytest.raises(RuntimeError, match="needs about"):
        import unittest.mock as mock
        with mock.patch.object(render, "available_memory", return_value=4.096e9):
            bpy.ops.symplectic.render()
    assert free == render.check_memory.__defaults__
    assert render.available_memory() > 0          # MemAvailable is read on Linux
    assert scene.symplectic.image_name not in bpy.data.images


def test_a_second_render_while_one_runs_is_refused(ext):
    floor_scene(8, 6)
    render = ext.operators.render
    render._RUNNING.add("a modal render")
    try:
        with pytest.raises(RuntimeError, match="already running"):
            bpy.ops.symplectic.render()
    finally:
        render._RUNNING.discard("a modal render")
    assert bpy.ops.symplectic.render() == {'FINISHED'}


def test_a_user_image_that_takes_the_name_mid_render_keeps_both(ext, monkeypatch):
    scene, _floor, _cam = floor_scene(8, 6)
    job_mod = ext.pipeline.job
    trace_slice = job_mod.RenderJob.trace_slice

    def taking_the_name(self, k):
        if scene.symplectic.image_name not in bpy.data.images:
            bpy.data.images.new(scene.symplectic.image_name, 4, 4)   # the user's image
        return trace_slice(self, k)
    monkeypatch.setattr(job_mod.RenderJob, "trace_slice", taking_the_name)
    scene.render.threads_mode, scene.render.threads = 'FIXED', 1     # traced here
    assert bpy.ops.symplectic.render() == {'FINISHED'}
    user = bpy.data.images[scene.symplectic.image_name]
    assert tuple(user.size) == (4, 4) and not user.get("symplectic_render")
    ours = [im for im in bpy.data.images if im.name.startswith(scene.symplectic.image_name + ".")]
    assert len(ours) == 1 and tuple(ours[0].size) == (8, 6)


def test_an_object_with_nan_vertices_is_named_and_left_out(ext):
    scene, floor, _cam = floor_scene(8, 6)
    floor.data.vertices[0].co = (float("nan"), 0.0, 0.0)
    last = f12(scene, ext)
    assert any("object 'Plane' has vertices at NaN" in w for w in last["warnings"])


def test_errors_are_described_in_one_line(ext):
    describe = ext.pipeline.report.describe
    assert "out of memory" in describe(MemoryError())
    assert describe(RuntimeError("a\nb")) == "a" and describe(KeyError()) == "KeyError"


# ----------------------------------------------------------- against Cycles (issue 10)
def _cycles_like_scene(width=64, height=48):
    """A diffuse red floor and a grey cube under a sun, black world: what Cycles renders
    with 0 bounces is direct sunlight with hard shadows, as our shading does."""
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    scene.render.film_transparent = True
    bpy.ops.mesh.primitive_plane_add(size=4.0, location=(0, 0, 0))
    floor = bpy.context.active_object
    bpy.ops.mesh.primitive_cube_add(size=0.8, location=(0.3, 0.2, 0.4))
    cube = bpy.context.active_object
    for ob, colour in ((floor, (0.8, 0.1, 0.1, 1.0)), (cube, (0.5, 0.5, 0.5, 1.0))):
        mat = bpy.data.materials.new(ob.name + "Diffuse")
        mat.use_nodes = True
        nodes = mat.node_tree.nodes
        for n in list(nodes):
            if n.type != 'OUTPUT_MATERIAL':
                nodes.remove(n)
        bsdf = nodes.new("ShaderNodeBsdfDiffuse")
        bsdf.inputs["Color"].default_value = colour
        mat.node_tree.links.new(bsdf.outputs["BSDF"], nodes["Material Output"].inputs["Surface"])
        ob.data.materials.append(mat)
    sun_data = bpy.data.lights.new("Sun", 'SUN')
    sun_data.energy = 3.0
    sun_data.angle = 0.0
    sun = bpy.data.objects.new("Sun", sun_data)
    scene.collection.objects.link(sun)
    sun.rotation_euler = (0.6, 0.3, 0.0)
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(cam)
    cam.location = (0.0, -4.5, 3.2)
    cam.rotation_euler = (math.radians(55), 0.0, 0.0)
    scene.camera = cam
    world = bpy.data.worlds.new("Black")
    world.use_nodes = True
    world.node_tree.nodes["Background"].inputs["Strength"].default_value = 0.0
    scene.world = world
    scene.view_settings.view_transform = "Standard"
    return scene


@pytest.mark.slow
def test_straight_rays_match_cycles_direct_light(ext, tmp_path):
    scene = _cycles_like_scene()
    scene.render.image_settings.file_format = 'OPEN_EXR'
    scene.render.image_settings.color_depth = '32'
    scene.render.engine = 'CYCLES'
    scene.cycles.samples = 64
    scene.cycles.max_bounces = 0
    scene.cycles.use_denoising = False
    scene.cycles.filter_width = 0.01          # pixel-centre samples, like ours
    scene.cycles.device = 'CPU'
    scene.render.filepath = str(tmp_path / "cycles.exr")
    assert bpy.ops.render.render(write_still=True) == {'FINISHED'}
    cycles = load_pixels(tmp_path / "cycles.exr")
    scene.render.engine = 'SYMPLECTIC'
    scene.symplectic.phenomenon = 'NONE'
    scene.symplectic.use_denoising = False      # the estimate itself, not denoised
    last = f12(scene, ext)
    ours = last["rgba"]
    mask_c, mask_o = cycles[..., 3] > 0.5, ours[..., 3] > 0.5
    assert mask_o.mean() > 0.3
    assert np.count_nonzero(mask_c != mask_o) == 0            # identical object masks
    both = mask_c & mask_o
    lit = both & (cycles[..., :3].sum(axis=2) > 0.05)
    # brightness: within 5 % on lit pixels (measured: median ratio 1.0000007, 90th
    # percentile of |ratio - 1| 7e-7: a sun at angle 0 on diffuse surfaces is noise-free)
    ratio = ours[..., :3][lit].sum(axis=1) / cycles[..., :3][lit].sum(axis=1)
    assert abs(np.median(ratio) - 1.0) < 0.05 and np.percentile(np.abs(ratio - 1), 90) < 0.1
    # shadows: the same pixels are dark (below 10 % of the lit floor)
    dark_c = both & (cycles[..., :3].sum(axis=2) < 0.1 * np.median(cycles[..., :3][lit].sum(axis=1)))
    dark_o = both & (ours[..., :3].sum(axis=2) < 0.1 * np.median(ours[..., :3][lit].sum(axis=1)))
    assert np.count_nonzero(dark_c != dark_o) <= 0.01 * both.sum()


@pytest.mark.slow
def test_a_spinning_hole_renders_through_the_engine(ext):
    import time
    scene = engine_demo("schwarzschild", 12, 8)
    scene.symplectic.bh_spin = 0.9
    t = time.perf_counter()
    last = f12(scene, ext)
    assert any("General 3-D" in w for w in last["warnings"])
    stats = last["stats"]
    assert stats["captured_rays"] > 0 and stats["failed_rays"] == 0, stats
    assert time.perf_counter() - t < 300


def test_frequency_shift_brightens_the_sky_for_a_camera_near_the_hole_and_can_be_off(ext):
    scene = engine_demo("schwarzschild", 32, 18, balls=False)
    scene.symplectic.bh_frequency_shift = False
    off = f12(scene, ext)["rgba"].copy()
    scene.symplectic.bh_frequency_shift = True
    on = f12(scene, ext)["rgba"]
    lit = off[..., :3].sum(axis=2) > 0
    ratio = on[..., :3][lit].sum() / off[..., :3][lit].sum()
    # the walls sit at about the camera's radius (g ~ 1), light from farther out is
    # blueshifted: a few per cent brighter overall (measured 1.015)
    assert 1.005 < ratio < 1.2, ratio
    np.testing.assert_array_equal(on[~lit], off[~lit])      # the shadow stays black


# ------------------------------------------------------------ the accretion disk
# (issue 12, item 3; the physics against exact references is tests/test_disk.py)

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


def test_the_disk_is_refused_inside_its_innermost_orbit_and_off_by_default(ext):
    settings = ext.pipeline.settings
    base = {"phenomenon": "BLACK_HOLE", "bh_radius": 1.0, "bh_form": "KERR_SCHILD"}
    assert settings.plan_render(base).disk is None
    plan = settings.plan_render({**base, "bh_disk": True, "bh_disk_outer": 12.0})
    assert plan.disk.inner == pytest.approx(3.0) and plan.disk.outer == pytest.approx(12.0)
    with pytest.raises(settings.SettingsError, match=r"Disk Outer Radius must be > 3 r_g"):
        settings.plan_render({**base, "bh_disk": True, "bh_disk_outer": 2.5})
    with pytest.raises(settings.SettingsError, match="Disk Peak Temperature"):
        settings.plan_render({**base, "bh_disk": True, "bh_disk_temperature": -5.0})
    spun = settings.plan_render({**base, "bh_spin": 0.9, "bh_disk": True,
                                 "bh_disk_outer": 12.0, "bh_disk_retrograde": True,
                                 "bh_frequency_shift": True})
    assert spun.disk.spin == pytest.approx(0.9) and not spun.disk.prograde
    assert spun.disk.inner > 4.0        # retrograde ISCO at a = 0.9: 8.7 M
    assert not any("Frequency" in w for w in spun.warnings)    # modelled for Kerr too
    none = settings.plan_render({**base, "bh_radius": 0.0, "bh_disk": True})
    assert none.disk is None and any("Accretion Disk" in w for w in none.warnings)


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


# ------------------------------------------------- moving emitters (issue 12, item 2)
def _linear_keys(ob):
    """Make every keyframe of ``ob``'s (layered, Blender 4.4+; or legacy) action LINEAR."""
    action = ob.animation_data.action
    bags = ([bag for layer in action.layers for strip in layer.strips
             for bag in strip.channelbags] if hasattr(action, "layers") and action.layers
            else [action])
    for bag in bags:
        for fc in bag.fcurves:
            for k in fc.keyframe_points:
                k.interpolation = 'LINEAR'


def moving_plane_scene(velocity_per_frame=(0.0, 0.0, 0.25)):
    """floor_scene with the floor a white emitter (black base colour) that moves by
    ``velocity_per_frame`` scene units per frame (LINEAR keys at frames 1 and 21),
    seen at frame 9, 24 fps."""
    scene, floor, cam = floor_scene(width=9, height=7)
    mat = floor.data.materials[0]
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0, 0, 0, 1)
    # no dielectric layer reflecting the world over the emission (core.render.principled)
    bsdf.inputs["Specular IOR Level"].default_value = 0.0
    bsdf.inputs["Emission Color"].default_value = (1, 1, 1, 1)
    bsdf.inputs["Emission Strength"].default_value = 1.0
    scene.render.fps, scene.render.fps_base = 24, 1.0
    floor.location = (0.0, 0.0, 0.0)
    floor.keyframe_insert("location", frame=1)
    floor.location = tuple(20 * np.asarray(velocity_per_frame))
    floor.keyframe_insert("location", frame=21)
    _linear_keys(floor)
    scene.frame_set(9)
    return scene, floor, cam


def test_object_velocity_is_read_from_keyframes_and_the_frame_is_restored(ext):
    """LINEAR location keys: the central difference over +-half a frame is exact,
    v = (keyed displacement per frame) * fps (float32 matrices: 1e-6); LINEAR rotation
    about Z of w_f rad/frame: V = J 2 sin(w_f / 2) / (1 frame / fps) (R(a) - R(-a) =
    2 sin(a) J: the closed form of the central difference of a rotation, J the
    generator; 1e-5 absolute for float32 matrices); the scene's frame, subframe and
    the object's location are as before."""
    scene, floor, _cam = moving_plane_scene((0.3, -0.1, 0.25))
    floor.rotation_euler = (0, 0, 0)
    floor.keyframe_insert("rotation_euler", frame=1)
    floor.rotation_euler = (0, 0, 2.0)
    floor.keyframe_insert("rotation_euler", frame=21)
    _linear_keys(floor)
    scene.frame_set(9)
    before = tuple(floor.matrix_world.translation)
    dg = bpy.context.evaluated_depsgraph_get()
    exported = ext.bridge.scene_export.export_scene(dg, for_render=True)
    lin, off, moved = ext.bridge.scene_export.read_motion(scene, dg, exported)
    assert scene.frame_current == 9 and scene.frame_subframe == 0.0
    assert tuple(floor.matrix_world.translation) == before and moved == []
    w_f = 0.1                                          # rad per frame
    spin = 2.0 * math.sin(w_f / 2) * 24.0             # 2 sin(w_f/2) / (1 frame / fps)
    np.testing.assert_allclose(lin[0], [[0, -spin, 0], [spin, 0, 0], [0, 0, 0]], atol=1e-5)
    # the keyed centre moves with (0.3, -0.1, 0.25) * 24: v(centre) = V c + w
    centre = np.array(before)
    np.testing.assert_allclose(lin[0] @ centre + off[0], np.array([0.3, -0.1, 0.25]) * 24,
                               rtol=1e-6, atol=1e-5)


def test_f12_doppler_shifts_a_moving_emitter_with_the_light_speed(ext):
    """A white emitting floor rising towards the camera at 6 units/s (0.25 per frame at 24
    fps) with Light Speed 10: each pixel shows g^3 (a flat spectrum), g = 1/(gamma (1 -
    beta cos theta)), theta between the velocity and the light's way to the camera (the
    closed form, float32 image: 1e-5); At Rest, or the physical light speed (g - 1 ~
    2e-8): white; the user's frame is back."""
    scene, floor, _cam = moving_plane_scene()
    s = scene.symplectic
    s.emitter_velocity, s.light_speed = 'OBJECT', 10.0
    last = f12(scene, ext)
    assert scene.frame_current == 9 and scene.frame_subframe == 0.0
    cam = ext.bridge.scene_export.camera_model(scene)
    _o, d = cam.rays(1, seed=0)
    beta = np.array([0.0, 0.0, 0.6])
    g = np.sqrt(1 - 0.36) / (1 - (-d) @ beta)
    rgb = last["rgba"][..., :3].reshape(-1, 3)
    np.testing.assert_allclose(rgb, (g ** 3)[:, None] * np.ones(3), rtol=1e-5)
    assert not any("Light Speed" in w for w in last["warnings"])
    s.light_speed = 0.0
    np.testing.assert_allclose(f12(scene, ext)["rgba"][..., :3], 1.0, rtol=1e-6)
    s.emitter_velocity = 'REST'
    s.light_speed = 10.0
    last = f12(scene, ext)
    assert np.all(last["rgba"][..., :3] == 1.0)
    assert any("Light Speed: used only with" in w for w in last["warnings"])


def test_a_moving_camera_is_named_and_an_object_as_fast_as_light_is_refused(ext):
    """Object Motion: the camera's own motion is not applied and a deforming modifier's
    motion is not read (warnings name them); a floor moving at 6 units/s with Light
    Speed 5 is refused before any work."""
    scene, _floor, cam = moving_plane_scene()
    s = scene.symplectic
    s.emitter_velocity, s.light_speed = 'OBJECT', 10.0
    cam.keyframe_insert("location", frame=1)
    cam.location = (0.5, 0.0, 4.0)
    cam.keyframe_insert("location", frame=21)
    scene.frame_set(9)
    _floor.modifiers.new("Wave", 'WAVE')
    last = f12(scene, ext)
    assert any("the motion of Cam is not applied" in w for w in last["warnings"])
    assert any("only the transform's motion of Plane is read" in w for w in last["warnings"])
    s.light_speed = 5.0
    with pytest.raises(RuntimeError, match="not slower than the Light Speed 5"):
        bpy.ops.render.render()               # error_set: the operator fails
    last = ext.operators.engine.LAST_RENDER
    assert not last.get("ok") and "not slower than the Light Speed" in last.get("error", "")
    assert scene.frame_current == 9 and scene.frame_subframe == 0.0
