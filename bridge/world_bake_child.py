"""The world bake in a Blender of its own (``world_bake.bake_world`` off the main
thread): F12 in Blender's window renders in a thread where a nested render is not
safe, so the World is written to a .blend, and this script, run by a separate
Blender (``blender -b --factory-startup --python world_bake_child.py -- ...``, or the
bpy module's Python), loads it, bakes it with ``world_bake._bake`` exactly as the main
thread does, and saves the map as a .npy file. Nothing of the user's session is
touched: not their data, not their Render Result.

    world_bake_child.py -- BLEND WORLD_NAME OUT.npy FRAME SUBFRAME WIDTH HEIGHT SAMPLES SEED THREADS
"""
import importlib.util
import os
import sys


def main(argv) -> int:
    if len(argv) != 10:
        print(__doc__, file=sys.stderr)
        return 2
    blend, name, out, frame, subframe, width, height, samples, seed, threads = argv
    import bpy
    import numpy as np
    here = os.path.dirname(os.path.abspath(__file__))
    spec = importlib.util.spec_from_file_location("symplectic_world_bake",
                                                  os.path.join(here, "world_bake.py"))
    bake = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bake)
    with bpy.data.libraries.load(blend, link=False) as (source, target):
        if name not in source.worlds:
            print(f"world {name!r} is not in {blend}", file=sys.stderr)
            return 1
        target.worlds = [name]
    pixels = bake._bake(target.worlds[0], int(frame), float(subframe), int(width),
                        int(height), int(samples), int(seed), int(threads))
    np.save(out, pixels)
    return 0


if __name__ == "__main__":
    # the first "--" ends Blender's (or Python's) own arguments: ours follow it, and a
    # World may itself be called "--"
    args = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else sys.argv[1:]
    sys.exit(main(args))
