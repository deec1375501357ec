"""Cost and brightness of diffuse bounces and bent shadow rays on the demo scenes.

    .venv/bin/python bench/indirect.py [--scale 8] [--demos schwarzschild heat_shimmer]

Builds each demo scene (headless bpy, the extension enabled from this tree), makes its
render job at 1/scale of the dashboard's resolution (bridge -> pipeline.build.
build_job, exactly as F12 does) and traces it on one core, once per configuration:

* ``before``: the shading of before (unoccluded ambient world, straight shadow rays);
* ``bent``: bent shadow rays where the straight criterion asks for them, ambient world;
* ``bounces k``: Diffuse Bounces = k with bent shadows (core.render.indirect).

Prints the rays traced through the field and their integration steps per camera
sample (deterministic: the cost that does not depend on the machine's load), time
(best of --repeat runs), the ratio to ``before``, the cost of the extra rays in ms per 1000 camera
samples, and the mean linear RGB of the image (brightness against the bounce count);
writes bench/indirect.json. Timings are of one core of this machine, in one run.
"""
import argparse
import importlib.util
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
#: the dashboard's resolutions (README): the targets are whole renders at these
FULL = {"schwarzschild": (1920, 1080), "heat_shimmer": (960, 540),
        "paper_mirage": (960, 540), "kerr_disk": (960, 540)}


def load_render_script():
    spec = importlib.util.spec_from_file_location("render_script",
                                                  os.path.join(ROOT, "scripts", "render.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def run_job(ext, scene, bounces, bent):
    import bpy
    render = ext.package.pipeline.build
    scene.symplectic.indirect_light = bounces is not None
    scene.symplectic.diffuse_bounces = 0 if bounces is None else bounces
    job, _warnings = render.build_job(scene, bpy.context.evaluated_depsgraph_get(),
                                      engine=True)
    sec = job.secondary
    assert sec.diffuse_bounces == bounces
    if not bent:
        sec.bent_shadows = False
    counts = {"rays": 0, "steps": 0}
    tracer = job.trace

    def counted(*a, **kw):                  # deterministic cost: rays and steps traced
        res = tracer(*a, **kw)
        counts["rays"] += len(res)
        counts["steps"] += int(np.asarray(res.steps, np.int64).sum())
        return res
    job.trace = sec.trace = counted
    start = time.perf_counter()
    while job.step():
        pass
    seconds = time.perf_counter() - start
    img = job.image()
    job.counts = counts
    return seconds, img[..., :3].reshape(-1, 3).mean(axis=0), job


def main(argv=None):
    parser = argparse.ArgumentParser()
    parser.add_argument("--scale", type=int, default=8, help="resolution divisor")
    parser.add_argument("--demos", nargs="+", default=list(FULL))
    parser.add_argument("--bounces", type=int, nargs="+", default=[0, 1, 2, 4])
    parser.add_argument("--samples", type=int, default=None)
    parser.add_argument("--repeat", type=int, default=3, help="best of this many runs")
    parser.add_argument("--json", default=os.path.join(HERE, "indirect.json"))
    args = parser.parse_args(argv)
    rs = load_render_script()
    rs.isolate_user_folders()
    import bpy
    ext = rs.Extension()
    out = {}
    try:
        for name in args.demos:
            scene = rs.build_demo(name)
            w, h = FULL[name]
            scene.render.resolution_x, scene.render.resolution_y = (
                max(1, w // args.scale), max(1, h // args.scale))
            scene.render.resolution_percentage = 100
            scene.render.film_transparent = False
            if args.samples:
                scene.symplectic.samples = args.samples
            configs = [("before", None, False), ("bent", None, True)] + [
                (f"bounces {k}", k, True) for k in args.bounces]
            rows = {}
            base = None
            for label, k, bent in configs:
                runs = [run_job(ext, scene, k, bent) for _ in range(args.repeat)]
                seconds = min(r[0] for r in runs)
                _, mean, job = runs[0]
                samples = job.width * job.height * job.samples
                base = seconds if base is None else base
                rows[label] = {"seconds": round(seconds, 3), "ratio": round(seconds / base, 3),
                               "extra_ms_per_1k_samples":
                                   round((seconds - base) / samples * 1e6, 3),
                               "mean_rgb": [round(float(x), 5) for x in mean],
                               "traced_rays_per_sample": round(job.counts["rays"] / samples, 3),
                               "steps_per_sample": round(job.counts["steps"] / samples, 1),
                               "samples": samples}
                print(f"{name:14s} {label:10s} {job.counts['rays'] / samples:5.2f} rays "
                      f"{job.counts['steps'] / samples:7.1f} steps per sample  "
                      f"{seconds:7.2f} s  x{seconds / base:5.2f}  "
                      f"+{(seconds - base) / samples * 1e6:7.3f} ms/1k samples  mean rgb "
                      f"{mean[0]:.4f} {mean[1]:.4f} {mean[2]:.4f}", flush=True)
            out[name] = {"resolution": [scene.render.resolution_x, scene.render.resolution_y],
                         "samples_per_pixel": scene.symplectic.samples, "rows": rows}
            bpy.data.scenes.remove(scene)
    finally:
        ext.close()
    with open(args.json, "w") as fh:
        json.dump({"scale": args.scale, "cpu": os.cpu_count(), "demos": out}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
