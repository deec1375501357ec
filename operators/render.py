"""``symplectic.render``: render the scene camera's view with curved rays into an image.

The operator only gathers settings, calls core/bridge and writes the result. The work
is a ``job.RenderJob``: slices of whole pixels (numpy, core and bridge are imported only
when a render starts). In the UI a timer-driven modal operator only collects the slices
worker processes trace (always at least one process, even for one slice or Threads 1,
so the window never waits for a slice; progress bar, header "Symplectic: 4/23 slices",
ESC cancels and keeps the partial image); in background mode, or when called from a
script (``bpy.ops.symplectic.render()`` runs ``execute``), the caller waits, and one
worker traces in its place.
Everything that can be checked is checked before any work starts: on an error the
operator reports it and returns ``{'CANCELLED'}`` without touching the file.
"""
from __future__ import annotations

import threading

import bpy

from ..bridge import image as bridge_image
from ..pipeline.build import RenderError, build_job, diagnostic_image_name
from ..pipeline.parallel import ParallelRun
from ..pipeline.report import UNFINISHED_HINT, describe, progress_text, report_level, summary
from . import running


def prepare_job(context, slice_rays=None):
    """Check everything, then build the ``RenderJob`` of the sidebar render (into the
    named Image); return it and warnings. Raises RenderError (with the message for the
    user) and then has changed nothing."""
    return build_job(context.scene, context.evaluated_depsgraph_get(), slice_rays=slice_rays)


def write_result(context, job):
    """Write the (possibly partial) image and the statistics, pack them into the .blend
    (they survive save and reopen); show the image when there is a UI."""
    try:
        image = bridge_image.write_image(job.settings["image_name"], job.image())
    except ValueError:
        # a user's image took the name while rendering: never overwrite it, never lose
        # the render: a new image next to it (Blender adds .001), named in a warning
        image = bridge_image.write_image(job.settings["image_name"], job.image(),
                                         overwrite_policy=bridge_image.NEW)
        job.warnings_after = ["An image of yours is now called '{}': the render went to "
                              "'{}' instead".format(job.settings["image_name"], image.name)]
    stats = job.stats()
    for key in [k for k in image.keys()            # statistics of an earlier render
                if k.startswith("symplectic_") and k != "symplectic_render"]:
        del image[key]
    for key, value in stats.items():
        image["symplectic_" + key] = value
    image["symplectic_phenomenon"] = job.settings["phenomenon"]
    image["symplectic_method"] = job.trace_options.get("method", "orbital_plane")
    for kind, pixels in job.diagnostic_images().items():
        diag = bridge_image.write_image(diagnostic_image_name(job.settings["image_name"], kind),
                                        pixels)
        diag["symplectic_diagnostic"] = kind
        image["symplectic_diagnostics_" + kind] = diag.name
        bridge_image.persist(diag)
    bridge_image.persist(image)
    if not bpy.app.background:
        bridge_image.show_in_image_editor(image, context)
    return image, stats


#: modal renders in progress (one at a time: a second is refused, not run over the first;
#: the engine's F12 refuses too while one runs): ``running.SIDEBAR`` itself
_RUNNING = running.SIDEBAR


class SYMPLECTIC_OT_render(bpy.types.Operator):
    """Render the active camera's view with curved rays into an image"""
    bl_idname = "symplectic.render"
    bl_label = "Render"
    bl_options = {'REGISTER'}

    _job = None
    _run = None
    _timer = None
    _area = None
    _denoiser = None          # the thread that denoises the finished image (modal only)
    _denoise_warnings = ()

    @classmethod
    def poll(cls, context):
        return context.scene is not None and hasattr(context.scene, "symplectic")

    def _prepare(self, context):
        if _RUNNING:
            self.report({'ERROR'}, "A Symplectic render is already running: wait for it or "
                        "press Esc to stop it")
            return None
        if running.f12_running():        # its pool and buffers beside ours: twice the memory
            self.report({'ERROR'}, running.F12_BUSY)
            return None
        try:
            job, warnings = prepare_job(context)
        except RenderError as exc:
            self.report({'ERROR'}, str(exc))
            return None
        for warning in warnings:
            self.report({'WARNING'}, warning)
        return job

    def _finish(self, context, job, warnings=None):
        for warning in job.finish() if warnings is None else warnings:   # the denoiser
            self.report({'WARNING'}, warning)
        _image, stats = write_result(context, job)
        for warning in getattr(job, "warnings_after", ()):
            self.report({'WARNING'}, warning)
        level = report_level(stats)
        if level != 'INFO':
            self.report({'WARNING'}, UNFINISHED_HINT)
        if level == 'INFO' and not stats["complete"]:
            level = 'WARNING'
        self.report({level}, summary(stats))

    # Synchronous: scripts, background mode.
    def execute(self, context):
        job = self._prepare(context)
        if job is None:
            return {'CANCELLED'}
        run = ParallelRun(job, job.workers)
        try:
            run.start().wait()
        except Exception as exc:   # a bug in the numerics: report it; the previous image stays
            run.cancel()
            self.report({'ERROR'}, "Render failed (the previous image is kept): {}".format(
                describe(exc)))
            return {'CANCELLED'}
        self._finish(context, job)
        return {'FINISHED'}

    # Interactive: workers trace, the timer only collects finished slices (the UI stays
    # responsive; ESC terminates the workers at once).
    def invoke(self, context, event):
        if bpy.app.background or context.window is None:
            return self.execute(context)
        job = self._prepare(context)
        if job is None:
            return {'CANCELLED'}
        self._job = job
        try:
            # a worker process even for one slice or Threads 1: the window stays free
            self._run = ParallelRun(job, job.workers, keep_caller_free=True).start()
        except Exception as exc:       # e.g. the fork failed: one line, nothing changed
            self.report({'ERROR'}, "Render failed (the previous image is kept): {}".format(
                describe(exc)))
            return {'CANCELLED'}
        _RUNNING.add(id(self))
        wm = context.window_manager
        wm.progress_begin(0, job.total)
        self._area = context.area
        self._header("Symplectic: 0/{} slices".format(job.total))
        self._timer = wm.event_timer_add(0.1, window=context.window)
        wm.modal_handler_add(self)
        return {'RUNNING_MODAL'}

    def _header(self, text):
        if self._area is not None:
            try:
                self._area.header_text_set(text)
            except ReferenceError:   # the area was closed meanwhile
                self._area = None

    def _end(self, context):
        _RUNNING.discard(id(self))
        wm = context.window_manager
        if self._timer is not None:
            wm.event_timer_remove(self._timer)
            self._timer = None
        wm.progress_end()
        self._header(None)

    def _denoise(self, job):
        """The denoiser on its own thread: OIDN takes seconds at 1080p and must not
        freeze the window (it releases the GIL while it runs)."""
        self._denoise_warnings = job.finish()

    def modal(self, context, event):
        job = self._job
        if event.type == 'ESC' and event.value == 'PRESS':
            self._run.cancel()
            self._end(context)
            stopped = (["Denoise stopped (Esc): the image is not denoised"]
                       if self._denoiser is not None and self._denoiser.is_alive() else [])
            self._finish(context, job, warnings=stopped)
            return {'CANCELLED'}
        if event.type != 'TIMER':
            return {'PASS_THROUGH'}
        if self._denoiser is not None:
            if self._denoiser.is_alive():
                return {'RUNNING_MODAL'}
            self._end(context)
            self._finish(context, job, warnings=list(self._denoise_warnings))
            return {'FINISHED'}
        try:
            more = self._run.poll()
        except Exception as exc:
            self._run.cancel()
            self._end(context)
            self.report({'ERROR'}, "Render failed (the previous image is kept): {}".format(
                describe(exc)))
            return {'CANCELLED'}
        context.window_manager.progress_update(job.done)
        self._header(progress_text(job))
        if more:
            return {'RUNNING_MODAL'}
        if job.frame.denoise is not None and job.finished:
            self._header("Symplectic: denoising")
            self._denoiser = threading.Thread(target=self._denoise, args=(job,),
                                              name="symplectic-denoise", daemon=True)
            self._denoiser.start()
            return {'RUNNING_MODAL'}
        self._end(context)
        self._finish(context, job)
        return {'FINISHED'}

    def cancel(self, context):   # window closed / file loaded while running
        if self._run is not None:
            self._run.cancel()
        self._end(context)


classes = (SYMPLECTIC_OT_render,)

# registers in order, unregisters in reverse
register, unregister = bpy.utils.register_classes_factory(classes)
