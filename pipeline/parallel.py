"""A render job's slices traced on every core while the caller stays free (no bpy).

Workers are forked processes where the platform can fork (they share the job's rays,
field and Embree scene without copying or pickling; threads elsewhere); the caller only
collects finished slices, which is how the UI stays responsive (the modal timer polls,
ESC terminates the workers at once) and scripts use every core. Each slice is computed
by the same code on the same data wherever it runs, so a parallel render is
bit-identical to a single-core one (tested).

The workers are this module's own processes, not a ``multiprocessing.Pool``: a pool
silently forks a replacement for a worker that died (the OOM killer's SIGKILL, a
SIGTERM, a crash) and the slice it held never arrives, so the render waited forever.
Here the caller hands each worker its slices and every poll checks that the workers
are alive: a dead one ends the run at once with :class:`WorkerLost`, which names the
slice and the signal (liveness, never a guess at how long a slice may take).
"""
from __future__ import annotations

import multiprocessing
import os
import pickle
import signal
import time
import traceback
from collections import deque
from concurrent.futures import ThreadPoolExecutor

#: slices a worker holds at once (the one it traces and the next), so it never idles
#: between slices while waiting for the caller's next poll (the modal timer's 0.1 s)
SLICES_PER_WORKER = 2
#: seconds terminated workers get to exit before they are killed
TERMINATE_GRACE = 2.0
#: what a worker's death by a signal most likely means, for the user
SIGNAL_HINTS = {"SIGKILL": "out of memory?", "SIGTERM": "stopped from outside",
                "SIGSEGV": "a crash", "SIGBUS": "a crash", "SIGABRT": "a crash"}


class WorkerLost(RuntimeError):
    """A worker process died while the run needed it: its slices will never arrive."""


class WorkerTraceback(Exception):
    """A worker's traceback text, the ``__cause__`` of the exception it sent back (so
    Blender's console shows where in the worker it was raised)."""


def exit_reason(exitcode: int) -> str:
    """How a process ended, in words: ``killed by signal 9 (SIGKILL: out of memory?)``."""
    if exitcode >= 0:
        return "exited with status {}".format(exitcode)
    number = -exitcode
    try:
        name = signal.Signals(number).name
    except ValueError:
        return "was killed by signal {}".format(number)
    hint = SIGNAL_HINTS.get(name)
    return "was killed by signal {} ({}{})".format(number, name,
                                                   ": " + hint if hint else "")


def default_workers() -> int:
    """Every core this process may run on."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:          # macOS, Windows
        return max(1, os.cpu_count() or 1)


def _portable(exc: BaseException) -> BaseException:
    """``exc`` if it survives pickling to the caller, else a RuntimeError saying it."""
    try:
        pickle.loads(pickle.dumps(exc))
        return exc
    except Exception:
        return RuntimeError("{}: {}".format(type(exc).__name__, exc))


def _serve(job, tasks, results, parent_ends):
    """A worker's life: trace the slices ``tasks`` brings until None (or the caller is
    gone), send each result back on ``results``."""
    for conn in parent_ends:      # the caller's ends, inherited by the fork: closed, so
        conn.close()              # a dead worker's pipes read as ended, never block
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # Ctrl-C is the caller's to handle
    signal.signal(signal.SIGTERM, signal.SIG_DFL)    # terminate() always ends a worker
    while True:
        try:
            k = tasks.recv()
        except (EOFError, OSError):    # the caller is gone
            return
        if k is None:
            return
        try:
            message = ("done", k, job.trace_slice(k))
        except Exception as exc:
            message = ("failed", k, (_portable(exc), traceback.format_exc()))
        try:
            results.send(message)
        except OSError:                # the caller is gone
            return


class _Worker:
    """One forked worker: its process, the pipe its slices go out on, the pipe results
    come back on, and the slices it holds in order (the first is the one it traces)."""

    def __init__(self, context, job, parent_ends):
        task_end, self.tasks = context.Pipe(duplex=False)
        self.results, result_end = context.Pipe(duplex=False)
        self.process = context.Process(
            target=_serve, name="symplectic-worker", daemon=True,
            args=(job, task_end, result_end, parent_ends + [self.tasks, self.results]))
        self.process.start()
        task_end.close()              # only the worker holds these now: when it dies
        result_end.close()            # its result pipe ends (reads never hang)
        self.pid = self.process.pid
        self.held = deque()

    def receive(self, job) -> list:
        """Store every result that has fully arrived; return the exceptions sent back."""
        errors = []
        while True:
            try:
                if not self.results.poll():
                    return errors
                kind, k, payload = self.results.recv()
            except (EOFError, OSError):    # a dead worker's cut-off message, or closed
                return errors
            if k in self.held:
                self.held.remove(k)
            if kind == "done":
                job.store(payload)
            else:
                exc, text = payload
                exc.__cause__ = WorkerTraceback(text)
                errors.append(exc)


class ParallelRun:
    """Trace a job's remaining slices on ``workers`` processes; the caller polls.
    ``job``: a :class:`pipeline.job.RenderJob` (anything with its ``total``, ``stored``,
    ``done``, ``trace_slice``, ``store``, ``step`` and ``seconds``).

    ``start()`` forks the workers (where the platform can fork; threads otherwise, which
    still keep the caller free), ``poll()`` stores the slices that have finished and
    returns True while any remain, ``cancel()`` stops at once (processes are
    terminated; what was stored stays), ``wait()`` polls to the end. One worker (or one
    slice) traces in the calling thread's place: ``poll`` then traces one slice per
    call, which is fine for scripts, the background and tests, but freezes a window for
    as long as a slice takes. ``keep_caller_free=True`` (the sidebar's modal render)
    traces even one slice on one worker process of its own (a thread without fork), so
    the caller's ``poll`` only ever collects.

    A worker's exception, or a worker process that died (:class:`WorkerLost`), is
    raised by ``poll()`` after every worker has been stopped and every slice that had
    arrived was stored; ``cancel()`` afterwards does nothing.
    """

    def __init__(self, job, workers: int | None = None, keep_caller_free: bool = False):
        self.job = job
        self.workers = default_workers() if workers is None else int(workers)
        if self.workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers!r}")
        self.keep_caller_free = bool(keep_caller_free)
        self.mode = None
        self.pending = {}      # threads: slice -> future
        self.procs = []        # processes: the live _Workers
        self.todo = deque()    # processes: slices not yet handed to a worker
        self.started = None

    def start(self) -> "ParallelRun":
        self.started = time.perf_counter()
        todo = [k for k in range(self.job.total) if not self.job.stored[k]]
        if not todo or (not self.keep_caller_free and (self.workers == 1 or len(todo) == 1)):
            self.mode = "inline"
            return self
        workers = min(self.workers, len(todo))
        if "fork" in multiprocessing.get_all_start_methods():
            # the job reaches each worker through the fork (inherited, never pickled)
            context = multiprocessing.get_context("fork")
            self.mode = "processes"
            self.todo = deque(todo)
            try:
                for _ in range(workers):
                    self.procs.append(_Worker(context, self.job,
                                              [c for w in self.procs
                                               for c in (w.tasks, w.results)]))
            except BaseException:      # a failed fork: none of them is left behind
                self._stop()
                raise
            self._hand_out()
        else:
            self.pool = ThreadPoolExecutor(workers, thread_name_prefix="symplectic")
            self.mode = "threads"
            self.pending = {k: self.pool.submit(self.job.trace_slice, k) for k in todo}
        return self

    def poll(self) -> bool:
        """Store finished slices (raises a worker's exception, or WorkerLost when a
        worker died); True while slices remain."""
        job = self.job
        if self.mode == "inline":
            more = job.step()
        elif self.mode == "processes":
            more = self._poll_processes()
        else:
            for k in [k for k, f in self.pending.items() if f.done()]:
                job.store(self.pending.pop(k).result())
            more = bool(self.pending)
            if not more:
                self.pool.shutdown(wait=True)
        job.seconds = time.perf_counter() - self.started
        return more

    def _poll_processes(self) -> bool:
        errors, lost = [], []
        for w in self.procs:
            dead = w.process.exitcode is not None   # first: all it sent is in the pipe
            errors += w.receive(self.job)
            if dead:
                lost.append(w)
        if errors or lost:
            message = None if errors else self._lost_message(lost)
            self._stop()
            if errors:
                raise errors[0]
            raise WorkerLost(message + "; {} of {} slices were not traced".format(
                self.job.total - self.job.done, self.job.total))
        self._hand_out()
        more = bool(self.todo) or any(w.held for w in self.procs)
        if not more:
            self._close()
        return more

    @staticmethod
    def _lost_message(lost) -> str:
        parts = []
        for w in lost:
            reason = exit_reason(w.process.exitcode)
            parts.append("worker {} for slice {} {}".format(w.pid, w.held[0], reason)
                         if w.held else "worker {} {} between slices".format(w.pid, reason))
        return "; ".join(parts)

    def _hand_out(self):
        """Top every worker up to SLICES_PER_WORKER slices."""
        for w in self.procs:
            while self.todo and len(w.held) < SLICES_PER_WORKER:
                k = self.todo[0]
                try:
                    w.tasks.send(k)
                except OSError:      # it died: the next poll says so
                    break
                w.held.append(self.todo.popleft())

    def wait(self, interval: float = 0.02) -> None:
        while self.poll():
            if self.mode != "inline":
                time.sleep(interval)

    def cancel(self) -> None:
        """Stop now; slices already traced stay in the image."""
        if self.mode == "processes":
            self._stop()
        elif self.mode == "threads":
            self.pool.shutdown(wait=True, cancel_futures=True)
            for k, f in list(self.pending.items()):
                if f.done() and not f.cancelled() and f.exception() is None:
                    self.job.store(f.result())
        self.pending = {}
        if self.started is not None:
            self.job.seconds = time.perf_counter() - self.started

    def _stop(self):
        """Terminate every worker now (killed if it does not go), then store every
        result that had fully arrived; no worker process is left."""
        for w in self.procs:
            if w.process.exitcode is None:
                w.process.terminate()
        deadline = time.monotonic() + TERMINATE_GRACE
        for w in self.procs:
            w.process.join(max(0.0, deadline - time.monotonic()))
            if w.process.exitcode is None:
                w.process.kill()
                w.process.join()
        self._release()

    def _close(self):
        """Every slice is in: let the workers exit."""
        for w in self.procs:
            try:
                w.tasks.send(None)
            except OSError:
                pass
        deadline = time.monotonic() + TERMINATE_GRACE
        for w in self.procs:
            w.process.join(max(0.0, deadline - time.monotonic()))
        self._stop()        # any that did not exit; releases the pipes

    def _release(self):
        for w in self.procs:
            w.receive(self.job)        # what arrived before the end (errors: too late)
            w.tasks.close()
            w.results.close()
            w.process.close()
        self.procs = []
        self.todo.clear()
