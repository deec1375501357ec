"""The path between two integrator steps, and chord hits moved onto it.

The tracer intersects the scene with chords q_k -> q_{k+1}. A chord misses the curved
path by its sagitta, about l^2 kappa / 8 for a step of length l and curvature kappa:
second order in the step whatever the integrator's order (measured: the paper mirage's
hit points were off by 1 px at the default step with every 4th-order method alike,
while its escaped directions were within 0.004 px). Here the path over a step is the
cubic Hermite interpolant of the two end states and their velocities dq/ds (dense
output, error O(l^4)); a chord hit is moved to where that curve crosses the hit
triangle's plane (Newton), and a short chord along the tangent there is intersected
again for the triangle, barycentrics and normal at the moved point. The same scheme
as ``core.paths.orbital_plane`` uses with its exact path.
"""
from __future__ import annotations

import numpy as np

#: Newton iterations on the hit's plane (the Hermite curve is a cubic: 3 suffice)
NEWTON_ITERATIONS = 3
#: sub-chords tried when the short chord at the moved point misses the surface
SUB_CHORDS = 8
#: half-length of the short chord, as a fraction of the step's tangent
SHORT_CHORD = 1e-3


class HermiteStep:
    """c(s), s in [0, 1]: c(0) = qa, c(1) = qb, c'(0) = ma, c'(1) = mb (per ray rows)."""

    def __init__(self, qa, qb, ma, mb):
        self.qa, self.qb, self.ma, self.mb = qa, qb, ma, mb

    def take(self, index) -> "HermiteStep":
        return HermiteStep(self.qa[index], self.qb[index], self.ma[index], self.mb[index])

    def at(self, s):
        """Points c(s) and tangents c'(s) for per-row parameters ``s``."""
        s = np.asarray(s, float)[:, None]
        s2, s3 = s * s, s * s * s
        h00, h10 = 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s
        h01, h11 = -2 * s3 + 3 * s2, s3 - s2
        d00, d10 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1
        d01, d11 = -6 * s2 + 6 * s, 3 * s2 - 2 * s
        x = h00 * self.qa + h10 * self.ma + h01 * self.qb + h11 * self.mb
        dx = d00 * self.qa + d10 * self.ma + d01 * self.qb + d11 * self.mb
        return x, dx


def _flow(field, q, p):
    if field.separable:
        return field.grad_q(q, p), field.grad_p(q, p)
    return field.grad_both(q, p)


def step_path(field, qa, pa, qb, pb, h):
    """The Hermite paths of steps (qa, pa) -> (qb, pb) of length ``h`` (scalar or per
    ray), of the position and of the momentum: their slopes are the integrated flow's
    dq/ds = dK/dp and dp/ds = -dK/dq, times the step. The momentum's path gives the
    photon's momentum at a hit (what a frequency shift reads), not the step's end's."""
    hv = np.asarray(h, float)
    if hv.ndim == 1:
        hv = hv[:, None]
    gqa, gpa = _flow(field, qa, pa)
    gqb, gpb = _flow(field, qb, pb)
    return (HermiteStep(qa, qb, hv * gpa, hv * gpb),
            HermiteStep(pa, pb, -hv * gqa, -hv * gqb))


def _on_plane(path, lo, hi, s, normal, point):
    """Newton on g(s) = normal . (c(s) - point) inside [lo, hi]."""
    for _ in range(NEWTON_ITERATIONS):
        x, dx = path.at(s)
        g = np.einsum("ij,ij->i", normal, x - point)
        gp = np.einsum("ij,ij->i", normal, dx)
        with np.errstate(invalid="ignore", divide="ignore"):
            delta = np.where(gp != 0, g / gp, 0.0)
        s = np.clip(s - np.where(np.isfinite(delta), delta, 0.0), lo, hi)
    return s


def _short_chord(intersect, path, s, hits):
    """Intersect a short chord along the tangent at c(s): (position, record, hit?)."""
    x, dx = path.at(s)
    half = SHORT_CHORD * dx
    start = x - half
    short = intersect(start, 2.0 * half, np.ones(len(s)))
    ok = short.hit
    pos = np.where(ok[:, None], start + np.where(ok, short.t, 0.0)[:, None] * (2.0 * half), x)
    rec = hits.take(slice(None))
    if np.any(ok):
        rec.put(ok, short.take(ok))
    return pos, rec, ok


def refine_hits(intersect, path: HermiteStep, t_chord, hits):
    """Move the chord hits (``hits`` at chord parameters ``t_chord``) onto ``path``.

    Returns (s, position, hits record): ``s`` the path parameter of the hit in [0, 1]
    (the tracer takes the direction there from the photon's momentum). Where the short chord at the moved point misses (the path crosses the
    plane off the triangle: near an edge, where chord and path meet different faces),
    the step is split into sub-chords on the path and the first that hits is refined
    the same way; a ray whose sub-chords all miss keeps the chord's hit (it grazes the
    surface within the chord's sagitta). Every reported point is on a surface.
    """
    m = len(t_chord)
    point = path.qa + t_chord[:, None] * (path.qb - path.qa)
    s = _on_plane(path, np.zeros(m), np.ones(m), np.asarray(t_chord, float).copy(),
                  hits.normal, point)
    pos, rec, ok = _short_chord(intersect, path, s, hits)
    miss = np.flatnonzero(~ok)
    if len(miss):
        sub = path.take(miss)
        nodes = [sub.qa] + [sub.at(np.full(len(miss), k / SUB_CHORDS))[0]
                            for k in range(1, SUB_CHORDS + 1)]
        found = np.zeros(len(miss), bool)
        for k in range(SUB_CHORDS):
            todo = np.flatnonzero(~found)
            if not len(todo):
                break
            seg = intersect(nodes[k][todo], nodes[k + 1][todo] - nodes[k][todo],
                            np.ones(len(todo)))
            hk = seg.hit
            if not np.any(hk):
                continue
            rows = todo[hk]
            i = miss[rows]
            got = seg.take(hk)
            xs = nodes[k][rows] + got.t[:, None] * (nodes[k + 1][rows] - nodes[k][rows])
            lo = np.full(len(i), k / SUB_CHORDS)
            hi = np.full(len(i), (k + 1) / SUB_CHORDS)
            pi = path.take(i)
            si = _on_plane(pi, lo, hi, lo + got.t / SUB_CHORDS, got.normal, xs)
            pp, rr, kk = _short_chord(intersect, pi, si, got)
            # the sub-chord's own hit is on the surface: it stands where the short
            # chord misses again
            pos[i] = np.where(kk[:, None], pp, xs)
            s[i] = np.where(kk, si, lo + got.t / SUB_CHORDS)
            rec.put(i, rr)
            found[rows] = True
        left = miss[~found]          # all sub-chords missed: the chord's hit stands
        pos[left] = point[left]
        s[left] = t_chord[left]
    return s, pos, rec
