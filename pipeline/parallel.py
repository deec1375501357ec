"""A render job's slices traced on every core while the caller stays free (no bpy).

Workers are forked processes where the platform can fork (they share the job's rays,
field and Embree scene without copying or pickling; threads elsewhere); the caller only
collects finished slices, which is how the UI stays responsive (the modal timer polls,
ESC terminates the workers at once) and scripts use every core. Each slice is computed
by the same code on the same data wherever it runs, so a parallel render is
bit-identical to a single-core one (tested).
"""
from __future__ import annotations

import multiprocessing
import os
import time
from concurrent.futures import ThreadPoolExecutor

_WORKER_JOB = None     # in a worker process: the job it traces (set by its initializer)


def _set_worker_job(job):
    global _WORKER_JOB
    _WORKER_JOB = job


def _trace_in_worker(k):
    return _WORKER_JOB.trace_slice(k)


def default_workers() -> int:
    """Every core this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:          # macOS, Windows
        return max(1, os.cpu_count() or 1)


class ParallelRun:
    """Trace a job's remaining slices on ``workers`` processes; the caller polls.
    ``job``: a :class:`pipeline.job.RenderJob` (anything with its ``total``, ``stored``,
    ``trace_slice``, ``store``, ``step`` and ``seconds``).

    ``start()`` forks the workers (where the platform can fork; threads otherwise, which
    still keep the caller free), ``poll()`` stores the slices that have finished and
    returns True while any remain, ``cancel()`` stops at once (processes are
    terminated; what was stored stays), ``wait()`` polls to the end. One worker traces
    in the calling thread's place: ``poll`` then traces one slice per call.
    """

    def __init__(self, job, workers: int | None = None):
        self.job = job
        self.workers = default_workers() if workers is None else int(workers)
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers!r}")
        self.mode = None
        self.pending = {}
        self.started = None

    def start(self) -> "ParallelRun":
        self.started = time.perf_counter()
        todo = [k for k in range(self.job.total) if not self.job.stored[k]]
        if self.workers == 1 or len(todo) <= 1:
            self.mode = "inline"
            return self
        workers = min(self.workers, len(todo))
        if "fork" in multiprocessing.get_all_start_methods():
            # the job reaches each worker as its initializer's argument: inherited by the
            # fork (never pickled), also by a worker the pool re-forks after one died
            self.pool = multiprocessing.get_context("fork").Pool(
                workers, initializer=_set_worker_job, initargs=(self.job,))
            self.mode = "processes"
            self.pending = {k: self.pool.apply_async(_trace_in_worker, (k,)) for k in todo}
            self.pool.close()
        else:
            self.pool = ThreadPoolExecutor(workers, thread_name_prefix="symplectic")
            self.mode = "threads"
            self.pending = {k: self.pool.submit(self.job.trace_slice, k) for k in todo}
        return self

    def poll(self) -> bool:
        """Store finished slices (raises a worker's exception); True while slices remain."""
        job = self.job
        if self.mode == "inline":
            more = job.step()
        else:
            for k in [k for k, r in self.pending.items()
                      if (r.ready() if self.mode == "processes" else r.done())]:
                r = self.pending.pop(k)
                job.store(r.get() if self.mode == "processes" else r.result())
            more = bool(self.pending)
            if not more:
                self._close()
        job.seconds = time.perf_counter() - self.started
        return more

    def wait(self, interval: float = 0.02) -> None:
        while self.poll():
            if self.mode != "inline":
                time.sleep(interval)

    def cancel(self) -> None:
        """Stop now; slices already traced stay in the image."""
        if self.mode == "processes":
            for k in [k for k, r in self.pending.items() if r.ready() and r.successful()]:
                self.job.store(self.pending.pop(k).get())
            self.pool.terminate()
            self.pool.join()
        elif self.mode == "threads":
            self.pool.shutdown(wait=True, cancel_futures=True)
            for k, f in list(self.pending.items()):
                if f.done() and not f.cancelled() and f.exception() is None:
                    self.job.store(f.result())
        self.pending = {}
        if self.started is not None:
            self.job.seconds = time.perf_counter() - self.started

    def _close(self):
        if self.mode == "processes":
            self.pool.join()
        elif self.mode == "threads":
            self.pool.shutdown(wait=True)


