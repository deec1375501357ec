"""One render as a list of slices of whole pixels, traced on every core (no bpy).

The operator builds a :class:`RenderJob` from the scene. :meth:`RenderJob.step` traces
the next slice in the calling thread (tests, the simplest use); a :class:`ParallelRun`
traces the slices in worker processes (forked: they share the job's rays, field and
Embree scene without copying or pickling; threads where a platform cannot fork) while
the caller only collects finished slices, which is how the UI stays responsive (the
modal timer polls, ESC terminates the workers at once) and scripts use every core.
Each slice is computed by the same code on the same data wherever it runs, so a
parallel render is bit-identical to a single-core one (tested). Untraced pixels stay
transparent black, so the image of a cancelled job is valid.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np

from .. import core
from ..core.paths.intersect import NearClip
from ..core.paths.tracer import Tracing
from ..core.render.records import Frame, Scene, Transport
from ..core.render.relativity import Relativity
from ..core.render.secondary import SecondaryRays
from ..bridge import denoise as bridge_denoise

#: Rays traced per slice (rounded down to whole pixels): one tracer pool of 8k rays,
#: about a second of work for the demo scenes, so progress and the ETA move smoothly.
SLICE_RAYS = 8192


@dataclass
class SliceResult:
    """What one slice sends back: pixel colours and the per-ray records."""

    index: int
    rgba: np.ndarray          # (pixels, 4) float32, samples averaged
    steps: np.ndarray         # (rays,) int32
    status: np.ndarray        # (rays,) uint8
    hamiltonian_error: np.ndarray
    seconds: float            # compute time of the slice
    passes: dict | None = None   # per-pixel render passes (RenderJob.passes), else None


#: Depth of pixels whose rays hit nothing (Blender's Z pass convention)
NO_DEPTH = 1.0e10
#: the denoiser's guides a job keeps with Frame.denoising_data: name -> channels
DENOISING_CHANNELS = {"Denoising Albedo": 3, "Denoising Normal": 3}
#: the passes a job can fill per pixel: name -> channels
PASS_CHANNELS = {"Depth": 1, "Normal": 3, "IndexOB": 1, "IndexMA": 1,
                 "Steps": 1, "Hamiltonian Error": 1, "Termination": 1}


def pixels_per_slice(width, pixels, samples, slice_rays=None, row_aligned=False) -> int:
    """Pixels of a job's largest slice: ``slice_rays`` (default :data:`SLICE_RAYS`) rays
    rounded down to whole pixels; for the engine's tiles (``row_aligned``) whole rows
    while a row fits, else segments of a row (never across a row's end)."""
    per = max(1, (SLICE_RAYS if slice_rays is None else int(slice_rays)) // max(samples, 1))
    if row_aligned and per >= width:
        per = per // max(width, 1) * width
    return min(per, max(pixels, 1))


class RenderJob:
    """The primary rays of an image, traced and shaded slice by slice, and their
    accumulated colours, passes and statistics.

    ``tracing``: how rays move (a :class:`core.paths.tracer.Tracing`: field, tracer,
    options); ``scene``: what they meet (:class:`core.render.records.Scene`);
    ``frame``: which rays for which pixels and what is written
    (:class:`core.render.records.Frame`); ``transport``: how far light is followed
    (:class:`core.render.records.Transport`). Every record is built once by
    ``pipeline.build`` from the Blender scene (or by hand in tests and scripts).
    """

    def __init__(self, tracing: Tracing, scene: Scene, frame: Frame,
                 transport: Transport | None = None):
        transport = Transport() if transport is None else transport
        self.tracing, self.scene, self.frame, self.transport = tracing, scene, frame, transport
        field = tracing.field
        self.field = field
        self.width, self.height, self.samples = frame.width, frame.height, frame.samples
        pixels = self.width * self.height
        if callable(frame.rays):
            # a ray source (p0, p1) -> (origins, directions) of pixels [p0, p1): rays are
            # made where a slice is traced, so memory is bounded by the slice
            self.ray_source, self.origins, self.directions = frame.rays, None, None
        else:
            origins, directions = frame.rays
            self.ray_source = None
            self.origins = np.asarray(origins, float)
            self.directions = np.asarray(directions, float)
            if len(self.origins) != pixels * self.samples:
                raise ValueError("expected {} rays for {}x{} pixels x {} samples, got {}".format(
                    pixels * self.samples, self.width, self.height, self.samples,
                    len(self.origins)))
        self.trace_options = dict(tracing.options)
        self.trace = tracing.trace                 # the tracer the plan chose
        self.intersect = scene.intersect
        if frame.clip_start > 0:             # Clip Start: the camera rays' own
            self.intersect = NearClip(scene.intersect, frame.eye, frame.clip_start)
        self.shading_scene = scene.shading
        per_slice = pixels_per_slice(self.width, pixels, self.samples, frame.slice_rays,
                                     frame.row_aligned)
        self.clip_end = frame.clip_end
        # shadow rays see the whole scene (Clip Start hides surfaces from the camera only)
        self.ray_intersectors = scene.views
        self.shadow_intersect = scene.shadow
        # reflections and refractions: the camera rays' tracer, options and field, the
        # whole scene (Clip Start, like Clip End, is the camera's only)
        self.secondary = SecondaryRays(tracing, scene.secondary_view, transport,
                                       seed=frame.seed, pixel_angle=frame.pixel_angle,
                                       bounds=scene.bounds, samples=self.samples)
        shift = transport.frequency_shift
        self.frequency_shift = shift and hasattr(field, "frequency_shift")
        self.disk = scene.disk
        self.disk_geometry = scene.disk_geometry
        self.disk_shift = shift
        motion = scene.motion
        if motion is not None and hasattr(field, "frequency_shift") and not shift:
            motion = None                 # Frequency Shift off: colours as they are
        self.relativity = None
        if self.disk is not None or self.frequency_shift or motion is not None:
            self.relativity = Relativity(
                field, gravity=self.frequency_shift, motion=motion,
                emitters={} if self.disk is None else {self.disk_geometry: self.disk})
            self.shading_scene = replace(scene.shading, relativity=self.relativity)
        self.passes = frame.passes
        self.transparent = frame.transparent
        self.object_pass_index = scene.object_pass_index
        self.triangle_material_pass = scene.triangle_material_pass
        self.denoising_data = frame.denoising_data
        self.denoised = False        # set by denoise(): rgba holds the denoised colour
        self.pass_buffers = {}
        if self.passes:
            self.pass_buffers.update({name: np.zeros((pixels, c), np.float32)
                                      for name, c in PASS_CHANNELS.items()})
            self.pass_buffers["Depth"][:] = NO_DEPTH
        if self.denoising_data:
            self.pass_buffers.update({name: np.zeros((pixels, c), np.float32)
                                      for name, c in DENOISING_CHANNELS.items()})
        if frame.row_aligned and per_slice < self.width:
            # a row's rays exceed a slice (wide images, many samples): segments of rows,
            # never across a row's end (the engine writes each as a rectangle)
            w = self.width
            self.bounds = [(r * w + x, r * w + min(x + per_slice, w))
                           for r in range(self.height) for x in range(0, w, per_slice)]
        else:
            self.bounds = [(p, min(p + per_slice, pixels))
                           for p in range(0, pixels, per_slice)]
        self.done = 0                                        # slices stored
        self.stored = np.zeros(len(self.bounds), bool)
        self.next_slice = 0                                  # next one step() traces
        self.rgba = np.zeros((pixels, 4), np.float32)        # untraced: transparent black
        self.steps = 0
        self.status_counts = np.zeros(8, np.int64)
        self.max_h_error = 0.0
        self.seconds = 0.0          # wall time spent rendering
        self.cpu_seconds = 0.0      # compute time summed over slices (all workers)
        self.diagnostics = frame.diagnostics
        if self.diagnostics:   # per-ray records for core.render.diagnostics (the error maps)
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

    def trace_slice(self, k: int) -> SliceResult:
        """Trace and shade slice ``k`` (pure: reads the job, writes nothing)."""
        start = time.perf_counter()
        p0, p1 = self.bounds[k]
        s = self.samples
        rays = slice(p0 * s, p1 * s)
        if self.ray_source is None:
            origins, directions = self.origins[rays], self.directions[rays]
        else:
            origins, directions = self.ray_source(p0, p1)
        result = self.trace(self.field, origins, directions,
                            intersect=self.intersect, **self.trace_options)
        if self.clip_end is not None:      # beyond Clip End: the world along the ray
            far = (result.status == core.Status.HIT) & (result.path_length > self.clip_end)
            result.status[far] = core.Status.ESCAPED
        keys = self.secondary.keys(len(result), first=p0 * s)   # per ray of the image
        # film_transparent: the world seen through alpha surfaces is alpha too (for the
        # rest it changes nothing: escaped rays are cleared below as before)
        if self.relativity is not None:
            colour = self._shade_relativistic(result, origins, directions, keys)
        else:
            colour = np.asarray(core.render.shading.shade(result, self.shading_scene,
                                                   self.shadow_intersect,
                                                   secondary=self.secondary, keys=keys,
                                                   film_transparent=self.transparent),
                                np.float32)
        if self.transparent:      # the world is seen through: premultiplied alpha 0
            colour[np.asarray(result.status) == core.Status.ESCAPED] = 0.0
        rgba = colour.reshape(p1 - p0, s, 4).mean(axis=1)
        passes = self._pixel_passes(result, p1 - p0) if self.passes else None
        if self.denoising_data:
            passes = dict(passes or {}, **self._denoising_passes(
                result, colour, p1 - p0, None if passes is None else passes["Normal"]))
        return SliceResult(k, rgba, np.asarray(result.steps, np.int32),
                           np.asarray(result.status, np.uint8),
                           np.asarray(result.hamiltonian_error, float),
                           time.perf_counter() - start, passes)

    def _shade_relativistic(self, result, origins, directions, keys):
        """Camera rays' RGBA with ``core.render.relativity``: emitter geometries (the disk) shaded
        by ``core.render.shading.radiance`` at every generation, the camera generation's sky and
        surfaces shifted here by ``Relativity.camera_shift`` (the static-emitter g of
        before, over D of moving surfaces)."""
        rel = self.relativity
        origins = np.broadcast_to(np.asarray(origins, float), (len(result), 3))
        colour = np.asarray(core.render.shading.shade(result, self.shading_scene, self.shadow_intersect,
                                               secondary=self.secondary, keys=keys,
                                               film_transparent=self.transparent,
                                               origins=origins, directions=directions),
                            np.float32)
        if rel.shift:
            on = rel.emitter_mask(result)
            own = colour[on]                       # emitters are shifted already
            g = rel.camera_shift(origins, result)
            colour[:, :3] = core.render.shading.shift_colour(colour[:, :3], g)
            colour[on] = own
        return colour

    def _pixel_passes(self, result, pixels: int) -> dict:
        """Per-pixel passes of one slice from its rays (``samples`` per pixel): depth and
        normal averaged over the samples that hit, indices of the first sample that hit,
        mean steps, largest Hamiltonian error, the first sample's termination status."""
        s = self.samples
        hit = (np.asarray(result.status) == core.Status.HIT).reshape(pixels, s)
        nhit = hit.sum(axis=1)
        any_hit = nhit > 0
        length = np.where(hit, np.asarray(result.path_length).reshape(pixels, s), 0.0)
        depth = np.where(any_hit, length.sum(axis=1) / np.maximum(nhit, 1), NO_DEPTH)
        normal = self._mean_normal(result, hit)
        first = np.argmax(hit, axis=1)
        rows = np.arange(pixels) * s + first
        geom = np.asarray(result.hit.geometry)[rows]
        prim = np.asarray(result.hit.primitive)[rows]
        ob = np.where(any_hit & (geom >= 0) & (geom < len(self.object_pass_index)),
                      self.object_pass_index[np.clip(geom, 0, max(len(self.object_pass_index) - 1, 0))]
                      if len(self.object_pass_index) else 0, 0)
        ma = np.where(any_hit & (prim >= 0) & (prim < len(self.triangle_material_pass))
                      & (geom != (-2 if self.disk_geometry is None else self.disk_geometry)),
                      self.triangle_material_pass[np.clip(prim, 0, max(len(self.triangle_material_pass) - 1, 0))]
                      if len(self.triangle_material_pass) else 0, 0)
        steps = np.asarray(result.steps, float).reshape(pixels, s).mean(axis=1)
        herr = np.asarray(result.hamiltonian_error, float).reshape(pixels, s).max(axis=1)
        status = np.asarray(result.status, float).reshape(pixels, s)[:, 0]
        col = lambda a: np.asarray(a, np.float32).reshape(pixels, -1)  # noqa: E731
        return {"Depth": col(depth), "Normal": col(normal), "IndexOB": col(ob),
                "IndexMA": col(ma), "Steps": col(steps), "Hamiltonian Error": col(herr),
                "Termination": col(status)}

    @staticmethod
    def _mean_normal(result, hit) -> np.ndarray:
        """(pixels, 3) unit normal facing the rays, averaged over the samples that hit
        (``hit`` (pixels, samples)); 0 where none did."""
        pixels, s = hit.shape
        n = np.asarray(result.hit.normal, float)
        d = np.asarray(result.direction, float)
        with np.errstate(invalid="ignore", divide="ignore"):
            n = n / np.linalg.norm(n, axis=1, keepdims=True)
        n = np.where((np.einsum("ij,ij->i", n, d) > 0)[:, None], -n, n)   # facing the ray
        n = np.where(hit.reshape(-1)[:, None] & np.isfinite(n), n, 0.0).reshape(pixels, s, 3)
        normal = n.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            size = np.linalg.norm(normal, axis=1, keepdims=True)
            return np.where(size > 0, normal / np.where(size > 0, size, 1.0), 0.0)

    def _denoising_passes(self, result, colour, pixels: int, normal=None) -> dict:
        """The denoiser's guides of one slice, averaged over the samples: the albedo of
        the first surface (its base colour; the clipped light itself where a ray sees
        the world, the disk or an unfinished colour) and its normal, as Cycles' Denoising
        Albedo and Normal; ``normal``: the Normal pass of the slice when it is kept)."""
        s = self.samples
        status = np.asarray(result.status).reshape(-1)
        albedo = np.clip(np.asarray(colour, float)[:, :3], 0.0, 1.0)
        surface = status == core.Status.HIT
        if self.disk_geometry is not None:
            surface &= np.asarray(result.hit.geometry) != self.disk_geometry
        rows = np.flatnonzero(surface)
        if len(rows):
            albedo[rows] = core.render.shading.base_albedo(self.shading_scene,
                                                          result.hit.take(rows))
        if normal is None:              # (the Normal pass is the same average when kept)
            normal = self._mean_normal(result, (status == core.Status.HIT).reshape(pixels, s))
        return {"Denoising Albedo": albedo.reshape(pixels, s, 3).mean(axis=1)
                .astype(np.float32),
                "Denoising Normal": np.asarray(normal, np.float32).reshape(pixels, 3)}

    def denoise(self, options) -> None:
        """Replace the image's colour by Open Image Denoise's (``options``: a
        ``bridge.denoise.DenoiseOptions``), guided by the first hits' albedo and normal;
        alpha is kept, the noisy colour stays in ``noisy_rgba``. Needs the job made with
        ``Frame.denoising_data``; raises ``bridge.denoise.DenoiseError`` when OIDN is
        missing or refuses."""
        if not self.denoising_data:
            raise ValueError("denoise needs a job made with Frame(denoising_data=True)")
        shape = (self.height, self.width, 3)
        noisy = self.rgba
        out = bridge_denoise.denoise(
            noisy[:, :3].reshape(shape),
            self.pass_buffers["Denoising Albedo"].reshape(shape),
            self.pass_buffers["Denoising Normal"].reshape(shape), options)
        denoised = noisy.copy()
        denoised[:, :3] = out.reshape(-1, 3)
        # swapped whole, never written in place: a reader on another thread (the
        # sidebar's modal timer while this runs in the background) sees one or the other
        self.noisy_rgba, self.rgba, self.denoised = noisy, denoised, True

    def finish(self) -> list:
        """What a complete render gets after its last slice: the denoiser, when the
        frame asks for it (an incomplete, cancelled one stays as traced). Returns one
        warning line per thing that could not be done (the noisy image is kept)."""
        if self.frame.denoise is None or not self.finished or self.denoised:
            return []
        try:
            self.denoise(self.frame.denoise)
        except bridge_denoise.DenoiseError as exc:
            return [f"{exc}: the image is not denoised"]
        return []

    def store(self, r: SliceResult) -> None:
        """Write a traced slice into the image and the statistics (once per slice)."""
        if self.stored[r.index]:
            return
        p0, p1 = self.bounds[r.index]
        s = self.samples
        rays = slice(p0 * s, p1 * s)
        self.rgba[p0:p1] = r.rgba
        if r.passes is not None:
            for name, values in r.passes.items():
                self.pass_buffers[name][p0:p1] = values
        self.steps += int(r.steps.sum())
        self.status_counts += np.bincount(r.status.astype(np.int64), minlength=8)[:8]
        finite = r.hamiltonian_error[np.isfinite(r.hamiltonian_error)]
        if finite.size:
            self.max_h_error = max(self.max_h_error, float(finite.max()))
        if self.diagnostics:
            self.ray_steps[rays] = r.steps
            self.ray_status[rays] = r.status
            self.ray_h_error[rays] = r.hamiltonian_error
        self.stored[r.index] = True
        self.done += 1
        self.cpu_seconds += r.seconds

    def step(self) -> bool:
        """Trace and shade the next slice here; return True while slices remain."""
        while self.next_slice < self.total and self.stored[self.next_slice]:
            self.next_slice += 1
        if self.next_slice >= self.total:
            return False
        start = time.perf_counter()
        self.store(self.trace_slice(self.next_slice))
        self.seconds += time.perf_counter() - start
        return not self.finished

    def run(self, workers: int | None = 1) -> None:
        """Trace every remaining slice: here (``workers=1``) or on ``workers`` processes
        (None: every core, :class:`pipeline.parallel.ParallelRun`)."""
        if workers == 1:
            while self.step():
                pass
        else:
            from .parallel import ParallelRun
            ParallelRun(self, workers).start().wait()

    def image(self) -> np.ndarray:
        """(H, W, 4) float32 linear RGBA, row 0 = bottom."""
        return self.rgba.reshape(self.height, self.width, 4)

    def diagnostic_images(self) -> dict:
        """{"steps", "hamiltonian_error", "status"} -> (H', W, 4) images with legends
        (core.render.diagnostics), or {} when diagnostics are off. Valid for partial jobs."""
        if not self.diagnostics:
            return {}
        from types import SimpleNamespace
        record = SimpleNamespace(steps=self.ray_steps, status=self.ray_status,
                                 hamiltonian_error=self.ray_h_error)
        titles = ("orbital_plane" if self.trace is core.paths.orbital_plane.trace_plane
                  else "general")
        return core.render.diagnostics.diagnostic_images(record, self.width, self.height,
                                                  self.samples, titles=titles)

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
            "cpu_seconds": round(self.cpu_seconds, 3),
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
            "denoised": self.denoised,
        }
