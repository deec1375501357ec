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

import multiprocessing
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

import numpy as np

from .. import core
from ..core.secondary import DEFAULT_MAX_DEPTH, SecondaryRays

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
#: the passes a job can fill per pixel: name -> channels
PASS_CHANNELS = {"Depth": 1, "Normal": 3, "IndexOB": 1, "IndexMA": 1,
                 "Steps": 1, "Hamiltonian Error": 1, "Termination": 1}


class RenderJob:
    """The primary rays of an image and their accumulated colours.

    ``origins``/``directions`` are ordered ``(j*W + i)*S + s`` (sample ``s`` of pixel
    column ``i``, row ``j`` from the bottom), as ``core.camera.CameraModel.rays`` gives
    them; ``trace_options`` are ``core.trace`` keyword arguments (method, step,
    max_steps); ``intersect`` follows the ``core.intersect`` protocol.
    """

    def __init__(self, field, origins, directions, width, height, samples, trace_options,
                 intersect, shading_scene, diagnostics=False, slice_rays=None, trace=None,
                 passes=False, transparent=False, object_pass_index=None,
                 triangle_material_pass=None, row_aligned=False, clip_end=None,
                 frequency_shift=False, shadow_intersect=None,
                 secondary_depth=DEFAULT_MAX_DEPTH, seed=0, disk=None, disk_geometry=None,
                 motion=None, ray_intersectors=None, diffuse_bounces=None,
                 pixel_angle=None, scene_bounds=None, coat_reflections=False):
        """``passes``: also keep per-pixel Depth (path length to the hit), Normal,
        object/material Pass Index and the diagnostics (:data:`PASS_CHANNELS`);
        ``transparent``: Film Transparent, samples that escape to the world get alpha 0
        (colours premultiplied, as Blender's Combined pass); ``row_aligned``: slices are
        whole image rows (the render engine writes each as a tile); ``clip_end``: the
        camera's Clip End, surfaces farther along the path show the world;
        ``secondary_depth``: generations of reflected / refracted rays of metallic and
        transmissive materials (traced by the same tracer through the same field,
        ``core.secondary``), ``seed`` their random streams (rough surfaces); ``disk``: a
        ``core.disk.AccretionDisk`` that ``intersect`` reports as geometry
        ``disk_geometry``: its hits are shaded as its blackbody light (shifted by the
        orbiting gas's g when ``frequency_shift`` is on), not as a material, by every
        generation of rays (``core.relativity``); ``motion``: a
        ``core.relativity.RigidMotion`` of the geometries (Emitter Velocity: Object
        Motion), whose surfaces are moving emitters (Doppler); a black hole with
        ``frequency_shift`` off shifts nothing, so it is not used there;
        ``ray_intersectors``: a ``core.intersect.RayIntersectors``, the scene each kind
        of ray sees (objects hidden from some rays): its ``shadow`` member is the shadow
        rays' scene (unless ``shadow_intersect`` is given), ``camera`` the scene a camera
        ray goes on in through alpha surfaces, ``glossy`` / ``transmission`` the
        reflections' and refractions' (``intersect`` stays the camera rays' own, with
        Clip Start and the disk); ``diffuse`` is kept as ``self.secondary.diffuse``.;
        ``diffuse_bounces`` (None: the unoccluded ambient world) and ``pixel_angle``
        (None: straight shadow rays), ``scene_bounds`` (the (2,3) box of the scene's
        triangles: where straight segments end): ``core.indirect`` via
        ``SecondaryRays``; ``coat_reflections``: trace the reflection of Principled's
        specular layer (``SecondaryRays(coat_reflections=)``)."""
        self.field = field
        self.width, self.height, self.samples = int(width), int(height), int(samples)
        pixels = self.width * self.height
        if callable(origins):
            # a ray source (p0, p1) -> (origins, directions) of pixels [p0, p1): rays are
            # made where a slice is traced, so memory is bounded by the slice
            self.ray_source, self.origins, self.directions = origins, None, None
        else:
            self.ray_source = None
            self.origins = np.asarray(origins, float)
            self.directions = np.asarray(directions, float)
            if len(self.origins) != pixels * self.samples:
                raise ValueError("expected {} rays for {}x{} pixels x {} samples, got {}".format(
                    pixels * self.samples, width, height, samples, len(self.origins)))
        self.trace_options = dict(trace_options)
        self.trace = core.trace if trace is None else trace     # the tracer the plan chose
        self.intersect = intersect
        self.shading_scene = shading_scene
        per_slice = max(1, (SLICE_RAYS if slice_rays is None else slice_rays) // self.samples)
        if row_aligned:
            per_slice = max(self.width, per_slice // self.width * self.width)
        self.clip_end = None if clip_end is None else float(clip_end)
        # shadow rays see the whole scene (Clip Start hides surfaces from the camera only)
        self.ray_intersectors = ray_intersectors
        if shadow_intersect is None and ray_intersectors is not None:
            shadow_intersect = ray_intersectors.shadow
        self.shadow_intersect = intersect if shadow_intersect is None else shadow_intersect
        # reflections and refractions: the camera rays' tracer, options and field, the
        # whole scene (Clip Start, like Clip End, is the camera's only)
        indirect = dict(diffuse_bounces=diffuse_bounces, pixel_angle=pixel_angle,
                        bounds=scene_bounds, samples=self.samples,
                        coat_reflections=bool(coat_reflections))
        if ray_intersectors is None:
            self.secondary = SecondaryRays(field, self.trace, self.trace_options,
                                           self.shadow_intersect, max_depth=secondary_depth,
                                           seed=seed, **indirect)
        else:
            self.secondary = SecondaryRays(field, self.trace, self.trace_options,
                                           ray_intersectors.camera, max_depth=secondary_depth,
                                           seed=seed, glossy=ray_intersectors.glossy,
                                           transmission=ray_intersectors.transmission,
                                           diffuse=ray_intersectors.diffuse, **indirect)
        self.frequency_shift = bool(frequency_shift) and hasattr(field, "frequency_shift")
        self.disk = disk
        self.disk_geometry = None if disk is None else int(disk_geometry)
        self.disk_shift = bool(frequency_shift)
        if motion is not None and hasattr(field, "frequency_shift") and not frequency_shift:
            motion = None                 # Frequency Shift off: colours as they are
        self.relativity = None
        if disk is not None or self.frequency_shift or motion is not None:
            from ..core.relativity import Relativity
            self.relativity = Relativity(
                field, gravity=self.frequency_shift, motion=motion,
                emitters={} if disk is None else {self.disk_geometry: disk})
            self.shading_scene = replace(shading_scene, relativity=self.relativity)
        self.passes = bool(passes)
        self.transparent = bool(transparent)
        self.object_pass_index = (np.zeros(0, np.int32) if object_pass_index is None
                                  else np.asarray(object_pass_index, np.int32))
        self.triangle_material_pass = (np.zeros(0, np.int32) if triangle_material_pass is None
                                       else np.asarray(triangle_material_pass, np.int32))
        if self.passes:
            self.pass_buffers = {name: np.zeros((pixels, c), np.float32)
                                 for name, c in PASS_CHANNELS.items()}
            self.pass_buffers["Depth"][:] = NO_DEPTH
        self.bounds = [(p, min(p + per_slice, pixels)) for p in range(0, pixels, per_slice)]
        self.done = 0                                        # slices stored
        self.stored = np.zeros(len(self.bounds), bool)
        self.next_slice = 0                                  # next one step() traces
        self.rgba = np.zeros((pixels, 4), np.float32)        # untraced: transparent black
        self.steps = 0
        self.status_counts = np.zeros(8, np.int64)
        self.max_h_error = 0.0
        self.seconds = 0.0          # wall time spent rendering
        self.cpu_seconds = 0.0      # compute time summed over slices (all workers)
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
            colour = np.asarray(core.shading.shade(result, self.shading_scene,
                                                   self.shadow_intersect,
                                                   secondary=self.secondary, keys=keys,
                                                   film_transparent=self.transparent),
                                np.float32)
        if self.transparent:      # the world is seen through: premultiplied alpha 0
            colour[np.asarray(result.status) == core.Status.ESCAPED] = 0.0
        rgba = colour.reshape(p1 - p0, s, 4).mean(axis=1)
        passes = self._pixel_passes(result, p1 - p0) if self.passes else None
        return SliceResult(k, rgba, np.asarray(result.steps, np.int32),
                           np.asarray(result.status, np.uint8),
                           np.asarray(result.hamiltonian_error, float),
                           time.perf_counter() - start, passes)

    def _shade_relativistic(self, result, origins, directions, keys):
        """Camera rays' RGBA with ``core.relativity``: emitter geometries (the disk) shaded
        by ``core.shading.radiance`` at every generation, the camera generation's sky and
        surfaces shifted here by ``Relativity.camera_shift`` (the static-emitter g of
        before, over D of moving surfaces)."""
        rel = self.relativity
        origins = np.broadcast_to(np.asarray(origins, float), (len(result), 3))
        colour = np.asarray(core.shading.shade(result, self.shading_scene, self.shadow_intersect,
                                               secondary=self.secondary, keys=keys,
                                               film_transparent=self.transparent,
                                               origins=origins, directions=directions),
                            np.float32)
        if rel.shift:
            on = rel.emitter_mask(result)
            own = colour[on]                       # emitters are shifted already
            g = rel.camera_shift(origins, result)
            colour[:, :3] = core.shading.shift_colour(colour[:, :3], g)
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
        n = np.asarray(result.hit.normal, float)
        d = np.asarray(result.direction, float)
        with np.errstate(invalid="ignore", divide="ignore"):
            n = n / np.linalg.norm(n, axis=1, keepdims=True)
        n = np.where((np.einsum("ij,ij->i", n, d) > 0)[:, None], -n, n)   # facing the ray
        n = np.where(hit.reshape(-1)[:, None] & np.isfinite(n), n, 0.0).reshape(pixels, s, 3)
        normal = n.sum(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            size = np.linalg.norm(normal, axis=1, keepdims=True)
            normal = np.where(size > 0, normal / np.where(size > 0, size, 1.0), 0.0)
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

    def store(self, r: SliceResult) -> None:
        """Write a traced slice into the image and the statistics (once per slice)."""
        if self.stored[r.index]:
            return
        p0, p1 = self.bounds[r.index]
        s = self.samples
        rays = slice(p0 * s, p1 * s)
        self.rgba[p0:p1] = r.rgba
        if self.passes and r.passes is not None:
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
        (None: every core)."""
        if workers == 1:
            while self.step():
                pass
        else:
            ParallelRun(self, workers).start().wait()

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
        titles = ("orbital_plane" if self.trace is core.orbital_plane.trace_plane
                  else "general")
        return core.diagnostics.diagnostic_images(record, self.width, self.height,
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
        }


# --------------------------------------------------------------------------- workers
_WORKER_JOB = None     # in a worker process: the job it traces (set by its initializer)


def _set_worker_job(job):
    global _WORKER_JOB
    _WORKER_JOB = job


def _trace_in_worker(k):
    return _WORKER_JOB.trace_slice(k)


def default_workers() -> int:
    """Every core this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:          # macOS, Windows
        return max(1, os.cpu_count() or 1)


class ParallelRun:
    """Trace a job's remaining slices on ``workers`` processes; the caller polls.

    ``start()`` forks the workers (where the platform can fork; threads otherwise, which
    still keep the caller free), ``poll()`` stores the slices that have finished and
    returns True while any remain, ``cancel()`` stops at once (processes are
    terminated; what was stored stays), ``wait()`` polls to the end. One worker traces
    in the calling thread's place: ``poll`` then traces one slice per call.
    """

    def __init__(self, job: RenderJob, workers: int | None = None):
        self.job = job
        self.workers = default_workers() if workers is None else int(workers)
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers!r}")
        self.mode = None
        self.pending = {}
        self.started = None

    def start(self) -> "ParallelRun":
        self.started = time.perf_counter()
        todo = [k for k in range(self.job.total) if not self.job.stored[k]]
        if self.workers == 1 or len(todo) <= 1:
            self.mode = "inline"
            return self
        workers = min(self.workers, len(todo))
        if "fork" in multiprocessing.get_all_start_methods():
            # the job reaches each worker as its initializer's argument: inherited by the
            # fork (never pickled), also by a worker the pool re-forks after one died
            self.pool = multiprocessing.get_context("fork").Pool(
                workers, initializer=_set_worker_job, initargs=(self.job,))
            self.mode = "processes"
            self.pending = {k: self.pool.apply_async(_trace_in_worker, (k,)) for k in todo}
            self.pool.close()
        else:
            self.pool = ThreadPoolExecutor(workers, thread_name_prefix="symplectic")
            self.mode = "threads"
            self.pending = {k: self.pool.submit(self.job.trace_slice, k) for k in todo}
        return self

    def poll(self) -> bool:
        """Store finished slices (raises a worker's exception); True while slices remain."""
        job = self.job
        if self.mode == "inline":
            more = job.step()
        else:
            for k in [k for k, r in self.pending.items()
                      if (r.ready() if self.mode == "processes" else r.done())]:
                r = self.pending.pop(k)
                job.store(r.get() if self.mode == "processes" else r.result())
            more = bool(self.pending)
            if not more:
                self._close()
        job.seconds = time.perf_counter() - self.started
        return more

    def wait(self, interval: float = 0.02) -> None:
        while self.poll():
            if self.mode != "inline":
                time.sleep(interval)

    def cancel(self) -> None:
        """Stop now; slices already traced stay in the image."""
        if self.mode == "processes":
            for k in [k for k, r in self.pending.items() if r.ready() and r.successful()]:
                self.job.store(self.pending.pop(k).get())
            self.pool.terminate()
            self.pool.join()
        elif self.mode == "threads":
            self.pool.shutdown(wait=True, cancel_futures=True)
            for k, f in list(self.pending.items()):
                if f.done() and not f.cancelled() and f.exception() is None:
                    self.job.store(f.result())
        self.pending = {}
        if self.started is not None:
            self.job.seconds = time.perf_counter() - self.started

    def _close(self):
        if self.mode == "processes":
            self.pool.join()
        elif self.mode == "threads":
            self.pool.shutdown(wait=True)


def report_level(stats: dict) -> str:
    """'INFO' when every traced ray finished, 'WARNING' when some did not (they show as
    orange / magenta pixels), 'ERROR' when most of them did not."""
    bad = stats["max_steps_rays"] + stats["failed_rays"]
    if bad == 0:
        return 'INFO'
    return 'ERROR' if bad * 2 > max(stats["rays"], 1) else 'WARNING'


#: the report line that follows a summary with unfinished rays
UNFINISHED_HINT = ("Rays that did not finish show orange (they ran out of steps: raise Max "
                   "Steps) or magenta (a step failed: try a smaller Step or another "
                   "Integrator)")


def summary(stats: dict) -> str:
    """The operator's closing report line."""
    text = ("Rendered {width}x{height}, {rays} rays in {seconds:.2f} s, "
            "mean {mean_steps:.1f} steps/ray".format(**stats))
    bad = stats["max_steps_rays"] + stats["failed_rays"]
    text += "; {} rays did not finish ({} max steps, {} failed)".format(
        bad, stats["max_steps_rays"], stats["failed_rays"])

    if not stats["complete"]:
        text += " (cancelled after {slices_done}/{slices_total} slices)".format(**stats)
    return text
