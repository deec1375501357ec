"""The speed dashboard of the orbital-plane Schwarzschild tracer (issue 8).

    .venv/bin/python bench/render_speed.py [--quick] [--no-1080p] [--no-chart]
                                           [--end-to-end | --features]

Prints a table and writes bench/render_speed.json (and, unless --no-chart, the chart
docs/images/render_speed_scaling.png). Everything runs on one core of this machine,
timed in the same run:

1. bare sky rays of a 480x270 camera at 10 r_g looking at the hole: the orbital-plane
   tracer against a starless-style yardstick written here (Cartesian
   x'' = -1.5 h^2 x / r^5, h = |x x v|, RK4, 250 steps of 0.16 r_s, numpy vectorised,
   the same rays) and the general 3-D tracer (shipped preset: isotropic, ninestage4) on
   a subset; worst direction errors against scipy orbit integrals;
2. the paper's Table 1 case (100x100, r_g = 0.01 in the cube room [-1, 1]^3, Embree);
3. the Schwarzschild demo's camera and room (bridge/demo_scenes.py: 10 m room, r_g =
   0.7 m isotropic, camera at (1.3, -4.3, 0.9) looking at (-0.6, 0, 0.2), 16 mm lens) at
   1920x1080, 1 sample, core only (ray generation + trace, no Blender, no shading);
4. time against resolution, camera distance (5 to 1000 r_g) and hole size (the chart);
5. ``--end-to-end``: whole headless renders through ``scripts/render.py`` (Blender start,
   scene build, every core, shading, PNG), wall time and CPU share, for the issues'
   targets: Schwarzschild demo 1920x1080 (<= 60 s), heat shimmer 960x540 (<= 25 s),
   paper mirage 960x540 (<= 30 s), the Kerr disk 960x540 (<= 3 min);
6. ``--features``: what each material and light feature costs per camera sample
   (``bench/feature_cost.py``: the room and the road through F12's render path, one core,
   one feature switched on per row), merged into the JSON.
"""
import argparse
import json
import math
import os
import time

import numpy as np
from scipy import integrate

from symplectic_raytracing import core
from symplectic_raytracing.core.paths import orbital_plane
from symplectic_raytracing.core.render.camera import CameraModel
from symplectic_raytracing.reference.schwarzschild import closest_approach, deflection
from symplectic_raytracing.reference.scenes import cube_triangles

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
B_C = 1.5 * math.sqrt(3.0)


# ------------------------------------------------------------------ helpers

def look_at(location, target, **camera):
    """CameraModel at ``location`` with -Z towards ``target`` and +Y up (Blender's
    to_track_quat('-Z', 'Y'))."""
    f = np.subtract(target, location).astype(float)
    f /= np.linalg.norm(f)
    z = -f
    up = np.array([0.0, 0.0, 1.0])
    y = up - (up @ f) * f
    y /= np.linalg.norm(y)
    x = np.cross(y, z)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, location
    return CameraModel(matrix_world=m, **camera)


def pixel_angle(cam):
    return cam.sensor_width / cam.lens / max(cam.width, cam.height)


def timed(fn, *args, repeat=1, **kw):
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn(*args, **kw)
        best = min(best, time.perf_counter() - t)
    return best, out


def exact_sky(u_c, b, outgoing):
    """Direction angle at infinity from scipy (independent of core)."""
    if outgoing:
        if b > B_C:
            u0 = 1.0 / closest_approach(b)
            t_c = math.sqrt(max(1.0 - u_c / u0, 0.0))
            f = lambda t: 2 * u0 * t / math.sqrt(max(1 / b**2 - (u0 * (1 - t * t))**2  # noqa
                                                  + (u0 * (1 - t * t))**3, 1e-300))
            return integrate.quad(f, t_c, 1.0, epsabs=1e-14, epsrel=1e-14, limit=500)[0]
        return integrate.quad(lambda u: 1 / math.sqrt(1 / b**2 - u * u + u**3), 0, u_c,
                              epsabs=1e-14, epsrel=1e-14, limit=500)[0]
    return deflection(b) + math.pi - exact_sky(u_c, b, True)


# ------------------------------------------------------------------ yardstick

def starless_rk4(x, v, steps=250, h=0.16):
    """starless-style fixed-step RK4 of x'' = -1.5 h^2 x / r^5 (r_s = 1, areal Cartesian
    coordinates). Returns (final velocity direction, captured)."""
    h2 = np.sum(np.cross(x, v) ** 2, axis=1)[:, None]

    def acc(p):
        r2 = np.einsum("ij,ij->i", p, p)[:, None]
        return -1.5 * h2 * p / (r2 * r2 * np.sqrt(r2))

    captured = np.zeros(len(x), bool)
    for _ in range(steps):
        k1v = acc(x)
        k1x = v
        k2v = acc(x + 0.5 * h * k1x)
        k2x = v + 0.5 * h * k1v
        k3v = acc(x + 0.5 * h * k2x)
        k3x = v + 0.5 * h * k2v
        k4v = acc(x + h * k3x)
        k4x = v + h * k3v
        x = x + (h / 6) * (k1x + 2 * k2x + 2 * k3x + k4x)
        v = v + (h / 6) * (k1v + 2 * k2v + 2 * k3v + k4v)
        captured |= np.einsum("ij,ij->i", x, x) < 1.0
    return v / np.linalg.norm(v, axis=1)[:, None], captured


def areal_start(field, o, d):
    """The same rays as areal-coordinate (x, unit tangent) for the yardstick."""
    pl = orbital_plane.Plane(field, o, d)
    x = pl.r[:, None] * pl.e1
    t = (-pl.w / pl.u ** 2)[:, None] * pl.e1 + (1.0 / pl.u)[:, None] * pl.e2
    return x, t / np.linalg.norm(t, axis=1)[:, None], pl


# ------------------------------------------------------------------ the cases

def sky_case(quick):
    field = core.fields.schwarzschild(1.0, form="isotropic")
    r_o = 10.0
    rho = 0.5 * (r_o - 0.5 + math.sqrt(r_o * r_o - r_o))
    cam = look_at([0.0, -rho, 0.0], [0.0, 0.0, 0.0], resolution_x=480, resolution_y=270,
                  lens=20.0)
    o, d = cam.rays()
    n = len(o)
    t_ours, ours = timed(orbital_plane.trace_plane, field, o, d, repeat=3)
    x, v, pl = areal_start(field, o, d)
    sub = slice(None, None, 8) if quick else slice(None)
    t_star, (v_star, cap_star) = timed(starless_rk4, x[sub], v[sub])
    n_star = len(x[sub])
    # the general tracer on a subset (it is ~30x slower)
    k = np.arange(0, n, 97)
    t_gen, gen = timed(core.trace, field, o[k], d[k], method="ninestage4")
    # errors against scipy on a sample of escaping rays, plus full-image comparison
    rng = np.random.default_rng(0)
    esc = np.flatnonzero(ours.status == core.Status.ESCAPED)
    sample = rng.choice(esc, 300, replace=False)
    err_ours, err_star, err_gen = [], [], []
    star_index = {i: j for j, i in enumerate(range(n)[sub])}
    gen_index = {i: j for j, i in enumerate(k)}
    for i in list(sample) + [i for i in k if ours.status[i] == core.Status.ESCAPED]:
        phi = exact_sky(pl.u[i], pl.b[i], bool(pl.outgoing[i]))
        ex = math.cos(phi) * pl.e1[i] + math.sin(phi) * pl.e2[i]
        ang = lambda a: math.atan2(np.linalg.norm(np.cross(a, ex)), a @ ex)  # noqa
        err_ours.append(ang(ours.direction[i]))
        if i in star_index and not cap_star[star_index[i]]:
            err_star.append(ang(v_star[star_index[i]]))
        if i in gen_index and gen.status[gen_index[i]] == core.Status.ESCAPED:
            err_gen.append(ang(gen.direction[gen_index[i]]))
    return {
        "rays": n, "camera_r_g": r_o,
        "orbital_plane_s": t_ours, "orbital_plane_rays_per_s": n / t_ours,
        "orbital_plane_worst_error_rad": max(err_ours),
        "yardstick_s": t_star * n / n_star, "yardstick_rays_per_s": n_star / t_star,
        "yardstick_worst_error_rad": max(err_star),
        "general_rays_per_s": len(k) / t_gen, "general_worst_error_rad": max(err_gen),
        "speedup_vs_yardstick": (n / t_ours) / (n_star / t_star),
        "status_counts": ours.counts(),
    }


def table1_case():
    from symplectic_raytracing.bridge.embree import EmbreeIntersector
    scene = EmbreeIntersector(cube_triangles(1.0))
    bounds = np.array([[-1.0] * 3, [1.0] * 3])
    m = np.eye(4)
    m[:3, :3] = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    m[:3, 3] = [0.0, -0.9, 0.0]
    cam = CameraModel(matrix_world=m, resolution_x=100, resolution_y=100, lens=20.0)
    o, d = cam.rays()
    out = {}
    for form in ("kerr_schild", "isotropic"):
        field = core.fields.schwarzschild(0.01, form=form)
        t, res = timed(orbital_plane.trace_plane, field, o, d, intersect=scene,
                       bounds=bounds, pixel_angle=pixel_angle(cam), repeat=5)
        out[form] = {"s": t, "rays_per_s": len(o) / t, "mean_steps": float(res.steps.mean()),
                     "counts": res.counts()}
    field = core.fields.schwarzschild(0.01, form="isotropic")
    t, res = timed(core.trace, field, o, d, intersect=scene)
    out["general_isotropic_yoshida4"] = {"s": t, "rays_per_s": len(o) / t}
    out["paper_s"] = 8 * 60 + 48
    return out


def demo_scene(r_g=0.7, distance=None):
    from symplectic_raytracing.bridge.embree import EmbreeIntersector
    scene = EmbreeIntersector(cube_triangles(5.0))
    bounds = np.array([[-5.0] * 3, [5.0] * 3])
    field = core.fields.schwarzschild(r_g, form="isotropic")
    return scene, bounds, field


def demo_camera(w, h, location=(1.3, -4.3, 0.9)):
    return look_at(np.array(location, float), [-0.6, 0.0, 0.2], resolution_x=w,
                   resolution_y=h, lens=16.0)


def demo_case(w, h, r_g=0.7):
    scene, bounds, field = demo_scene(r_g)
    cam = demo_camera(w, h)
    t0 = time.perf_counter()
    o, d = cam.rays()
    t1 = time.perf_counter()
    res = orbital_plane.trace_plane(field, o, d, intersect=scene, bounds=bounds,
                                    pixel_angle=pixel_angle(cam))
    t2 = time.perf_counter()
    return {"resolution": [w, h], "rays": len(o), "rays_s": t1 - t0, "trace_s": t2 - t1,
            "total_s": t2 - t0, "rays_per_s": len(o) / (t2 - t1),
            "mean_steps": float(res.steps.mean()), "counts": res.counts()}


def distance_case(r_cam, w=160, h=90):
    """Camera at r_cam r_g looking at the hole, a field of view that keeps the shadow
    at a fixed share of the frame; bare sky, and with a wall 20 r_g behind the hole."""
    from symplectic_raytracing.bridge.embree import EmbreeIntersector
    field = core.fields.schwarzschild(1.0, form="kerr_schild")
    shadow = math.asin(B_C / r_cam * math.sqrt(1 - 1 / r_cam))
    lens = 18.0 / math.tan(3.0 * shadow)          # half-width = 3 shadow radii
    cam = look_at([0.0, -r_cam, 0.0], [0.0, 0.0, 0.0], resolution_x=w, resolution_y=h,
                  lens=lens)
    o, d = cam.rays()
    t_sky, _ = timed(orbital_plane.trace_plane, field, o, d, repeat=2)
    s = 40.0 * r_cam
    wall = np.array([[[-s, 20, -s], [s, 20, -s], [s, 20, s]], [[-s, 20, -s], [s, 20, s],
                                                              [-s, 20, s]]])
    scene = EmbreeIntersector(wall)
    bounds = np.array([[-s, 20, -s], [s, 20, s]])
    t_wall, res = timed(orbital_plane.trace_plane, field, o, d, intersect=scene,
                        bounds=bounds, pixel_angle=pixel_angle(cam))
    return {"r_cam": r_cam, "sky_s": t_sky, "wall_s": t_wall, "rays": len(o),
            "wall_mean_steps": float(res.steps.mean())}


def chart(data, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    from matplotlib.ticker import NullFormatter
    res = list(data["vs_resolution"]) + ([data["demo_1080p"]] if "demo_1080p" in data else [])
    px = [r["rays"] for r in res]
    ax[0].loglog(px, [r["trace_s"] for r in res], "o-", label="demo room, orbital plane")
    ax[0].loglog(px, [p / data["sky"]["yardstick_rays_per_s"] for p in px], "k--",
                 label="yardstick sky rays (RK4)")
    ax[0].xaxis.set_minor_formatter(NullFormatter())
    ax[0].set_xlabel("rays (1 sample per pixel; 1920x1080 = 2.07M)")
    ax[0].set_ylabel("core time (s)")
    ax[0].set_title("time vs resolution")
    ax[0].legend(fontsize=8)
    dist = data["vs_distance"]
    ax[1].semilogx([r["r_cam"] for r in dist], [r["sky_s"] for r in dist], "o-",
                   label="bare sky")
    ax[1].semilogx([r["r_cam"] for r in dist], [r["wall_s"] for r in dist], "s-",
                   label="wall 20 r_g behind the hole")
    ax[1].set_xlabel("camera distance (r_g)")
    ax[1].set_ylabel(f"time for {dist[0]['rays']} rays (s)")
    ax[1].set_title("time vs camera distance")
    ax[1].legend(fontsize=8)
    size = data["vs_hole_size"]
    ax[2].plot([r["r_g"] for r in size], [r["trace_s"] for r in size], "o-")
    ax[2].set_xlabel("r_g (m) in the 10 m demo room")
    ax[2].set_ylabel(f"time for {size[0]['rays']} rays (s)")
    ax[2].set_title("time vs hole size")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def end_to_end(case, args_):
    """Wall and CPU seconds of one ``scripts/render.py`` run (its own process)."""
    import resource
    import subprocess
    import sys
    import tempfile
    out = os.path.join(tempfile.mkdtemp(prefix="symplectic-bench-"), case + ".png")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "render.py"), *args_,
                           "--output", out], capture_output=True, text=True)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    line = (proc.stdout.strip().splitlines() or [""])[-1]
    return {"case": case, "args": list(args_), "wall_s": wall, "cpu_s": cpu,
            "cpu_share": cpu / wall, "ok": proc.returncode == 0, "summary": line,
            "stderr": proc.stderr.strip()[-400:] if proc.returncode else ""}


END_TO_END = (
    ("schwarzschild_1080p", ["--preset", "schwarzschild", "--resolution", "1920", "1080"], 60),
    ("heat_shimmer_960x540", ["--preset", "heat_shimmer", "--resolution", "960", "540"], 25),
    ("paper_mirage_960x540", ["--preset", "paper_mirage", "--resolution", "960", "540"], 30),
    ("kerr_disk_960x540", ["--preset", "kerr_disk", "--resolution", "960", "540"], 180),
)


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="yardstick on 1/8 of the rays")
    ap.add_argument("--no-1080p", action="store_true", help="skip the 1920x1080 demo")
    ap.add_argument("--no-chart", action="store_true")
    ap.add_argument("--end-to-end", action="store_true",
                    help="only the whole headless renders (section 5), merged into the JSON")
    ap.add_argument("--features", action="store_true",
                    help="only the cost per sample of each material and light feature "
                         "(section 6: bench/feature_cost.py), merged into the JSON")
    args = ap.parse_args()
    if args.features:
        import subprocess
        import sys
        subprocess.run([sys.executable, os.path.join(HERE, "feature_cost.py")], check=True)
        path = os.path.join(HERE, "render_speed.json")
        data = json.load(open(path)) if os.path.exists(path) else {}
        data["features"] = json.load(open(os.path.join(HERE, "feature_cost.json")))
        with open(path, "w") as fh:
            json.dump(data, fh, indent=1, default=float)
        return
    if args.end_to_end:
        path = os.path.join(HERE, "render_speed.json")
        data = json.load(open(path)) if os.path.exists(path) else {}
        rows = [end_to_end(case, a) for case, a, _target in END_TO_END]
        print("5. whole headless renders (scripts/render.py, Blender start included)")
        for (case, _a, target), r in zip(END_TO_END, rows):
            print(f"   {case:24s} {r['wall_s']:6.1f} s wall (target {target} s), "
                  f"CPU {100 * r['cpu_share']:.0f}%{'' if r['ok'] else '  FAILED ' + r['stderr']}",
                  flush=True)
        data["end_to_end"] = rows
        with open(path, "w") as fh:
            json.dump(data, fh, indent=1, default=float)
        return
    data = {"machine_cores": os.cpu_count(), "note": "one core, numpy float64, Embree"}
    path = os.path.join(HERE, "render_speed.json")
    if os.path.exists(path):        # the whole renders (--end-to-end) are kept
        previous = json.load(open(path))
        for key in ("end_to_end", "features"):
            if previous.get(key):
                data[key] = previous[key]

    sky = data["sky"] = sky_case(args.quick)
    print("1. bare sky rays, 480x270 camera at 10 r_g (isotropic, r_g = 1)")
    print(f"   {'tracer':34s} {'rays/s':>10s} {'worst err rad':>14s}")
    print(f"   {'orbital plane (exact integral)':34s} {sky['orbital_plane_rays_per_s']:10.0f} "
          f"{sky['orbital_plane_worst_error_rad']:14.2e}")
    print(f"   {'yardstick: starless RK4 250x0.16':34s} {sky['yardstick_rays_per_s']:10.0f} "
          f"{sky['yardstick_worst_error_rad']:14.2e}")
    print(f"   {'general 3-D tracer, ninestage4':34s} {sky['general_rays_per_s']:10.0f} "
          f"{sky['general_worst_error_rad']:14.2e}")
    print(f"   speed-up over the yardstick: {sky['speedup_vs_yardstick']:.1f}x", flush=True)

    t1 = data["table1"] = table1_case()
    print("2. paper's Table 1: 100x100, r_g = 0.01, cube room (paper: 8:48 = 528 s)")
    for form in ("kerr_schild", "isotropic"):
        print(f"   orbital plane {form:12s} {t1[form]['s']:8.4f} s  "
              f"{t1[form]['mean_steps']:.1f} steps/ray")
    print(f"   general tracer isotropic  {t1['general_isotropic_yoshida4']['s']:8.3f} s",
          flush=True)

    if not args.no_1080p:
        demo = data["demo_1080p"] = demo_case(1920, 1080)
        print("3. Schwarzschild demo camera and room, 1920x1080, 1 sample, core only")
        print(f"   rays {demo['rays_s']:.2f} s + trace {demo['trace_s']:.2f} s = "
              f"{demo['total_s']:.2f} s ({demo['rays_per_s']:.0f} rays/s, "
              f"{demo['mean_steps']:.1f} steps/ray) {demo['counts']}", flush=True)

    print("4. scaling")
    data["vs_resolution"] = [demo_case(w, h) for w, h in
                             ((160, 90), (320, 180), (640, 360), (960, 540))]
    for r in data["vs_resolution"]:
        print(f"   demo {r['resolution'][0]}x{r['resolution'][1]}: {r['trace_s']:.3f} s",
              flush=True)
    data["vs_distance"] = [distance_case(r) for r in (5, 10, 30, 100, 300, 1000)]
    for r in data["vs_distance"]:
        print(f"   camera at {r['r_cam']:5g} r_g: sky {r['sky_s']:.4f} s, with wall "
              f"{r['wall_s']:.4f} s ({r['wall_mean_steps']:.1f} steps/ray)", flush=True)
    data["vs_hole_size"] = []
    for r_g in (0.1, 0.35, 0.7, 1.4, 2.1):
        r = demo_case(320, 180, r_g=r_g)
        r["r_g"] = r_g
        data["vs_hole_size"].append(r)
        print(f"   demo 320x180, r_g = {r_g} m: {r['trace_s']:.3f} s "
              f"({r['mean_steps']:.1f} steps/ray)", flush=True)
    with open(os.path.join(HERE, "render_speed.json"), "w") as fh:
        json.dump(data, fh, indent=1, default=float)
    if not args.no_chart:
        path = os.path.join(ROOT, "docs", "images", "render_speed_scaling.png")
        chart(data, path)
        print("chart:", os.path.relpath(path, ROOT))


if __name__ == "__main__":
    main()
