"""What the light and visibility settings of issue 13 item 2 cost.

    .venv/bin/python bench/light_visibility.py [--resolution W H] [--samples S] [--rounds N]

1. Renders (the F12 path, ``pipeline.build.build_job``, ONE core, interleaved rounds,
   best of N) of the room demo: as it is; its mirror ball hidden from the camera
   (Ray Visibility > Camera off: a second Embree scene without it); the ball casting no
   shadow (Shadow off); the room light's Cast Shadow off (no shadow rays at all).
2. Core: ``light_sample`` of a 1 m square area light at 10^6 shading points, Spread
   180 deg (the path of before) against 60 deg (sampling within the reach).
Writes bench/light_visibility.json.
"""
import argparse
import json
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "scripts"))
sys.path.insert(0, HERE)
from feature_cost import demo_rows  # noqa: E402  (the same timing as the dashboard's)


def room_configs(scene):
    objects = {ob.name: ob for ob in scene.objects}
    ball = objects["Mirror Ball"]
    light = objects["Room Light"].data

    def state(camera=True, shadow=True, cast=True):
        def apply():
            ball.visible_camera = camera
            ball.visible_shadow = shadow
            light.use_shadow = cast
        return apply

    return [("demo (every object seen by every ray)", state()),
            ("mirror ball hidden from the camera", state(camera=False)),
            ("mirror ball casts no shadow", state(shadow=False)),
            ("room light's Cast Shadow off", state(cast=False))]


def core_spread(n=1_000_000, rounds=5):
    import numpy as np
    from symplectic_raytracing.core.render import shading as sh
    rng = np.random.default_rng(1)
    p = np.c_[rng.uniform(-3, 3, (n, 2)), np.zeros(n)]
    normals = np.tile([0.0, 0.0, 1.0], (n, 1))
    u1, u2 = rng.random(n), rng.random(n)
    out = []
    for deg in (180.0, 60.0):
        light = sh.Light("AREA", (0, 0, 2.0), (0, 0, -1.0), power=100.0, size=1.0,
                         spread=np.radians(deg))
        best = min(_timed(lambda: sh.light_sample(light, p, p, normals, u1, u2))
                   for _ in range(rounds))
        out.append({"spread_deg": deg, "points": n, "seconds": best})
        print(f"   light_sample, spread {deg:5.1f} deg: {best * 1e3:7.1f} ms per 1e6 points",
              flush=True)
    return out


def _timed(fn):
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--resolution", nargs=2, type=int, default=(320, 180), metavar=("W", "H"))
    ap.add_argument("--samples", type=int, default=4)
    ap.add_argument("--rounds", type=int, default=3, help="best of this many rounds")
    args = ap.parse_args()
    import render as render_script
    render_script.isolate_user_folders()
    import bpy  # noqa: F401  (first: Blender's addon_utils needs it)
    ext = render_script.Extension()
    try:
        rows = demo_rows(ext, render_script, "schwarzschild", room_configs, args.resolution,
                         args.samples, args.rounds)
    finally:
        ext.close()
    spread = core_spread()
    with open(os.path.join(HERE, "light_visibility.json"), "w") as fh:
        json.dump({"resolution": list(args.resolution), "samples": args.samples,
                   "note": "one core (RenderJob.run(workers=1)), same run", "rows": rows,
                   "spread": spread}, fh, indent=1)


if __name__ == "__main__":
    main()
