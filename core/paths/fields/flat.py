"""Empty flat space: straight rays, the classical ray tracer and the baseline."""
from __future__ import annotations

import numpy as np

from .. import regions
from .base import Field


class Flat(Field):
    """Empty flat space, H = |p|^2/2: straight rays, the classical ray tracer."""

    name = "flat"
    separable = True
    kinetic_form = "quadratic"

    def __init__(self):
        self.region = regions.Nowhere()

    def kinetic(self, p):
        return 0.5 * (p[0] * p[0] + p[1] * p[1] + p[2] * p[2])

    def potential(self, q):
        return 0.0 * q[0]

    def hamiltonian(self, q, p):
        return self.kinetic(p) - 0.5

    def momentum(self, origins, directions):
        return np.array(directions, float)

    def path_deviation(self, a, b):
        """Straight rays stray by nothing."""
        return np.zeros(len(np.asarray(a).reshape(-1, 3)))


def flat() -> Flat:
    return Flat()
