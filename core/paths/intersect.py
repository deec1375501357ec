"""Chord/scene intersection contract and pure-numpy intersectors.

The tracer never knows what the scene is: it hands segments ``origins + t*vectors``
(``0 <= t <= tmax``) to a callable and gets a :class:`Hits` back. The Blender side
passes an Embree intersector (``bridge/embree.py``); tests and validation scripts use
the exact analytic ones below.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Optional

import numpy as np


@dataclass
class Hits:
    """Nearest hit per segment; miss entries have t = inf and geometry = -1."""

    t: np.ndarray          # (M,) float64 segment parameter, inf on miss
    geometry: np.ndarray   # (M,) int32 mesh-instance index, -1 on miss
    primitive: np.ndarray  # (M,) int32 scene-wide triangle index, -1 on miss
    u: np.ndarray          # (M,) barycentric u
    v: np.ndarray          # (M,) barycentric v
    normal: np.ndarray     # (M,3) geometric normal (any length)

    @classmethod
    def misses(cls, m: int) -> "Hits":
        return cls(
            t=np.full(m, np.inf),
            geometry=np.full(m, -1, np.int32),
            primitive=np.full(m, -1, np.int32),
            u=np.zeros(m),
            v=np.zeros(m),
            normal=np.zeros((m, 3)),
        )

    @property
    def hit(self) -> np.ndarray:
        return self.geometry >= 0

    def take(self, index) -> "Hits":
        return Hits(self.t[index], self.geometry[index], self.primitive[index],
                    self.u[index], self.v[index], self.normal[index])

    def put(self, index, other: "Hits") -> None:
        """Write ``other`` into the entries ``index`` of this record."""
        self.t[index] = other.t
        self.geometry[index] = other.geometry
        self.primitive[index] = other.primitive
        self.u[index] = other.u
        self.v[index] = other.v
        self.normal[index] = other.normal

    def nearest(self, other: "Hits") -> "Hits":
        """Entry-wise nearer of two hit records over the same segments."""
        closer = other.t < self.t
        out = self.take(slice(None))
        out.put(closer, other.take(closer))
        return out


def no_intersector(origins, vectors, tmax) -> Hits:
    """An empty scene: every segment misses."""
    return Hits.misses(len(origins))


class NearClip:
    """An intersector that ignores surfaces closer than ``near`` to ``eye``: the camera's
    Clip Start (Blender starts camera rays there). Within ``near`` of the camera a path
    is straight for every field here, so the distance to the eye is the path length.
    A dropped hit is looked past: the rest of the segment is intersected again.
    ``triangle_count`` passes through (an empty scene stays empty)."""

    def __init__(self, intersect, eye, near: float, passes: int = 4):
        self.intersect = intersect
        self.eye = np.asarray(eye, float).reshape(3)
        self.near = float(near)
        self.passes = int(passes)
        self.triangle_count = getattr(intersect, "triangle_count", None)

    def __call__(self, origins, vectors, tmax) -> Hits:
        origins = np.asarray(origins, float)
        vectors = np.asarray(vectors, float)
        tmax = np.broadcast_to(np.asarray(tmax, float), (len(origins),)).copy()
        out = self.intersect(origins, vectors, tmax)
        if self.near <= 0:
            return out
        for _ in range(self.passes):
            idx = self._too_close(origins, vectors, out)
            if not len(idx):
                return out
            nudge = out.t[idx] + 1e-6 * np.maximum(1.0, out.t[idx])
            again = self.intersect(origins[idx] + nudge[:, None] * vectors[idx], vectors[idx],
                                   tmax[idx] - nudge)
            again.t = np.where(again.hit, again.t + nudge, np.inf)
            out.put(idx, again)
        idx = self._too_close(origins, vectors, out)
        out.put(idx, Hits.misses(len(idx)))
        return out

    def _too_close(self, origins, vectors, hits):
        """Indices of the hits nearer the eye than ``near`` (only hits are looked at:
        most chords of a render miss)."""
        idx = np.flatnonzero(hits.hit)
        if not len(idx):
            return idx
        point = origins[idx] + hits.t[idx, None] * vectors[idx]
        d = point - self.eye
        return idx[np.einsum("ij,ij->i", d, d) < self.near * self.near]


class PlaneIntersector:
    """Exact intersection with an infinite plane n·x = offset (geometry id ``geometry``)."""

    def __init__(self, normal, offset: float, geometry: int = 0):
        self.normal = np.asarray(normal, float) / np.linalg.norm(normal)
        self.offset = float(offset)
        self.geometry = int(geometry)

    def __call__(self, origins, vectors, tmax) -> Hits:
        m = len(origins)
        hits = Hits.misses(m)
        denom = vectors @ self.normal
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (self.offset - origins @ self.normal) / denom
        ok = np.isfinite(t) & (t >= 0) & (t <= tmax) & (denom != 0)
        hits.t[ok] = t[ok]
        hits.geometry[ok] = self.geometry
        hits.primitive[ok] = 0
        hits.normal[ok] = self.normal
        return hits


class SphereIntersector:
    """Exact intersection with a sphere (outer surface, first crossing)."""

    def __init__(self, center, radius: float, geometry: int = 0):
        self.center = np.asarray(center, float)
        self.radius = float(radius)
        self.geometry = int(geometry)

    def __call__(self, origins, vectors, tmax) -> Hits:
        m = len(origins)
        hits = Hits.misses(m)
        oc = origins - self.center
        a = np.einsum("ij,ij->i", vectors, vectors)
        b = np.einsum("ij,ij->i", oc, vectors)
        c = np.einsum("ij,ij->i", oc, oc) - self.radius ** 2
        disc = b * b - a * c
        with np.errstate(invalid="ignore", divide="ignore"):
            sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
            t0 = (-b - sq) / a
            t1 = (-b + sq) / a
        t = np.where(t0 >= 0, t0, t1)
        ok = np.isfinite(t) & (t >= 0) & (t <= tmax)
        hits.t[ok] = t[ok]
        hits.geometry[ok] = self.geometry
        hits.primitive[ok] = 0
        hits.normal[ok] = oc[ok] + t[ok, None] * vectors[ok]
        return hits


class TriangleIntersector:
    """Brute-force Möller-Trumbore over a small triangle soup (tests only).

    Barycentrics follow Embree: P = (1-u-v) A + u B + v C. Geometry id per triangle.
    """

    def __init__(self, triangles, geometry=None):
        self.tri = np.asarray(triangles, float).reshape(-1, 3, 3)
        n = len(self.tri)
        self.geometry_of = (np.zeros(n, np.int32) if geometry is None
                            else np.asarray(geometry, np.int32))

    def __call__(self, origins, vectors, tmax) -> Hits:
        m = len(origins)
        best = Hits.misses(m)
        for k, (a, b, c) in enumerate(self.tri):
            e1, e2 = b - a, c - a
            pvec = np.cross(vectors, e2)
            det = pvec @ e1
            with np.errstate(divide="ignore", invalid="ignore"):
                inv = 1.0 / det
                s = origins - a
                u = np.einsum("ij,ij->i", s, pvec) * inv
                qvec = np.cross(s, e1)
                v = np.einsum("ij,ij->i", vectors, qvec) * inv
                t = (qvec @ e2) * inv
            ok = (np.abs(det) > 1e-300) & (u >= 0) & (v >= 0) & (u + v <= 1) \
                & (t >= 0) & (t <= tmax) & (t < best.t)
            best.t[ok] = t[ok]
            best.geometry[ok] = self.geometry_of[k]
            best.primitive[ok] = k
            best.u[ok] = u[ok]
            best.v[ok] = v[ok]
            best.normal[ok] = np.cross(e1, e2)
        return best


class union:
    """The nearest hit of several intersectors over the same segments (``Hits.nearest``
    entry by entry), itself an intersector; e.g. the scene's Embree one and an accretion
    disk's (``core.render.disk.AccretionDisk.intersector``). Their geometry ids must not clash.
    ``triangle_count``: the sum of the members' counts where all of them report one,
    else None (unknown, treated as "has geometry")."""

    def __init__(self, *intersectors):
        if not intersectors or not all(callable(i) for i in intersectors):
            raise ValueError("union needs one or more intersector callables "
                             "(origins, vectors, tmax) -> Hits")
        self.members = tuple(intersectors)
        counts = [getattr(i, "triangle_count", None) for i in self.members]
        self.triangle_count = (None if any(c is None for c in counts)
                               else int(sum(counts)))

    def __call__(self, origins, vectors, tmax) -> Hits:
        out = self.members[0](origins, vectors, tmax)
        for it in self.members[1:]:
            out = out.nearest(it(origins, vectors, tmax))
        return out


# ------------------------------------------------------------ ray visibility (issue 13)

#: the kinds of ray whose visibility Blender sets per object (Object Properties >
#: Visibility > Ray Visibility: Camera, Diffuse, Glossy, Transmission, Shadow)
RAY_TYPES = ("camera", "diffuse", "glossy", "transmission", "shadow")


class LookPast:
    """An intersector that does not see the geometries ``hidden`` (ids as in
    ``Hits.geometry``): a hit on one is looked past, the rest of the segment is
    intersected again from just beyond it (as :class:`NearClip`), up to ``passes``
    hidden surfaces per segment (beyond that the segment counts as a miss).
    For any intersector; the Blender side builds scenes without the hidden triangles
    instead (``bridge.scene_export.SceneExport.ray_intersectors``), which is exact and
    costs no second pass."""

    def __init__(self, intersect, hidden, passes: int = 64):
        self.intersect = intersect
        self.hidden = np.unique(np.asarray(hidden, np.int64).reshape(-1))
        self.passes = int(passes)
        self.triangle_count = getattr(intersect, "triangle_count", None)

    def _masked(self, hits) -> np.ndarray:
        return np.flatnonzero(np.isin(hits.geometry, self.hidden))

    def __call__(self, origins, vectors, tmax) -> Hits:
        origins = np.asarray(origins, float)
        vectors = np.asarray(vectors, float)
        tmax = np.broadcast_to(np.asarray(tmax, float), (len(origins),)).copy()
        out = self.intersect(origins, vectors, tmax)
        for _ in range(self.passes):
            idx = self._masked(out)
            if not len(idx):
                return out
            nudge = out.t[idx] + 1e-6 * np.maximum(1.0, out.t[idx])
            again = self.intersect(origins[idx] + nudge[:, None] * vectors[idx],
                                   vectors[idx], tmax[idx] - nudge)
            again.t = np.where(again.hit, again.t + nudge, np.inf)
            out.put(idx, again)
        idx = self._masked(out)
        out.put(idx, Hits.misses(len(idx)))
        return out


@dataclass
class RayVisibility:
    """Per mesh instance (``Hits.geometry``), whether each kind of ray (:data:`RAY_TYPES`)
    sees it: (G,) bool arrays. Built at export from Blender's Ray Visibility."""

    camera: np.ndarray
    diffuse: np.ndarray
    glossy: np.ndarray
    transmission: np.ndarray
    shadow: np.ndarray

    def __post_init__(self):
        for ray in RAY_TYPES:
            setattr(self, ray, np.asarray(getattr(self, ray), bool).reshape(-1))
        if len({len(getattr(self, ray)) for ray in RAY_TYPES}) != 1:
            raise ValueError("RayVisibility masks must all have one entry per geometry, got "
                             + ", ".join(f"{r} {len(getattr(self, r))}" for r in RAY_TYPES))

    @classmethod
    def everywhere(cls, geometries: int) -> "RayVisibility":
        """Every geometry seen by every ray (what a scene without the flags is)."""
        return cls(*(np.ones(int(geometries), bool) for _ in RAY_TYPES))

    def hidden(self, ray: str) -> np.ndarray:
        """The ids of the geometries rays of kind ``ray`` do not see."""
        if ray not in RAY_TYPES:
            raise ValueError(f"ray must be one of {RAY_TYPES}, got {ray!r}")
        return np.flatnonzero(~getattr(self, ray))

    @property
    def all_visible(self) -> bool:
        return all(bool(np.all(getattr(self, ray))) for ray in RAY_TYPES)


@dataclass
class RayIntersectors:
    """The scene as each kind of ray sees it: one intersector per :data:`RAY_TYPES`
    entry. Kinds that hide the same geometries share one object, and where nothing is
    hidden it is the full scene's own intersector, so a scene without hidden objects
    costs nothing. Route: camera rays (and their continuation through alpha surfaces)
    ``camera``; shadow rays ``shadow``; metallic and dielectric reflections ``glossy``;
    refractions ``transmission``; a diffuse bounce ``diffuse``."""

    camera: Callable
    diffuse: Callable
    glossy: Callable
    transmission: Callable
    shadow: Callable

    @classmethod
    def build(cls, intersect, visibility: Optional[RayVisibility] = None,
              without: Optional[Callable] = None) -> "RayIntersectors":
        """From the full scene's ``intersect`` and ``visibility`` (None: all visible);
        ``without(hidden_ids) -> intersector`` makes the scene without some geometries
        (default :class:`LookPast` over ``intersect``)."""
        if without is None:
            def without(hidden):
                return LookPast(intersect, hidden)
        made = {}
        members = []
        for ray in RAY_TYPES:
            hidden = (np.zeros(0, np.int64) if visibility is None
                      else visibility.hidden(ray))
            key = tuple(int(g) for g in hidden)
            if key not in made:
                made[key] = intersect if not key else without(hidden)
            members.append(made[key])
        return cls(*members)

    def of(self, ray: str) -> Callable:
        if ray not in RAY_TYPES:
            raise ValueError(f"ray must be one of {RAY_TYPES}, got {ray!r}")
        return getattr(self, ray)
