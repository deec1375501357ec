"""The engine as a Blender citizen (issue 21, items 1 and 5): Blender's own Properties
panels show for it (camera Lens, UV Maps, Output's encoding and metadata, View Layer,
...), EEVEE's own settings do not, View Layer > Passes lists the passes it writes, and
an F12 render's warnings reach the status bar and a Last Render panel; the background
stats line is throttled."""
import itertools
from fnmatch import fnmatchcase

import pytest

bpy = pytest.importorskip("bpy")

from conftest import f12  # noqa: E402

pytestmark = [pytest.mark.bpy, pytest.mark.usefixtures("empty_engine_file")]

ENGINE = "SYMPLECTIC"


@pytest.fixture(scope="module")
def ext(engine_ext):
    return engine_ext


class PanelContext:
    """What a Properties editor's panel poll reads (``context.engine``, ``.camera``,
    ``.mesh``, ...), set per tab: a panel's poll is a classmethod of its context only,
    and the bpy module has no Properties editor to give one."""

    def __init__(self, **members):
        self.__dict__.update(members)

    def __getattr__(self, name):       # a member the tab does not have
        return None


def scene_with_everything():
    """A scene rendered by the engine with a mesh (material, UVs, a shape key, a vertex
    group), a camera, a spot and an area light, a world."""
    scene = bpy.context.scene
    scene.render.engine = ENGINE
    bpy.ops.mesh.primitive_cube_add()
    cube = bpy.context.active_object
    cube.shape_key_add(name="Basis")
    cube.vertex_groups.new(name="Group")
    material = bpy.data.materials.new("Paint")
    cube.data.materials.append(material)
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(cam)
    scene.camera = cam
    lights = {}
    for kind in ("SPOT", "AREA"):
        ob = bpy.data.objects.new(kind, bpy.data.lights.new(kind, kind))
        scene.collection.objects.link(ob)
        lights[kind] = ob
    scene.world = bpy.data.worlds.new("Sky")
    return scene, cube, cam, lights


def tab_contexts(engine=ENGINE):
    """One PanelContext per Properties tab (and data kind) of :func:`scene_with_everything`."""
    scene, cube, cam, lights = scene_with_everything()
    base = dict(engine=engine, scene=scene, view_layer=bpy.context.view_layer,
                world=scene.world)
    return {
        "mesh": PanelContext(object=cube, mesh=cube.data, material=cube.active_material,
                             material_slot=cube.material_slots[0], **base),
        "camera": PanelContext(object=cam, camera=cam.data, **base),
        "spot": PanelContext(object=lights["SPOT"], light=lights["SPOT"].data, **base),
        "area": PanelContext(object=lights["AREA"], light=lights["AREA"].data, **base),
        "scene": PanelContext(**base),
    }


#: Blender's panels (and ours) an artist expects with the engine, by the tab that draws them
SHOWN = {
    "camera": ("DATA_PT_context_camera", "DATA_PT_lens", "DATA_PT_camera",
               "DATA_PT_camera_dof", "DATA_PT_camera_dof_aperture",
               "DATA_PT_camera_safe_areas", "DATA_PT_camera_background_image",
               "DATA_PT_camera_display", "OBJECT_PT_transform"),
    "mesh": ("DATA_PT_context_mesh", "DATA_PT_vertex_groups", "DATA_PT_shape_keys",
             "DATA_PT_uv_texture", "DATA_PT_vertex_colors", "DATA_PT_mesh_attributes",
             "DATA_PT_customdata", "DATA_PT_texture_space", "DATA_PT_remesh",
             "OBJECT_PT_transform", "OBJECT_PT_relations", "OBJECT_PT_visibility",
             "SYMPLECTIC_OBJECT_PT_ray_visibility",
             "EEVEE_MATERIAL_PT_context_material", "EEVEE_MATERIAL_PT_surface",
             "EEVEE_MATERIAL_PT_settings", "MATERIAL_PT_preview", "MATERIAL_PT_viewport"),
    "spot": ("DATA_PT_context_light", "DATA_PT_EEVEE_light", "DATA_PT_spot",
             "SYMPLECTIC_LIGHT_PT_settings", "OBJECT_PT_visibility",
             "SYMPLECTIC_OBJECT_PT_ray_visibility"),
    "area": ("DATA_PT_EEVEE_light", "SYMPLECTIC_LIGHT_PT_settings"),
    "scene": ("RENDER_PT_format", "RENDER_PT_frame_range", "RENDER_PT_output",
              "RENDER_PT_encoding", "RENDER_PT_encoding_video", "RENDER_PT_stamp",
              "RENDER_PT_stamp_note", "RENDER_PT_stamp_burn", "RENDER_PT_post_processing",
              "RENDER_PT_time_stretching", "RENDER_PT_output_color_management",
              "RENDER_PT_color_management", "RENDER_PT_color_management_curves",
              "RENDER_PT_simplify", "RENDER_PT_simplify_render",
              "VIEWLAYER_PT_layer", "SYMPLECTIC_VIEWLAYER_PT_passes",
              "EEVEE_WORLD_PT_surface", "WORLD_PT_context_world",
              "SYMPLECTIC_RENDER_PT_sampling", "SYMPLECTIC_RENDER_PT_last_render",
              "SYMPLECTIC_RENDER_PT_performance_compositor",
              "RENDER_PT_stereoscopy"),       # on in a file: the warning's fix is here
}

#: EEVEE's own settings, Freestyle, light probes, Grease Pencil, multi-view, and
#: Blender's passes panel (ours replaces it): never drawn for the engine
HIDDEN = {
    "scene": ("RENDER_PT_eevee_sampling", "RENDER_PT_eevee_sampling_shadows",
              "RENDER_PT_eevee_raytracing", "RENDER_PT_eevee_volumes",
              "RENDER_PT_eevee_motion_blur", "RENDER_PT_eevee_film",
              "RENDER_PT_freestyle", "VIEWLAYER_PT_freestyle", "RENDER_PT_gpencil",
              "RENDER_PT_grease_pencil_render", "RENDER_PT_simplify_greasepencil",
              "VIEWLAYER_PT_layer_passes", "VIEWLAYER_PT_eevee_layer_passes_data",
              "VIEWLAYER_PT_filter", "VIEWLAYER_PT_override", "SCENE_PT_eevee_light_probes",
              "EEVEE_WORLD_PT_volume", "EEVEE_WORLD_PT_mist", "EEVEE_WORLD_PT_settings"),
    "mesh": ("EEVEE_MATERIAL_PT_volume", "EEVEE_MATERIAL_PT_settings_surface",
             "EEVEE_MATERIAL_PT_displacement", "MATERIAL_PT_freestyle_line",
             "OBJECT_PT_shading"),
    "spot": ("DATA_PT_light", "DATA_PT_EEVEE_light_shadow", "DATA_PT_EEVEE_light_distance",
             "DATA_PT_EEVEE_light_influence"),
}


def drawn(name, ctx) -> bool:
    """Whether the Properties editor would draw panel ``name`` in ``ctx``: our engine in
    its COMPAT_ENGINES (where it has one) and its poll accepting the context."""
    panel = getattr(bpy.types, name)
    engines = getattr(panel, "COMPAT_ENGINES", None)
    if engines is not None and ctx.engine not in engines:
        return False
    poll = getattr(panel, "poll", None)
    return poll is None or bool(poll(ctx))


def test_blender_panels_an_artist_expects_show_for_the_engine(ext):
    bpy.context.scene.render.image_settings.media_type = 'VIDEO'   # Encoding's poll
    contexts = tab_contexts()
    for tab, names in SHOWN.items():
        for name in names:
            assert hasattr(bpy.types, name), name
            assert drawn(name, contexts[tab]), (tab, name)
            engines = getattr(getattr(bpy.types, name), "COMPAT_ENGINES", None)
            assert engines is None or ENGINE in engines, name


def test_eevee_freestyle_and_probe_panels_do_not(ext):
    contexts = tab_contexts()
    for tab, names in HIDDEN.items():
        for name in names:
            assert hasattr(bpy.types, name), name
            assert ENGINE not in getattr(bpy.types, name).COMPAT_ENGINES, name
            assert not drawn(name, contexts[tab]), (tab, name)


def test_the_panels_by_tab_with_the_engine_selected(ext):
    """Every Properties panel Blender would draw, listed per tab: each tab has Blender's
    own panels again, and every panel that lists BLENDER_RENDER / EEVEE either has our
    engine or is left out by a documented pattern (or its parent, or a shared set)."""
    builtin = ext.ui.builtin_panels
    contexts = tab_contexts()
    by_tab = {}
    for panel in builtin.compatible_panels():
        if getattr(panel, "bl_space_type", "") == 'PROPERTIES':
            by_tab.setdefault(getattr(panel, "bl_context", ""), []).append(panel.__name__)
    for tab in ("render", "output", "view_layer", "world", "data", "material", "object",
                "particle", "physics"):
        assert by_tab.get(tab), (tab, sorted(by_tab))
    for name in by_tab["view_layer"] + by_tab["output"]:
        assert ENGINE in getattr(bpy.types, name).COMPAT_ENGINES, name
    assert drawn("VIEWLAYER_PT_layer", contexts["scene"])
    compatible = {p.__name__ for p in builtin.compatible_panels()}
    for panel in builtin.panel_classes():
        engines = getattr(panel, "COMPAT_ENGINES", None)
        if isinstance(engines, set) and engines & builtin.SOURCE_ENGINES:
            name = panel.__name__
            ours = name in compatible or name.startswith("SYMPLECTIC")
            assert (ENGINE in engines) == ours, name


def test_every_exclusion_names_real_panels(ext):
    """The documented list stays honest: each pattern matches a panel of this Blender."""
    builtin = ext.ui.builtin_panels
    names = {p.__name__ for p in builtin.panel_classes()}
    for pattern, why in builtin.EXCLUDED.items():
        assert why
        assert any(fnmatchcase(n, pattern) for n in names), pattern


def test_the_passes_panel_lists_what_the_engine_writes(ext):
    engine = ext.operators.engine
    ctx = tab_contexts()["scene"]
    panel = bpy.types.SYMPLECTIC_VIEWLAYER_PT_passes
    assert panel.bl_context == "view_layer" and drawn(panel.__name__, ctx)
    assert not drawn(panel.__name__, PanelContext(**dict(ctx.__dict__, engine="CYCLES")))
    layer = ctx.view_layer
    for name, (toggle, *_rest) in engine.STANDARD_PASSES.items():
        assert hasattr(layer, toggle), toggle          # drawn from the view layer itself
    assert set(engine.STANDARD_PASSES) == {"Depth", "Normal", "IndexOB", "IndexMA"}
    assert engine.DIAGNOSTIC_PASSES == ("Steps", "Hamiltonian Error", "Termination")
    # what the panel's toggles switch is what the engine writes
    layer.use_pass_z = layer.use_pass_material_index = True
    ctx.scene.symplectic.diagnostics = True
    assert engine.enabled_passes(ctx.scene, layer) == [
        "Depth", "IndexMA", "Steps", "Hamiltonian Error", "Termination"]


def test_the_panels_draw_without_errors(ext):
    """Each of our new panels' draw() runs on a stand-in layout (a typo in a property
    name would be an error in Blender's window only)."""
    drawn_props = []

    class Layout:
        use_property_split = use_property_decorate = active = enabled = alert = False

        def __getattr__(self, name):
            return lambda *args, **kwargs: self

        def prop(self, data, name, **kwargs):
            assert name in data.bl_rna.properties.keys(), name
            drawn_props.append(name)
            return self

        def label(self, text="", icon='NONE', **kwargs):
            assert icon in icons, icon
            return self

    icons = bpy.types.UILayout.bl_rna.functions["label"].parameters["icon"].enum_items.keys()

    contexts = tab_contexts()
    contexts["scene"].scene.symplectic.last_render_warnings = "first\nsecond " + "x" * 100
    for name, tab in (("SYMPLECTIC_VIEWLAYER_PT_passes", "scene"),
                      ("SYMPLECTIC_OBJECT_PT_ray_visibility", "mesh"),
                      ("SYMPLECTIC_OBJECT_PT_ray_visibility", "spot"),
                      ("SYMPLECTIC_LIGHT_PT_settings", "area"),
                      ("SYMPLECTIC_RENDER_PT_last_render", "scene"),
                      ("SYMPLECTIC_RENDER_PT_performance_compositor", "scene")):
        panel = getattr(bpy.types, name)
        stand_in = type("Drawn", (), {"layout": Layout()})()
        for method in ("draw_header", "draw"):
            if hasattr(panel, method):
                getattr(panel, method)(stand_in, contexts[tab])
    for name in ("use_pass_z", "use_pass_normal", "use_pass_object_index",
                 "use_pass_material_index", "diagnostics", "visible_camera",
                 "visible_shadow", "visible_diffuse", "use_shadow", "spread",
                 "compositor_device", "compositor_denoise_device"):
        assert name in drawn_props, name


def test_after_unregister_no_panel_keeps_the_engine(ext):
    """Unregistering takes out exactly what registering added: a panel that listed the
    engine itself keeps it."""
    import addon_utils

    class ThirdPartyOwn(bpy.types.Panel):
        bl_idname = "THIRDPARTY_PT_own"
        bl_label = "Own"
        bl_space_type, bl_region_type, bl_context = 'PROPERTIES', 'WINDOW', "render"
        COMPAT_ENGINES = {"BLENDER_RENDER", ENGINE}

        def draw(self, context):
            pass
    addon_utils.disable(ext.module, default_set=True, handle_error=None)
    bpy.utils.register_class(ThirdPartyOwn)
    try:
        keeping = [ext.ui.builtin_panels.panel_id(p) for p in ext.ui.builtin_panels.panel_classes()
                   if ENGINE in (getattr(p, "COMPAT_ENGINES", None) or ())]
        assert keeping == ["THIRDPARTY_PT_own"], keeping
        addon_utils.enable(ext.module, default_set=True, handle_error=None)
        assert ENGINE in bpy.types.DATA_PT_lens.COMPAT_ENGINES
        addon_utils.disable(ext.module, default_set=True, handle_error=None)
        assert ENGINE in ThirdPartyOwn.COMPAT_ENGINES
        for panel in ext.ui.builtin_panels.panel_classes():
            engines = getattr(panel, "COMPAT_ENGINES", None) or ()
            assert ENGINE not in engines or panel is ThirdPartyOwn, panel.__name__
    finally:
        bpy.utils.unregister_class(ThirdPartyOwn)
        addon_utils.enable(ext.module, default_set=True, handle_error=None)
        ext.operators.engine.KEEP_BUFFERS = True
    assert ENGINE in bpy.types.RENDER_PT_stamp.COMPAT_ENGINES


# ------------------------------------------------------------ warnings, stats line

def floor_scene(width=16, height=12):
    """A grey floor seen from above, rendered by the engine with straight rays."""
    scene = bpy.context.scene
    scene.render.engine = ENGINE
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    bpy.ops.mesh.primitive_plane_add(size=2.0)
    cam = bpy.data.objects.new("Cam", bpy.data.cameras.new("Cam"))
    scene.collection.objects.link(cam)
    cam.location = (0.0, 0.0, 4.0)
    scene.camera = cam
    scene.world = bpy.data.worlds.new("Sky")
    scene.symplectic.phenomenon = 'NONE'
    return scene


def test_a_warning_is_counted_in_the_report_and_listed_in_last_render(ext, monkeypatch):
    stats = []
    monkeypatch.setattr(ext.operators.engine.SymplecticRenderEngine, "show_stats",
                        lambda self, text: stats.append(text))
    scene = floor_scene()
    scene.render.use_motion_blur = True
    last = f12(ext)
    reports = [text for level, text in last["reports"] if level == 'WARNING']
    assert any(t.startswith("Motion blur is not supported") for t in reports), reports
    # the count is the last report (what the status bar keeps) and in the stats line
    assert last["reports"][-1] == ('WARNING', "1 warning: see Render Properties > Last Render")
    assert stats[-1].endswith("slices; 1 warning"), stats
    lines = ext.ui.render_properties.warning_lines(scene)
    assert len(lines) == 1 and lines[0].startswith("Motion blur is not supported")
    assert drawn("SYMPLECTIC_RENDER_PT_last_render", PanelContext(engine=ENGINE, scene=scene))
    # multi-view is a second one
    scene.render.use_multiview = True
    last = f12(ext)
    assert last["reports"][-1][1].startswith("2 warnings:"), last["reports"]
    assert len(ext.ui.render_properties.warning_lines(scene)) == 2
    # a render without warnings clears the list and says nothing of warnings
    scene.render.use_motion_blur = scene.render.use_multiview = False
    last = f12(ext)
    assert scene.symplectic.last_render_warnings == ""
    assert not any("warning" in t for _l, t in last["reports"]), last["reports"]


def test_a_refused_render_clears_the_last_warnings(ext):
    scene = floor_scene()
    scene.symplectic.last_render_warnings = "from before"
    scene.symplectic.phenomenon = 'BLACK_HOLE'
    scene.symplectic.bh_form = 'KERR_SCHILD'
    scene.symplectic.bh_radius = 5.0             # the camera (4 from it) is inside the horizon
    with pytest.raises(RuntimeError, match="horizon"):
        bpy.ops.render.render()
    assert scene.symplectic.last_render_warnings == ""


def test_multi_view_is_named_in_a_warning(ext):
    scene = floor_scene()
    scene.render.use_multiview = True     # Blender calls render() once: the first view
    last = f12(ext)
    assert any("multi-view" in w and "only the first view" in w
               for w in last["warnings"]), last["warnings"]


def test_freestyle_on_in_a_file_is_named_in_a_warning(ext):
    """Its panels are left out (not supported); Blender would still run it after the
    render (with EEVEE, along straight rays), so a file that has it on is told."""
    scene = floor_scene()
    assert not ext.pipeline.build.engine_warnings(scene, scene.camera)
    scene.render.use_freestyle = True
    warnings = ext.pipeline.build.engine_warnings(scene, scene.camera)
    assert len(warnings) == 1 and warnings[0].startswith("Freestyle is not supported")


def stats_lines(ext, monkeypatch, seconds_per_look):
    """The stats lines of a 64-slice background render whose clock advances
    ``seconds_per_look`` each time the throttle reads it."""
    engine = ext.operators.engine
    ticks = itertools.count()
    monkeypatch.setattr(engine, "clock", lambda: next(ticks) * seconds_per_look)
    monkeypatch.setattr(ext.pipeline.job, "SLICE_RAYS", 64)       # one row per slice
    lines = []
    monkeypatch.setattr(engine.SymplecticRenderEngine, "show_stats",
                        lambda self, text: lines.append(text))
    scene = floor_scene(64, 64)
    scene.render.threads_mode, scene.render.threads = 'FIXED', 1
    last = f12(ext)
    assert last["stats"]["slices_total"] == 64
    return lines


def test_the_background_stats_line_is_throttled(ext, monkeypatch):
    assert bpy.app.background
    lines = stats_lines(ext, monkeypatch, 0.01)    # 64 slices in 0.64 s: 0, .25, .5, end
    assert 2 <= len(lines) <= 5, lines
    assert lines[0].startswith("Symplectic: ") and lines[-1] == "Symplectic: 64/64 slices"


def test_slow_slices_each_get_their_stats_line(ext, monkeypatch):
    lines = stats_lines(ext, monkeypatch, 1.0)      # a second per slice: every one shown
    assert len(lines) == 64 and lines[-1] == "Symplectic: 64/64 slices"


def test_throttle_keeps_the_first_and_final_message():
    from symplectic_raytracing.pipeline.report import Throttle, warning_count
    now = [0.0]
    throttle = Throttle(0.25, lambda: now[0])
    seen = []
    for k in range(10):
        now[0] = k * 0.1
        seen.append(throttle.due(final=k == 9))
    assert seen == [True, False, False, True, False, False, True, False, False, True]
    assert warning_count(1) == "1 warning" and warning_count(3) == "3 warnings"


def test_a_render_threads_warnings_are_written_by_the_main_thread(monkeypatch):
    """With a window, F12's render() runs in a thread of its own: the Last Render text
    is queued for the main thread's timer (which draws the panel), not written there."""
    import sys
    import threading
    import types
    from symplectic_raytracing.bridge import world_bake
    monkeypatch.setitem(sys.modules, "bpy", types.SimpleNamespace(
        app=types.SimpleNamespace(background=False)))      # as in Blender's window
    seen = []
    worker = threading.Thread(target=world_bake.call_on_main_thread_soon,
                              args=(lambda: seen.append(threading.current_thread()),))
    worker.start()
    worker.join()                         # it did not wait for the main thread ...
    assert seen == []
    world_bake._run_queued()              # ... whose timer runs it (no window in tests)
    assert seen == [threading.main_thread()]
    world_bake.call_on_main_thread_soon(lambda: seen.append("now"))   # the main thread
    assert seen[-1] == "now"
