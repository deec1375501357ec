"""Working memory of one slice per traced ray (issue 23): what ``pipeline.build.
BYTES_PER_RAY_SLICE`` is sized from.

    .venv/bin/python bench/slice_memory.py [--resolution W H] [--samples S]

Builds the Schwarzschild demo and the heat shimmer demo through Blender (bpy module),
makes their render jobs through the same ``pipeline.build.build_job`` as the sidebar
(and as F12, with its passes), and traces slices 0 and the middle one of each with
``tracemalloc`` on: the peak of the Python and numpy allocations during
``RenderJob.trace_slice`` (the rays, the tracer's state, intersections, shading, the
returned ``SliceResult``) over the slice's ray count. Embree's own scene is built at
export, before the slices, and is not part of it. Prints a table and writes
bench/slice_memory.json.
"""
import argparse
import json
import os
import sys
import tracemalloc

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, os.path.join(ROOT, "scripts"))


def slice_bytes_per_ray(job, k):
    """(peak bytes, rays) of tracing slice ``k`` of ``job``, tracemalloc's peak above
    what was allocated before."""
    p0, p1 = job.bounds[k]
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        tracemalloc.reset_peak()
        result = job.trace_slice(k)
        peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    del result
    return peak, (p1 - p0) * job.samples


def measure(ext, scene, engine):
    import bpy
    build = ext.package.pipeline.build
    job, _warnings = build.build_job(scene, bpy.context.evaluated_depsgraph_get(),
                                     engine=engine)
    rows = []
    for k in (0, 0, job.total // 4, job.total // 2, job.total - 1):
        peak, rays = slice_bytes_per_ray(job, k)
        rows.append({"slice": k, "rays": rays, "peak_bytes": peak,
                     "bytes_per_ray": peak / rays})
    return job, rows


def main():
    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--resolution", nargs=2, type=int, default=(480, 270))
    ap.add_argument("--samples", type=int, default=4)
    args = ap.parse_args()
    import render as render_script
    render_script.isolate_user_folders()
    import bpy  # noqa: F401
    ext = render_script.Extension()
    out = []
    try:
        for demo in ("schwarzschild", "heat_shimmer"):
            scene = render_script.build_demo(demo)
            scene.render.resolution_x, scene.render.resolution_y = args.resolution
            scene.render.resolution_percentage = 100
            scene.symplectic.samples = args.samples
            for engine in (False, True):
                job, rows = measure(ext, scene, engine)
                for row in rows:
                    row.update(scene=demo, engine=engine)
                    out.append(row)
                    print("{:14s} {:7s} slice {:3d}: {:6d} rays, {:8.1f} MB peak, "
                          "{:7.0f} bytes/ray".format(demo, "F12" if engine else "sidebar",
                                                     row["slice"], row["rays"],
                                                     row["peak_bytes"] / 1e6,
                                                     row["bytes_per_ray"]), flush=True)
    finally:
        ext.close()
    build = ext.package.pipeline.build
    worst = max(r["bytes_per_ray"] for r in out)
    print("worst {:.0f} bytes/ray; BYTES_PER_RAY_SLICE = {}".format(
        worst, getattr(build, "BYTES_PER_RAY_SLICE", None)))
    with open(os.path.join(HERE, "slice_memory.json"), "w") as fh:
        json.dump({"resolution": list(args.resolution), "samples": args.samples,
                   "rows": out, "worst_bytes_per_ray": worst}, fh, indent=1)


if __name__ == "__main__":
    main()
