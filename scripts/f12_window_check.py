"""Inside Blender's window (Xvfb): F12 (INVOKE_DEFAULT, the threaded render job) of a
small scene whose world is a Sky Texture, with the Symplectic engine. Prints the
render's warnings (none: the world was baked, by a separate Blender since F12 renders
in a thread of its own; a flattened world would be named) and the datablocks before
and after (the bake leaves none behind). Run by ``sudo scripts/screenshot_chroot.sh
f12check`` in a real Blender window; the tests cover the same path with the bpy
module (tests/test_world_bake.py)."""
import math, sys
import addon_utils
import bpy

MODULE = "bl_ext.user_default.symplectic_raytracing"


def log(*a):
    print("F12CHECK:", *a, flush=True)


def steps():
    addon_utils.extensions_refresh(ensure_wheels=True)
    addon_utils.enable(MODULE, default_set=True, handle_error=None)
    scene = bpy.context.scene
    scene.render.engine = "SYMPLECTIC"
    scene.render.resolution_x, scene.render.resolution_y = 64, 48
    scene.render.resolution_percentage = 100
    scene.symplectic.phenomenon = "NONE"
    world = bpy.data.worlds.new("Sky World")
    world.use_nodes = True
    sky = world.node_tree.nodes.new("ShaderNodeTexSky")
    world.node_tree.links.new(sky.outputs["Color"],
                              world.node_tree.nodes["Background"].inputs["Color"])
    scene.world = world
    engine = sys.modules[MODULE + ".operators.engine"]
    engine.KEEP_BUFFERS = True
    done = {}
    bpy.app.handlers.render_complete.append(lambda *a: done.update(complete=True))
    bpy.app.handlers.render_cancel.append(lambda *a: done.update(cancel=True))
    yield 0.5
    win = bpy.context.window_manager.windows[0]
    area = next(a for a in win.screen.areas if a.type == "VIEW_3D")
    with bpy.context.temp_override(window=win, area=area):
        bpy.ops.render.render("INVOKE_DEFAULT")
    log("F12 started; scenes", len(bpy.data.scenes), "images",
        sorted(i.name for i in bpy.data.images))
    waited = 0
    while not done and waited < 240:
        yield 1.0
        waited += 1
    last = engine.LAST_RENDER
    log("done", done, "after", waited, "s; ok", last.get("ok"), "error", last.get("error"))
    log("warnings", last.get("warnings"))
    rgba = last.get("rgba")
    if rgba is not None:
        log("sky pixel mean", [round(float(x), 4) for x in rgba[..., :3].mean(axis=(0, 1))])
    log("scenes after", len(bpy.data.scenes), "images", sorted(i.name for i in bpy.data.images))
    bpy.ops.wm.quit_blender()


gen = steps()


def tick():
    try:
        return next(gen)
    except StopIteration:
        return None


bpy.app.timers.register(tick, first_interval=1.0)
