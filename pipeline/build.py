"""Blender scene -> render job: the one place where Blender data becomes core records.

:func:`build_job` reads the evaluated scene through ``bridge`` (camera, meshes,
materials, lights, world, motion), validates the settings once
(``pipeline.settings.plan_render``) and builds the four records a
``pipeline.job.RenderJob`` takes: the :class:`core.paths.tracer.Tracing`, the
:class:`core.render.records.Scene`, :class:`~core.render.records.Frame` and
:class:`~core.render.records.Transport`. It imports no bpy itself: the scene and
depsgraph are passed in by the operator or the render engine.
"""
from __future__ import annotations

import dataclasses
import os

import numpy as np

from .. import core
from ..bridge import denoise as bridge_denoise
from ..bridge import embree, scene_export, world_bake
from ..bridge import image as bridge_image
from ..core.paths.tracer import Tracing
from ..core.render.records import Frame, Scene, Transport
from . import settings as settings_mod
from .job import RenderJob, pixels_per_slice
from .parallel import default_workers


class RenderError(Exception):
    """A problem to report to the user (no traceback)."""


def build_job(scene, depsgraph, slice_rays=None, engine=False, set_time=None,
              result_channels=None, view=None):
    """The ``RenderJob`` of ``scene`` as ``depsgraph`` evaluates it (the evaluated camera
    and centre object: animation moves them), and the warnings to report.

    ``engine``: for the Render Engine: no Image datablock is involved, slices are whole
    rows (tiles), the passes and Film Transparent are filled, the border is honoured;
    ``result_channels``: the float channels of Blender's Render Result for it (every
    view layer and view rendered), counted by the memory check.
    ``set_time(frame, subframe)``: re-evaluates ``depsgraph`` at another time (the
    engine's ``frame_set``; default ``scene.frame_set``), for the velocities of moving
    emitters (Emitter Velocity: Object Motion); the time is restored afterwards.
    ``view``: a :class:`core.render.view_camera.ViewCamera`, the Rendered viewport's
    rays instead of the scene camera's (its size, no border, no passes; the viewport's
    depsgraph, and a world set-up Cycles would bake is read as it is, named in a
    warning: the bake takes seconds).
    Raises RenderError, having changed nothing.
    """
    render = scene.render
    camera_eval = None
    if view is None:
        camera = scene.camera
        if camera is None or camera.type != 'CAMERA':
            raise RenderError("The scene has no active camera: add one (Shift A > Camera) "
                              "and make it active")
        camera_eval = camera.evaluated_get(depsgraph)
        pct = render.resolution_percentage
        width = int(render.resolution_x * pct / 100)
        height = int(render.resolution_y * pct / 100)
        location = tuple(camera_eval.matrix_world.translation)
    else:
        width, height, location = view.width, view.height, tuple(view.location)
    settings = settings_mod.settings_from_scene(scene)
    settings["unit_scale"] = scene.unit_settings.scale_length     # Light Speed 0: physical
    center = scene.symplectic.bh_center
    if center is not None:
        matrix = center.evaluated_get(depsgraph).matrix_world
        settings["center"] = tuple(matrix.translation)
        settings["axis"] = settings_mod.spin_axis(matrix)
    # Blender's own Render > Performance > Threads decides how many cores we take
    workers = (int(render.threads) if getattr(render, "threads_mode", "AUTO") == 'FIXED'
               else default_workers())
    try:
        if not engine:
            bridge_image.check_image_name(settings["image_name"])
            if settings["diagnostics"]:
                for kind in DIAGNOSTIC_TITLES:
                    bridge_image.check_image_name(
                        diagnostic_image_name(settings["image_name"], kind))
        plan = settings_mod.plan_render(
            settings, resolution=(width, height), camera_location=location,
            camera_height=location[2] - float(settings.get("ground_z", 0.0)))
        if view is not None and getattr(view, "samples", None):
            plan.samples = int(view.samples)   # the viewport's progressive passes
        camera_model = (view if view is not None
                        else scene_export.camera_model(scene, camera_eval))
        box = (0, 0, camera_model.width, camera_model.height)
        if engine and view is None and render.use_border:
            # as Blender sizes the border result: float32 products, truncated
            f32 = np.float32
            x0, x1 = (int(f32(render.border_min_x) * f32(width)),
                      int(f32(render.border_max_x) * f32(width)))
            y0, y1 = (int(f32(render.border_min_y) * f32(height)),
                      int(f32(render.border_max_y) * f32(height)))
            x0, y0 = min(max(x0, 0), width - 1), min(max(y0, 0), height - 1)
            x1, y1 = max(min(x1, width), x0 + 1), max(min(y1, height), y0 + 1)
            box = (x0, y0, x1, y1)
        denoise = settings_mod.denoise_options(settings)
        check_memory(box, plan.samples, engine, settings["diagnostics"],
                     denoise=denoise is not None, workers=workers,
                     result_channels=result_channels, slice_rays=slice_rays,
                     denoising_data=engine and bool(settings.get("denoising_store_passes")))
        rays = RaySource(camera_model, box, plan.samples, plan.seed)
        # the camera must be a valid observer: every origin on a coarse grid of the image
        # (all of them coincide for a pinhole; orthographic origins span the view plane)
        plan.field.check_observer(rays.probe_origins())
    except ValueError as exc:
        raise RenderError(str(exc)) from None
    field, options = plan.field, plan.options

    clip_end = camera_eval.data.clip_end if view is None else view.clip_end
    exported = scene_export.export_scene(depsgraph, for_render=view is None)
    warnings = []
    if view is None:
        # a world set-up not read exactly is baked by Cycles, once per render and frame
        world_bake.bake_into(exported, scene)
    elif exported.world_flattened:
        warnings.append("Viewport: the world's node set-up is drawn as read (F12 bakes "
                        "it with Cycles)")
    warnings += (list(exported.warnings) + plan.warnings
                 + settings_mod.indirect_warnings(settings))
    motion = None
    if plan.moving_emitters and len(exported.instance_keys) and view is not None:
        warnings.append("Viewport: Emitter Velocity is not applied (F12 applies it)")
    elif plan.moving_emitters and len(exported.instance_keys):
        motion, notes = emitter_motion(scene, depsgraph, exported, plan.light_speed, set_time)
        warnings += notes
    if engine and view is None:
        warnings += engine_warnings(scene, camera_eval)
    if len(exported.triangles) == 0:
        warnings.append("The scene has no visible geometry: rendering only the world")
    intersect = embree.EmbreeIntersector(exported.triangles, exported.triangle_geometry)
    shadow_intersect = intersect
    ray_intersectors = None
    if exported.visibility is not None:
        # objects hidden from some kinds of ray: a scene per set of hidden objects
        ray_intersectors = exported.ray_intersectors(intersect)
        intersect = ray_intersectors.camera
        shadow_intersect = ray_intersectors.shadow
    disk_geometry = None
    if plan.disk is not None:
        # the disk is one more geometry, after the scene's mesh instances: an opaque
        # emitter that camera rays, reflected / refracted / bounce rays and shadow rays
        # all see (it casts shadows on the scene)
        disk_geometry = len(exported.object_pass_index)
        disk_intersect = plan.disk.intersector(disk_geometry)
        intersect = core.paths.intersect.union(intersect, disk_intersect)
        shadow_intersect = core.paths.intersect.union(shadow_intersect, disk_intersect)
        if ray_intersectors is not None:   # every kind of ray sees the disk, as above
            ray_intersectors = dataclasses.replace(ray_intersectors, **{
                ray: core.paths.intersect.union(getattr(ray_intersectors, ray), disk_intersect)
                for ray in core.paths.intersect.RAY_TYPES})
    if settings["phenomenon"] == "MEDIUM" and len(exported.triangles):
        # an air layer is unbounded, the scene is not: rays that have left the scene's
        # box for good are finished straight instead of running to max steps
        options = dict(options, bounds=settings_mod.padded_bounds(exported.triangles))
    if plan.orbital_plane:
        # chords only where there is geometry, sized by the pixel footprint
        options = dict(options, pixel_angle=camera_model.pixel_angle())
        boxes = []
        if len(exported.triangles):
            boxes.append(settings_mod.padded_bounds(exported.triangles))
        if plan.disk is not None:
            boxes.append(plan.disk.bounds)
        if boxes:
            options["bounds"] = np.stack([np.min([b[0] for b in boxes], axis=0),
                                          np.max([b[1] for b in boxes], axis=0)])
    jw, jh = box[2] - box[0], box[3] - box[1]
    tracing = Tracing(field, plan.trace, options)
    scene_record = Scene(
        shading=exported.shading, intersect=intersect, views=ray_intersectors,
        shadow=shadow_intersect,
        bounds=(settings_mod.padded_bounds(exported.triangles)
                if len(exported.triangles) else None),
        disk=plan.disk, disk_geometry=disk_geometry, motion=motion,
        object_pass_index=exported.object_pass_index,
        triangle_material_pass=exported.triangle_material_pass)
    if view is not None:
        denoise = None                     # the viewport shows the estimate (as Cycles')
    if denoise is not None:
        usable, why = bridge_denoise.available()
        if not usable:
            warnings.append(why)
            denoise = None
    tiles = engine and view is None
    store_denoising = tiles and bool(settings.get("denoising_store_passes", False))
    frame = Frame(rays, jw, jh, samples=plan.samples, seed=plan.seed,
                  pixel_angle=camera_model.pixel_angle(), clip_end=clip_end,
                  clip_start=clip_start_of(camera_model),
                  eye=np.asarray(camera_model.location, float),
                  passes=tiles, diagnostics=settings["diagnostics"] and not engine,
                  transparent=engine and render.film_transparent, row_aligned=tiles,
                  slice_rays=slice_rays, denoise=denoise,
                  denoising_data=denoise is not None or store_denoising)
    transport = Transport(
        diffuse_bounces=settings_mod.diffuse_bounces(settings),
        coat_reflections=bool(settings.get(
            "coat_reflections", core.render.secondary.DEFAULT_COAT_REFLECTIONS)),
        frequency_shift=(settings["phenomenon"] == "BLACK_HOLE"
                         and bool(settings.get("bh_frequency_shift", False))))
    job = RenderJob(tracing, scene_record, frame, transport)
    job.settings = settings
    job.box = box                            # where the job's pixels sit in the frame
    job.workers = workers
    return job, warnings


def emitter_motion(scene, depsgraph, exported, light_speed, set_time=None):
    """The ``core.render.relativity.RigidMotion`` of the exported mesh instances (velocities from
    ``scene_export.read_motion``, the scene's time restored), and the warnings: the
    camera's and lights' own motion is not applied. RenderError for an object whose
    vertices move as fast as light (at the Light Speed)."""
    linear, offset, moved = scene_export.read_motion(scene, depsgraph, exported, set_time,
                                                     for_render=True)
    motion = core.render.relativity.RigidMotion(linear, offset, light_speed)
    corners = np.asarray(exported.triangles, float).reshape(-1, 3)
    fastest = motion.max_speed(corners, np.repeat(exported.triangle_geometry, 3))
    if np.any(fastest >= light_speed):
        g = int(np.argmax(fastest))
        raise RenderError("Object '{}' moves at up to {:.4g} scene units/s, not slower than "
                          "the Light Speed {:.4g}: raise Light Speed (0 = physical) or slow "
                          "it down".format(exported.object_names[g], fastest[g], light_speed))
    notes = []
    deforming = scene_export.deforming_objects(scene, exported)
    if deforming:
        notes.append("Emitter Velocity: only the transform's motion of {} is read (their "
                     "deformation is not)".format(", ".join(deforming)))
    if moved:
        notes.append("Emitter Velocity: the motion of {} is not applied (the camera is an "
                     "observer at rest, lamps shine at rest)".format(", ".join(moved)))
    return motion, notes


def clip_start_of(camera) -> float:
    """The Clip Start the job applies along camera rays: a perspective camera's (an
    orthographic one starts its rays on the clip plane already)."""
    return 0.0 if camera.type == "ORTHO" else max(float(camera.clip_start), 0.0)


class RaySource:
    """The camera's rays of job pixels [p0, p1) (the job covers ``box`` of the frame),
    made where a slice is traced: memory is bounded by the slice, not the image."""

    def __init__(self, camera_model, box, samples, seed):
        self.camera, self.box, self.samples, self.seed = camera_model, box, samples, seed

    def __call__(self, p0, p1):
        x0, y0, x1, _y1 = self.box
        w, full = x1 - x0, self.camera.width
        if w == full and x0 == 0:        # whole rows: one contiguous frame range
            off = y0 * full
            return self.camera.pixel_rays(off + p0, off + p1, self.samples, self.seed)
        parts = []
        for row in range(p0 // w, (p1 - 1) // w + 1):
            a, b = max(p0, row * w) - row * w, min(p1, (row + 1) * w) - row * w
            start = (y0 + row) * full + x0
            parts.append(self.camera.pixel_rays(start + a, start + b, self.samples, self.seed))
        return tuple(np.concatenate(c) for c in zip(*parts))

    def probe_origins(self):
        """Ray origins of a coarse grid of pixels (corners included)."""
        x0, y0, x1, y1 = self.box
        full = self.camera.width
        xs = np.unique(np.linspace(x0, x1 - 1, 9).astype(int))
        ys = np.unique(np.linspace(y0, y1 - 1, 9).astype(int))
        out = [self.camera.pixel_rays(y * full + x, y * full + x + 1, self.samples,
                                      self.seed)[0] for y in ys for x in xs]
        return np.concatenate(out)


#: bytes the render keeps per pixel (colour) and per ray (diagnostics), and the passes
BYTES_PER_PIXEL, BYTES_PER_RAY_DIAGNOSTICS = 16, 13
BYTES_PER_PIXEL_PASSES = 4 * 9
#: the denoiser's guides (albedo, normal), the noisy copy and OIDN's float32 images
#: (colour, guides prefiltered, output)
BYTES_PER_PIXEL_DENOISE = 4 * 6 + 16 + 4 * 3 * 4
#: the denoiser's guides alone (Denoising Data without Denoise)
BYTES_PER_PIXEL_GUIDES = 4 * 6
#: the sidebar's Image block: its float RGBA buffer, the copy ``save_render`` makes to
#: write the EXR it is packed from, and the packed file (``bridge.image.persist``);
#: the three diagnostics images (Diagnostics on) take as much each
BYTES_PER_PIXEL_IMAGE = 3 * 16
#: Blender's Render Result (F12): float32 per channel per pixel, for every view layer
#: and view rendered; writing the file converts Combined into an image buffer of its
#: own (float RGBA) and a byte buffer for display while the Result is still held
BYTES_PER_RESULT_CHANNEL = 4
BYTES_PER_PIXEL_RESULT_WRITE = 16 + 4
#: working memory of one slice per ray it traces (rays, tracer state, hits, shading,
#: secondary rays, the SliceResult), measured with tracemalloc by bench/slice_memory.py
#: (480x270, 16 samples, one slice of each: Schwarzschild demo 1.4-2.2 kB, heat shimmer
#: 1.0-3.7 kB, 7.0 kB with the one-time caches its first slice in a process builds),
#: rounded up to 8 KiB; each worker holds one slice at a time
BYTES_PER_RAY_SLICE = 8 * 1024


def rays_per_slice(width, pixels, samples, slice_rays=None, row_aligned=False) -> int:
    """How many rays the largest slice of a job traces, known before the job exists
    (the job's own slicing, ``pipeline.job.pixels_per_slice``)."""
    return pixels_per_slice(width, pixels, samples, slice_rays, row_aligned) * samples


@dataclasses.dataclass
class MemoryNeeds:
    """What a render allocates besides the scene (bytes), as :func:`memory_needed`
    counts it."""

    buffers: int           # the job's colour, passes, guides, diagnostics
    images: int            # the sidebar's Image blocks, or Blender's Render Result
    slices: int            # every worker's slice working memory
    workers: int           # slices traced at once

    @property
    def total(self) -> int:
        return self.buffers + self.images + self.slices


def available_memory():
    """Bytes the system can give without swapping (Linux MemAvailable, which counts the
    reclaimable page cache; free pages elsewhere), or None when unknown."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def memory_needed(box, samples, engine, diagnostics, workers=1, result_channels=None,
                  denoise=False, denoising_data=False, slice_rays=None) -> MemoryNeeds:
    """What rendering ``box`` with ``samples`` allocates: the job's buffers (colour,
    the engine's passes, the denoiser's images, the sidebar's per-ray diagnostics), the
    sidebar's Image blocks or (``engine``) Blender's Render Result of
    ``result_channels`` float channels (all view layers and views rendered; default
    Combined alone) plus its copy while the file is written, and ``workers`` slices'
    working memory (:data:`BYTES_PER_RAY_SLICE` per ray)."""
    width, height = box[2] - box[0], box[3] - box[1]
    pixels = width * height
    per_pixel = BYTES_PER_PIXEL + (BYTES_PER_PIXEL_PASSES if engine else 0)
    if denoise:
        per_pixel += BYTES_PER_PIXEL_DENOISE
    elif denoising_data:
        per_pixel += BYTES_PER_PIXEL_GUIDES
    buffers = pixels * per_pixel
    if diagnostics and not engine:
        buffers += pixels * samples * BYTES_PER_RAY_DIAGNOSTICS
    if engine:
        channels = 4 if result_channels is None else int(result_channels)
        images = pixels * (channels * BYTES_PER_RESULT_CHANNEL + BYTES_PER_PIXEL_RESULT_WRITE)
    else:
        images = pixels * BYTES_PER_PIXEL_IMAGE * (1 + (3 if diagnostics else 0))
    rays = rays_per_slice(width, pixels, samples, slice_rays, row_aligned=engine)
    slices = -(-pixels * samples // max(rays, 1))
    at_once = max(1, min(int(workers), slices))
    return MemoryNeeds(int(buffers), int(images), at_once * rays * BYTES_PER_RAY_SLICE,
                       at_once)


def check_memory(box, samples, engine, diagnostics, available=None, denoise=False,
                 workers=1, result_channels=None, denoising_data=False,
                 slice_rays=None) -> None:
    """Refuse, before allocating, a render that cannot fit in the memory free now:
    :func:`memory_needed` against 80 % of ``available`` (default
    :func:`available_memory`)."""
    needs = memory_needed(box, samples, engine, diagnostics, workers=workers,
                          result_channels=result_channels, denoise=denoise,
                          denoising_data=denoising_data, slice_rays=slice_rays)
    if available is None:
        available = available_memory()
        if available is None:
            return
    if needs.total > 0.8 * available:
        raise RenderError(
            "Resolution {}x{} with {} samples needs about {:.1f} GB ({:.1f} GB of buffers, "
            "{:.1f} GB of {}, {:.1f} GB for {} worker slice(s)) but only {:.1f} GB of "
            "memory is free: lower the resolution %, the samples{} or Render > "
            "Performance > Threads".format(
                box[2] - box[0], box[3] - box[1], samples, needs.total / 1e9,
                needs.buffers / 1e9, needs.images / 1e9,
                "Blender's Render Result" if engine else "images", needs.slices / 1e9,
                needs.workers, available / 1e9,
                ", Diagnostics" if diagnostics and not engine else ""))


def engine_warnings(scene, camera) -> list:
    """One line per scene setting the engine does not honour (never silently ignored)."""
    out = []
    render = scene.render
    if render.use_motion_blur:
        out.append("Motion blur is not supported by the Symplectic engine: rendered without it")
    if getattr(camera.data, "type", "PERSP") == "PANO":
        out.append("Panoramic cameras are not supported: rendered as perspective")
    if getattr(render, "use_freestyle", False):
        out.append("Freestyle is not supported by the Symplectic engine: lines Blender "
                   "adds for it follow straight rays, not the curved light")
    if getattr(render, "use_multiview", False):
        out.append("Stereoscopy (multi-view) is not supported by the Symplectic engine: "
                   "only the first view is rendered (from the scene camera), the others "
                   "stay empty")
    return out


DIAGNOSTIC_TITLES = {"steps": "Steps", "hamiltonian_error": "Hamiltonian Error",
                     "status": "Termination"}


def diagnostic_image_name(image_name: str, kind: str) -> str:
    """Name of a diagnostics image next to the render, e.g. 'Symplectic Render Steps'."""
    return "{} {}".format(image_name, DIAGNOSTIC_TITLES[kind])
