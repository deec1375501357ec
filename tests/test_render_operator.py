"""symplectic.render, the demo scenes, presets and the panel, inside bpy.

The extension is enabled from the source tree (conftest's ``symplectic_extension``);
every test starts from an empty file. Renders are tiny (at most 64x48).
"""
import math
import os
import sys

import numpy as np
import pytest

from conftest import EnabledPackage  # noqa: E402

bpy = pytest.importorskip("bpy")

pytestmark = pytest.mark.bpy

IMAGE = "Symplectic Render"


@pytest.fixture(scope="module")
def ext(symplectic_extension):
    return EnabledPackage(symplectic_extension)


@pytest.fixture(autouse=True)
def empty_file(ext):
    bpy.ops.wm.read_homefile(use_empty=True)
    yield


def demo(name, width, height, balls=True, **settings):
    """Build a demo through the operator, at ``width`` x ``height``; return its scene.
    ``balls=False``: the room without its mirror and glass balls (whose reflections of
    the shadow would add black pixels that no captured camera ray made)."""
    assert bpy.ops.symplectic.add_demo_scene(demo=name) == {'FINISHED'}
    scene = bpy.context.window.scene
    scene.symplectic.use_denoising = False      # the estimate itself, not denoised
    for ob in scene.objects:
        if "Ball" in ob.name:
            ob.hide_render = not balls
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    for key, value in settings.items():
        setattr(scene.symplectic, key, value)
    return scene


def render(scene=None):
    """Run the operator; return the (H, W, 4) pixels of the output image and its stats."""
    scene = scene or bpy.context.scene
    assert bpy.ops.symplectic.render() == {'FINISHED'}
    image = bpy.data.images[scene.symplectic.image_name]
    w, h = image.size
    pixels = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(pixels)
    stats = {k[len("symplectic_"):]: image[k] for k in image.keys() if k.startswith("symplectic_")}
    return pixels.reshape(h, w, 4), stats


def render_error(fragment):
    """The operator must refuse with an ERROR report containing ``fragment``."""
    with pytest.raises(RuntimeError) as info:
        bpy.ops.symplectic.render()
    message = str(info.value)
    assert fragment in message, message
    assert "Traceback" not in message
    return message


def snapshot():
    """What a refused render must leave untouched."""
    def ids(collection):
        return sorted(item.name for item in collection)
    scene = bpy.context.scene
    settings = {key: getattr(scene.symplectic, key) for key in scene.symplectic.bl_rna.properties.keys()
                if key not in ("rna_type", "bh_center")}
    settings = {k: tuple(v) if hasattr(v, "__len__") and not isinstance(v, str) else v
                for k, v in settings.items()}
    return {
        "objects": sorted((o.name, o.type, tuple(round(x, 9) for x in o.matrix_world.translation))
                          for o in bpy.data.objects),
        "images": ids(bpy.data.images), "meshes": ids(bpy.data.meshes),
        "scenes": ids(bpy.data.scenes), "materials": ids(bpy.data.materials),
        "render": (scene.render.resolution_x, scene.render.resolution_y,
                   scene.render.resolution_percentage),
        "settings": settings, "camera": scene.camera.name if scene.camera else None,
    }


# --------------------------------------------------------------------- registration

def test_operators_panels_and_properties_are_registered(ext):
    for name in ("SYMPLECTIC_OT_render", "SYMPLECTIC_OT_add_demo_scene", "SYMPLECTIC_OT_add_preset",
                 "SYMPLECTIC_PT_main", "SYMPLECTIC_PT_phenomenon", "SYMPLECTIC_PT_integrator",
                 "SYMPLECTIC_PT_output", "SYMPLECTIC_MT_presets", "SYMPLECTIC_MT_demo_scenes"):
        assert hasattr(bpy.types, name), name
    assert bpy.types.SYMPLECTIC_PT_main.bl_category == "Symplectic"
    s = bpy.context.scene.symplectic
    assert s.image_name == IMAGE and s.step == 0.0 and s.bh_center is None
    assert [i.identifier for i in s.bl_rna.properties["integrator"].enum_items] == [
        "AUTO", "EULER", "STRANG", "YOSHIDA4", "NINESTAGE4", "RK4", "SPLIT9", "SPLIT4"]


def test_disable_and_enable_again_cleanly(ext):
    import addon_utils
    addon_utils.disable(ext.module, default_set=True, handle_error=None)
    try:
        assert not hasattr(bpy.types.Scene, "symplectic")
        assert not hasattr(bpy.types, "SYMPLECTIC_PT_main")
        assert "render" not in dir(bpy.ops.symplectic)      # the operator is gone
        with pytest.raises(KeyError):
            bpy.ops.symplectic.render.get_rna_type()
        settings = ext.pipeline.settings
        assert settings.PRESET_DIR not in bpy.utils.preset_paths(settings.PRESET_SUBDIR)
    finally:
        addon_utils.enable(ext.module, default_set=True, handle_error=None)
    assert hasattr(bpy.types.Scene, "symplectic")
    assert bpy.ops.symplectic.render.idname() == "SYMPLECTIC_OT_render"


# ---------------------------------------------------------------------- the demos

@pytest.mark.parametrize("name", ["schwarzschild", "heat_shimmer", "paper_mirage",
                                  "kerr_disk"])
def test_add_demo_scene_selects_the_engine_and_a_frame_range(ext, name):
    """Issue 21: F12 on a new demo renders the curved light (not EEVEE's straight view);
    Ctrl F12 renders the shimmer's drift, one frame of a still demo."""
    scene = demo(name, 32, 18)
    assert scene.render.engine == "SYMPLECTIC"
    expected = (1, 48) if name == "heat_shimmer" else (1, 1)
    assert (scene.frame_start, scene.frame_end) == expected


@pytest.mark.slow
@pytest.mark.parametrize("name", ["schwarzschild", "heat_shimmer", "paper_mirage"])
def test_each_demo_renders_with_its_preset(ext, name):
    settings = ext.pipeline.settings
    scene = demo(name, 32, 18)
    preset = settings.read_preset(settings.preset_path(name))
    for key, value in preset.items():
        got = getattr(scene.symplectic, key)
        got = tuple(got) if isinstance(value, tuple) else got
        assert got == pytest.approx(value) if isinstance(value, float) else got == value, key
    assert bpy.context.scene == scene
    pixels, stats = render(scene)
    assert pixels.shape == (18, 32, 4)
    assert np.all(np.isfinite(pixels)) and np.all(pixels[..., 3] == 1.0)
    assert stats["complete"] and stats["rays"] == 32 * 18
    assert stats["failed_rays"] == 0 and stats["max_steps_rays"] == 0
    assert stats["hit_rays"] > 0
    if name == "schwarzschild":
        assert scene.symplectic.bh_center.name.startswith("Black Hole")
        assert stats["captured_rays"] > 0
    else:
        assert stats["escaped_rays"] > 0
    assert stats["mean_steps"] > 1          # the rays were really integrated


def test_massless_black_hole_equals_straight_rays(ext):
    scene = demo("schwarzschild", 32, 24, bh_radius=0.0)
    curved, stats = render(scene)
    assert stats["captured_rays"] == 0
    scene.symplectic.phenomenon = 'NONE'
    scene.symplectic.use_denoising = False      # the estimate itself, not denoised
    straight, _ = render(scene)
    np.testing.assert_allclose(curved, straight, atol=1e-5, rtol=0)


@pytest.mark.parametrize("form, size, method", [("ISOTROPIC", (64, 48), "YOSHIDA4"),
                                                ("KERR_SCHILD", (32, 24), "STRANG")])
@pytest.mark.slow
def test_black_hole_shadow_has_the_photon_sphere_radius(ext, form, size, method):
    """A static observer at areal radius r_o sees a shadow of angular radius theta,
    sin(theta) = (b_c / r_o) sqrt(1 - r_g / r_o), b_c = 3 sqrt(3) / 2 r_g."""
    w, h = size
    scene = demo("schwarzschild", w, h, balls=False, bh_form=form, integrator=method)
    r_g = scene.symplectic.bh_radius
    hole = scene.symplectic.bh_center.matrix_world.translation
    cam = scene.camera
    # aim the demo camera straight at the hole (the demo frames it off-centre)
    from mathutils import Matrix
    location = cam.matrix_world.translation.copy()
    aim = (hole - location).to_track_quat('-Z', 'Y')
    cam.matrix_world = Matrix.Translation(location) @ aim.to_matrix().to_4x4()
    cam.location = location
    cam.rotation_mode = 'QUATERNION'
    cam.rotation_quaternion = aim
    direction = hole - cam.matrix_world.translation
    distance = direction.length
    forward = -cam.matrix_world.to_3x3().normalized().col[2]
    assert direction.normalized().dot(forward) > 0.99999, "the demo camera looks at the hole"
    r_o = distance * (1 + r_g / (4 * distance)) ** 2 if form == "ISOTROPIC" else distance
    theta = math.asin(1.5 * math.sqrt(3) * r_g / r_o * math.sqrt(1 - r_g / r_o))
    pixel = cam.data.sensor_width / cam.data.lens / w        # horizontal fit, tan per pixel
    expected = math.tan(theta) / pixel
    assert expected < min(w, h) / 2 - 1, "the shadow must fit in the frame"
    pixels, stats = render(scene)
    black = pixels[..., :3].max(axis=2) < 1e-6
    assert black.sum() == stats["captured_rays"]
    measured = math.sqrt(black.sum() / math.pi)
    print("shadow radius: measured {:.2f} px, expected {:.2f} px".format(measured, expected))
    assert measured == pytest.approx(expected, abs=1.5)
    jj, ii = np.nonzero(black)                                   # centred on the image
    assert abs(ii.mean() + 0.5 - w / 2) < 0.5 and abs(jj.mean() + 0.5 - h / 2) < 0.5


def test_heat_shimmer_shows_the_sky_below_the_horizon(ext):
    core = ext.core
    w, h = 64, 36
    scene = demo("heat_shimmer", w, h)
    # direct light only: at 1 sample the noise of the bounce light and of the specular
    # layer's traced reflection moves road pixels across the sky-likeness threshold
    # between the two renders; the mirage's mirror is the point here
    scene.symplectic.indirect_light = False
    scene.symplectic.coat_reflections = False
    mirage, _ = render(scene)
    scene.symplectic.phenomenon = 'NONE'
    scene.symplectic.use_denoising = False      # the estimate itself, not denoised
    straight, _ = render(scene)
    camera = ext.bridge.scene_export.camera_model(scene)
    _origins, directions = camera.rays()
    depression = -np.degrees(np.arcsin(directions[:, 2])).reshape(h, w)   # > 0 below horizon
    # The sky just above the horizon, as the straight render sees it.
    above = (depression < 0) & (depression > -0.5)
    sky = np.median(straight[above][:, :3], axis=0)
    looks_like_sky = lambda img: np.abs(img[..., :3] - sky).max(axis=2) < 0.15  # noqa: E731
    below = depression > 0
    road_in_straight = below & ~looks_like_sky(straight)
    mirage_pixels = road_in_straight & looks_like_sky(mirage)
    assert mirage_pixels.sum() >= w // 4, "the hot road should mirror the sky"
    # ... and only within the critical angle of the hot layer (plus a pixel).
    s = scene.symplectic
    critical = math.degrees(core.paths.profiles.heat_shimmer(
        s.ground_celsius, s.air_celsius, s.layer_height, s.pressure_hpa, s.ground_z).critical_angle)
    pixel = math.degrees(scene.camera.data.sensor_width / scene.camera.data.lens / w)
    assert depression[mirage_pixels].max() < critical + pixel
    assert not np.any(looks_like_sky(straight) & below & (depression > pixel))


# ---------------------------------------------------------------- refused settings

def test_empty_file_has_no_camera_and_is_refused(ext):
    before = snapshot()
    render_error("no active camera")
    assert snapshot() == before
    assert IMAGE not in bpy.data.images


def _camera_only_scene(color=(0.2, 0.4, 0.6)):
    scene = bpy.context.scene
    cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    world = bpy.data.worlds.new("World")
    bg = next(n for n in world.node_tree.nodes if n.type == "BACKGROUND")
    bg.inputs["Color"].default_value = (*color, 1.0)
    scene.world = world
    scene.render.resolution_x, scene.render.resolution_y = 16, 12
    return scene


def test_scene_without_geometry_renders_the_world(ext, capfd):
    scene = _camera_only_scene()
    scene.symplectic.phenomenon = 'NONE'
    scene.symplectic.use_denoising = False      # the estimate itself, not denoised
    pixels, stats = render(scene)
    assert stats["hit_rays"] == 0 and stats["escaped_rays"] == 16 * 12
    np.testing.assert_allclose(pixels[..., :3], np.broadcast_to((0.2, 0.4, 0.6), (12, 16, 3)),
                               atol=1e-5)
    assert "no visible geometry" in capfd.readouterr().out


@pytest.mark.parametrize("breakage, fragment", [
    ("expression", "Invalid refractive-index expression"),
    ("resolution", "out of range"),
    ("percentage", "out of range"),
    ("negative_step", "Step must be >= 0"),
    ("negative_max_steps", "Max steps must be >= 0"),
    ("inside_horizon", "inside the black hole's horizon"),
    ("inside_horizon_isotropic", "inside the black hole's horizon"),
    ("no_camera", "no active camera"),
    ("user_image", "already exists"),
    ("mirage_camera_below_ground", "above Ground Z"),
    ("influence", "influence_radius"),
])
def test_bad_settings_are_reported_and_change_nothing(ext, breakage, fragment):
    scene = demo("schwarzschild", 32, 24)
    s = scene.symplectic
    if breakage == "expression":
        s.phenomenon, s.profile, s.expression = 'MEDIUM', 'EXPRESSION', "1 + __import__('os')"
        assert s.expression_error           # validated live by the update callback
    elif breakage == "resolution":
        scene.render.resolution_x = 20000
    elif breakage == "percentage":
        scene.render.resolution_x, scene.render.resolution_percentage = 40, 1
    elif breakage == "negative_step":
        s["step"] = -1.0                    # the property clamps; raw API access does not
    elif breakage == "negative_max_steps":
        s["max_steps"] = -5
    elif breakage.startswith("inside_horizon"):
        s.bh_form = 'ISOTROPIC' if breakage.endswith("isotropic") else 'KERR_SCHILD'
        scene.camera.location = s.bh_center.location + type(s.bh_center.location)((0.1, 0.0, 0.0))
        bpy.context.view_layer.update()
    elif breakage == "no_camera":
        scene.camera = None
    elif breakage == "user_image":
        bpy.data.images.new(IMAGE, 4, 4)
    elif breakage == "mirage_camera_below_ground":
        s.phenomenon, s.profile, s.ground_z = 'MEDIUM', 'PAPER_MIRAGE', 2.0
    elif breakage == "influence":
        s.bh_influence = 1.5
    before = snapshot()
    render_error(fragment)
    assert snapshot() == before
    if breakage != "user_image":
        assert IMAGE not in bpy.data.images
    else:
        assert "symplectic_rays" not in bpy.data.images[IMAGE]


def test_expression_error_is_validated_live(ext):
    s = bpy.context.scene.symplectic
    s.expression = "1 + 0.001*exp(-z"
    assert "expression" in s.expression_error
    s.expression = "1 + 0.001*exp(-z)"
    assert s.expression_error == ""


def test_cancelled_render_keeps_a_valid_partial_image(ext):
    """What ESC does in the modal operator: the traced slices stay, the rest is transparent."""
    render_mod = ext.operators.render
    scene = demo("schwarzschild", 32, 24, phenomenon='NONE')
    job, _warnings = render_mod.prepare_job(bpy.context, slice_rays=32 * 4)  # 4 rows a slice
    assert job.total == 6
    assert job.step() and job.step()
    image, stats = render_mod.write_result(bpy.context, job)
    assert not stats["complete"] and stats["slices_done"] == 2 and stats["rays"] == 32 * 8
    assert "cancelled after 2/6 slices" in ext.pipeline.report.summary(stats)
    pixels = np.empty(32 * 24 * 4, np.float32)
    image.pixels.foreach_get(pixels)
    pixels = pixels.reshape(24, 32, 4)
    assert np.all(pixels[:8, :, 3] == 1.0) and np.all(pixels[8:] == 0.0)
    assert image["symplectic_complete"] is False or image["symplectic_complete"] == 0
    full, _ = render(scene)
    np.testing.assert_array_equal(full[:8], pixels[:8])


def test_diagnostics_images_come_with_the_render(ext):
    core = ext.core
    w, h = 32, 24
    scene = demo("schwarzschild", w, h, balls=False, diagnostics=True)
    pixels, stats = render(scene)
    name = scene.symplectic.image_name
    images = {}
    for kind, title in (("steps", "Steps"), ("hamiltonian_error", "Hamiltonian Error"),
                        ("status", "Termination")):
        img = bpy.data.images[name + " " + title]
        strip = img.size[1] - h                                  # legend strip at the bottom
        assert img.size[0] == w and strip > 0
        buf = np.empty(img.size[0] * img.size[1] * 4, np.float32)
        img.pixels.foreach_get(buf)
        images[kind] = buf.reshape(h + strip, w, 4)[strip:]
    # the termination map paints exactly the black (captured) pixels of the render with
    # the CAPTURED colour
    captured = pixels[..., :3].max(axis=2) < 1e-6
    colour = np.array(core.render.diagnostics.STATUS_COLORS[core.Status.CAPTURED][:3], np.float32)
    on = np.abs(images["status"][..., :3] - colour).max(axis=2) < 1e-4
    assert captured.sum() == stats["captured_rays"] > 0
    np.testing.assert_array_equal(on, captured)
    # rays grazing the photon sphere take the most steps: the brightest steps pixel
    # sits on the shadow's rim, not in the room far from it
    lum = images["steps"][..., :3].sum(axis=2)
    j, i = np.unravel_index(np.argmax(lum), lum.shape)
    from scipy import ndimage
    rim = ndimage.binary_dilation(captured, iterations=3) & ~ndimage.binary_erosion(captured, iterations=1)
    assert rim[j, i]


def test_samples_are_averaged(ext):
    scene = demo("schwarzschild", 16, 12, phenomenon='NONE', samples=4)
    pixels, stats = render(scene)
    assert stats["rays"] == 16 * 12 * 4 and stats["samples"] == 4
    assert np.all(pixels[..., 3] == pytest.approx(1.0))


# ------------------------------------------------------------------------ presets

def test_shipped_presets_are_found_and_load_like_the_demo(ext):
    settings = ext.pipeline.settings
    paths = bpy.utils.preset_paths(settings.PRESET_SUBDIR)
    assert any(os.path.samefile(p, settings.PRESET_DIR) for p in paths)
    for name in settings.preset_names():
        bpy.ops.wm.read_homefile(use_empty=True)
        path = settings.preset_path(name)
        menu = bpy.types.SYMPLECTIC_MT_presets
        assert menu.preset_operator == "symplectic.load_preset"      # data, never run
        assert bpy.ops.symplectic.load_preset(filepath=path, menu_idname=menu.__name__) \
            == {'FINISHED'}
        s = bpy.context.scene.symplectic
        for key, value in settings.read_preset(path).items():
            got = tuple(getattr(s, key)) if isinstance(value, tuple) else getattr(s, key)
            assert got == pytest.approx(value), (name, key)


def test_add_preset_writes_what_read_preset_reads(ext):
    settings = ext.pipeline.settings
    s = bpy.context.scene.symplectic
    s.phenomenon, s.integrator, s.step, s.wind, s.expression = \
        'MEDIUM', 'NINESTAGE4', 0.125, (2.0, -3.0), "1 + 0.001*z"
    assert bpy.ops.symplectic.add_preset(name="Test Preset Roundtrip") == {'FINISHED'}
    path = bpy.utils.preset_find("Test_Preset_Roundtrip", settings.PRESET_SUBDIR)
    try:
        assert path and not path.startswith(settings.PRESET_DIR)   # a user preset
        values = settings.read_preset(path)
        assert set(values) == set(settings.PRESET_PROPERTIES)
        assert values["integrator"] == 'NINESTAGE4' and values["step"] == 0.125
        assert values["wind"] == (2.0, -3.0) and values["expression"] == "1 + 0.001*z"
    finally:
        assert bpy.ops.symplectic.add_preset(name="Test_Preset_Roundtrip", remove_name=True) \
            == {'FINISHED'}
    assert not os.path.exists(path)


# -------------------------------------------------------------------------- panel

class _Layout:
    """Records what a panel draws; a property that does not exist fails the test."""

    def __init__(self, drawn):
        self.drawn = drawn
        self.use_property_split = self.use_property_decorate = self.alert = False
        self.scale_y = 1.0

    def _child(self, *args, **kwargs):
        return _Layout(self.drawn)

    row = column = box = split = _child

    def prop(self, data, name, **kwargs):
        assert name in data.bl_rna.properties.keys(), name
        self.drawn.append(name)

    def operator(self, idname, **kwargs):
        module, _, op = idname.partition(".")
        assert op in dir(getattr(bpy.ops, module)), idname

        class Props:
            pass
        self.drawn.append(idname)
        return Props()

    def menu(self, name, **kwargs):
        assert hasattr(bpy.types, name), name
        self.drawn.append(name)

    def label(self, **kwargs):
        self.drawn.append(kwargs.get("text", ""))


@pytest.mark.parametrize("phenomenon, profile", [("NONE", "HEAT_SHIMMER"),
                                                 ("BLACK_HOLE", "HEAT_SHIMMER"),
                                                 ("MEDIUM", "HEAT_SHIMMER"),
                                                 ("MEDIUM", "PAPER_MIRAGE"),
                                                 ("MEDIUM", "EXPRESSION")])
def test_panels_draw_existing_properties(ext, phenomenon, profile):
    s = bpy.context.scene.symplectic
    s.phenomenon, s.profile = phenomenon, profile
    s.expression = "1 +"
    drawn = []
    for name in ("SYMPLECTIC_PT_main", "SYMPLECTIC_PT_phenomenon", "SYMPLECTIC_PT_integrator",
                 "SYMPLECTIC_PT_output"):
        cls = getattr(bpy.types, name)
        panel = type("Fake", (), {"layout": _Layout(drawn)})()
        cls.draw(panel, bpy.context)
    assert "symplectic.render" in drawn
    assert "The scene has no camera" in drawn
    if phenomenon == "BLACK_HOLE":
        assert {"bh_radius", "bh_center", "bh_form", "bh_influence"} <= set(drawn)
    if profile == "EXPRESSION" and phenomenon == "MEDIUM":
        assert any("expression" in text for text in drawn if isinstance(text, str))


# ------------------------------------------------------------------ scripts/render.py

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXT_ID = "symplectic_raytracing"


def _run_script(tmp_path, *args):
    import subprocess
    import sys
    env = dict(os.environ)
    env["BLENDER_USER_RESOURCES"] = str(tmp_path / "blender")   # its own user folders
    return subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "render.py"), *args],
                          capture_output=True, text=True, timeout=300, env=env, cwd=str(tmp_path))


@pytest.mark.slow
def test_render_script_writes_png_and_exr(tmp_path):
    exr = tmp_path / "out" / "mirage.exr"
    proc = _run_script(tmp_path, "--preset", "paper_mirage", "--resolution", "16", "9",
                       "--method", "strang", "--output", str(exr))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "paper_mirage: 16x9, 144 rays" in proc.stdout and exr.stat().st_size > 0
    with open(exr, "rb") as fh:
        assert fh.read(4) == b"v/1\x01"                     # OpenEXR magic number
    proc = _run_script(tmp_path, "--preset", "schwarzschild", "--resolution", "8", "6",
                       "--diagnostics", "--output", "hole.png")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in ("hole.png", "hole_steps.png", "hole_hamiltonian_error.png", "hole_status.png"):
        with open(tmp_path / name, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    assert not os.path.lexists(tmp_path / "blender" / "extensions" / "user_default" / EXT_ID)



@pytest.mark.slow
def test_render_script_reports_bad_settings_and_fails(tmp_path):
    proc = _run_script(tmp_path, "--preset", "schwarzschild", "--resolution", "8", "6",
                       "--step", "-1", "--output", "bad.png")
    assert proc.returncode == 1
    assert "Step must be >= 0" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "bad.png").exists()
    proc = _run_script(tmp_path, "--resolution", "8", "6")
    assert proc.returncode == 1 and "--preset must name a demo" in proc.stderr
    proc = _run_script(tmp_path, "--preset", "heat_shimmer", "--resolution", "8", "6",
                       "--diffuse-bounces", "17", "--output", "bad.png")
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "Diffuse Bounces must be >= 0 and <= 16, got 17" in proc.stderr
    assert not (tmp_path / "bad.png").exists()


def test_render_script_sets_indirect_light_and_diffuse_bounces(ext):
    """--indirect-light on/off, --diffuse-bounces N, --specular-reflections on/off and
    --denoise on/off reach the scene's settings (and so the render), over what the preset said."""
    import importlib.util
    spec = importlib.util.spec_from_file_location(
        "render_script_under_test", os.path.join(ROOT, "scripts", "render.py"))
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    scene = demo("heat_shimmer", 8, 6)
    assert scene.symplectic.indirect_light is True             # the road's preset
    args = script.parse_args(["--indirect-light", "off", "--diffuse-bounces", "2"])
    script.apply_options(scene, args, ext=None)
    assert scene.symplectic.indirect_light is False and scene.symplectic.diffuse_bounces == 2
    script.apply_options(scene, script.parse_args(["--indirect-light", "on"]), ext=None)
    assert scene.symplectic.indirect_light is True and scene.symplectic.diffuse_bounces == 2
    for word, value in (("on", True), ("off", False)):
        script.apply_options(scene, script.parse_args(["--specular-reflections", word]),
                             ext=None)
        assert scene.symplectic.coat_reflections is value
        script.apply_options(scene, script.parse_args(["--denoise", word]), ext=None)
        assert scene.symplectic.use_denoising is value
    assert ext.pipeline.settings.diffuse_bounces(
        ext.pipeline.settings.settings_from_scene(scene)) == 2


# ------------------------------------------------ failures are visible (issue 11)
def test_unfinished_rays_are_coloured_and_reported(ext):
    scene = demo("heat_shimmer", 16, 9, max_steps=3)       # far too few steps
    with pytest.raises(RuntimeError, match="did not finish"):   # ERROR: most rays
        bpy.ops.symplectic.render()
    image = bpy.data.images[scene.symplectic.image_name]
    pixels = np.empty(16 * 9 * 4, np.float32)
    image.pixels.foreach_get(pixels)
    rgb = pixels.reshape(-1, 4)[:, :3]
    orange = np.all(np.abs(rgb - [1.0, 0.35, 0.0]) < 1e-6, axis=1)
    assert image["symplectic_max_steps_rays"] > 16 * 9 // 2 and orange.mean() > 0.5


def test_report_levels_follow_how_many_rays_did_not_finish(ext):
    level = ext.pipeline.report.report_level
    base = {"rays": 100, "max_steps_rays": 0, "failed_rays": 0}
    assert level(base) == 'INFO'
    assert level(dict(base, failed_rays=1)) == 'WARNING'
    assert level(dict(base, max_steps_rays=30, failed_rays=21)) == 'ERROR'


@pytest.mark.slow
def test_render_script_exits_non_zero_when_rays_did_not_finish(tmp_path):
    proc = _run_script(tmp_path, "--preset", "heat_shimmer", "--resolution", "8", "6",
                       "--max-steps", "3", "--output", "short.png")
    assert proc.returncode == 1 and "did not finish" in proc.stderr
    assert (tmp_path / "short.png").exists()                 # the image is still written
    proc = _run_script(tmp_path, "--preset", "heat_shimmer", "--resolution", "8", "6",
                       "--max-steps", "3", "--allow-unfinished", "--output", "ok.png")
    assert proc.returncode == 0, proc.stderr



def test_a_preset_file_is_read_as_data_never_run(ext, tmp_path):
    marker = tmp_path / "ran"
    evil = tmp_path / "evil.py"
    evil.write_text("import bpy\nsymplectic = bpy.context.scene.symplectic\n"
                    "open({!r}, 'w').write('x')\nsymplectic.step = 0.5\n".format(str(marker)))
    assert bpy.ops.symplectic.load_preset(filepath=str(evil)) == {'FINISHED'}
    assert not marker.exists() and bpy.context.scene.symplectic.step == 0.5
    code = tmp_path / "code.py"
    code.write_text("symplectic.step = __import__('os').getpid()\n")
    with pytest.raises(RuntimeError, match="cannot be read"):
        bpy.ops.symplectic.load_preset(filepath=str(code))
    nan = tmp_path / "nan.py"
    nan.write_text("symplectic.step = nan\n")          # what a NaN setting saves as
    with pytest.raises(RuntimeError, match="cannot be read"):
        bpy.ops.symplectic.load_preset(filepath=str(nan))
    other = tmp_path / "other.py"
    other.write_text("symplectic.image_name = 'Mine'\nsymplectic.step = 0.25\n")
    with pytest.raises(RuntimeError, match="image_name, which presets do not carry"):
        bpy.ops.symplectic.load_preset(filepath=str(other))
    assert bpy.context.scene.symplectic.step == 0.5      # nothing applied


@pytest.mark.slow
def test_render_script_refuses_a_bad_preset_file_in_one_line(tmp_path):
    blend = tmp_path / "scene.blend"
    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    bad = tmp_path / "bad.py"
    bad.write_text("symplectic.step = __import__('os').getpid()\n")
    import subprocess
    temp = tmp_path / "tmp"
    temp.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "BLENDER_USER_RESOURCES"}
    env["TMPDIR"] = str(temp)            # the script's own throw-away user folders go here
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "render.py"),
                           "--blend", str(blend), "--preset", str(bad)],
                          capture_output=True, text=True, timeout=300, env=env, cwd=str(tmp_path))
    assert proc.returncode == 1 and "cannot be read" in proc.stderr
    assert "Traceback" not in proc.stderr
    assert list(temp.iterdir()) == []     # and are removed again
