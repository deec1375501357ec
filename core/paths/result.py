"""What a trace returns: the per-ray termination status and the result record.

Defined once here; the tracer fills them, shading and diagnostics read them.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from .intersect import Hits


class Status(enum.IntEnum):
    RUNNING = 0
    HIT = 1
    ESCAPED = 2
    CAPTURED = 3
    MAX_STEPS = 4
    FAILED = 5


@dataclass
class TraceResult:
    """Per-ray outcome; see docs/design.md for the meaning of every field."""

    position: np.ndarray
    direction: np.ndarray
    momentum: np.ndarray
    status: np.ndarray
    steps: np.ndarray
    hit: Hits
    hamiltonian_error: np.ndarray
    path_length: np.ndarray

    def __len__(self):
        return len(self.status)

    def counts(self) -> dict:
        """How many rays ended in each way, by status name."""
        return {s.name: int(np.count_nonzero(self.status == s)) for s in Status
                if s != Status.RUNNING}

    def never_nan(self, origins, directions) -> "TraceResult":
        """Make "rays never end in NaN" true whatever happened inside a tracer: a ray
        whose position, direction or momentum is not finite is FAILED, at its origin,
        along its start direction, momentum 0 (a non-finite error estimate becomes inf).
        Returns self."""
        bad = ~(np.all(np.isfinite(self.position), axis=1)
                & np.all(np.isfinite(self.direction), axis=1)
                & np.all(np.isfinite(self.momentum), axis=1))
        if bad.any():
            self.status[bad] = Status.FAILED
            self.position[bad] = np.asarray(origins, float)[bad]
            self.direction[bad] = np.asarray(directions, float)[bad]
            self.momentum[bad] = 0.0
            self.hit.put(np.flatnonzero(bad), Hits.misses(int(bad.sum())))
        self.hamiltonian_error[~np.isfinite(self.hamiltonian_error)] = np.inf
        self.path_length[~np.isfinite(self.path_length)] = np.inf
        return self

    @classmethod
    def empty(cls, n: int) -> "TraceResult":
        return cls(np.zeros((n, 3)), np.zeros((n, 3)), np.zeros((n, 3)),
                   np.zeros(n, np.uint8), np.zeros(n, np.int32), Hits.misses(n),
                   np.zeros(n), np.zeros(n))
