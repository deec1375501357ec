"""pipeline/parallel.py when a worker process dies (issue 23): the OOM killer's SIGKILL,
a SIGTERM. The render ends within seconds with a WorkerLost that names the slice and the
signal, keeps the slices that had finished, and leaves no worker process behind (a
multiprocessing.Pool forked a replacement and waited forever for the lost slice)."""
import multiprocessing
import os
import signal
import time

import numpy as np
import pytest

from symplectic_raytracing import core
from symplectic_raytracing.core.paths.intersect import PlaneIntersector
from symplectic_raytracing.core.paths.tracer import Tracing
from symplectic_raytracing.core.render.camera import CameraModel
from symplectic_raytracing.core.render.records import Frame, Scene
from symplectic_raytracing.core.render.shading import Material, ShadingScene, World
from symplectic_raytracing.pipeline import parallel
from symplectic_raytracing.pipeline.job import RenderJob
from symplectic_raytracing.pipeline.parallel import ParallelRun, WorkerLost

pytestmark = pytest.mark.skipif("fork" not in multiprocessing.get_all_start_methods(),
                                reason="needs fork")

#: a run that has not ended by then hangs: the test fails instead of waiting forever
DEADLINE = 20.0


def make_job(width=8, height=6, slice_rays=8):
    """A plane seen from above in a medium that bends the rays: 6 slices of one row."""
    m = np.eye(4)
    m[2, 3] = 1.0
    cam = CameraModel(matrix_world=m, resolution_x=width, resolution_y=height)
    field = core.fields.medium(core.paths.profiles.expression("1 + 0.05*z*z"))
    shading = ShadingScene(materials=[Material(name="Floor", base_color=(0.5, 0.5, 0.5))],
                           triangle_material=[0], world=World(color=(0.1, 0.2, 0.3)))
    return RenderJob(Tracing(field, None, {"method": "strang", "step": 0.05,
                                           "max_steps": 400}),
                     Scene(shading, PlaneIntersector((0, 0, 1), 0.0)),
                     Frame(cam.rays(1, seed=0), width, height, samples=1,
                           slice_rays=slice_rays))


def kill_on(job, victim, signum, delay=0.0):
    """Make the worker that traces slice ``victim`` send itself ``signum`` (never the
    test's own process); the other slices wait ``delay`` first, so they are still
    running when it dies."""
    parent = os.getpid()
    trace = job.trace_slice

    def trace_slice(k):
        if os.getpid() != parent:
            if k == victim:
                os.kill(os.getpid(), signum)
                time.sleep(5.0)          # the signal ends it before this does
            time.sleep(delay)
        return trace(k)
    job.trace_slice = trace_slice


def poll_until_end(run):
    """poll() until it returns False or raises; fail rather than hang past DEADLINE."""
    end = time.monotonic() + DEADLINE
    while run.poll():
        assert time.monotonic() < end, "the run did not end: a lost slice is waited for"
        time.sleep(0.02)


def alive(pids):
    """The pids of ``pids`` that still run (a zombie counts as gone)."""
    out = []
    for pid in pids:
        try:
            with open("/proc/{}/stat".format(pid)) as fh:
                state = fh.read().rsplit(")", 1)[1].split()[0]
        except FileNotFoundError:
            continue
        if state not in ("Z", "X"):
            out.append(pid)
    return out


@pytest.mark.parametrize("signum, name, hint", [
    (signal.SIGKILL, "SIGKILL", "out of memory?"),
    (signal.SIGTERM, "SIGTERM", "stopped from outside")])
def test_a_killed_worker_ends_the_run_naming_slice_and_signal(signum, name, hint):
    single = make_job()
    single.run()
    job = make_job()
    assert job.total == 6
    job.store(job.trace_slice(0))            # one slice traced before the workers
    kill_on(job, victim=3, signum=signum)
    run = ParallelRun(job, workers=2).start()
    assert run.mode == "processes"
    pids = [w.pid for w in run.procs]
    t0 = time.monotonic()
    with pytest.raises(WorkerLost) as info:
        poll_until_end(run)
    assert time.monotonic() - t0 < 10.0
    text = str(info.value)
    assert "\n" not in text
    assert "for slice 3 was killed by signal {} ({}: {})".format(int(signum), name,
                                                                 hint) in text
    assert "worker {}".format(pids[0]) in text or "worker {}".format(pids[1]) in text
    assert "slices were not traced" in text
    assert not job.stored[3] and job.stored[0] and not job.finished
    # what had finished is in the image, exactly as a single-core render has it
    img, ref = job.rgba, single.rgba
    for k in np.flatnonzero(job.stored):
        p0, p1 = job.bounds[k]
        np.testing.assert_array_equal(img[p0:p1], ref[p0:p1])
    p0, p1 = job.bounds[3]
    assert np.all(img[p0:p1] == 0.0)         # the lost slice stays transparent black
    assert alive(pids) == [] and run.procs == []
    run.cancel()                             # what the callers do next: nothing left


def test_the_other_workers_are_terminated_at_once_and_their_finished_slices_kept():
    job = make_job()
    kill_on(job, victim=0, signum=signal.SIGKILL, delay=30.0)   # the others take 30 s
    run = ParallelRun(job, workers=3).start()
    pids = [w.pid for w in run.procs]
    t0 = time.monotonic()
    with pytest.raises(WorkerLost, match=r"for slice 0 was killed by signal 9 \(SIGKILL"):
        poll_until_end(run)
    assert time.monotonic() - t0 < 10.0      # not the others' 30 s
    assert job.done == 0 and alive(pids) == []


def test_a_worker_killed_between_slices_ends_the_run_too():
    job = make_job()
    run = ParallelRun(job, workers=2).start()
    victim = run.procs[0]
    os.kill(victim.pid, signal.SIGKILL)      # whatever it holds or not
    with pytest.raises(WorkerLost, match=r"worker {} .*killed by signal 9".format(victim.pid)):
        poll_until_end(run)
    assert alive([w.pid for w in [victim]]) == [] and run.procs == []


def test_a_worker_exception_stops_the_others_and_keeps_the_finished_slices():
    job = make_job()
    parent = os.getpid()
    trace = job.trace_slice

    def trace_slice(k):
        if os.getpid() != parent and k == 4:
            raise ValueError("numerics bug in slice 4")
        return trace(k)
    job.trace_slice = trace_slice
    run = ParallelRun(job, workers=2).start()
    pids = [w.pid for w in run.procs]
    with pytest.raises(ValueError, match="numerics bug in slice 4") as info:
        poll_until_end(run)
    assert isinstance(info.value.__cause__, parallel.WorkerTraceback)
    assert "trace_slice" in str(info.value.__cause__)     # where, for the console
    assert not job.stored[4] and alive(pids) == []


def test_exit_reasons_read_as_words():
    assert parallel.exit_reason(-9) == "was killed by signal 9 (SIGKILL: out of memory?)"
    assert parallel.exit_reason(-15) == "was killed by signal 15 (SIGTERM: stopped from outside)"
    assert parallel.exit_reason(-int(signal.SIGHUP)) == "was killed by signal {} (SIGHUP)".format(
        int(signal.SIGHUP))
    assert parallel.exit_reason(3) == "exited with status 3"


def test_a_normal_parallel_run_equals_single_core_bit_for_bit_and_leaves_no_worker():
    single = make_job()
    single.run()
    job = make_job()
    run = ParallelRun(job, workers=3).start()
    pids = [w.pid for w in run.procs]
    poll_until_end(run)
    assert job.finished
    np.testing.assert_array_equal(job.image(), single.image())
    assert job.steps == single.steps and job.max_h_error == single.max_h_error
    assert alive(pids) == [] and run.procs == []


def test_a_worker_killed_while_sending_its_result_never_blocks_the_caller():
    """The worker dies with half its result in the pipe (the caller was not reading):
    the cut-off message is dropped, the run still ends with WorkerLost."""
    import threading
    job = make_job()
    parent = os.getpid()
    trace = job.trace_slice

    def trace_slice(k):
        result = trace(k)
        if os.getpid() != parent and k == 1:
            result.padding = np.ones(1_000_000)           # 8 MB: far over a pipe's buffer
            threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGKILL)).start()
        return result
    job.trace_slice = trace_slice
    run = ParallelRun(job, workers=2).start()
    pids = [w.pid for w in run.procs]
    time.sleep(1.5)               # no poll meanwhile: the send stops at the full pipe
    with pytest.raises(WorkerLost, match=r"for slice 1 was killed by signal 9"):
        poll_until_end(run)
    assert not job.stored[1] and alive(pids) == []
