"""Any Hamiltonian written with dual arithmetic, from Python callables (scripts, tests)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .. import regions
from .base import Field


@dataclass
class Custom(Field):
    """Any Hamiltonian written with dual arithmetic (for scripts and tests)."""

    fn: object = None
    separable_parts: tuple | None = None  # (T(p), V(q)) when separable
    momentum_fn: object = None
    H0_value: float = 0.0

    def __post_init__(self):
        self.region = regions.Everywhere()
        self.separable = self.separable_parts is not None
        self.H0 = self.H0_value
        self.default_step = 0.05
        self.default_max_steps = 4000

    def hamiltonian(self, q, p):
        if self.separable:
            return self.separable_parts[0](p) + self.separable_parts[1](q)
        return self.fn(q, p)

    def kinetic(self, p):
        return self.separable_parts[0](p)

    def potential(self, q):
        return self.separable_parts[1](q)

    def momentum(self, origins, directions):
        if self.momentum_fn is None:
            return np.array(directions, float)
        return self.momentum_fn(origins, directions)


def custom(hamiltonian=None, kinetic=None, potential=None, momentum=None, H0=0.0) -> Custom:
    """A field from Python callables: either ``hamiltonian(q, p)`` (non-separable)
    or ``kinetic(p)`` and ``potential(q)`` (separable)."""
    if (kinetic is None) != (potential is None):
        raise ValueError("give both kinetic and potential, or neither")
    if hamiltonian is None and kinetic is None:
        raise ValueError("give hamiltonian, or kinetic and potential")
    parts = (kinetic, potential) if kinetic is not None else None
    return Custom(fn=hamiltonian, separable_parts=parts, momentum_fn=momentum, H0_value=H0)
