"""Trace batches of light rays through a field and a scene.

Rays are integrated together (vectorised across rays, the paper's Fig. 8b) in chunks
of ``chunk_size`` rays (8k fit this machine's caches best). Inside the field's
region of influence a ray advances by integrator steps; after every step the chord
q_k -> q_{k+1} of each live ray goes to ``intersect``. Outside the region a ray is
straight: one segment to the region (if it enters) or to infinity. Rays that leave
for good report their asymptotic direction, which is what a sky is looked up with.
"""
from __future__ import annotations

from dataclasses import dataclass, field as dc_field
from typing import Callable, Optional

import numpy as np

from . import dense_output, integrators
from .intersect import no_intersector
from .result import Status, TraceResult


#: the Hamiltonian error is sampled every this many steps (and at each ray's end)
H_EVERY = 4
#: regula-falsi iterations that put a ray leaving the region on its boundary
EXIT_ITERATIONS = 6
#: layered steps (field.step_factor) are chosen every this many steps, for as many
#: steps ahead (a descending ray's next FACTOR_EVERY steps stay in their layer)
FACTOR_EVERY = 4


def _rays(name, a):
    a = np.asarray(a, dtype=float)
    if a.ndim == 1 and a.shape == (3,):
        a = a[None, :]
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must have shape (N, 3), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be finite (found NaN or inf)")
    return a


def camera_rays(field, origins, directions):
    """``origins`` and unit ``directions`` as (N, 3) float arrays, checked (one origin is
    shared by every direction), and the camera checked as the field's observer: what
    every tracer does with the rays it is given."""
    origins = _rays("origins", origins)
    directions = _rays("directions", directions)
    if len(origins) != len(directions):
        if len(origins) == 1:
            origins = np.broadcast_to(origins, directions.shape)
        else:
            raise ValueError(f"origins and directions must have the same length, got "
                             f"{len(origins)} and {len(directions)}")
    norm = np.linalg.norm(directions, axis=1)
    if np.any(norm == 0):
        raise ValueError("directions must be non-zero vectors")
    field.check_observer(origins)
    return origins, directions / norm[:, None]


def check_options(field, method="yoshida4", step=None, max_steps=None):
    """The integrator, step and max steps ``trace`` would use for ``field``, validated:
    ``ValueError`` naming the argument and its allowed range otherwise. Callers that
    validate settings before any work (the render operator) use this, not a probe trace."""
    integ, step, max_steps, _, _ = _check_common(field, method, step, max_steps, None, 1)
    return integ, step, max_steps


def _check_common(field, method, step, max_steps, intersect, chunk_size):
    integ = integrators.get(method)
    if integ.kind == "split" and not field.separable and getattr(field, "exact_flows", None) is None:
        raise ValueError(f"method {integ.name!r} needs a field with exact sub-flows (the "
                         f"Kerr-Schild Schwarzschild hole) or a separable one; {field.name} "
                         f"has neither: use {field.preferred_method!r}")
    if step is None:
        step = field.step_for(integ.name)
    try:
        step = float(step)
    except (TypeError, ValueError):
        raise ValueError(f"step must be a number > 0, got {step!r}") from None
    if not np.isfinite(step) or step <= 0:
        raise ValueError(f"step must be finite and > 0 (scene units of path), got {step}")
    if max_steps is None:
        max_steps = field.default_max_steps
    if isinstance(max_steps, bool) or not float(max_steps).is_integer() or max_steps < 1 \
            or max_steps > 10_000_000:
        raise ValueError(f"max_steps must be an integer in [1, 10000000], got {max_steps!r}")
    if intersect is None:
        intersect = no_intersector
    elif not callable(intersect):
        raise ValueError("intersect must be a callable (origins, vectors, tmax) -> Hits")
    if isinstance(chunk_size, bool) or int(chunk_size) != chunk_size or chunk_size < 1:
        raise ValueError(f"chunk_size must be an integer >= 1, got {chunk_size!r}")
    return integ, step, int(max_steps), intersect, int(chunk_size)


def trace(field, origins, directions, method="yoshida4", step=None, max_steps=None,
          intersect=None, chunk_size=8192, progress=None, bounds=None) -> TraceResult:
    """Trace rays leaving ``origins`` along unit ``directions`` seen by a static observer.

    ``step``: integration step (affine parameter; for media and far from a black hole
    about the path length per step, in scene units); default ``field.step_for(method)``,
    the step measured to meet the field's accuracy target with that method.
    ``intersect``: the scene, see :mod:`core.paths.intersect`; None is an empty scene.
    ``progress(done, total)`` is called as rays finish.
    ``bounds``: optional (2, 3) box around the scene's objects, for fields whose rays
    cannot turn back towards it once outside and moving away (``field.
    straight_beyond_scene``: stratified media, bent mostly vertically, over a scene
    whose box reaches the ground): such rays have nothing left to hit and are finished
    straight. A heat layer is unbounded, a road is not. Other fields ignore it.
    """
    origins, directions = camera_rays(field, origins, directions)
    return _trace(field, origins, directions, None, method, step, max_steps, intersect,
                  chunk_size, progress, bounds)


@dataclass(frozen=True)
class Tracing:
    """How rays are traced: a ``field``, the tracer that suits it (``trace``: a callable
    ``(field, origins, directions, intersect=..., **options) -> TraceResult``, default
    :func:`trace`; :func:`core.paths.orbital_plane.trace_plane` for a Schwarzschild hole)
    and its keyword ``options`` (method, step, max_steps, bounds, pixel_angle ...).

    One record for every generation of rays of a render: the camera's, and the
    reflected, refracted, bounce and shadow rays that follow them, so a mirror beside a
    hole shows a lensed reflection. Picklable when the field is."""

    field: object
    trace: Optional[Callable] = None
    options: dict = dc_field(default_factory=dict)

    def __post_init__(self):
        if self.trace is None:
            object.__setattr__(self, "trace", trace)
        if not callable(self.trace):
            raise ValueError("trace must be a tracer callable (field, origins, directions, "
                             "intersect=..., **options) -> TraceResult")
        object.__setattr__(self, "options", dict(self.options or {}))

    def __call__(self, origins, directions, intersect=None, **overrides) -> TraceResult:
        """Trace ``origins`` along ``directions`` through ``intersect``'s scene with the
        options, ``overrides`` replacing some of them."""
        return self.trace(self.field, origins, directions, intersect=intersect,
                          **dict(self.options, **overrides))

    def with_options(self, **changes) -> "Tracing":
        """The same field and tracer with some options changed."""
        return Tracing(self.field, self.trace, dict(self.options, **changes))


def trace_canonical(field, q0, p0, method="yoshida4", step=None, max_steps=None,
                    intersect=None, chunk_size=8192, progress=None, bounds=None) -> TraceResult:
    """Trace from canonical positions and momenta (exact impact parameters etc.)."""
    q0 = _rays("q0", q0)
    p0 = _rays("p0", p0)
    if q0.shape != p0.shape:
        raise ValueError(f"q0 and p0 must have the same shape, got {q0.shape} and {p0.shape}")
    field.check_observer(q0)
    v = field.velocity(q0, p0)
    speed = np.linalg.norm(v, axis=1)
    if not np.all(np.isfinite(speed) & (speed > 0)):
        raise ValueError("p0 must give every ray a finite, non-zero velocity dH/dp")
    d0 = v / speed[:, None]
    return _trace(field, q0, d0, p0, method, step, max_steps, intersect, chunk_size, progress,
                  bounds)


def check_bounds(bounds):
    """``bounds`` as a checked (2, 3) box (min, max corners), or None."""
    if bounds is None:
        return None
    b = np.asarray(bounds, dtype=float)
    if b.shape != (2, 3) or not np.all(np.isfinite(b)) or np.any(b[0] > b[1]):
        raise ValueError("bounds must be [[xmin, ymin, zmin], [xmax, ymax, zmax]] with "
                         f"finite min <= max, got {bounds!r}")
    return b


def _trace(field, origins, directions, p0, method, step, max_steps, intersect, chunk_size,
           progress, bounds=None):
    integ, h, max_steps, intersect, chunk_size = _check_common(
        field, method, step, max_steps, intersect, chunk_size)
    run = _Run(field, integ, h, max_steps, intersect, len(origins), progress,
               check_bounds(bounds))
    ready = []
    for start in range(0, len(origins), chunk_size):
        sl = slice(start, min(len(origins), start + chunk_size))
        ready.append(run.approach(np.arange(sl.start, sl.stop), origins[sl], directions[sl],
                                  None if p0 is None else p0[sl]))
    run.integrate(ready, chunk_size)
    return run.res.never_nan(origins, directions)


def _unit(a):
    n = np.linalg.norm(a, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return a / n[:, None]


class _Run:
    """One call of :func:`trace`: the result arrays and the two phases that fill them.

    Phase 1 (``approach``) moves every ray straight to where it enters the field's
    region (or finishes it there). Phase 2 (``integrate``) keeps a pool of up to
    ``chunk_size`` live rays and tops it up from the queue as rays finish, so the
    vectors stay long (rays near a black hole take many times the median number of
    steps; a fixed chunk would spend its tail on a handful of rays).
    """

    def __init__(self, field, integ, h, max_steps, intersect, n, progress, bounds):
        self.field, self.integ, self.h = field, integ, h
        self.bounds = bounds
        self.max_steps, self.intersect = max_steps, intersect
        self.res = TraceResult.empty(n)
        self.n = n
        self.done = 0
        self.progress = progress

    def finish(self, idx, status, pos, direc, mom, hits=None):
        res = self.res
        res.status[idx] = status
        res.position[idx] = pos
        res.direction[idx] = direc
        res.momentum[idx] = mom
        if hits is not None:
            res.hit.put(idx, hits)
        self.done += len(idx)

    def report(self):
        if self.progress is not None:
            self.progress(self.done, self.n)

    def leave_straight(self, idx, qs, ps):
        """Straight segment to infinity from outside the region: a hit or the sky."""
        if len(idx) == 0:
            return
        field = self.field
        d = _unit(field.velocity(qs, ps))
        hits = self.intersect(qs, d, np.full(len(idx), np.inf))
        hit = hits.hit
        if np.any(hit):
            t = hits.t[hit]
            self.finish(idx[hit], Status.HIT, qs[hit] + t[:, None] * d[hit], d[hit], ps[hit],
                        hits.take(hit))
            self.res.path_length[idx[hit]] += t
        esc = ~hit
        if np.any(esc):
            self.finish(idx[esc], Status.ESCAPED, qs[esc],
                        field.asymptotic_direction(qs[esc], ps[esc]), ps[esc])

    def approach(self, idx, origins, directions, p0):
        """Phase 1 for rays ``idx``; returns (idx, q, p) of the rays inside the region."""
        field, res = self.field, self.res
        q = origins.copy()
        p = field.momentum(origins, directions) if p0 is None else p0.copy()
        t_in = field.region.entry(q, directions)
        never = ~np.isfinite(t_in)
        self.leave_straight(idx[never], q[never], p[never])
        keep = np.isfinite(t_in)
        far = keep & (t_in > 0)
        if np.any(far):
            ia = np.flatnonzero(far)
            hits = self.intersect(q[ia], directions[ia], t_in[ia])
            hit = hits.hit
            if np.any(hit):
                t = hits.t[hit]
                j = ia[hit]
                self.finish(idx[j], Status.HIT, q[j] + t[:, None] * directions[j],
                            directions[j], p[j], hits.take(hit))
                res.path_length[idx[j]] = t
                keep[j] = False
            e = ia[~hit]
            q[e] = q[e] + t_in[e, None] * directions[e]
            p[e] = field.enter(q[e], directions[e], origins[e], p[e])
            res.path_length[idx[e]] = t_in[e]
        self.report()
        return idx[keep], q[keep], p[keep]

    def exit_point(self, qa, pa, qn, pn, steps, iterations=EXIT_ITERATIONS):
        """Where the step qa -> qn left the region: the state one integrator step of
        length tau from (qa, pa) with region.excess = 0, found per ray by the Illinois
        variant of regula falsi on tau (explicit methods take per-ray steps). Rays that
        started outside (their step did not cross the boundary) are returned as they
        are. Locates the exit to the method's order instead of to a whole step.
        ``steps``: the step each ray took (scalar or per ray)."""
        region, field, integ = self.field.region, self.field, self.integ
        fa = region.excess(qa)
        fb = region.excess(qn)
        cross = (fa < 0) & (fb >= 0)
        if not cross.any():
            return qn, pn
        ic = np.flatnonzero(cross)
        q0, p0 = qa[ic], pa[ic]
        lo = np.zeros(len(ic))
        hi = np.broadcast_to(np.asarray(steps, float), (len(qa),))[ic].copy()
        flo, fhi = fa[ic], fb[ic]
        qb, pb = qn[ic].copy(), pn[ic].copy()
        side = np.zeros(len(ic), np.int8)
        for _ in range(iterations):
            tau = hi - fhi * (hi - lo) / (fhi - flo)
            tau = np.where(np.isfinite(tau), np.clip(tau, lo, hi), 0.5 * (lo + hi))
            with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
                qt, pt, ok = integ.step(field, q0, p0, tau[:, None])
            ft = region.excess(qt)
            ok &= np.isfinite(ft)
            if not ok.all():
                break
            above = ft >= 0
            # Illinois: halve the value kept on the side that did not move
            flo = np.where(above & (side == -1), 0.5 * flo, flo)
            fhi = np.where(~above & (side == 1), 0.5 * fhi, fhi)
            hi, fhi = np.where(above, tau, hi), np.where(above, ft, fhi)
            lo, flo = np.where(above, lo, tau), np.where(above, flo, ft)
            side = np.where(above, -1, 1).astype(np.int8)
            qb = np.where(above[:, None], qt, qb)
            pb = np.where(above[:, None], pt, pb)
        qn, pn = qn.copy(), pn.copy()
        qn[ic], pn[ic] = qb, pb
        return qn, pn

    def integrate(self, ready, pool_size):
        """Phase 2: integrate chord by chord, refilling the pool from ``ready``.

        The per-step work is kept lean (issue 9): step counts, path lengths and H errors
        live in pool arrays written back once per finished ray; the Hamiltonian error is
        sampled every ``H_EVERY`` steps and at each ray's end (a symplectic method's
        error oscillates step to step, so the sampled maximum is its envelope); chords
        of a pool with no failed ray go to the intersector without copies.
        """
        field, integ, h, res = self.field, self.integ, self.h, self.res
        queue = [r for r in ready if len(r[0])]
        live = np.zeros(0, np.int64)
        q = np.zeros((0, 3))
        p = np.zeros((0, 3))
        herr = np.zeros(0)
        h0 = np.zeros(0)          # each ray's H where it starts integrating
        nst = np.zeros(0, np.int32)   # steps of each live ray
        plen = np.zeros(0)            # path length of each live ray
        ones = np.ones(pool_size)
        tick = 0
        boxed = self.bounds is not None and field.straight_beyond_scene
        layered = getattr(field, "step_factor", None)
        # the last kick's force is the next step's first (integrators.reuses_force)
        reuse = integ.reuses_force(field)
        force = np.zeros((0, 3))
        factor = None
        while len(live) or queue:
            # top up the pool when it has drained to half
            if queue and len(live) <= pool_size // 2:
                add_i, add_q, add_p = [live], [q], [p]
                room = pool_size - len(live)
                while queue and room > 0:
                    i, qq, pp = queue[0]
                    take = min(room, len(i))
                    add_i.append(i[:take])
                    add_q.append(qq[:take])
                    add_p.append(pp[:take])
                    room -= take
                    if take == len(i):
                        queue.pop(0)
                    else:
                        queue[0] = (i[take:], qq[take:], pp[take:])
                new = np.concatenate(add_i[1:])
                herr = np.concatenate([herr, np.zeros(len(new))])
                h0 = np.concatenate([h0] + [field.physical(qq, pp)
                                            for qq, pp in zip(add_q[1:], add_p[1:])])
                nst = np.concatenate([nst, res.steps[new]])
                plen = np.concatenate([plen, res.path_length[new]])
                live, q, p = np.concatenate(add_i), np.concatenate(add_q), np.concatenate(add_p)
                if reuse:
                    force = np.concatenate([force] + [field.grad_q(qq, pp)
                                                      for qq, pp in zip(add_q[1:], add_p[1:])])
            n = len(live)
            with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
                # layered media: a per-ray multiple of the step, fixed within a layer
                if layered is not None and (factor is None or len(factor) != n
                                            or tick % FACTOR_EVERY == 0):
                    factor = layered(q, p, integ.order, h * FACTOR_EVERY)
                hs = h if factor is None else h * factor
                hstep = h if factor is None else hs[:, None]
                if reuse:
                    qn, pn, ok, force_n = integ.step_reusing_force(field, q, p, hstep, force)
                else:
                    qn, pn, ok = integ.step(field, q, p, hstep)
                tick += 1
                if tick % H_EVERY == 0:
                    hn = np.abs(field.physical(qn, pn) - h0)
                    ok &= np.isfinite(hn)
                    herr = np.where(ok, np.maximum(herr, hn), herr)
                chord = qn - q
                length = np.sqrt(np.einsum("ij,ij->i", chord, chord))
            nst += 1
            all_ok = bool(ok.all())
            hit = np.zeros(n, bool)
            if all_ok:
                hits = self.intersect(q, chord, ones[:n])
                hit = hits.hit
                sel = hit
            else:
                ig = np.flatnonzero(ok)
                hits = self.intersect(q[ig], chord[ig], ones[:len(ig)])
                sel = hits.hit
                hit[ig[sel]] = True
            any_hit = bool(hit.any())
            if any_hit:
                # chord hits moved onto the step's dense-output path (order 4, not the
                # chord's sagitta: core.paths.dense_output)
                path, mom = dense_output.step_path(field, q[hit], p[hit], qn[hit], pn[hit],
                                                   h if factor is None else hs[hit])
                s_hit, x_hit, rec_hit = dense_output.refine_hits(
                    self.intersect, path, hits.t[sel], hits.take(sel))
                p_hit = mom.at(s_hit)[0]
                # the direction there from the photon's momentum (4th order; the cubic's
                # own tangent is a power lower)
                d_hit = _unit(field.velocity(x_hit, p_hit))
                plen[hit] += s_hit * length[hit]
            moving = ok & ~hit if (any_hit or not all_ok) else ok
            plen[moving] += length[moving]
            qa, pa = q, p                 # the state before the step (failed rays, hits)
            q, p = qn, pn
            if reuse:
                force = force_n
            cap = moving & field.captured(q, p)
            rest = moving & ~cap
            whole = bool(rest.all())
            ir = None if whole else np.flatnonzero(rest)
            qi, pi = (q, p) if whole else (q[ir], p[ir])
            v = field.velocity(qi, pi)
            away = field.region.leaving(qi, v)
            if boxed:
                lo, hi = self.bounds
                away |= np.any(((qi < lo) & (v < 0)) | ((qi > hi) & (v > 0)), axis=1)
            if whole:
                out = away
            else:
                out = np.zeros(n, bool)
                out[ir[away]] = True
            limit = rest & ~out & (nst >= self.max_steps)
            ended = ~(rest & ~out & ~limit)
            if not ended.any():
                continue
            # write back the finished rays' records, then finish them
            ie = live[ended]
            res.steps[ie] = nst[ended]
            res.path_length[ie] = plen[ended]
            with np.errstate(invalid="ignore", over="ignore"):
                fin = ended & ok
                hend = np.abs(field.physical(q[fin], p[fin]) - h0[fin])
                herr_end = herr.copy()
                herr_end[fin] = np.where(np.isfinite(hend), np.maximum(herr[fin], hend),
                                         herr[fin])
            res.hamiltonian_error[ie] = herr_end[ended]
            failed = ~ok
            if not all_ok:
                self.finish(live[failed], Status.FAILED, qa[failed],
                            _unit(field.velocity(qa[failed], pa[failed])), pa[failed])
            if any_hit:
                self.finish(live[hit], Status.HIT, x_hit, d_hit, p_hit, rec_hit)
            if cap.any():
                self.finish(live[cap], Status.CAPTURED, q[cap],
                            _unit(field.velocity(q[cap], p[cap])), p[cap])
            if out.any():
                qo, po = q[out], p[out]
                if field.separable:
                    qo, po = self.exit_point(qa[out], pa[out], qo, po,
                                             h if factor is None else hs[out])
                self.leave_straight(live[out], qo, po)
            if limit.any():
                self.finish(live[limit], Status.MAX_STEPS, q[limit],
                            _unit(field.velocity(q[limit], p[limit])), p[limit])
            keep = ~ended
            live, q, p, herr, h0 = live[keep], q[keep], p[keep], herr[keep], h0[keep]
            if reuse:
                force = force[keep]
            if factor is not None:
                factor = factor[keep]
            nst, plen = nst[keep], plen[keep]
            self.report()
