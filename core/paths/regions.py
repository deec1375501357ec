"""Regions of influence: where a field bends light. Outside, rays are straight.

Every region is convex, so a straight ray that leaves it never comes back, and a
straight ray from outside enters it at most once: the tracer replaces the outside
parts of a path by single straight segments (the classical ray tracer).

``excess(q)`` is a signed distance that is < 0 inside and >= 0 outside: the tracer
finds where a step crossed the boundary (its root) to the integrator's order.
"""
from __future__ import annotations

import numpy as np


class Nowhere:
    """Flat space: no bending anywhere."""


    def entry(self, origins, directions):
        return np.full(len(origins), np.inf)

    def leaving(self, q, v):
        return np.ones(len(q), bool)

    def excess(self, q):
        return np.ones(len(q))


class Everywhere:
    """The field bends light everywhere (rays end by a hit or max_steps)."""


    def entry(self, origins, directions):
        return np.zeros(len(origins))

    def leaving(self, q, v):
        return np.zeros(len(q), bool)

    def excess(self, q):
        return np.full(len(q), -1.0)


class Ball:
    """|q - center| < radius."""

    def __init__(self, center, radius: float):
        self.center = np.asarray(center, float)
        self.radius = float(radius)


    def entry(self, origins, directions):
        """Ray parameter where a straight ray first enters the ball (0 inside, inf never)."""
        oc = origins - self.center
        b = np.einsum("ij,ij->i", oc, directions)
        a = np.einsum("ij,ij->i", directions, directions)
        c = np.einsum("ij,ij->i", oc, oc) - self.radius ** 2
        disc = b * b - a * c
        t = np.full(len(origins), np.inf)
        inside = c < 0
        t[inside] = 0.0
        ok = ~inside & (disc > 0) & (b < 0)
        t[ok] = (-b[ok] - np.sqrt(disc[ok])) / a[ok]
        return t

    def leaving(self, q, v):
        """Outside the ball and moving away from it."""
        d = q - self.center
        return (np.einsum("ij,ij->i", d, d) >= self.radius ** 2) & \
            (np.einsum("ij,ij->i", d, v) >= 0)

    def excess(self, q):
        d = q - self.center
        return np.sqrt(np.einsum("ij,ij->i", d, d)) - self.radius


class BelowPlane:
    """z < top: a layer of air over the ground (heat haze, mirages)."""

    def __init__(self, top: float):
        self.top = float(top)


    def entry(self, origins, directions):
        t = np.full(len(origins), np.inf)
        inside = origins[:, 2] < self.top
        t[inside] = 0.0
        down = ~inside & (directions[:, 2] < 0)
        t[down] = (self.top - origins[down, 2]) / directions[down, 2]
        return t

    def leaving(self, q, v):
        return (q[:, 2] >= self.top) & (v[:, 2] >= 0)

    def excess(self, q):
        return q[:, 2] - self.top
