"""``symplectic.render``: render the scene camera's view with curved rays into an image.

The operator only gathers settings, calls core/bridge and writes the result. The work
is a ``job.RenderJob``: slices of whole pixels (numpy, core and bridge are imported only
when a render starts). In the UI a timer-driven modal operator traces one slice per tick
(progress bar, header "Symplectic: 4/23 slices", ESC cancels and keeps the partial
image); in background mode, or when called from a script (``bpy.ops.symplectic.render()``
runs ``execute``), the slices run synchronously.
Everything that can be checked is checked before any work starts: on an error the
operator reports it and returns ``{'CANCELLED'}`` without touching the file.
"""
from __future__ import annotations

import bpy

import dataclasses
import os

import numpy as np

from .. import core
from ..bridge import embree, scene_export, world_bake
from ..bridge import image as bridge_image
from . import settings as settings_mod
from .job import (UNFINISHED_HINT, ParallelRun, RenderJob, default_workers, report_level,
                  summary)


class RenderError(Exception):
    """A problem to report to the user (no traceback)."""


def prepare_job(context, slice_rays=None):
    """Check everything, then build the ``RenderJob`` of the sidebar render (into the
    named Image); return it and warnings. Raises RenderError (with the message for the
    user) and then has changed nothing."""
    return build_job(context.scene, context.evaluated_depsgraph_get(), slice_rays=slice_rays)


def build_job(scene, depsgraph, slice_rays=None, engine=False, set_time=None):
    """The ``RenderJob`` of ``scene`` as ``depsgraph`` evaluates it (the evaluated camera
    and centre object: animation moves them), and the warnings to report.

    ``engine``: for the Render Engine: no Image datablock is involved, slices are whole
    rows (tiles), the passes and Film Transparent are filled, the border is honoured.
    ``set_time(frame, subframe)``: re-evaluates ``depsgraph`` at another time (the
    engine's ``frame_set``; default ``scene.frame_set``), for the velocities of moving
    emitters (Emitter Velocity: Object Motion); the time is restored afterwards.
    Raises RenderError, having changed nothing.
    """
    camera = scene.camera
    if camera is None or camera.type != 'CAMERA':
        raise RenderError("The scene has no active camera: add one (Shift A > Camera) "
                          "and make it active")
    camera_eval = camera.evaluated_get(depsgraph)
    render = scene.render
    pct = render.resolution_percentage
    width = int(render.resolution_x * pct / 100)
    height = int(render.resolution_y * pct / 100)
    settings = settings_mod.settings_from_scene(scene)
    settings["unit_scale"] = scene.unit_settings.scale_length     # Light Speed 0: physical
    center = scene.symplectic.bh_center
    if center is not None:
        matrix = center.evaluated_get(depsgraph).matrix_world
        settings["center"] = tuple(matrix.translation)
        settings["axis"] = settings_mod.spin_axis(matrix)
    location = tuple(camera_eval.matrix_world.translation)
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
        camera_model = scene_export.camera_model(scene, camera_eval)
        box = (0, 0, camera_model.width, camera_model.height)
        if engine and render.use_border:
            # as Blender sizes the border result: float32 products, truncated
            f32 = np.float32
            x0, x1 = (int(f32(render.border_min_x) * f32(width)),
                      int(f32(render.border_max_x) * f32(width)))
            y0, y1 = (int(f32(render.border_min_y) * f32(height)),
                      int(f32(render.border_max_y) * f32(height)))
            x0, y0 = min(max(x0, 0), width - 1), min(max(y0, 0), height - 1)
            x1, y1 = max(min(x1, width), x0 + 1), max(min(y1, height), y0 + 1)
            box = (x0, y0, x1, y1)
        check_memory(box, plan.samples, engine, settings["diagnostics"])
        rays = RaySource(camera_model, box, plan.samples, plan.seed)
        # the camera must be a valid observer: every origin on a coarse grid of the image
        # (all of them coincide for a pinhole; orthographic origins span the view plane)
        plan.field.check_observer(rays.probe_origins())
    except ValueError as exc:
        raise RenderError(str(exc)) from None
    field, options = plan.field, plan.options

    clip_end = camera_eval.data.clip_end
    exported = scene_export.export_scene(depsgraph, for_render=True)
    # a world set-up not read exactly is baked by Cycles, once per render and frame
    world_bake.bake_into(exported, scene)
    warnings = (list(exported.warnings) + plan.warnings
                + settings_mod.indirect_warnings(settings))
    motion = None
    if plan.moving_emitters and len(exported.instance_keys):
        motion, notes = emitter_motion(scene, depsgraph, exported, plan.light_speed, set_time)
        warnings += notes
    if engine:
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
    if camera_model.type != "ORTHO" and camera_model.clip_start > 0:
        # Clip Start: surfaces nearer the camera are not seen (orthographic cameras start
        # their rays on the clip plane already)
        intersect = core.intersect.NearClip(intersect, camera_model.location,
                                            camera_model.clip_start)
    disk_geometry = None
    if plan.disk is not None:
        # the disk is one more geometry, after the scene's mesh instances: an opaque
        # emitter that camera rays, reflected / refracted / bounce rays and shadow rays
        # all see (it casts shadows on the scene)
        disk_geometry = len(exported.object_pass_index)
        disk_intersect = plan.disk.intersector(disk_geometry)
        intersect = core.intersect.union(intersect, disk_intersect)
        shadow_intersect = core.intersect.union(shadow_intersect, disk_intersect)
        if ray_intersectors is not None:   # every kind of ray sees the disk, as above
            ray_intersectors = dataclasses.replace(ray_intersectors, **{
                ray: core.intersect.union(getattr(ray_intersectors, ray), disk_intersect)
                for ray in core.intersect.RAY_TYPES})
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
    job = RenderJob(field, rays, None, jw, jh, plan.samples, options, intersect,
                    exported.shading, diagnostics=settings["diagnostics"] and not engine,
                    slice_rays=slice_rays, trace=plan.trace, passes=engine,
                    transparent=engine and render.film_transparent,
                    object_pass_index=exported.object_pass_index,
                    triangle_material_pass=exported.triangle_material_pass,
                    row_aligned=engine, clip_end=clip_end,
                    frequency_shift=(settings["phenomenon"] == "BLACK_HOLE"
                                     and bool(settings.get("bh_frequency_shift", False))),
                    shadow_intersect=shadow_intersect, seed=plan.seed,
                    disk=plan.disk, disk_geometry=disk_geometry, motion=motion,
                    ray_intersectors=ray_intersectors,
                    diffuse_bounces=settings_mod.diffuse_bounces(settings),
                    coat_reflections=bool(settings.get(
                        "coat_reflections", core.secondary.DEFAULT_COAT_REFLECTIONS)),
                    pixel_angle=camera_model.pixel_angle(),
                    scene_bounds=(settings_mod.padded_bounds(exported.triangles)
                                  if len(exported.triangles) else None))
    job.settings = settings
    job.box = box                            # where the job's pixels sit in the frame
    # Blender's own Render > Performance > Threads decides how many cores we take
    job.workers = (int(render.threads) if getattr(render, "threads_mode", "AUTO") == 'FIXED'
                   else default_workers())
    return job, warnings


def emitter_motion(scene, depsgraph, exported, light_speed, set_time=None):
    """The ``core.relativity.RigidMotion`` of the exported mesh instances (velocities from
    ``scene_export.read_motion``, the scene's time restored), and the warnings: the
    camera's and lights' own motion is not applied. RenderError for an object whose
    vertices move as fast as light (at the Light Speed)."""
    linear, offset, moved = scene_export.read_motion(scene, depsgraph, exported, set_time,
                                                     for_render=True)
    motion = core.relativity.RigidMotion(linear, offset, light_speed)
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


def check_memory(box, samples, engine, diagnostics, available=None) -> None:
    """Refuse, before allocating, a render whose buffers cannot fit: the image's colour
    (and passes), the per-ray diagnostics, and a slice per worker (bounded)."""
    pixels = (box[2] - box[0]) * (box[3] - box[1])
    need = pixels * (BYTES_PER_PIXEL + (BYTES_PER_PIXEL_PASSES if engine else 0))
    if diagnostics and not engine:
        need += pixels * samples * BYTES_PER_RAY_DIAGNOSTICS
    if available is None:
        available = available_memory()
        if available is None:
            return
    if need > 0.8 * available:
        raise RenderError(
            "Resolution {}x{} with {} samples needs about {:.1f} GB for its buffers but only "
            "{:.1f} GB of memory is free: lower the resolution %{}".format(
                box[2] - box[0], box[3] - box[1], samples, need / 1e9, available / 1e9,
                " or turn Diagnostics off" if diagnostics else ""))


def engine_warnings(scene, camera) -> list:
    """One line per scene setting the engine does not honour (never silently ignored)."""
    out = []
    render = scene.render
    if render.use_motion_blur:
        out.append("Motion blur is not supported by the Symplectic engine: rendered without it")
    if getattr(camera.data, "type", "PERSP") == "PANO":
        out.append("Panoramic cameras are not supported: rendered as perspective")
    return out


DIAGNOSTIC_TITLES = {"steps": "Steps", "hamiltonian_error": "Hamiltonian Error",
                     "status": "Termination"}


def diagnostic_image_name(image_name: str, kind: str) -> str:
    """Name of a diagnostics image next to the render, e.g. 'Symplectic Render Steps'."""
    return "{} {}".format(image_name, DIAGNOSTIC_TITLES[kind])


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


def describe(exc) -> str:
    """An exception as one line for the user (MemoryError has no message of its own)."""
    if isinstance(exc, MemoryError):
        return "out of memory: lower the resolution % or the samples"
    text = str(exc).strip().splitlines()
    return text[0] if text else type(exc).__name__


def progress_text(job) -> str:
    """Header line while rendering: slices done and the time left at the rate so far."""
    text = "Symplectic: {}/{} slices".format(job.done, job.total)
    if 0 < job.done < job.total and job.seconds > 0:
        left = job.seconds / job.done * (job.total - job.done)
        text += ", about {:.0f} s left".format(left) if left < 120 else \
            ", about {:.0f} min left".format(left / 60)
    return text


#: modal renders in progress (one at a time: a second is refused, not run over the first)
_RUNNING = set()


class SYMPLECTIC_OT_render(bpy.types.Operator):
    """Render the active camera's view with curved rays into an image"""
    bl_idname = "symplectic.render"
    bl_label = "Render"
    bl_options = {'REGISTER'}

    _job = None
    _run = None
    _timer = None
    _area = None

    @classmethod
    def poll(cls, context):
        return context.scene is not None and hasattr(context.scene, "symplectic")

    def _prepare(self, context):
        if _RUNNING:
            self.report({'ERROR'}, "A Symplectic render is already running: wait for it or "
                        "press Esc to stop it")
            return None
        try:
            job, warnings = prepare_job(context)
        except RenderError as exc:
            self.report({'ERROR'}, str(exc))
            return None
        for warning in warnings:
            self.report({'WARNING'}, warning)
        return job

    def _finish(self, context, job):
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
            self._run = ParallelRun(job, job.workers).start()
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

    def modal(self, context, event):
        job = self._job
        if event.type == 'ESC' and event.value == 'PRESS':
            self._run.cancel()
            self._end(context)
            self._finish(context, job)
            return {'CANCELLED'}
        if event.type != 'TIMER':
            return {'PASS_THROUGH'}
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
