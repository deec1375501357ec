"""Refractive media: H = (|p|^2 - n^2)/2 for a profile n(x, y, z, t) (core.paths.profiles)."""
from __future__ import annotations

import numpy as np

from .. import regions
from ..dual import EVALUATIONS, value
from .base import Field, check_number, unit


class Medium(Field):
    """A refractive medium n(x, y, z, t): H = (|p|^2 - n^2)/2, separable.

    On H = 0, |p| = n and dx/dtau = p, so a step of tau is about n times its length
    in scene units. ``time`` is the scene time (s) at which the profile is frozen
    (light crosses a scene in nanoseconds).
    """

    name = "medium"
    separable = True
    kinetic_form = "quadratic"
    straight_beyond_scene = True

    def __init__(self, profile, time=0.0, top=None):
        self.profile = profile
        self.time = check_number("time", time)
        top = getattr(profile, "top", None) if top is None else check_number("top", top)
        self.region = regions.Everywhere() if top is None else regions.BelowPlane(top)
        self.default_step = getattr(profile, "default_step", 0.05)
        self.default_max_steps = getattr(profile, "default_max_steps", 4000)
        if callable(getattr(profile, "step_factor", None)):
            self.step_factor = self._layered_step

    def _layered_step(self, q, p, order, h):
        """The profile's per-ray step multiples for a method of ``order``, to hold for
        a stretch ``h`` of tau (dq/dtau = p: the ray moves by h p over it; the tracer
        passes its step times the steps the choice holds for)."""
        return self.profile.step_factor(q[:, 2], h * p[:, 2], order)

    def asymptotic_direction(self, q, p):
        """Direction at infinity of a ray that leaves the region or the scene's box.

        Where the profile is stratified above a height (``profile.stratified_above``,
        n = n(z) there, rising to ``profile.index_at_infinity``), an upward ray keeps its
        horizontal momentum and reaches infinity with p_z^2 + n_inf^2 - n(q)^2 (Snell's
        law, exact; written with the change of n so the Hamiltonian's error cancels).
        A grazing ray leaving at 1.5 m over a hot road still turns by 1e-6 / angle rad
        on its way up. Elsewhere the ray is taken as straight from ``q``."""
        d = unit(self.velocity(q, p))
        above = getattr(self.profile, "stratified_above", None)
        if above is None or not len(q):
            return d
        up = np.flatnonzero((q[:, 2] >= above) & (p[:, 2] >= 0))
        if len(up):
            qu, pu = q[up], p[up]
            n = np.asarray(value(self.index(qu[:, 0], qu[:, 1], qu[:, 2])), float)
            n_inf = self.profile.index_at_infinity
            pz2 = pu[:, 2] * pu[:, 2] + (n_inf - n) * (n_inf + n)
            v = pu.copy()
            v[:, 2] = np.sqrt(np.maximum(pz2, 0.0))
            d[up] = unit(v)
        return d

    #: points per segment at which :meth:`path_deviation` reads the index gradient
    DEVIATION_SAMPLES = 9
    #: its margin over the largest sampled curvature (the samples can miss a peak)
    DEVIATION_FACTOR = 2.0

    def path_deviation(self, a, b):
        """A ray's curvature is at most |grad n| / n, so over a chord of length L it
        strays by at most max(|grad n| / n) L^2 / 2; the maximum is estimated from
        DEVIATION_SAMPLES points along the chord, times DEVIATION_FACTOR (an estimate,
        not a strict bound: features of n thinner than L / 8 can be missed)."""
        a = np.asarray(a, float).reshape(-1, 3)
        b = np.asarray(b, float).reshape(-1, 3)
        if not len(a):
            return np.zeros(0)
        seg = b - a
        length = np.linalg.norm(seg, axis=1)
        s = np.linspace(0.0, 1.0, self.DEVIATION_SAMPLES)
        q = (a[:, None, :] + s[None, :, None] * seg[:, None, :]).reshape(-1, 3)
        # points outside the profile's domain (below a ground, say) give non-finite
        # values: those segments count as bent (inf below), without a numpy warning
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            n = np.asarray(value(self.index(q[:, 0], q[:, 1], q[:, 2])), float)
            n = np.broadcast_to(n, (len(q),))
            force = self.grad_q(q, np.zeros_like(q))          # -n grad n
            curvature = np.linalg.norm(force, axis=1) / (n * n)
        curvature = np.where(np.isfinite(curvature), curvature, np.inf)
        kappa = curvature.reshape(len(a), -1).max(axis=1)
        with np.errstate(invalid="ignore"):
            dev = self.DEVIATION_FACTOR * kappa * length * length / 2.0
        return np.where(np.isfinite(dev), dev, np.inf)

    def index(self, x, y, z):
        return self.profile(x, y, z, self.time)

    def grad_q(self, q, p):
        """dH/dq = -n grad n, from a profile's written-out ``index_and_gradient`` where
        it has one (a third of the cost of the dual-number path), else from duals."""
        written = getattr(self.profile, "index_and_gradient", None)
        if written is None:
            return super().grad_q(q, p)
        n, g = written(q[:, 0], q[:, 1], q[:, 2], self.time)
        EVALUATIONS.count_gradient(len(q))
        out = np.empty_like(q)
        np.multiply(g[0], n, out=out[:, 0])
        np.multiply(g[1], n, out=out[:, 1])
        np.multiply(g[2], n, out=out[:, 2])
        np.negative(out, out=out)
        return out

    def kinetic(self, p):
        return 0.5 * (p[0] * p[0] + p[1] * p[1] + p[2] * p[2])

    def potential(self, q):
        n = self.index(q[0], q[1], q[2])
        return -0.5 * n * n

    def _camera_index(self, origins):
        o = np.atleast_2d(np.asarray(origins, float))
        n = np.asarray(value(self.index(o[:, 0], o[:, 1], o[:, 2])), float)
        n = np.broadcast_to(n, (len(o),))
        if len(o) and (not np.all(np.isfinite(n)) or np.any(n <= 0)):
            raise ValueError("refractive index must be finite and > 0 at the camera; "
                             f"got n = {float(np.min(n)):g}")
        return n

    def check_observer(self, origins):
        """A camera needs a finite index n > 0 where it stands."""
        self._camera_index(origins)

    def momentum(self, origins, directions):
        n = self._camera_index(origins)
        return np.asarray(directions, float) * n[:, None]


def medium(profile, time=0.0, top=None) -> Medium:
    """A refractive medium from a profile (see :mod:`core.paths.profiles`)."""
    if not callable(profile):
        raise ValueError(f"profile must be callable n(x, y, z, t), got {type(profile).__name__}")
    return Medium(profile, time=time, top=top)
