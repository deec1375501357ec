"""Diffuse bounces and bent shadow rays (issue 13): the light a surface receives along
curved paths.

**Diffuse bounces.** Per camera sample a diffuse hit sends one cosine-weighted ray
(:func:`cosine_directions`, from the ray's own random stream, dimensions
:data:`BOUNCE_DIMENSIONS`), weighted by ``albedo (1 - metallic)(1 - transmission)``
(cosine sampling cancels the Lambert BRDF's cos / pi). What it reaches is shaded as a
camera ray would be, through the same tracer and field (``core.render.secondary``): the world
along the asymptotic direction if it escapes (the *occluded* world light, which
replaces the ambient term ``albedo * World.mean_radiance()``), black if a
hole captures it, a surface's emission, and, while the bounce count allows, that
surface's own direct light and bounce. "Diffuse Bounces = k" is Cycles' Max Bounces >
Diffuse: the surface a camera ray finds and those after up to k diffuse bounces get
the lamps' direct light and a bounce ray; a surface reached after k + 1 bounces adds
only its emission (Cycles' "terminate on next surface"). So k = 0 still lights a
surface by the world it sees (occluded) and by emitting meshes, as Cycles does with 0
diffuse bounces. ``None`` (the core default) keeps the ambient term: the world's mean
radiance where one straight cosine-weighted occlusion ray sees it
(``core.render.shading``: the fast path; bent world light is the bounce rays').

**The straight criterion.** A shadow or bounce segment from a shading point a to b
(the light's sample point; for a sun or a bounce ray the straight ray's first hit,
else where it leaves the scene's box) is tested straight (Embree only) when the
field's bound on the path's sideways stray from the chord
(``field.path_deviation(a, b)``: 0 for flat space, ``1.5 * 2 r_g L / d`` near a hole,
``2 max(|grad n|/n) L^2 / 2`` in a medium) is at most the pixel footprint at a:
``pixel_angle * D``, D the path length from the camera to a (through earlier
bounces: the camera pixel's footprint, a proxy that ignores the spreading at a
bounce, so it errs towards tracing). Otherwise the segment is traced through the
field (:meth:`BentShadows.blocked`). A bounce ray samples a cosine lobe, not a
pixel: it is also straight when its stray is below ``L / sqrt(S * 64)`` (L its
length to the straight hit or the box, S the samples per pixel, 64 the pixels of an
8 x 8 patch: :func:`bounce_angle`), the angle to which the patch's samples resolve
the lobe, so the bias of a straight bounce stays below the patch's noise. The
specular layer's traced reflection (``core.render.secondary``, Specular Reflections) samples
a GGX lobe of width about alpha = roughness^2: it is straight when its stray is below
``alpha L / sqrt(S * 64)`` or the pixel footprint (``Spawned.lobe``); at roughness
exactly 0 the layer is a mirror and its ray is always traced, as a mirror's is. Segments
that leave the scene's box end there (nothing beyond to hit); without a box they
are traced.

**A bent shadow ray** leaves the shading point along the chord and the light is
blocked when the curved path hits the scene before its length reaches the chord's
length L, or falls into a hole. Towards a sun (at infinity) the start direction is
first corrected so that the path's direction at infinity is the sun's (a fixed-point
step ``d1 = d0 + (s - a(d0))``, a the traced asymptotic direction, then a secant step:
:meth:`BentShadows.aim_at_infinity`). For a light at a finite distance the path ends
beside the light by at most the deviation bound: the visibility of a point lamp is
that of the ray aimed at it (documented approximation; the same for each sample of a
sized light).
"""
from __future__ import annotations

import numpy as np

from ..paths.result import Status
from .microfacet import basis

#: Diffuse Bounces of a new scene: Cycles' default (docs/indirect.md has why)
DEFAULT_DIFFUSE_BOUNCES = 4
#: Indirect Light of a new Blender scene, on: rooms lit as Cycles lights them at the
#: same bounce count (two shipped presets turn it off for their speed targets;
#: docs/indirect.md). The core's own default stays diffuse_bounces=None, the
#: ambient world (occluded by one ray per point since issue 21)
DEFAULT_INDIRECT_LIGHT = True
#: the most diffuse bounces accepted (Cycles allows 1024; each costs one ray per sample)
MAX_DIFFUSE_BOUNCES = 16
#: random-stream dimensions of the bounce direction: clear of the rough lobes' 0, 1 and
#: the lights' 2 + 2k, 3 + 2k for up to 499 lights
BOUNCE_DIMENSIONS = (1000, 1001)
#: ``core.render.sampling.child`` branch of a bounce ray's stream (0, 1: reflected, refracted)
BOUNCE_BRANCH = 2
#: pixels whose noise the eye averages (an 8 x 8 patch): sets the bounce criterion
PATCH_PIXELS = 64


def bounce_angle(samples: int) -> float:
    """The angular stray (rad) a bounce ray may have and stay straight: a cosine lobe
    sampled S times per pixel over a patch of PATCH_PIXELS pixels resolves directions
    to about 1 / sqrt(S * PATCH_PIXELS) rad; a smaller bias in where the bounce rays
    land is below the patch's own Monte Carlo noise (module text)."""
    return 1.0 / np.sqrt(max(int(samples), 1) * PATCH_PIXELS)


def check_bounces(value, name: str = "diffuse_bounces"):
    """``value`` as an int in [0, MAX_DIFFUSE_BOUNCES], or None; else ValueError."""
    if value is None:
        return None
    if isinstance(value, bool) or not float(value).is_integer() \
            or not 0 <= value <= MAX_DIFFUSE_BOUNCES:
        raise ValueError(f"{name} must be an integer in [0, {MAX_DIFFUSE_BOUNCES}] "
                         f"(or None: the ambient world), got {value!r}")
    return int(value)


def cosine_directions(normals, u1, u2) -> np.ndarray:
    """Unit directions (N,3) about unit ``normals`` with density cos(theta) / pi
    (Malley: uniform on the disk, lifted to the hemisphere)."""
    n = np.asarray(normals, float)
    r = np.sqrt(u1)
    phi = 2.0 * np.pi * u2
    tx, ty = basis(n)
    z = np.sqrt(np.maximum(1.0 - u1, 0.0))
    d = (r * np.cos(phi))[:, None] * tx + (r * np.sin(phi))[:, None] * ty + z[:, None] * n
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def box_exit(origins, directions, bounds) -> np.ndarray:
    """(N,) distance along unit ``directions`` to where each ray leaves the (2,3) box
    ``bounds`` (inf without a box; 0 for a ray starting outside and moving away)."""
    o = np.asarray(origins, float).reshape(-1, 3)
    if bounds is None:
        return np.full(len(o), np.inf)
    d = np.asarray(directions, float).reshape(-1, 3)
    lo, hi = np.asarray(bounds, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (lo - o) / d
        t2 = (hi - o) / d
    far = np.where(d > 0, t2, np.where(d < 0, t1, np.inf))
    return np.maximum(np.min(far, axis=1), 0.0)


def segment_ends(origins, vectors, tmax, bounds) -> np.ndarray:
    """(N,3) far ends of segments ``origins + t vectors``, t <= tmax; an infinite one
    ends where it leaves the box (nothing beyond it to hit; inf without a box)."""
    o = np.asarray(origins, float).reshape(-1, 3)
    v = np.asarray(vectors, float).reshape(-1, 3)
    tmax = np.asarray(tmax, float).reshape(-1)
    ends = np.empty_like(o)
    finite = np.isfinite(tmax)
    ends[finite] = o[finite] + tmax[finite, None] * v[finite]
    inf = ~finite
    if inf.any():
        d = v[inf] / np.linalg.norm(v[inf], axis=1, keepdims=True)
        t = box_exit(o[inf], d, bounds)
        with np.errstate(invalid="ignore"):
            ends[inf] = o[inf] + np.where(np.isfinite(t), t, np.inf)[:, None] * d
    return ends


def straight_enough(field, origins, ends, footprint) -> np.ndarray:
    """(N,) True where the field bends a segment by no more than ``footprint`` (the
    criterion of the module text); infinite ends are never straight unless the field
    is flat."""
    o = np.asarray(origins, float).reshape(-1, 3)
    e = np.asarray(ends, float).reshape(-1, 3)
    if getattr(field, "name", "") == "flat":      # nothing bends, even to infinity
        return np.zeros(len(o)) <= np.asarray(footprint, float).reshape(-1)
    ok = np.all(np.isfinite(e), axis=1)
    dev = np.full(len(o), np.inf)
    if ok.any():
        dev[ok] = field.path_deviation(o[ok], e[ok])
    return dev <= np.asarray(footprint, float).reshape(-1)


def startable(field, origins) -> np.ndarray:
    """(N,) whether a ray can start at each origin in the field (a static observer can
    stand there: n finite and > 0 in a medium, outside a horizon); the others are
    left to the straight test."""
    o = np.asarray(origins, float).reshape(-1, 3)
    index = getattr(field, "index", None)
    if getattr(field, "name", "") == "medium" and callable(index):   # n(x, y, z), scene coords
        from ..paths.dual import value
        with np.errstate(invalid="ignore"):
            n = np.broadcast_to(np.asarray(value(index(o[:, 0], o[:, 1], o[:, 2])), float),
                                (len(o),))
        return np.isfinite(n) & (n > 0)
    try:
        field.check_observer(o)
        return np.ones(len(o), bool)
    except ValueError:
        ok = np.zeros(len(o), bool)
        for i in range(len(o)):
            try:
                field.check_observer(o[i:i + 1])
                ok[i] = True
            except ValueError:
                pass
        return ok


class BentShadows:
    """Shadow tests for the shading points of one :func:`core.render.shading.surface` call:
    ``occluded(rows, origins, vectors, tmax)`` -> (M,) blocked, ``rows`` into the
    points; straight (the intersector, bit for bit as before) where
    :func:`straight_enough` says so for ``footprint[rows]``, traced elsewhere."""

    def __init__(self, field, trace, trace_options, intersect, footprint, bounds=None,
                 offset=None):
        self.field = field
        # (N,) the points' path length from the camera: the chords of a traced shadow
        # ray are sized as the camera sees them (tracers with accepts_path_offset)
        self.offset = None if offset is None else np.asarray(offset, float).reshape(-1)
        self.bounds = (trace_options or {}).get("bounds") if bounds is None else bounds
        self.trace = trace
        self.options = dict(trace_options or {})
        self.intersect = intersect
        self.footprint = np.asarray(footprint, float).reshape(-1)
        self.traced = 0            # segments traced through the field (statistics)

    def __call__(self, rows, origins, vectors, tmax) -> np.ndarray:
        blocked = np.asarray(self.intersect(origins, vectors, tmax).geometry) >= 0
        ends = segment_ends(origins, vectors, tmax, self.bounds)
        bent = ~straight_enough(self.field, origins, ends, self.footprint[rows])
        if bent.any():
            bent[bent] = startable(self.field, origins[bent])
        if bent.any():
            idx = np.flatnonzero(bent)
            blocked[idx] = self.blocked(origins[idx], vectors[idx], tmax[idx],
                                        blocked[idx],
                                        None if self.offset is None
                                        else self.offset[np.asarray(rows)[idx]])
        return blocked

    def blocked(self, origins, vectors, tmax, straight=None, offset=None) -> np.ndarray:
        """(M,) whether the curved path from ``origins`` towards ``origins + tmax
        vectors`` (tmax inf: a sun along ``vectors``) is blocked (module text).
        Rays that do not finish (max steps, failed) keep the ``straight`` answer;
        ``offset`` (M,): the origins' path length from the camera."""
        o = np.asarray(origins, float).reshape(-1, 3)
        v = np.asarray(vectors, float).reshape(-1, 3)
        tmax = np.asarray(tmax, float).reshape(-1)
        norm = np.linalg.norm(v, axis=1)
        d = v / norm[:, None]
        length = np.where(np.isfinite(tmax), norm * tmax, np.inf)
        captured = np.zeros(len(o), bool)
        sun = np.flatnonzero(~np.isfinite(tmax))
        if len(sun):
            d[sun], captured[sun] = self.aim_at_infinity(o[sun], d[sun])
        options = self.options
        if getattr(self.trace, "accepts_path_offset", False):
            # chords sized as the camera sees them, no path beyond the light, chord hits
            # as they are (within the sagitta tolerance of the footprint: an occlusion
            # test needs no point on the surface)
            options = dict(options, stop_length=np.where(np.isfinite(length),
                                                         length * (1.0 + 1e-9), np.inf),
                           refine=False)
            if offset is not None:
                options["path_offset"] = offset
        res = self.trace(self.field, o, d, intersect=self.intersect, **options)
        self.traced += len(o)
        status = np.asarray(res.status)
        out = (captured | (status == Status.CAPTURED)
               | ((status == Status.HIT) & (np.asarray(res.path_length) < length)))
        unfinished = (status == Status.MAX_STEPS) | (status == Status.FAILED)
        if straight is not None and unfinished.any():
            out[unfinished] = np.asarray(straight, bool)[unfinished]
        return out


    def aim_at_infinity(self, origins, directions):
        """Start directions whose paths leave towards the unit ``directions`` s at
        infinity: a fixed-point step ``d1 = d0 + (s - a(d0))`` (a: the traced
        asymptotic direction, no scene), then a secant step along d1 - d0 (near a hole
        the problem is planar, so the secant line holds the answer). Also whether the
        path along s falls into a hole (such rays keep s and count as blocked).
        Returns ``(aimed (M,3), captured (M,))``; two traces per ray."""
        s = np.asarray(directions, float).reshape(-1, 3)
        free = self.trace(self.field, origins, s, intersect=None, **self.options)
        ok = np.asarray(free.status) == Status.ESCAPED
        captured = np.asarray(free.status) == Status.CAPTURED
        a0 = np.asarray(free.direction, float)
        d1 = _unit(s + (s - a0))
        out = np.where(ok[:, None], d1, s)
        idx = np.flatnonzero(ok)
        if not len(idx):
            return out, captured
        second = self.trace(self.field, origins[idx], d1[idx], intersect=None, **self.options)
        ok1 = np.asarray(second.status) == Status.ESCAPED
        a1 = np.asarray(second.direction, float)
        dd = d1[idx] - s[idx]
        da = a1 - a0[idx]
        denom = np.einsum("ij,ij->i", da, da)
        with np.errstate(invalid="ignore", divide="ignore"):
            lam = np.einsum("ij,ij->i", da, s[idx] - a1) / denom
        good = ok1 & np.isfinite(lam) & (denom > 0)
        d2 = _unit(d1[idx] + np.where(good, lam, 0.0)[:, None] * dd)
        out[idx] = np.where(ok1[:, None], d2, s[idx])
        return out, captured


def _unit(v):
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def merge_results(straight, bent, rows):
    """``straight`` (a TraceResult of all rays) with rows ``rows`` replaced by
    ``bent``'s (a TraceResult of len(rows) rays); returns ``straight``."""
    rows = np.asarray(rows, np.int64)
    if not len(rows):
        return straight
    for name in ("position", "direction", "momentum", "status", "steps",
                 "hamiltonian_error", "path_length"):
        getattr(straight, name)[rows] = getattr(bent, name)
    straight.hit.put(rows, bent.hit)
    return straight
