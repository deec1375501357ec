"""Heat shimmer: the jitter of a distant edge, predicted and traced, and the cost.

    .venv/bin/python bench/shimmer.py [--quick]

1. Cost: the heat-shimmer demo camera (600 mm lens, 1 m above the road, 0.3 deg down)
   at 192x108 over a ground plane and a wall 800 m away, the preset's method (strang)
   and default steps, without turbulence and with 2 K (turbulence_scale 2.7 m, wind
   3 m/s: the preset): best wall time of three interleaved runs each (shared machine:
   the ratio is the number)
   and the sinusoids evaluated per ray.
2. Jitter: a vertical fan of rays from the camera to a wall at 300 m (a distant edge),
   traced at many times; the rms vertical displacement of the hit points against the
   first-order estimate (the path integral of the transverse index gradient along the
   unperturbed ray, with and without the mean layer's lensing; docs/physics.md), and
   the frame-to-frame motion at 24 fps in pixels of the demo's 480-pixel-wide image.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from symplectic_raytracing import core  # noqa: E402
from symplectic_raytracing.core.paths.intersect import PlaneIntersector  # noqa: E402

LENS_MM, SENSOR_MM = 600.0, 36.0
EYE = np.array([1.5, 0.0, 1.0])
PITCH = np.radians(-0.3)
FPS = 24.0
PRESET = dict(ground_celsius=55.0, air_celsius=25.0, layer_height=0.15,
              turbulence_scale=2.7, wind=(3.0, 0.0))


def pixel_angle(width):
    return SENSOR_MM / LENS_MM / width


def union(*intersectors):
    def intersect(o, v, tmax):
        hits = intersectors[0](o, v, tmax)
        for it in intersectors[1:]:
            hits = hits.nearest(it(o, v, tmax))
        return hits
    return intersect


def camera_rays(width, height):
    """Directions of the demo camera's pixel centres (pinhole, sensor fit horizontal)."""
    f = LENS_MM / SENSOR_MM * width
    i = np.arange(width) - (width - 1) / 2
    j = np.arange(height) - (height - 1) / 2
    u, v = np.meshgrid(i, j)
    fwd = np.array([0.0, np.cos(PITCH), np.sin(PITCH)])
    up = np.array([0.0, -np.sin(PITCH), np.cos(PITCH)])
    d = fwd * f + u.reshape(-1, 1) * np.array([1.0, 0, 0]) + v.reshape(-1, 1) * up
    return d / np.linalg.norm(d, axis=1)[:, None]


def mean_path(profile, origin, direction, y_end, dtau=0.05):
    """The unperturbed ray (no turbulence), leapfrog in H = (|p|^2 - n^2)/2 with a fine
    step: positions and path-length increments until y = y_end."""
    q = np.array(origin, float)
    n0 = profile(q[0:1], q[1:2], q[2:3], 0.0)[0]
    p = n0 * np.asarray(direction, float)
    pts = [q.copy()]
    while q[1] < y_end:
        n, g = profile.index_and_gradient(q[0:1], q[1:2], q[2:3])
        p = p + 0.5 * dtau * n[0] * np.array([g[0][0], g[1][0], g[2][0]])
        q = q + dtau * p
        n, g = profile.index_and_gradient(q[0:1], q[1:2], q[2:3])
        p = p + 0.5 * dtau * n[0] * np.array([g[0][0], g[1][0], g[2][0]])
        pts.append(q.copy())
    return np.array(pts)


def predicted_displacement(mean_profile, turb_profile, path, y_end, times, lensing=True):
    """First-order vertical displacement of the ray's point on the plane y = y_end:
    dz'' = n0''(z) dz + d/dz(n - n0) along the unperturbed path (the Jacobi equation;
    without ``lensing`` just the path integral of (y_end - y) d(dn)/dz)."""
    x, y, z = path[:, 0], path[:, 1], path[:, 2]
    ds = np.linalg.norm(np.diff(path, axis=0), axis=1)
    _, g0 = mean_profile.index_and_gradient(x, y, z)
    prof = mean_profile
    h = z - prof.ground_z
    e = np.exp(-h / prof.layer_height)
    T = prof.t_air + prof.dt_ground * e
    T1 = -prof.dt_ground * e / prof.layer_height
    T2 = prof.dt_ground * e / prof.layer_height ** 2
    n_zz = -prof.k * (T2 / T ** 2 - 2 * T1 ** 2 / T ** 3)
    out = []
    for t in times:
        _, g = turb_profile.index_and_gradient(x, y, z, t)
        src = g[2] - g0[2]
        if not lensing:
            out.append(np.sum(0.5 * ((y_end - y[1:]) * src[1:] + (y_end - y[:-1]) * src[:-1]) * ds))
            continue
        dz = v = 0.0
        for k in range(len(ds)):          # semi-implicit Euler on the linear ODE
            v += (n_zz[k] * dz + src[k]) * ds[k]
            dz += v * ds[k]
        out.append(dz - v * (y[-1] - y_end))   # back to the plane y = y_end
    return np.array(out)


def trace_fan(profile, elevations, wall_y, times, method="strang"):
    """Hit heights on the wall for a vertical fan from the camera at each time. With a
    crosswind along x and a mean profile uniform in x, the field at time t seen from x0
    is the field at time 0 seen from x0 - wx t (Taylor), so all times go in one trace
    (tests/test_shimmer.py checks this against tracing at the time itself)."""
    assert profile.wind[1] == 0
    d = np.stack([np.zeros_like(elevations), np.cos(elevations), np.sin(elevations)], 1)
    o = np.repeat(EYE[None], len(d), 0)
    O = np.concatenate([o - [profile.wind[0] * t, 0, 0] for t in times])
    scene = union(PlaneIntersector([0, 0, 1], 0.0, 0), PlaneIntersector([0, 1, 0], wall_y, 1))
    r = core.trace(core.fields.medium(profile, time=0.0), O, np.tile(d, (len(times), 1)),
                   method=method, intersect=scene)
    z = np.where(r.hit.geometry == 1, r.position[:, 2], np.nan)
    return z.reshape(len(times), len(d))


def jitter(quick=False):
    wall = 300.0
    elev = np.radians(np.linspace(-0.2, -0.05, 4 if quick else 7))
    mean = core.paths.profiles.heat_shimmer(**PRESET)
    turb = core.paths.profiles.heat_shimmer(turbulence_kelvin=2.0, **PRESET)
    times = np.linspace(0.0, 240.0, 80)
    z0 = trace_fan(mean, elev, wall, [0.0])[0]
    zt = trace_fan(turb, elev, wall, times)
    zf = trace_fan(turb, elev, wall, np.arange(49) / FPS)        # 2 s at 24 fps
    zg = trace_fan(turb, elev, wall, np.arange(12) * 6 / FPS)    # the GIF's 0.25 s
    rows = []
    for i, a in enumerate(elev):
        path = mean_path(mean, EYE, [0, np.cos(a), np.sin(a)], wall)
        pred = predicted_displacement(mean, turb, path, wall, times)
        pred_line = predicted_displacement(mean, turb, path, wall, times, lensing=False)
        pred_long = predicted_displacement(mean, turb, path, wall, np.linspace(0, 1200, 400))
        meas = zt[:, i] - z0[i]
        px = wall * pixel_angle(480)
        rows.append(dict(
            elevation_deg=float(np.degrees(a)), z_wall=float(z0[i]),
            lowest=float(path[:, 2].min()),
            rms_measured_urad=float(np.std(meas) / wall * 1e6),
            rms_predicted_urad=float(np.std(pred) / wall * 1e6),
            rms_predicted_no_lensing_urad=float(np.std(pred_line) / wall * 1e6),
            rms_expected_1200s_urad=float(np.std(pred_long) / wall * 1e6),
            correlation=float(np.corrcoef(meas, pred)[0, 1]),
            rms_px480=float(np.std(meas) / px),
            frame_to_frame_px480=float(np.sqrt(np.mean(np.diff(zf[:, i]) ** 2)) / px),
            gif_step_px480=float(np.sqrt(np.mean(np.diff(zg[:, i]) ** 2)) / px)))
    return rows


def cost(quick=False):
    w, h = (96, 54) if quick else (192, 108)
    d = camera_rays(w, h)
    o = np.repeat(EYE[None], len(d), 0)
    scene = union(PlaneIntersector([0, 0, 1], 0.0, 0), PlaneIntersector([0, 1, 0], 800.0, 1))
    out = {}
    for rnd in range(3):                    # interleaved; the best of three counts
        for name, kelvin in (("none", 0.0), ("2K", 2.0)):
            prof = core.paths.profiles.heat_shimmer(turbulence_kelvin=kelvin, **PRESET)
            field = core.fields.medium(prof, time=1.0)
            t0 = time.perf_counter()
            r = core.trace(field, o, d, method="strang", intersect=scene)
            sec = time.perf_counter() - t0
            if name not in out or sec < out[name]["seconds"]:
                out[name] = dict(seconds=sec, mean_steps=float(r.steps.mean()),
                                 sin_per_ray=prof.sin_evaluations / len(d),
                                 step=prof.default_step)
    ratio = out["2K"]["seconds"] / out["none"]["seconds"]
    return dict(rays=len(d), runs=out, ratio=ratio)


def frame_motion(paths, box):
    """Per-frame vertical and horizontal shift (pixels) of the picture inside ``box`` =
    (x0, x1, y0, y1) (image rows from the top) against the first frame, from the peak of
    the cross-correlation of its edge profiles (parabolic sub-pixel peak)."""
    from PIL import Image
    x0, x1, y0, y1 = box
    imgs = [np.asarray(Image.open(p).convert("L"), float)[y0:y1, x0:x1] for p in paths]

    def shift(a, b, axis):
        pa = np.abs(np.diff(a, axis=axis)).sum(axis=1 - axis)
        pb = np.abs(np.diff(b, axis=axis)).sum(axis=1 - axis)
        pa, pb = pa - pa.mean(), pb - pb.mean()
        c = np.correlate(pb, pa, mode="full")
        k = int(np.argmax(c))
        off = 0.0
        if 0 < k < len(c) - 1:
            den = c[k - 1] - 2 * c[k] + c[k + 1]
            off = 0.5 * (c[k - 1] - c[k + 1]) / den if den else 0.0
        return k - (len(pa) - 1) + off

    return np.array([[shift(imgs[0], im, 0), shift(imgs[0], im, 1)] for im in imgs])


def make_gif(frame_dir, out, fps):
    from PIL import Image
    paths = sorted(os.path.join(frame_dir, f) for f in os.listdir(frame_dir)
                   if f.endswith(".png"))
    frames = [Image.open(p).convert("RGB") for p in paths]
    pal = [f.quantize(colors=255, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
           for f in frames]
    pal[0].save(out, save_all=True, append_images=pal[1:], duration=int(1000 / fps), loop=0,
                optimize=False)
    return paths


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--gif", nargs=2, metavar=("FRAME_DIR", "OUT"),
                    help="assemble the numbered PNGs of FRAME_DIR into an animated GIF and "
                         "measure the frame-to-frame motion of the red car (300 m)")
    ap.add_argument("--gif-fps", type=float, default=4.0)
    args = ap.parse_args()
    if args.gif:
        paths = make_gif(*args.gif, args.gif_fps)
        for name, box in (("red car, 300 m", (215, 280, 60, 160)),
                          ("blue car, 480 m", (165, 210, 70, 160))):
            m = frame_motion(paths, box)
            steps = np.diff(m, axis=0)
            print(f"{name}: shift vs first frame (rows, columns) px:",
                  np.round(m[:, 0], 2).tolist(), "median |step| between frames (rows, columns):",
                  np.round(np.median(np.abs(steps), axis=0), 2).tolist())
        return
    c = cost(args.quick)
    print(f"cost, {c['rays']} demo-camera rays, strang, default steps (best of 3):")
    for k, v in c["runs"].items():
        print(f"  {k:11s} {v['seconds']:6.2f} s  step {v['step']:.3f} m  "
              f"{v['mean_steps']:6.1f} steps/ray  {v['sin_per_ray']:7.0f} sin+cos/ray")
    print(f"  turbulence / none: {c['ratio']:.2f}x")
    rows = jitter(args.quick)
    print("jitter of a wall 300 m away (2 K, preset: scale 2.7 m, wind 3 m/s), 80 times "
          "over 240 s; urad rms unless px (480 px wide, 125 urad/px):")
    print("  elev deg  z_wall  lowest  traced  Jacobi  path-int  1200 s  corr   px rms"
          "  px/frame@24fps  px/0.25 s")
    for r in rows:
        print("  {elevation_deg:7.3f} {z_wall:6.3f} {lowest:6.3f}  {rms_measured_urad:6.1f}"
              "  {rms_predicted_urad:6.1f}  {rms_predicted_no_lensing_urad:7.1f}"
              "  {rms_expected_1200s_urad:6.1f}  {correlation:5.2f}  {rms_px480:6.2f}"
              "  {frame_to_frame_px480:13.3f}  {gif_step_px480:8.2f}".format(**r))
    m = np.array([r["rms_measured_urad"] for r in rows])
    p = np.array([r["rms_predicted_urad"] for r in rows])
    print(f"  over the fan: traced {np.sqrt(np.mean(m ** 2)):.1f}, Jacobi estimate "
          f"{np.sqrt(np.mean(p ** 2)):.1f} urad rms")
    with open(os.path.join(ROOT, "bench", "shimmer.json"), "w") as fh:
        json.dump(dict(cost=c, jitter=rows), fh, indent=1)


if __name__ == "__main__":
    main()
