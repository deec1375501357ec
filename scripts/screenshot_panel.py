"""Screenshots of the "Symplectic" tab of the 3D View sidebar, for the README.

How to run (needs ``blender`` and ``xvfb-run`` on PATH, e.g. Debian's ``apt-get install
blender xvfb``, and Pillow + numpy for the cropping, e.g. the project's .venv)::

    .venv/bin/python scripts/screenshot_panel.py            # writes docs/panel.png and
                                                            # docs/panel_medium.png
    .venv/bin/python scripts/screenshot_panel.py --out-dir /tmp/shots --keep-full

Run with a plain Python, the script is the driver: it makes temporary Blender user
folders (nothing is written to ~), links this source tree into them as the legacy add-on
``symplectic_raytracing`` (Blender < 4.2 has no extensions; the add-on's ``bl_info``
serves), saves a start-up .blend (so no splash screen is shown), then starts a real
Blender window under Xvfb with this same file as ``--python`` script, and finally crops
the full-window screenshots to the sidebar region whose coordinates Blender reported.

Run inside Blender (``blender scene.blend --python scripts/screenshot_panel.py -- OUT``,
what the driver does), it enables the add-on, sets the scene up (Black Hole with a centre
object; then the Heat Shimmer medium), opens the sidebar, clicks its "Symplectic" tab with
simulated events (needs ``--enable-event-simulate``), takes ``screen.screenshot`` of the
window for each state, writes the region coordinates to ``OUT/regions.json`` and quits.
Tested with Debian's Blender 3.4.1 under Xvfb.
"""
import json
import os
import sys

ADDON = "symplectic_raytracing"
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHOTS = (  # (file name, preset of the shipped presets that sets the panel up)
    ("panel.png", "schwarzschild"),
    ("panel_medium.png", "heat_shimmer"),
)
UI_SCALE = 1.25  # bigger text in the README image
BOTTOM_MARGIN = 10  # pixels of background kept below the panels
SIDEBAR_EXTRA = 120  # widen the sidebar by this many (unscaled) pixels


# --------------------------------------------------------------------------- inside Blender

def _in_blender():
    import bpy
    import addon_utils

    out_dir = sys.argv[sys.argv.index("--") + 1]
    prefs = bpy.context.preferences
    prefs.view.ui_scale = UI_SCALE
    prefs.system.use_region_overlap = False   # opaque sidebar: readable on any viewport

    addon_utils.enable(ADDON, default_set=True, handle_error=None)
    if not hasattr(bpy.types.Scene, "symplectic"):
        print("SCREENSHOT: add-on did not register", file=sys.stderr)
        bpy.ops.wm.quit_blender()
        return
    settings = sys.modules[ADDON].operators.settings  # bpy-free; reads presets with ast

    def setup(preset):
        scene = bpy.context.scene
        s = scene.symplectic
        settings.apply_values(s, settings.read_preset(settings.preset_path(preset)))
        if s.phenomenon == 'BLACK_HOLE':
            hole = bpy.data.objects.get("Black Hole")
            if hole is None:
                hole = bpy.data.objects.new("Black Hole", None)
                hole.empty_display_type = 'SPHERE'
                scene.collection.objects.link(hole)
            s.bh_center = hole
        else:
            s.turbulence_kelvin = 2.0     # show the shimmer settings in use
        s.samples = 4

    def view3d():
        win = bpy.context.window_manager.windows[0]
        areas = [a for a in win.screen.areas if a.type == 'VIEW_3D']
        area = max(areas, key=lambda a: a.width * a.height)
        region = next(r for r in area.regions if r.type == 'UI')
        return win, area, region

    def region_box(region):
        return {"x": region.x, "y": region.y, "width": region.width, "height": region.height}

    mouse = [0, 0]

    def move(win, x, y):
        mouse[:] = [int(x), int(y)]
        win.event_simulate(type='MOUSEMOVE', value='NOTHING', x=mouse[0], y=mouse[1])

    def press(win, value):
        win.event_simulate(type='LEFTMOUSE', value=value, x=mouse[0], y=mouse[1])

    drawn = {"main": False}

    def note_drawn(_panel, _context):   # appended to the add-on's main panel
        drawn["main"] = True

    def steps():
        """Generator driven by the timer: each ``yield`` waits that many seconds."""
        scale = prefs.view.ui_scale
        win, area, region = view3d()
        with bpy.context.temp_override(window=win, area=area):
            bpy.ops.screen.screen_full_area()   # Ctrl Space: the sidebar gets the full height
        yield 0.5
        win, area, region = view3d()
        area.spaces.active.show_region_ui = True
        yield 0.5

        # Widen the sidebar by dragging its left edge (its width has no Python API).
        win, area, region = view3d()
        y = region.y + region.height // 2
        move(win, region.x + 2, y)
        yield 0.1
        press(win, 'PRESS')
        for x in range(region.x + 2, region.x + 2 - int(SIDEBAR_EXTRA * scale), -20):
            move(win, x, y)
            yield 0.02
        press(win, 'RELEASE')
        yield 0.3

        # Click down the tab strip until the "Symplectic" panels are drawn.
        win, area, region = view3d()
        panel_type = getattr(bpy.types, "SYMPLECTIC_PT_main")
        panel_type.append(note_drawn)
        tab_x = region.x + region.width - int(10 * scale)
        top = region.y + region.height - int(5 * scale)
        for tab_y in range(top, region.y, -int(12 * scale)):
            drawn["main"] = False
            move(win, tab_x, tab_y)
            yield 0.05
            press(win, 'PRESS')
            press(win, 'RELEASE')
            move(win, region.x - 200, region.y + 200)   # mouse off the sidebar (no tooltip)
            area.tag_redraw()
            yield 0.25
            if drawn["main"]:
                print("SCREENSHOT: Symplectic tab at", tab_x, tab_y)
                break
        else:
            print("SCREENSHOT: Symplectic tab not found", file=sys.stderr)
            bpy.ops.wm.quit_blender()
            return
        panel_type.remove(note_drawn)

        boxes = {}
        for name, preset in SHOTS:
            setup(preset)
            area.tag_redraw()
            yield 0.6
            win, area, region = view3d()
            boxes[name] = {"window": [win.width, win.height], "region": region_box(region)}
            with bpy.context.temp_override(window=win, area=area):
                bpy.ops.screen.screenshot(filepath=os.path.join(out_dir, name))
            yield 0.3
        with open(os.path.join(out_dir, "regions.json"), "w") as fh:
            json.dump(boxes, fh, indent=1)
        print("SCREENSHOT: done", boxes)
        bpy.ops.wm.quit_blender()

    gen = steps()

    def tick():
        try:
            return next(gen)
        except StopIteration:
            return None

    setup(SHOTS[0][1])
    bpy.app.timers.register(tick, first_interval=1.0)


# --------------------------------------------------------------------------- driver

def crop(src, box, dst):
    """Cut the sidebar region out of a window screenshot (Blender's y axis points up)."""
    import numpy as np
    from PIL import Image

    image = Image.open(src)
    win_w, win_h = box["window"]
    r = box["region"]
    sx, sy = image.width / win_w, image.height / win_h   # 1 unless the screenshot is scaled
    left, right = r["x"] * sx, (r["x"] + r["width"]) * sx
    top, bottom = (win_h - r["y"] - r["height"]) * sy, (win_h - r["y"]) * sy
    image = image.crop(tuple(round(v) for v in (left, top, right, bottom))).convert("RGB")
    # Drop the empty rows below the panels: rows like one near the bottom (the very last
    # rows are the area's border line).
    pixels = np.asarray(image).astype(int)[:-3]
    filled = np.nonzero(np.abs(pixels - pixels[-8]).max(axis=(1, 2)) > 3)[0]
    if filled.size:
        image = image.crop((0, 0, image.width, min(image.height, filled[-1] + 1 + BOTTOM_MARGIN)))
    image.save(dst, optimize=True)
    print("wrote", dst)


def _driver(argv):
    import argparse
    import shutil
    import subprocess
    import tempfile

    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--out-dir", default=os.path.join(ROOT, "docs"))
    parser.add_argument("--blender", default="blender")
    parser.add_argument("--keep-full", action="store_true",
                        help="also keep the uncropped window screenshots")
    args = parser.parse_args(argv)

    tmp = tempfile.mkdtemp(prefix="symplectic-shot-")
    try:
        env = dict(os.environ)
        for var, sub in (("TMPDIR", "tmp"), ("XDG_CACHE_HOME", "cache"),
                         ("BLENDER_USER_CONFIG", "config"), ("BLENDER_USER_SCRIPTS", "scripts"),
                         ("BLENDER_USER_RESOURCES", "resources"), ("HOME", "home")):
            env[var] = os.path.join(tmp, sub)
            os.makedirs(env[var])
        addons = os.path.join(env["BLENDER_USER_SCRIPTS"], "addons")
        os.makedirs(addons)
        os.symlink(ROOT, os.path.join(addons, ADDON))
        shots = os.path.join(tmp, "shots")
        os.makedirs(shots)
        blend = os.path.join(tmp, "start.blend")
        subprocess.run([args.blender, "--background", "--factory-startup", "-noaudio",
                        "--python-expr",
                        "import bpy; bpy.ops.wm.save_as_mainfile(filepath=%r)" % blend],
                       env=env, check=True, stdout=subprocess.DEVNULL)
        subprocess.run(["xvfb-run", "-a", "-s", "-screen 0 1920x1080x24",
                        args.blender, "--factory-startup", "-noaudio", "--enable-event-simulate",
                        blend, "--python", os.path.abspath(__file__), "--", shots],
                       env=env, check=True, timeout=300)
        if not os.path.exists(os.path.join(shots, "regions.json")):
            print("screenshot_panel: Blender wrote no screenshots (see its output above)",
                  file=sys.stderr)
            return 1
        with open(os.path.join(shots, "regions.json")) as fh:
            boxes = json.load(fh)
        os.makedirs(args.out_dir, exist_ok=True)
        for name, box in boxes.items():
            crop(os.path.join(shots, name), box, os.path.join(args.out_dir, name))
            if args.keep_full:
                shutil.copy(os.path.join(shots, name),
                            os.path.join(args.out_dir, name[:-4] + "_full.png"))
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return 0


if __name__ == "__main__":
    try:
        import bpy
        IN_UI = not bpy.app.background   # a Blender window, not the bpy module
    except ImportError:
        IN_UI = False
    if IN_UI:
        _in_blender()
    else:
        sys.exit(_driver(sys.argv[1:]))
