"""The "Symplectic" render engine: F12, animations, passes, the Render Result.

A ``bpy.types.RenderEngine`` that renders the scene's active camera with curved rays,
as Cycles would be used: F12 / Ctrl F12 / ``blender -b file.blend -f N`` or ``-a``
write the Output properties' format and path, Blender applies the scene's colour
management to the linear scene-referred values handed to it, tiles (whole rows) appear
as they finish, ESC stops, and the passes (Depth, Normal, object and material index,
and the diagnostics Steps / Hamiltonian Error / Termination) go to the compositor.

The work is the same ``RenderJob`` as the sidebar's Render button, traced on every core
(``ParallelRun``); this class only hands settings in and pixels out. The Rendered
viewport (``view_update`` / ``view_draw``) is ``operators.viewport``'s progressive
session over the same pipeline.
"""
from __future__ import annotations

import time

import bpy
import numpy as np

from ..bridge import world_bake
from ..pipeline.parallel import ParallelRun, WorkerLost
from ..pipeline.report import (UNFINISHED_HINT, Throttle, describe, progress_text,
                               report_level, summary, warning_count, warnings_line)
from ..pipeline.build import RenderError, build_job
from . import running
from .viewport import ViewportSession

#: pass -> (view-layer toggle, channels, channel ids, type): Blender's standard passes
STANDARD_PASSES = {
    "Depth": ("use_pass_z", 1, "Z", 'VALUE'),
    "Normal": ("use_pass_normal", 3, "XYZ", 'VECTOR'),
    "IndexOB": ("use_pass_object_index", 1, "X", 'VALUE'),
    "IndexMA": ("use_pass_material_index", 1, "X", 'VALUE'),
}
#: the engine's own passes, on when Output > Diagnostics is on
DIAGNOSTIC_PASSES = ("Steps", "Hamiltonian Error", "Termination")
#: the denoiser's guides, on with Denoising Data (Cycles' names): pass -> (ids, type)
DENOISING_PASSES = {"Denoising Normal": ("XYZ", 'VECTOR'), "Denoising Albedo": ("RGB", 'COLOR')}

#: what the last render did, for scripts and tests (Blender reports an exception inside
#: render() only on the console and still returns FINISHED): ok, frame, stats, summary,
#: warnings, error, reports ((level, text) as reported); with KEEP_BUFFERS also the
#: pixels handed to Blender ("rgba", "passes", "box": the job's (x0, y0, x1, y1) in the
#: frame)
LAST_RENDER = {}
KEEP_BUFFERS = False

#: seconds between stats lines in the background (``blender -b`` prints each one)
BACKGROUND_STATS_INTERVAL = 0.25
#: the clock the stats throttle reads (a test injects its own)
clock = time.monotonic


def enabled_passes(scene, view_layer) -> list:
    names = [name for name, (toggle, *_rest) in STANDARD_PASSES.items()
             if getattr(view_layer, toggle, False)]
    if scene.symplectic.diagnostics:
        names += list(DIAGNOSTIC_PASSES)
    if scene.symplectic.denoising_store_passes:
        names += list(DENOISING_PASSES)
    return names


def render_result_channels(scene, view_layer=None) -> int:
    """Float channels of Blender's Render Result per pixel for a render of ``scene``:
    Combined (RGBA) and each enabled pass, for every view layer rendered (the active
    ``view_layer`` alone with Render Single Layer) and every view (stereoscopy), all of
    them held at once until the render ends; for the memory check."""
    render = scene.render
    layers = [layer for layer in scene.view_layers if layer.use]
    if getattr(render, "use_single_layer", False) and view_layer is not None:
        layers = [view_layer]
    channels = 0
    for layer in layers or [view_layer or scene.view_layers[0]]:
        channels += 4
        for name in enabled_passes(scene, layer):
            if name in STANDARD_PASSES:
                channels += STANDARD_PASSES[name][1]
            elif name in DENOISING_PASSES:
                channels += 3
            else:
                channels += 1
    views = 1
    if getattr(render, "use_multiview", False):
        views = (2 if render.views_format == 'STEREO_3D'
                 else max(1, sum(1 for v in render.views if v.use)))
    return channels * views


class SymplecticRenderEngine(bpy.types.RenderEngine):
    """Curved light: black holes, mirages and heat shimmer"""
    bl_idname = "SYMPLECTIC"
    bl_label = "Symplectic"
    bl_use_preview = False            # material previews stay with EEVEE
    bl_use_postprocess = True         # compositor and sequencer after the render
    bl_use_eevee_viewport = True      # Material Preview shading in the viewport uses EEVEE
    bl_use_shading_nodes_custom = False   # materials are edited with Blender's own nodes

    def update_render_passes(self, scene=None, renderlayer=None):
        self.register_pass(scene, renderlayer, "Combined", 4, "RGBA", 'COLOR')
        for name in enabled_passes(scene, renderlayer):
            if name in STANDARD_PASSES:
                _toggle, channels, ids, kind = STANDARD_PASSES[name]
                self.register_pass(scene, renderlayer, name, channels, ids, kind)
            elif name in DENOISING_PASSES:
                ids, kind = DENOISING_PASSES[name]
                self.register_pass(scene, renderlayer, name, 3, ids, kind)
            else:
                self.register_pass(scene, renderlayer, name, 1, "X", 'VALUE')

    def render(self, depsgraph):
        scene = depsgraph.scene
        LAST_RENDER.clear()
        LAST_RENDER.update(frame=scene.frame_current, ok=False, reports=[])
        if running.sidebar_running():    # a second pool beside the sidebar's: refused
            LAST_RENDER["error"] = running.SIDEBAR_BUSY
            self._report('ERROR', running.SIDEBAR_BUSY)
            self.error_set(running.SIDEBAR_BUSY)
            return
        running.F12.add(id(self))
        try:
            self._render(depsgraph, scene)
        finally:
            running.F12.discard(id(self))

    def _render(self, depsgraph, scene):
        """render()'s work, while this render counts as running (``running.F12``)."""
        show_warnings(scene, [])
        try:
            job, warnings = build_job(
                scene, depsgraph, engine=True,
                set_time=lambda f, sub: self.frame_set(f, subframe=sub),
                result_channels=render_result_channels(scene, depsgraph.view_layer))
        except RenderError as exc:
            LAST_RENDER["error"] = str(exc)
            self._report('ERROR', str(exc))
            self.error_set(str(exc))
            return
        for warning in warnings:
            self._report('WARNING', warning)
        LAST_RENDER["warnings"] = list(warnings)
        show_warnings(scene, warnings)
        view_layer = depsgraph.view_layer
        passes = ["Combined"] + enabled_passes(scene, view_layer)
        run = ParallelRun(job, job.workers)
        written = set()
        cancelled = False
        stats_note = "; " + warning_count(len(warnings)) if warnings else ""
        stats_due = Throttle(BACKGROUND_STATS_INTERVAL if bpy.app.background else 0.0, clock)
        try:
            run.start()
            while True:
                more = run.poll()
                self._write_tiles(job, view_layer.name, passes, written)
                self.update_progress(job.done / max(job.total, 1))
                if stats_due.due(final=not more):
                    self.show_stats(progress_text(job) + stats_note)
                if not more:
                    break
                if self.test_break():
                    run.cancel()              # keeps the slices that had finished ...
                    self._write_tiles(job, view_layer.name, passes, written)   # ... shown
                    cancelled = True
                    break
                time.sleep(0.02)
        except Exception as exc:          # a numerics bug: report it, keep what was traced
            run.cancel()
            if isinstance(exc, WorkerLost):   # a worker died: the slices that came are shown
                self._write_tiles(job, view_layer.name, passes, written)
            LAST_RENDER["error"] = "Render failed: {}".format(describe(exc))
            self._report('ERROR', LAST_RENDER["error"])
            self.error_set(LAST_RENDER["error"])
            return
        if not cancelled:
            late = job.finish()                   # the denoiser, when asked
            for warning in late:
                self._report('WARNING', warning)
            if late:
                warnings = list(warnings) + late
                LAST_RENDER["warnings"] = list(warnings)
                show_warnings(scene, warnings)
            if job.denoised:                      # the denoised image replaces the tiles
                written.clear()
                self._write_tiles(job, view_layer.name, passes, written)
        stats = job.stats()
        LAST_RENDER.update(ok=not cancelled and stats["complete"], stats=stats,
                           summary=summary(stats))
        if KEEP_BUFFERS:
            LAST_RENDER.update(rgba=job.image(), box=job.box, passes={
                name: buf.reshape(job.height, job.width, -1)
                for name, buf in job.pass_buffers.items()})
        level = report_level(stats)
        if level != 'INFO':
            self._report('WARNING', UNFINISHED_HINT)
        self._report('WARNING' if level == 'INFO' and not LAST_RENDER["ok"] else level,
                     summary(stats))
        if warnings:                   # last: the line the status bar keeps showing
            self._report('WARNING', warnings_line(len(warnings)))

    # ------------------------------------------------------------ Rendered viewport
    def view_update(self, context, depsgraph):
        """The scene changed (or the viewport opened): the next draw traces it anew,
        exporting the scene again (a moving view alone reuses the export)."""
        self._viewport_scene_changed = True

    def view_draw(self, context, depsgraph):
        """Draw the viewport's latest image; start, advance or restart its passes
        (``operators.viewport``); never waits for tracing."""
        import gpu
        from gpu_extras.presets import draw_texture_2d
        session = getattr(self, "_viewport", None)
        if session is None:
            session = self._viewport = ViewportSession()
        region, view = context.region, context.region_data
        width, height = region.width, region.height
        key = (width, height, tuple(tuple(row) for row in view.view_matrix),
               tuple(tuple(row) for row in view.window_matrix))
        changed = getattr(self, "_viewport_scene_changed", True)
        if changed or session.needs_restart(key):
            session.start(depsgraph.scene, depsgraph, view, width, height, key=key,
                          scene_changed=changed)
            self._viewport_scene_changed = False
        busy = session.poll()
        image = session.image
        if image is not None and image.shape[:2] == (height, width):
            if getattr(self, "_viewport_shown", None) is not image:
                data = np.ascontiguousarray(image, np.float32).ravel()
                self._viewport_texture = gpu.types.GPUTexture(
                    (width, height), format='RGBA16F',
                    data=gpu.types.Buffer('FLOAT', len(data), data))
                self._viewport_shown = image
            gpu.state.blend_set('ALPHA_PREMULT')
            self.bind_display_space_shader(depsgraph.scene)
            draw_texture_2d(self._viewport_texture, (0, 0), width, height)
            self.unbind_display_space_shader()
            gpu.state.blend_set('NONE')
        self.update_stats("", session.message)
        if busy:
            self.tag_redraw()

    def __del__(self):
        session = getattr(self, "_viewport", None)
        if session is not None:
            session.cancel()

    def show_stats(self, text):
        """The stats line (Blender's header; a console line in the background)."""
        self.update_stats("", text)

    def _report(self, level, text):
        """Report ``text`` to Blender (status bar, Info editor) and keep it in LAST_RENDER."""
        LAST_RENDER.setdefault("reports", []).append((level, text))
        self.report({level}, text)

    def _write_tiles(self, job, layer, passes, written):
        """Hand every newly stored slice to Blender as the rectangle it covers (whole rows
        of the job's box, or a segment of one row when a row's rays exceed a slice); with
        a border the Render Result is the border itself, so tiles sit relative to it."""
        w = job.width
        for k in range(job.total):
            if k in written or not job.stored[k]:
                continue
            p0, p1 = job.bounds[k]
            if p0 % w == 0 and (p1 % w == 0 or p1 == job.width * job.height):
                x0, y0, tw, th = 0, p0 // w, w, (p1 - p0 + w - 1) // w
                q0, q1 = p0, min(p0 + tw * th, job.width * job.height)
            else:                              # a segment of row p0 // w
                x0, y0, tw, th = p0 % w, p0 // w, p1 - p0, 1
                q0, q1 = p0, p1
            result = self.begin_result(x0, y0, tw, th, layer=layer)
            target = result.layers[0].passes
            target["Combined"].rect.foreach_set(job.rgba[q0:q1].ravel())
            for name in passes[1:]:
                p = target.get(name)
                if p is not None:
                    p.rect.foreach_set(job.pass_buffers[name][q0:q1].ravel())
            self.end_result(result)
            written.add(k)


def show_warnings(scene, warnings) -> None:
    """Keep ``warnings`` on the scene (``scene.symplectic.last_render_warnings``, one a
    line) for Render Properties > Last Render: written by Blender's main thread, which
    draws it, the scene looked up by name then (F12 renders in a thread of its own)."""
    name = getattr(scene, "original", scene).name
    text = "\n".join(warnings)

    def write():
        original = bpy.data.scenes.get(name)
        props = getattr(original, "symplectic", None)
        if props is not None and props.last_render_warnings != text:
            props.last_render_warnings = text
    world_bake.call_on_main_thread_soon(write)


def register():
    bpy.utils.register_class(SymplecticRenderEngine)
    world_bake.register_main_thread_runner()     # F12's world bake writes from there


def unregister():
    world_bake.unregister_main_thread_runner()
    bpy.utils.unregister_class(SymplecticRenderEngine)
