"""Refractive media: H = (|p|^2 - n^2)/2 for a profile n(x, y, z, t) (core.profiles)."""
from __future__ import annotations

import numpy as np

from .. import regions
from ..dual import value
from .base import Field, check_number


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

    def index(self, x, y, z):
        return self.profile(x, y, z, self.time)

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
    """A refractive medium from a profile (see :mod:`core.profiles`)."""
    if not callable(profile):
        raise ValueError(f"profile must be callable n(x, y, z, t), got {type(profile).__name__}")
    return Medium(profile, time=time, top=top)
