"""The Rendered viewport of the "Symplectic" engine: progressive, never blocking.

Blender calls the engine's ``view_update`` when the scene changes and ``view_draw`` on
every redraw of a 3D View in Rendered shading. A :class:`ViewportSession` traces the
view (its own matrices: :class:`core.render.view_camera.ViewCamera`, the same
pipeline as F12) in passes: a coarse image first (one ray per 8 x 8 pixels), then 4 x 4,
2 x 2, every pixel, and last the scene's Samples per pixel, each pass on the worker
processes while Blender keeps drawing (``view_draw`` only collects finished slices and
asks for another redraw). A change of the view or of the scene restarts from the
coarse pass; the last finished image stays on screen meanwhile. An error (a camera
inside the horizon) is shown in the viewport's text and nothing is traced.
"""
from __future__ import annotations

import time
import weakref

import numpy as np

from ..core.render.records import Frame
from ..core.render.view_camera import ViewCamera
from ..pipeline.build import RaySource, RenderError, build_job, clip_start_of
from ..pipeline.job import RenderJob
from ..pipeline.parallel import ParallelRun
from ..pipeline.report import describe


def frame_box(view) -> tuple:
    """The pixels a viewport job covers: all of its raster."""
    return (0, 0, view.width, view.height)

#: the live sessions (one per 3D View in Rendered shading), for scripts that wait on them
SESSIONS = weakref.WeakSet()

#: the passes, as pixels per traced ray along each side (0: every pixel at the scene's
#: Samples); the first is the image shown within the first second
PASSES = (8, 4, 2, 1, 0)


def pass_size(width: int, height: int, block: int) -> tuple:
    """The traced raster of a pass over a ``width x height`` region."""
    if block <= 1:
        return width, height
    return max(1, -(-width // block)), max(1, -(-height // block))


def upscale(image: np.ndarray, width: int, height: int) -> np.ndarray:
    """``image`` (h, w, 4) shown over ``width x height`` pixels (nearest: a coarse pass
    looks coarse, never blurred into something it did not trace)."""
    h, w = image.shape[:2]
    if (w, h) == (width, height):
        return image
    rows = np.minimum(np.arange(height) * h // height, h - 1)
    cols = np.minimum(np.arange(width) * w // width, w - 1)
    return image[rows][:, cols]


class ViewportSession:
    """What one 3D View's Rendered shading has traced and is tracing.

    ``start(scene, depsgraph, region_data, width, height)`` begins the passes for that
    view (cancelling what runs); ``poll()`` collects finished slices and moves to the
    next pass, returning True while work remains (the caller asks for a redraw);
    ``image`` is the latest (height, width, 4) linear RGBA to draw, ``message`` the
    viewport's text (progress or an error)."""

    def __init__(self):
        self.key = None
        self.image = None
        self.message = ""
        self.warnings = []
        self._run = None
        self._job = None
        self._pass = None
        self._request = None
        self._base = None          # the first pass's job: its scene and plan are reused
        self.started = None        # when the current view's passes began (perf_counter)
        self.first_image_seconds = None   # how long its first image took
        self.done = False          # every pass of the current view finished
        SESSIONS.add(self)

    def needs_restart(self, key) -> bool:
        return key != self.key

    def start(self, scene, depsgraph, region_data, width, height, key=None,
              scene_changed=True) -> None:
        """Trace the view anew; the scene is exported again only when it changed (a
        view that moves reuses the exported scene, its Embree BVH and the plan)."""
        self.cancel()
        self.key = key
        self.started, self.first_image_seconds, self.done = time.perf_counter(), None, False
        if scene_changed:
            self._base = None
        self._request = (scene, depsgraph, region_data, int(width), int(height))
        self._pass = -1
        self._next_pass()

    def _frame_job(self, view):
        """The job of ``view``: the base job's field, scene and light transport, this
        view's rays (the camera must be a valid observer there: one line if not)."""
        scene, depsgraph = self._request[:2]
        if self._base is None:
            self._base, self.warnings = build_job(scene, depsgraph, engine=True, view=view)
            return self._base
        base = self._base
        rays = RaySource(view, (0, 0, view.width, view.height), view.samples,
                         base.frame.seed)
        base.field.check_observer(rays.probe_origins())
        tracing = base.tracing
        if "pixel_angle" in tracing.options:          # chords sized for this raster
            tracing = tracing.with_options(pixel_angle=view.pixel_angle())
        frame = Frame(rays, view.width, view.height, samples=view.samples,
                      seed=base.frame.seed, pixel_angle=view.pixel_angle(),
                      clip_end=view.clip_end, clip_start=clip_start_of(view),
                      eye=np.asarray(view.location, float),
                      transparent=base.frame.transparent)
        job = RenderJob(tracing, base.scene, frame, base.transport)
        job.settings, job.workers, job.box = base.settings, base.workers, frame_box(view)
        return job

    def _next_pass(self) -> bool:
        """Start the next pass; False when every pass is done (or one failed)."""
        scene, _depsgraph, region_data, width, height = self._request
        while True:
            self._pass += 1
            if self._pass >= len(PASSES):
                self._run, self._job = None, None
                return False
            block = PASSES[self._pass]
            samples = 1 if block else max(1, int(scene.symplectic.samples))
            if block == 0 and samples == 1:
                continue                    # the 1 x 1 pass already traced that
            break
        w, h = pass_size(width, height, block)
        view = ViewCamera.from_region(region_data, w, h)
        view.samples = samples
        try:
            job = self._frame_job(view)
        except (RenderError, ValueError) as exc:
            self.message = "Symplectic: " + str(exc)
            self._run, self._job = None, None
            return False
        self._job = job
        self._run = ParallelRun(job, job.workers, keep_caller_free=True).start()
        self.message = "Symplectic: pass {} of {}".format(self._pass + 1, len(PASSES))
        return True

    def poll(self) -> bool:
        """Collect finished slices; show a finished pass; start the next. True while
        tracing goes on."""
        if self._run is None:
            return False
        try:
            more = self._run.poll()
        except Exception as exc:            # a worker died or the numerics failed
            self.cancel()
            self.message = "Symplectic: viewport render failed: " + describe(exc)
            return False
        if more:
            return True
        job, (width, height) = self._job, self._request[3:]
        self.image = upscale(job.image(), width, height)
        if self.first_image_seconds is None:
            self.first_image_seconds = time.perf_counter() - self.started
        if not self._next_pass():
            self.done = self._run is None and self._pass >= len(PASSES)
            if self._run is None and not self.message.startswith("Symplectic: viewport"):
                self.message = "" if not self.warnings else "Symplectic: {} warning{}".format(
                    len(self.warnings), "" if len(self.warnings) == 1 else "s")
            return False
        return True

    def cancel(self) -> None:
        if self._run is not None:
            self._run.cancel()
        self._run, self._job = None, None
