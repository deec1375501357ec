"""The World as Blender evaluates it: baked by Cycles into an equirectangular map.

``scene_export`` reads a few world set-ups exactly (a Background colour, an
equirectangular Environment Texture through an optional Mapping node, an unlinked
Strength). Any other node set-up (Sky Texture, gradients, Mix nodes, a linked Strength,
mirror-ball projections, ...) would otherwise be flattened; instead, once per render
and frame, Cycles renders the world alone through an equirectangular panoramic camera
at the origin, and the float map becomes ``World(texture=map, strength=1)``: escaped
rays look it up in their direction at infinity (``core.render.shading.equirectangular_uv``)
and the diffuse ambient takes its solid-angle mean.

How: a temporary scene that links the same World (nothing else in it), a panoramic
camera turned so that the map is in ``equirectangular_uv``'s orientation (Cycles'
panorama looks along the camera's -Z with +Y up and u growing to the camera's +X;
:data:`CAMERA_ROTATION` puts world +X at the centre, +Z up, +Y a quarter to the left),
a box pixel filter one pixel wide (each texel is its pixel's mean radiance, so a sun
smaller than a texel keeps its power), a 32-bit EXR in a temporary folder read back
with ``bpy.data.images.load``; then the scene, camera, images and files are removed
and the user's data is as it was.

Limits: what is baked is what a camera ray sees (a Light Path node's "Is Camera Ray"
is 1); a Sky Texture's sun is a few texels at 1024 x 512 (0.35 deg each, the sun disc
0.5 deg): its power is kept, its shape is blurred by the bilinear lookup, and it lights
surfaces only through the ambient mean (no sun shadow). ``render_pre``/``render_post``
handlers of the user run for the bake's render too. F12 in Blender's window renders in
a thread of its own, where a nested render would race the window's render state: there
the World is written to a temporary .blend (by Blender's main thread, through a timer
the engine registers: the window may be changing the data meanwhile) and a separate
Blender in the background bakes it the same way (``world_bake_child.py``; about 2-3 s
more for its start; its temporary files go into ours), which leaves the user's
session, Render Result included, untouched. It cannot be cancelled while it runs
(at most CHILD_TIMEOUT).
"""
from __future__ import annotations

import math
import os
import queue
import shutil
import tempfile
import threading

import numpy as np

#: the baked map's size and Cycles samples per texel (a smooth sky is clean at 16 with
#: a box filter: the only noise is a texel's own variation; 1.7 s on 2 cores)
BAKE_WIDTH, BAKE_HEIGHT, BAKE_SAMPLES = 1024, 512, 16
#: Euler XYZ of the panoramic camera: camera -Z -> world +X, camera +Y -> world +Z
CAMERA_ROTATION = (math.pi / 2, 0.0, -math.pi / 2)
_TEMP_NAME = "Symplectic World Bake"
#: seconds the separate Blender of an off-main-thread bake may take
CHILD_TIMEOUT = 300


class WorldBakeError(RuntimeError):
    """Cycles could not bake the world (the reason is in the message)."""


def _check(value, name, low, high) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) \
            or not low <= value <= high:
        raise ValueError(f"{name} must be an integer in [{low}, {high}], got {value!r}")
    return int(value)


def bake_world(world, frame: int = 1, subframe: float = 0.0, width: int = BAKE_WIDTH,
               height: int = BAKE_HEIGHT, samples: int = BAKE_SAMPLES, seed: int = 0,
               threads: int = 0) -> np.ndarray:
    """(height, width, 4) float32 linear radiance of ``world`` (alpha 1), row 0 = bottom,
    in ``core.render.shading.equirectangular_uv``'s orientation, as Cycles renders it at
    ``frame`` + ``subframe``. ``threads`` 0: Cycles' automatic count. Off Blender's
    main thread (F12 in Blender's window renders in a thread of its own, where a nested
    render is not safe) a separate Blender bakes it (:func:`_bake_in_child`). Raises
    WorldBakeError."""
    width = _check(width, "width", 2, 16384)
    height = _check(height, "height", 1, 8192)
    samples = _check(samples, "samples", 1, 65536)
    _check(threads, "threads", 0, 1024)
    if world is None:
        raise ValueError("world must be a World datablock, got None")
    world = getattr(world, "original", world)
    args = (world, int(frame), float(subframe), width, height, samples, int(seed),
            int(threads))
    if threading.current_thread() is not threading.main_thread():
        # Blender starts a render only from its main thread; a render job's thread (F12
        # in Blender's window) calling the operator would race the UI's own render
        # state: there a separate Blender bakes it
        return _bake_in_child(*args)
    return _bake(*args)


#: seconds the render thread waits for Blender's main thread to write the World
MAIN_THREAD_TIMEOUT = 30.0


#: work handed to Blender's main thread by render threads (:func:`_on_main_thread`),
#: run by the timer :func:`register_main_thread_runner` registers (Blender's documented
#: pattern for reacting to other threads)
_MAIN_QUEUE = queue.Queue()


def _run_queued():
    while True:
        try:
            job = _MAIN_QUEUE.get_nowait()
        except queue.Empty:
            return 0.25                # seconds to the next look
        job()


def register_main_thread_runner() -> None:
    """Register the main-thread timer that runs :func:`_on_main_thread`'s work (the
    render engine's registration calls this, from the main thread)."""
    import bpy
    if not bpy.app.timers.is_registered(_run_queued):
        bpy.app.timers.register(_run_queued, first_interval=0.25, persistent=True)


def unregister_main_thread_runner() -> None:
    import bpy
    if bpy.app.timers.is_registered(_run_queued):
        bpy.app.timers.unregister(_run_queued)


def _on_main_thread(call):
    """Run ``call()`` on Blender's main thread and wait for it: writing a .blend reads
    the session's data, which the window's main thread may be changing while F12
    renders. With a window, the main thread's timer (:func:`register_main_thread_runner`)
    does it; in the background (no window, nothing else changes the data; the bpy
    module) it runs here. WorldBakeError when the main thread does not get to it in
    MAIN_THREAD_TIMEOUT."""
    import bpy
    if bpy.app.background or threading.current_thread() is threading.main_thread():
        return call()
    done = threading.Event()
    box = {}

    def job():
        try:
            box["value"] = call()
        except Exception as exc:       # handed to the waiting render thread
            box["error"] = exc
        done.set()
    _MAIN_QUEUE.put(job)
    if not done.wait(MAIN_THREAD_TIMEOUT):
        raise WorldBakeError("Blender's main thread did not write the world for the "
                             f"separate bake within {MAIN_THREAD_TIMEOUT:g} s")
    if "error" in box:
        raise WorldBakeError(f"writing the world for the separate bake failed "
                             f"({box['error']})")
    return box.get("value")


def call_on_main_thread_soon(call) -> None:
    """Run ``call()`` on Blender's main thread without waiting for it: at once in the
    background or on the main thread, else from the main thread's timer
    (:func:`register_main_thread_runner`). For a render thread's small writes to the
    session's data (the engine's Last Render warnings), which the window's main thread
    may be drawing at the same time."""
    import bpy
    if bpy.app.background or threading.current_thread() is threading.main_thread():
        call()
    else:
        _MAIN_QUEUE.put(call)


def child_command(script: str, args) -> list:
    """The command that runs ``script`` with ``args`` in a Blender of its own: the
    Blender executable in the background with factory settings (no user add-ons or
    startup file), or, under the bpy module (no executable), its Python. Either way a
    ``--`` ends the command's own options: the script reads what follows the first
    ``--``, so an argument such as a World named ``--`` or ``-P`` stays an argument."""
    import sys
    import bpy
    binary = bpy.app.binary_path
    if binary and os.path.basename(binary).lower().startswith("blender"):
        return [binary, "--background", "--factory-startup", "--python-exit-code", "1",
                "--python", script, "--", *args]
    return [sys.executable, script, "--", *args]


def _bake_in_child(world, frame, subframe, width, height, samples, seed,
                   threads) -> np.ndarray:
    """:func:`_bake` in a separate Blender process (``world_bake_child.py``): the World
    and what it uses (images by absolute path, node groups, its animation) are written
    to a temporary .blend, baked there, and the map read back."""
    import subprocess
    import bpy
    folder = tempfile.mkdtemp(prefix="symplectic-world-")
    try:
        blend = os.path.join(folder, "world.blend")
        out = os.path.join(folder, "world.npy")
        _on_main_thread(lambda: bpy.data.libraries.write(
            blend, {world}, path_remap="ABSOLUTE", fake_user=True))
        script = os.path.join(os.path.dirname(os.path.abspath(__file__)),
                              "world_bake_child.py")
        args = [blend, world.name, out, str(frame), repr(float(subframe)), str(width),
                str(height), str(samples), str(seed), str(threads)]
        # the child's own temporary files (its EXR) go into our folder, removed below
        # even when it is killed
        env = dict(os.environ, TMPDIR=folder, TEMP=folder, TMP=folder)
        flags = getattr(subprocess, "CREATE_NO_WINDOW", 0) if os.name == "nt" else 0
        try:
            proc = subprocess.run(child_command(script, args), capture_output=True,
                                  text=True, timeout=CHILD_TIMEOUT, env=env,
                                  creationflags=flags)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise WorldBakeError(f"the separate Blender that bakes it did not run ({exc})")
        if proc.returncode != 0 or not os.path.exists(out):
            lines = [ln for ln in ((proc.stderr or "") + "\n" + (proc.stdout or ""))
                     .splitlines() if ln.strip()]
            why = " / ".join(ln.strip() for ln in lines[-2:]) if lines else "no output"
            raise WorldBakeError("the separate Blender that bakes it failed (exit "
                                 f"{proc.returncode}: {why})")
        pixels = np.load(out)
        if pixels.shape != (height, width, 4) or not np.all(np.isfinite(pixels)):
            raise WorldBakeError(f"the separate Blender's map is {pixels.shape}, or not "
                                 "finite")
        return pixels.astype(np.float32)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _bake(world, frame, subframe, width, height, samples, seed, threads) -> np.ndarray:
    import bpy
    before = {kind: set(getattr(bpy.data, kind)) for kind in
              ("scenes", "objects", "cameras", "images")}
    folder = tempfile.mkdtemp(prefix="symplectic-world-")
    path = os.path.join(folder, "world.exr")
    try:
        scene = bpy.data.scenes.new(_TEMP_NAME)
        scene.world = world
        try:
            scene.render.engine = "CYCLES"
        except TypeError:
            raise WorldBakeError("Cycles is not available in this Blender") from None
        cycles = scene.cycles
        cycles.device = "CPU"
        cycles.samples = samples
        cycles.use_adaptive_sampling = False
        cycles.use_denoising = False
        cycles.seed = seed
        cycles.use_animated_seed = False
        cycles.pixel_filter_type = "BOX"
        cycles.filter_width = 1.0
        cycles.sample_clamp_direct = 0.0
        cycles.sample_clamp_indirect = 0.0
        render = scene.render
        render.resolution_x, render.resolution_y = width, height
        render.resolution_percentage = 100
        render.pixel_aspect_x = render.pixel_aspect_y = 1.0
        render.use_border = False
        render.film_transparent = False
        render.use_motion_blur = False
        render.use_compositing = False
        render.use_sequencer = False
        if threads:
            render.threads_mode, render.threads = "FIXED", threads
        render.filepath = path
        render.use_file_extension = False
        settings = render.image_settings
        settings.file_format = "OPEN_EXR"
        settings.color_depth = "32"
        scene.frame_set(frame, subframe=subframe)

        data = bpy.data.cameras.new(_TEMP_NAME)
        data.type = "PANO"
        data.panorama_type = "EQUIRECTANGULAR"
        data.latitude_min, data.latitude_max = -math.pi / 2, math.pi / 2
        data.longitude_min, data.longitude_max = -math.pi, math.pi
        camera = bpy.data.objects.new(_TEMP_NAME, data)
        camera.location = (0.0, 0.0, 0.0)
        camera.rotation_mode = "XYZ"
        camera.rotation_euler = CAMERA_ROTATION
        scene.collection.objects.link(camera)
        scene.camera = camera

        # the scene through the context, not the operator's ``scene`` argument: with the
        # argument Blender evaluates the world's animation at frame 1 whatever the frame
        with bpy.context.temp_override(scene=scene):
            result = bpy.ops.render.render(write_still=True)
        if "FINISHED" not in result or not os.path.exists(path):
            raise WorldBakeError(f"the Cycles render did not finish ({sorted(result)})")
        image = bpy.data.images.load(path, check_existing=False)
        w, h = image.size
        if (w, h) != (width, height) or image.channels != 4:
            raise WorldBakeError(f"the baked map is {w}x{h}x{image.channels}, "
                                 f"not {width}x{height}x4")
        flat = np.empty(w * h * 4, np.float32)
        image.pixels.foreach_get(flat)
        pixels = flat.reshape(h, w, 4)
        if not np.all(np.isfinite(pixels[:, :, :3])):
            raise WorldBakeError("the baked map has NaN or infinite texels")
        pixels[:, :, 3] = 1.0
        return pixels
    finally:
        for kind in ("images", "objects", "cameras", "scenes"):
            collection = getattr(bpy.data, kind)
            for block in [b for b in collection if b not in before[kind]]:
                collection.remove(block)
        shutil.rmtree(folder, ignore_errors=True)


def bake_into(exported, scene, **options) -> bool:
    """Replace the flattened world of a ``SceneExport`` by Cycles' bake of it.

    Nothing happens when the world was read exactly (``exported.world_flattened`` is
    empty). On success the world becomes the baked map (strength 1) and the flattening
    warnings are dropped; on failure they stay, with one more line saying why the bake
    failed. Returns whether a map was baked."""
    if not exported.world_flattened or scene.world is None:
        return False
    from ..core.render.shading import World
    world = scene.world
    render = scene.render
    threads = int(render.threads) if getattr(render, "threads_mode", "AUTO") == "FIXED" else 0
    try:
        texture = bake_world(world, scene.frame_current, scene.frame_subframe,
                             threads=threads, **options)
    except WorldBakeError as exc:
        exported.warnings.append(f"world '{world.name}': Cycles could not bake it ({exc}); "
                                 "it is flattened as said above")
        return False
    exported.shading.world = World(color=(0.0, 0.0, 0.0), strength=1.0, texture=texture)
    exported.warnings[:] = [w for w in exported.warnings if w not in exported.world_flattened]
    exported.world_flattened = []
    return True
