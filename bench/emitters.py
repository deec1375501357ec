"""What the emitter hook and moving emitters cost (issue 12): the mirror-over-disk scene
of tests/test_emitters.py at 96x72 through the orbital-plane tracer, best of three runs
on one core, for the code paths a job can take:

    .venv/bin/python bench/emitters.py

No timing here is asserted by a test (the machine is shared; rough figures)."""
import math
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                "tests"))
import test_emitters as te  # noqa: E402

from symplectic_raytracing.core.paths.orbital_plane import trace_plane  # noqa: E402
from symplectic_raytracing.core.render.relativity import RigidMotion  # noqa: E402
from symplectic_raytracing.core.paths.tracer import Tracing  # noqa: E402
from symplectic_raytracing.core.render.records import Frame, Scene, Transport  # noqa: E402
from symplectic_raytracing.pipeline.job import RenderJob  # noqa: E402


def main(w=96, h=72, repeat=3):
    field, disk, scene, shading, bounds, origin = te._mirror_scene()
    d = te._fan(origin, (0.0, -2.0, te.MIRROR_Z), w, h, math.radians(70))
    o = np.broadcast_to(origin, d.shape).copy()

    def run(**kw):
        best = math.inf
        for _ in range(repeat):
            shift = kw.pop("frequency_shift", False)
            job = RenderJob(Tracing(field, trace_plane, {"bounds": bounds}),
                            Scene(shading, scene, shadow=scene, **kw), Frame((o, d), w, h),
                            Transport(frequency_shift=shift))
            kw["frequency_shift"] = shift
            t = time.perf_counter()
            job.run()
            best = min(best, time.perf_counter() - t)
        return best

    moving = RigidMotion(np.zeros((1, 3, 3)), [[0.0, 0.0, 3.0]], 10.0)
    cases = [("disk, Frequency Shift off", dict(disk=disk, disk_geometry=5)),
             ("disk, Frequency Shift on", dict(disk=disk, disk_geometry=5,
                                               frequency_shift=True)),
             ("disk, Frequency Shift on, moving mirror",
              dict(disk=disk, disk_geometry=5, frequency_shift=True, motion=moving))]
    print(f"mirror over a disk, {w}x{h}, trace_plane, best of {repeat}:")
    for name, kw in cases:
        print(f"  {name:42s} {run(**kw):6.3f} s")


if __name__ == "__main__":
    main()
