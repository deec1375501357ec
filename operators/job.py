"""One render as a list of slices of whole pixels, traced one at a time (no bpy).

The operator builds a :class:`RenderJob` from the scene and calls :meth:`RenderJob.step`
until it returns False (synchronously, or once per timer tick in the modal UI, which is
how it shows progress and lets ESC stop it). Untraced pixels stay transparent black, so
the image of a cancelled job is valid.
"""
from __future__ import annotations

import time

import numpy as np

from .. import core

#: Rays traced per slice (rounded down to whole pixels).
SLICE_RAYS = 8192 * 4


class RenderJob:
    """The primary rays of an image and their accumulated colours.

    ``origins``/``directions`` are ordered ``(j*W + i)*S + s`` (sample ``s`` of pixel
    column ``i``, row ``j`` from the bottom), as ``core.camera.CameraModel.rays`` gives
    them; ``trace_options`` are ``core.trace`` keyword arguments (method, step,
    max_steps); ``intersect`` follows the ``core.intersect`` protocol.
    """

    def __init__(self, field, origins, directions, width, height, samples, trace_options,
                 intersect, shading_scene, diagnostics=False, slice_rays=None, trace=None):
        self.field = field
        self.origins = np.asarray(origins, float)
        self.directions = np.asarray(directions, float)
        self.width, self.height, self.samples = int(width), int(height), int(samples)
        pixels = self.width * self.height
        if len(self.origins) != pixels * self.samples:
            raise ValueError("expected {} rays for {}x{} pixels x {} samples, got {}".format(
                pixels * self.samples, width, height, samples, len(self.origins)))
        self.trace_options = dict(trace_options)
        self.trace = core.trace if trace is None else trace     # the tracer the plan chose
        self.intersect = intersect
        self.shading_scene = shading_scene
        per_slice = max(1, (SLICE_RAYS if slice_rays is None else slice_rays) // self.samples)
        self.bounds = [(p, min(p + per_slice, pixels)) for p in range(0, pixels, per_slice)]
        self.done = 0                                        # slices traced
        self.rgba = np.zeros((pixels, 4), np.float32)        # untraced: transparent black
        self.steps = 0
        self.status_counts = np.zeros(8, np.int64)
        self.max_h_error = 0.0
        self.seconds = 0.0
        self.diagnostics = bool(diagnostics)
        if self.diagnostics:   # per-ray records for core.diagnostics (the error maps)
            n = pixels * self.samples
            self.ray_steps = np.zeros(n, np.int32)
            self.ray_status = np.zeros(n, np.uint8)      # RUNNING = not traced (yet)
            self.ray_h_error = np.zeros(n, np.float64)

    @property
    def total(self) -> int:
        return len(self.bounds)

    @property
    def finished(self) -> bool:
        return self.done >= self.total

    def step(self) -> bool:
        """Trace and shade the next slice; return True while slices remain."""
        if self.finished:
            return False
        start = time.perf_counter()
        p0, p1 = self.bounds[self.done]
        s = self.samples
        rays = slice(p0 * s, p1 * s)
        result = self.trace(self.field, self.origins[rays], self.directions[rays],
                            intersect=self.intersect, **self.trace_options)
        colour = core.shading.shade(result, self.shading_scene, self.intersect)
        self.rgba[p0:p1] = np.asarray(colour, np.float32).reshape(p1 - p0, s, 4).mean(axis=1)
        steps = np.asarray(result.steps)
        self.steps += int(steps.sum())
        self.status_counts += np.bincount(np.asarray(result.status, np.int64), minlength=8)[:8]
        h_error = np.asarray(result.hamiltonian_error, float)
        finite = h_error[np.isfinite(h_error)]
        if finite.size:
            self.max_h_error = max(self.max_h_error, float(finite.max()))
        if self.diagnostics:
            self.ray_steps[rays] = steps
            self.ray_status[rays] = result.status
            self.ray_h_error[rays] = h_error
        self.done += 1
        self.seconds += time.perf_counter() - start
        return not self.finished

    def run(self) -> None:
        while self.step():
            pass

    def image(self) -> np.ndarray:
        """(H, W, 4) float32 linear RGBA, row 0 = bottom."""
        return self.rgba.reshape(self.height, self.width, 4)

    def diagnostic_images(self) -> dict:
        """{"steps", "hamiltonian_error", "status"} -> (H', W, 4) images with legends
        (core.diagnostics), or {} when diagnostics are off. Valid for partial jobs."""
        if not self.diagnostics:
            return {}
        from types import SimpleNamespace
        record = SimpleNamespace(steps=self.ray_steps, status=self.ray_status,
                                 hamiltonian_error=self.ray_h_error)
        return core.diagnostics.diagnostic_images(record, self.width, self.height,
                                                       self.samples)

    def stats(self) -> dict:
        status = core.Status
        counts = self.status_counts
        rays = int(counts.sum())
        return {
            "width": self.width,
            "height": self.height,
            "samples": self.samples,
            "rays": rays,
            "seconds": round(self.seconds, 3),
            "mean_steps": self.steps / rays if rays else 0.0,
            "hit_rays": int(counts[status.HIT]),
            "escaped_rays": int(counts[status.ESCAPED]),
            "captured_rays": int(counts[status.CAPTURED]),
            "max_steps_rays": int(counts[status.MAX_STEPS]),
            "failed_rays": int(counts[status.FAILED]),
            "max_hamiltonian_error": self.max_h_error,
            "slices_done": self.done,
            "slices_total": self.total,
            "complete": self.finished,
        }


def summary(stats: dict) -> str:
    """The operator's closing report line."""
    text = ("Rendered {width}x{height}, {rays} rays in {seconds:.2f} s, "
            "mean {mean_steps:.1f} steps/ray".format(**stats))
    text += "; {} rays did not finish ({} max steps, {} failed)".format(
        stats["max_steps_rays"] + stats["failed_rays"], stats["max_steps_rays"],
        stats["failed_rays"])
    if not stats["complete"]:
        text += " (cancelled after {slices_done}/{slices_total} slices)".format(**stats)
    return text
