"""Screenshots of the extension's UI in a real Blender (4.2+) window, for the README.

Writes, under ``docs/images/`` by default:

* ``ui_render_properties.png``: the Properties editor's Render tab with the render engine
  set to "Symplectic", its panels for the Schwarzschild (black hole) demo scene;
* ``ui_render_properties_medium.png``: the same for the Heat Shimmer demo (a medium);
* ``ui_sidebar.png``: the "Symplectic" tab of the 3D View sidebar (black-hole scene);
* ``ui_viewport_first.png`` / ``ui_viewport_rendered.png``: the 3D View in Rendered
  shading through the black-hole demo's camera, at its first (coarse) image and when
  every pass is done (``--no-viewport`` skips them);
* ``ui_render_result.png``: the Render Result window after an F12 render
  (``render.render('INVOKE_DEFAULT')``, the F12 operator) of the black-hole demo at
  ``--render-size`` (480x360, the demo's own) with 4 samples (about 17 s on 2 cores);
  ``--no-render`` skips it.

How to run (needs ``blender`` >= 4.2 and ``xvfb-run`` on PATH, and Pillow + numpy for the
cropping, e.g. the project's .venv)::

    .venv/bin/python scripts/build_extension.py --output-dir /tmp/zips
    .venv/bin/python scripts/screenshot_panel.py \
        --zip /tmp/zips/symplectic_raytracing-0.1.0-linux_x64.zip
    .venv/bin/python scripts/screenshot_panel.py        # no --zip: links this source tree

Where the system's Blender is older than 4.2 (Debian bookworm ships 3.4.1), run Blender
in a Debian trixie chroot (Blender 4.3.2): ``scripts/screenshot_chroot.sh`` builds the
chroot, runs this script in it with ``--raw-dir`` (Blender only: full-window screenshots
plus ``regions.json``, no Pillow needed) and crops here with ``--crop-from``.

Run with a plain Python, the script is the driver: it makes temporary Blender user
folders (``BLENDER_USER_RESOURCES``, ``XDG_CACHE_HOME``, ``TMPDIR``, ``HOME``: nothing is
written to ~), installs the extension there (``blender -c extension install-file`` of the
zip, which also installs its embreex wheel, or a symlink of this source tree into the
``user_default`` extensions repository, as scripts/render.py's ``Extension`` does), saves a
start-up .blend (so no splash screen is shown), starts a real Blender window under Xvfb
(``xvfb-run -a -s "-screen 0 1920x1080x24 -fbdir DIR"``) with this same file as
``--python`` script, and crops the screenshots to the areas whose coordinates Blender
reported. The screenshots are Xvfb's own framebuffer (``DIR/Xvfb_screen0``, an X window
dump, copied at each shot), because Blender 4.3's ``screen.screenshot`` reads back an
all-black image under Xvfb's software OpenGL (Mesa llvmpipe); without
``$SYMPLECTIC_SHOT_FBDIR`` the script falls back to ``screen.screenshot``.

Run inside Blender (``blender --enable-event-simulate start.blend --python
scripts/screenshot_panel.py -- OUT [--no-render]``, what the driver does), it enables the
extension, builds the demo scenes with ``symplectic.add_demo_scene``, selects the engine,
enlarges the Properties editor (``screen.area_move``), shows its Render tab, opens the 3D
View sidebar on its "Symplectic" tab (``Region.active_panel_category``, or simulated
clicks down the tab strip where that is missing), renders with the F12 operator, copies the
framebuffer for each state, writes the areas' coordinates to
``OUT/regions.json`` and quits. Tested with Debian trixie's Blender 4.3.2 under Xvfb.
"""
import json
import os
import sys

EXTENSION_ID = "symplectic_raytracing"
REPO = "user_default"
MODULE = "bl_ext.{}.{}".format(REPO, EXTENSION_ID)
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT_OUT = os.path.join(ROOT, "docs", "images")
UI_SCALE = 1.0
PROPERTIES_WIDTH = 560    # pixels of the enlarged Properties editor
SIDEBAR_EXTRA = 100       # widen the 3D View sidebar by this many (unscaled) pixels
BOTTOM_MARGIN = 10        # pixels of background kept below the panels
RENDER_TIMEOUT = 240.0    # seconds to wait for the F12 render
RENDER_SAMPLES = 4        # pixel samples of the F12 render (the demo preset has 1)
SCREEN = (1920, 1080)     # the Xvfb screen
RENDER_WINDOW_CENTRE = (560, 560)   # window pixels, y up
#: the Xvfb ``-fbdir`` folder: its ``Xvfb_screen0`` (XWD) is the screen's framebuffer
FBDIR_ENV = "SYMPLECTIC_SHOT_FBDIR"


# --------------------------------------------------------------------------- inside Blender

def _log(*args):
    print("SCREENSHOT:", *args, flush=True)


def _in_blender(argv):
    import shutil

    import addon_utils
    import bpy

    import time

    out_dir = argv[0]
    do_render = "--no-render" not in argv
    do_viewport = "--no-viewport" not in argv
    render_size = (480, 360)
    if "--render-size" in argv:
        w, h = argv[argv.index("--render-size") + 1].lower().split("x")
        render_size = (int(w), int(h))

    prefs = bpy.context.preferences
    prefs.view.ui_scale = UI_SCALE
    prefs.view.show_splash = False
    prefs.system.use_region_overlap = False   # opaque sidebar: readable on any viewport
    prefs.view.render_display_type = 'WINDOW'  # F12 opens the Render Result window

    addon_utils.extensions_refresh(ensure_wheels=True)
    addon_utils.enable(MODULE, default_set=True, handle_error=None)
    if not hasattr(bpy.types.Scene, "symplectic"):
        _log("ERROR the extension did not register")
        bpy.ops.wm.quit_blender()
        return
    _log("extension enabled:", MODULE, "embreex:", _has_embreex())
    _demo_scenes_shim(bpy)

    boxes = {}

    def window():
        return bpy.context.window_manager.windows[0]

    def area_of(kind, win=None):
        win = win or window()
        areas = [a for a in win.screen.areas if a.type == kind]
        return max(areas, key=lambda a: a.width * a.height) if areas else None

    def box(thing):
        return {"x": thing.x, "y": thing.y, "width": thing.width, "height": thing.height}

    def shoot(name, win, thing, trim=True):
        fbdir = os.environ.get(FBDIR_ENV)
        if fbdir:   # the X server's own pixels (screen.screenshot reads black here)
            shutil.copy(os.path.join(fbdir, "Xvfb_screen0"),
                        os.path.join(out_dir, name[:-4] + ".xwd"))
        else:
            with bpy.context.temp_override(window=win):
                bpy.ops.screen.screenshot(filepath=os.path.join(out_dir, name))
        boxes[name] = {"window": [win.width, win.height], "window_pos": [win.x, win.y],
                       "box": box(thing), "trim": trim}
        _log("shot", name, boxes[name])

    def demo(name):
        win = window()
        view = area_of('VIEW_3D')
        with bpy.context.temp_override(window=win, area=view):
            bpy.ops.symplectic.add_demo_scene(demo=name)
        scene = win.scene
        scene.render.engine = 'SYMPLECTIC'
        _log("demo", name, "scene", scene.name, "engine", scene.render.engine)
        return scene

    def tag_redraw():
        for area in window().screen.areas:
            area.tag_redraw()

    mouse = [0, 0]

    def move(win, x, y):
        mouse[:] = [int(x), int(y)]
        win.event_simulate(type='MOUSEMOVE', value='NOTHING', x=mouse[0], y=mouse[1])

    def press(win, value):
        win.event_simulate(type='LEFTMOUSE', value=value, x=mouse[0], y=mouse[1])

    drawn = {"main": False}

    def note_drawn(_panel, _context):   # appended to the sidebar's main panel
        drawn["main"] = True

    def steps():
        """Generator driven by the timer: each ``yield`` waits that many seconds."""
        scale = prefs.view.ui_scale
        win = window()
        _log("window", win.width, win.height,
             [(a.type, a.x, a.y, a.width, a.height) for a in win.screen.areas])

        # --- enlarge the Properties editor: wider, and the Outliner above it pushed up
        props = area_of('PROPERTIES')
        with bpy.context.temp_override(window=win, area=props):
            bpy.ops.screen.area_move(x=props.x, y=props.y + props.height // 2,
                                     delta=-(PROPERTIES_WIDTH - props.width))
        yield 0.3
        props = area_of('PROPERTIES')
        outliner = area_of('OUTLINER')
        if outliner is not None:
            with bpy.context.temp_override(window=win, area=props):
                bpy.ops.screen.area_move(x=props.x + props.width // 2,
                                         y=props.y + props.height,
                                         delta=outliner.height)   # as far as it goes
        yield 0.3
        props = area_of('PROPERTIES')
        props.spaces.active.context = 'RENDER'
        _log("properties", box(props))

        # --- (a) Render Properties, black hole
        demo("schwarzschild")
        tag_redraw()
        yield 1.0
        shoot("ui_render_properties.png", window(), area_of('PROPERTIES'))

        # --- (c) the 3D View sidebar, "Symplectic" tab, same scene
        win = window()
        view = area_of('VIEW_3D')
        space = view.spaces.active
        space.show_region_ui = True
        yield 0.5
        region = next(r for r in view.regions if r.type == 'UI')
        y = region.y + region.height // 2     # widen it: drag its left edge
        move(win, region.x + 2, y)
        yield 0.1
        press(win, 'PRESS')
        for x in range(region.x + 2, region.x + 2 - int(SIDEBAR_EXTRA * scale), -20):
            move(win, x, y)
            yield 0.02
        press(win, 'RELEASE')
        yield 0.3
        region = next(r for r in view.regions if r.type == 'UI')
        panel_type = bpy.types.SYMPLECTIC_PT_main
        panel_type.append(note_drawn)
        if hasattr(region, "active_panel_category"):
            try:
                region.active_panel_category = "Symplectic"
            except (TypeError, AttributeError, ValueError) as exc:
                _log("active_panel_category not set:", exc)
            view.tag_redraw()
            yield 0.5
        if not drawn["main"]:       # click down the tab strip until the panels are drawn
            tab_x = region.x + region.width - int(10 * scale)
            top = region.y + region.height - int(5 * scale)
            for tab_y in range(top, region.y, -int(12 * scale)):
                drawn["main"] = False
                move(win, tab_x, tab_y)
                yield 0.05
                press(win, 'PRESS')
                press(win, 'RELEASE')
                view.tag_redraw()
                yield 0.25
                if drawn["main"]:
                    _log("Symplectic tab clicked at", tab_x, tab_y)
                    break
        move(win, view.x + 200, view.y + 200)   # mouse off the sidebar (no tooltip)
        panel_type.remove(note_drawn)
        if not drawn["main"]:
            _log("ERROR Symplectic sidebar tab not found")
        else:
            view.tag_redraw()
            yield 0.6
            region = next(r for r in view.regions if r.type == 'UI')
            shoot("ui_sidebar.png", window(), region)

        # --- (b) Render Properties, heat shimmer (a medium)
        demo("heat_shimmer")
        tag_redraw()
        yield 1.0
        shoot("ui_render_properties_medium.png", window(), area_of('PROPERTIES'))

        # --- (d) the Rendered viewport, black hole, through the camera
        if do_viewport:
            demo("schwarzschild")
            win = window()
            view = area_of('VIEW_3D')
            space = view.spaces.active
            space.show_region_ui = False
            region = next(r for r in view.regions if r.type == 'WINDOW')
            with bpy.context.temp_override(window=win, area=view, region=region):
                bpy.ops.view3d.view_camera()
            yield 0.5
            viewport_mod = sys.modules.get(MODULE + ".operators.viewport")
            space.shading.type = 'RENDERED'
            view.tag_redraw()
            started = time.monotonic()
            waited = 0.0
            while waited < RENDER_TIMEOUT:
                sessions = list(getattr(viewport_mod, "SESSIONS", ()))
                if any(s.first_image_seconds is not None for s in sessions):
                    break
                yield 0.1
                waited = time.monotonic() - started
            sessions = list(getattr(viewport_mod, "SESSIONS", ()))
            _log("viewport first image:", [(s.first_image_seconds, s.message)
                                           for s in sessions])
            yield 0.3
            shoot("ui_viewport_first.png", win, view)
            while waited < RENDER_TIMEOUT and not any(s.done for s in sessions):
                yield 0.5
                waited = time.monotonic() - started
                sessions = list(getattr(viewport_mod, "SESSIONS", ()))
            yield 0.5
            _log("viewport done after", round(waited, 1), "s:",
                 [(s.done, s.message, s.warnings) for s in sessions])
            shoot("ui_viewport_rendered.png", win, view)
            space.shading.type = 'SOLID'             # the F12 shot below: a plain view
            yield 0.5

        # --- (e) F12 and the Render Result window, black hole at a small size
        if do_render:
            scene = demo("schwarzschild")
            scene.render.resolution_x, scene.render.resolution_y = render_size
            scene.render.resolution_percentage = 100
            scene.symplectic.samples = RENDER_SAMPLES
            yield 0.5
            win = window()
            done = {"complete": False, "cancel": False}

            def on_complete(*_args):
                done["complete"] = True

            def on_cancel(*_args):
                done["cancel"] = True

            bpy.app.handlers.render_complete.append(on_complete)
            bpy.app.handlers.render_cancel.append(on_cancel)
            # The Render Result window opens centred on the (simulated) mouse: on the
            # screen, away from the X pointer that Xvfb draws at the screen's centre.
            move(win, *RENDER_WINDOW_CENTRE)
            yield 0.2
            view = area_of('VIEW_3D')
            with bpy.context.temp_override(window=win, area=view):
                bpy.ops.render.render('INVOKE_DEFAULT')
            _log("F12 started", render_size)
            waited = 0.0
            while not (done["complete"] or done["cancel"]) and waited < RENDER_TIMEOUT:
                yield 1.0
                waited += 1.0
            yield 1.5                                # the window redraws the last tiles
            engine_mod = sys.modules.get(MODULE + ".operators.engine")
            last = getattr(engine_mod, "LAST_RENDER", {})
            _log("render", done, "after", waited, "s:",
                 {k: v for k, v in last.items() if k in ("ok", "stats", "warnings", "error")})
            wins = [w for w in bpy.context.window_manager.windows if w != win]
            if done["complete"] and last.get("ok", True) and wins:
                result = wins[-1]
                image_area = area_of('IMAGE_EDITOR', result)
                if image_area is not None:          # the whole image in view
                    region = next(r for r in image_area.regions if r.type == 'WINDOW')
                    with bpy.context.temp_override(window=result, area=image_area,
                                                   region=region):
                        bpy.ops.image.view_all(fit_view=True)
                    yield 0.8
                shoot("ui_render_result.png", result,
                      type("Whole", (), {"x": 0, "y": 0, "width": result.width,
                                         "height": result.height})(), trim=False)
            else:
                _log("ERROR no Render Result window shot (windows: {})".format(len(wins)))

        with open(os.path.join(out_dir, "regions.json"), "w") as fh:
            json.dump(boxes, fh, indent=1)
        _log("done")
        bpy.ops.wm.quit_blender()

    gen = steps()

    def tick():
        try:
            return next(gen)
        except StopIteration:
            return None
        except Exception:
            import traceback
            traceback.print_exc()
            _log("ERROR inside the shot script")
            bpy.ops.wm.quit_blender()
            return None

    bpy.app.timers.register(tick, first_interval=1.0)


def _demo_scenes_shim(bpy):
    """Work around bridge/demo_scenes.py on Blender < 5.0 (for these screenshots only).

    There ``bpy.data.materials.new`` / ``worlds.new`` make a datablock with
    ``use_nodes = False`` and ``node_tree = None`` (5.0 gives every new material and
    world a node tree), so ``_material`` / ``_world`` fail with "'NoneType' object has
    no attribute 'nodes'". The fix belongs in demo_scenes (``use_nodes = True`` before
    ``.node_tree``); until it is there, recompile those two functions from their own
    source with that one line added. A no-op where a new material has a node tree.
    """
    import inspect
    import re
    probe = bpy.data.materials.new("symplectic-shot-probe")
    has_tree = probe.node_tree is not None
    bpy.data.materials.remove(probe)
    if has_tree:
        return
    demo_scenes = sys.modules[MODULE + ".bridge.demo_scenes"]
    for name in ("_material", "_world"):
        source = inspect.getsource(getattr(demo_scenes, name))
        if ".use_nodes = True" in source:
            continue                        # fixed in the extension
        fixed = re.sub(r"^(\s*)tree = (\w+)\.node_tree$", r"\1\2.use_nodes = True\n\g<0>",
                       source, count=1, flags=re.M)
        if fixed != source:
            exec(compile(fixed, demo_scenes.__file__, "exec"), demo_scenes.__dict__)
            _log("SHIM demo_scenes.{} gets use_nodes = True (Blender {})".format(
                name, bpy.app.version_string))


def _has_embreex():
    try:
        import embreex  # noqa: F401
        return True
    except ImportError:
        return False


# --------------------------------------------------------------------------- driver

def read_xwd(path):
    """An X window dump (what Xvfb's ``-fbdir`` keeps up to date) as a PIL RGB image."""
    import struct

    import numpy as np
    from PIL import Image

    with open(path, "rb") as fh:
        data = fh.read()
    h = struct.unpack(">25I", data[:100])
    header, width, height, byte_order, bpp, line = h[0], h[4], h[5], h[7], h[11], h[12]
    masks = h[14:17]
    if bpp != 32:
        raise ValueError("{}: {} bits per pixel, only 32 is read".format(path, bpp))
    start = header + h[19] * 12                       # after the colour map
    words = np.frombuffer(data[start:start + height * line], ">u4" if byte_order else "<u4")
    words = words.reshape(height, line // 4)[:, :width]
    rgb = [(words & m) >> (int(m) & -int(m)).bit_length() - 1 for m in masks]
    return Image.fromarray(np.stack(rgb, axis=-1).astype(np.uint8), "RGB")


def crop(src, entry, dst):
    """Cut an area out of a window screenshot (Blender's y axis points up) or out of a
    dump of the whole X screen (``.xwd``); with ``trim``, drop the empty rows below the
    panels."""
    import numpy as np
    from PIL import Image

    win_w, win_h = entry["window"]
    r = entry["box"]
    xwd = src[:-4] + ".xwd"
    if os.path.exists(xwd):
        image = read_xwd(xwd)
        # Blender's window position: its bottom left corner on the screen, y pointing up
        win_x, win_y = entry.get("window_pos", (0, 0))
        top = image.height - win_y - win_h
        image = image.crop((win_x, top, win_x + win_w, top + win_h))
    else:
        image = Image.open(src)
    sx, sy = image.width / win_w, image.height / win_h   # 1 unless the screenshot is scaled
    left, right = r["x"] * sx, (r["x"] + r["width"]) * sx
    top, bottom = (win_h - r["y"] - r["height"]) * sy, (win_h - r["y"]) * sy
    image = image.crop(tuple(round(v) for v in (left, top, right, bottom))).convert("RGB")
    if entry.get("trim", True):
        # Rows like the one 10 pixels above the bottom are background (the last rows and
        # the side columns hold the area's rounded corners and border).
        pixels = np.asarray(image).astype(int)[:-10, 6:-6]
        filled = np.nonzero(np.abs(pixels - pixels[-1]).max(axis=(1, 2)) > 3)[0]
        if filled.size:
            image = image.crop((0, 0, image.width,
                                min(image.height, filled[-1] + 1 + BOTTOM_MARGIN)))
    image.save(dst, optimize=True)
    print("wrote", dst, "{}x{}".format(image.width, image.height),
          "{} KB".format(os.path.getsize(dst) // 1024))


def crop_all(shots, out_dir, keep_full=False):
    import shutil
    with open(os.path.join(shots, "regions.json")) as fh:
        boxes = json.load(fh)
    os.makedirs(out_dir, exist_ok=True)
    for name, entry in boxes.items():
        src = os.path.join(shots, name)
        crop(src, entry, os.path.join(out_dir, name))
        if keep_full:
            full = os.path.join(out_dir, name[:-4] + "_full.png")
            if os.path.exists(src[:-4] + ".xwd"):
                read_xwd(src[:-4] + ".xwd").save(full)
            else:
                shutil.copy(src, full)
    return 0


def run_blender(blender, shots, zip_path=None, render=True, render_size=None):
    """Install the extension into temporary user folders and take the raw shots."""
    import shutil
    import subprocess
    import tempfile

    tmp = tempfile.mkdtemp(prefix="symplectic-shot-")
    try:
        env = dict(os.environ)
        for var, sub in (("TMPDIR", "tmp"), ("XDG_CACHE_HOME", "cache"),
                         ("XDG_CONFIG_HOME", "xdg-config"),
                         ("BLENDER_USER_RESOURCES", "resources"), ("HOME", "home")):
            env[var] = os.path.join(tmp, sub)
            os.makedirs(env[var])
        base = [blender, "--factory-startup", "-noaudio"]
        if zip_path:
            subprocess.run(base + ["--command", "extension", "install-file", "-r", REPO,
                                   "-e", os.path.abspath(zip_path)], env=env, check=True)
        else:
            repo_dir = os.path.join(env["BLENDER_USER_RESOURCES"], "extensions", REPO)
            os.makedirs(repo_dir)
            os.symlink(ROOT, os.path.join(repo_dir, EXTENSION_ID), target_is_directory=True)
        os.makedirs(shots, exist_ok=True)
        env[FBDIR_ENV] = os.path.join(tmp, "fb")
        os.makedirs(env[FBDIR_ENV])
        blend = os.path.join(tmp, "start.blend")
        subprocess.run(base + ["--background", "--python-expr",
                               "import bpy; bpy.ops.wm.save_as_mainfile(filepath=%r)" % blend],
                       env=env, check=True, stdout=subprocess.DEVNULL)
        inner = ["--", os.path.abspath(shots)]
        if not render:
            inner.append("--no-render")
        if render_size:
            inner += ["--render-size", render_size]
        screen = "-screen 0 {}x{}x24 -fbdir {}".format(*SCREEN, env[FBDIR_ENV])
        subprocess.run(["xvfb-run", "-a", "-s", screen] + base
                       + ["--enable-event-simulate", blend,
                          "--python", os.path.abspath(__file__)] + inner,
                       env=env, check=True, timeout=RENDER_TIMEOUT + 300)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if not os.path.exists(os.path.join(shots, "regions.json")):
        print("screenshot_panel: Blender wrote no screenshots (see its output above)",
              file=sys.stderr)
        return 1
    return 0


def _driver(argv):
    import argparse
    import shutil
    import tempfile

    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--out-dir", default=DEFAULT_OUT,
                        help="where the cropped PNGs go (default: docs/images)")
    parser.add_argument("--blender", default="blender")
    parser.add_argument("--zip", help="install this extension zip (default: link the "
                                      "source tree into the user extensions folder)")
    parser.add_argument("--no-render", action="store_true",
                        help="skip the F12 render and the Render Result window")
    parser.add_argument("--render-size", default="480x360", help="WxH of the F12 render")
    parser.add_argument("--raw-dir", help="only run Blender: leave the full-window "
                                          "screenshots and regions.json here, no cropping")
    parser.add_argument("--crop-from", help="only crop: the --raw-dir of an earlier run")
    parser.add_argument("--keep-full", action="store_true",
                        help="also keep the uncropped window screenshots")
    args = parser.parse_args(argv)

    if args.crop_from:
        return crop_all(args.crop_from, args.out_dir, args.keep_full)
    if args.raw_dir:
        return run_blender(args.blender, args.raw_dir, args.zip, not args.no_render,
                           args.render_size)
    shots = tempfile.mkdtemp(prefix="symplectic-shots-")
    try:
        rc = run_blender(args.blender, shots, args.zip, not args.no_render, args.render_size)
        return rc or crop_all(shots, args.out_dir, args.keep_full)
    finally:
        shutil.rmtree(shots, ignore_errors=True)


if __name__ == "__main__":
    try:
        import bpy
        IN_UI = not bpy.app.background   # a Blender window, not the bpy module
    except ImportError:
        IN_UI = False
    if IN_UI:
        _in_blender(sys.argv[sys.argv.index("--") + 1:])
    else:
        sys.exit(_driver(sys.argv[1:]))
