"""Observers, emitters and the frequency shift of every generation of rays (issue 12).

A traced ray runs from an *observer* (the camera, or a surface that reflects or refracts
it) back to an *emitter* (the sky at rest at infinity, a surface, an emitter geometry such
as the accretion disk). Its light is seen shifted by

    g = nu_observed / nu_emitted = (k . u_observer) / (k . u_emitter)

from the photon's momentum k at the two ends. Each surface is the emitter of what it
reflects (in its rest frame a mirror keeps the frequency), so the g's of successive
generations multiply: the sky in a static mirror at r_m seen by a static camera at r_o is
shifted by (1/sqrt(1 - r_g/r_m)) (sqrt(1 - r_g/r_m)/sqrt(1 - r_g/r_o)), the sky's own
1/sqrt(1 - r_g/r_o). docs/physics.md, "Observers, emitters and the chaining of g".

* Rest observers: static in Schwarzschild and flat space (and media); in Kerr the static
  observer outside the ergosphere, the ZAMO inside it (``field.observer_energy``,
  ``observer="rest"``). The camera is the field's observer (Kerr: ZAMO by default).
* Moving surfaces: the rest observer at the point boosted by beta = v / c, v the object's
  velocity read in the rest observer's orthonormal frame (whose axes are the images of
  the scene axes, as for the camera's directions): -k . u = (-k . u_rest) gamma (1 - beta . n),
  n = k_rest / E_rest the light's spatial momentum over its energy in that frame
  (``field.rest_direction``: a unit vector in vacuum, length n in a medium). So
  g = g_rest D_observer / D_emitter with D = gamma (1 - beta . n); beta = 0 gives D = 1
  and g_rest unchanged, bit for bit.
* Emitter geometries (``emitters``: geometry id -> an object with
  ``light(points, momenta, field=None, origins=None, observer_energy=None) -> (M,3)``):
  their rays show their own light, shifted by themselves from the observer's
  -k . u (:meth:`AccretionDisk.light <core.render.disk.AccretionDisk.light>`).

:func:`core.render.shading.radiance` calls this for every generation: the emitter geometries
always, the sky's and surfaces' shift from the second generation on (the camera
generation's is applied by the caller to the whole camera colour, as before:
:meth:`Relativity.camera_shift`).
"""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from ..paths.result import Status

#: the speed of light in m/s (exact, SI)
SPEED_OF_LIGHT = 299792458.0


def doppler(beta, n) -> np.ndarray:
    """D = gamma (1 - beta . n) per row: -k . u of an observer moving with ``beta``
    (N,3) relative to a rest observer, over the rest observer's -k . u; ``n`` (N,3) the
    light's spatial momentum over its energy in the rest frame (propagation direction)."""
    beta = np.asarray(beta, float)
    b2 = np.einsum("ij,ij->i", beta, beta)
    return (1.0 - np.einsum("ij,ij->i", beta, np.asarray(n, float))) / np.sqrt(1.0 - b2)


class RigidMotion:
    """Velocity fields v(x) = V_g x + w_g of rigid objects (scene units per second), one
    per geometry id g of the render's intersector, and the light speed c (scene units per
    second) that turns them into beta = v / c. ``linear`` (G,3,3), ``offset`` (G,3);
    geometries >= G (and misses) are at rest."""

    def __init__(self, linear, offset, light_speed):
        lin = np.asarray(linear, float).reshape(-1, 3, 3)
        off = np.asarray(offset, float).reshape(-1, 3)
        if len(lin) != len(off):
            raise ValueError(f"linear and offset must have one entry per geometry, got "
                             f"{len(lin)} and {len(off)}")
        if not (np.all(np.isfinite(lin)) and np.all(np.isfinite(off))):
            raise ValueError("linear and offset (object velocities) must be finite")
        try:
            c = float(light_speed)
        except (TypeError, ValueError):
            raise ValueError(f"light_speed must be a number > 0 (scene units per second), "
                             f"got {light_speed!r}") from None
        if not (math.isfinite(c) and c > 0):
            raise ValueError(f"light_speed must be finite and > 0 (scene units per second), "
                             f"got {light_speed!r}")
        self.linear, self.offset, self.light_speed = lin, off, c
        #: (G,) whether geometry g moves at all
        self.moving = np.any(lin != 0, axis=(1, 2)) | np.any(off != 0, axis=1)

    def is_moving(self, geometry) -> np.ndarray:
        """(N,) whether each geometry id moves (False for misses, -1)."""
        g = np.asarray(geometry, np.int64).reshape(-1)
        ok = (g >= 0) & (g < len(self.moving))
        out = np.zeros(len(g), bool)
        out[ok] = self.moving[g[ok]]
        return out

    def velocity(self, points, geometry) -> np.ndarray:
        """(N,3) velocity at ``points`` of geometries ``geometry`` (0 where at rest)."""
        p = np.asarray(points, float).reshape(-1, 3)
        g = np.asarray(geometry, np.int64).reshape(-1)
        out = np.zeros((len(p), 3))
        rows = np.flatnonzero(self.is_moving(g))
        if len(rows):
            gg = g[rows]
            out[rows] = np.einsum("nij,nj->ni", self.linear[gg], p[rows]) + self.offset[gg]
        return out

    def beta(self, points, geometry) -> np.ndarray:
        """(N,3) v / c at ``points``; ValueError where an object moves as fast as light."""
        b = self.velocity(points, geometry) / self.light_speed
        fast = np.einsum("ij,ij->i", b, b) >= 1.0
        if np.any(fast):
            raise ValueError(f"an object moves at {np.sqrt(np.max(np.sum(b * b, 1))):.4g} c "
                             f"(Light Speed {self.light_speed:g} scene units/s): it must "
                             "be slower than light")
        return b

    def max_speed(self, corners, geometry) -> np.ndarray:
        """(G,) the largest |v| over points ``corners`` (K,3) of each geometry (|V x + w|
        is convex: its largest value on a mesh is at a vertex)."""
        c = np.asarray(corners, float).reshape(-1, 3)
        g = np.asarray(geometry, np.int64).reshape(-1)
        speed = np.linalg.norm(self.velocity(c, g), axis=1)
        out = np.zeros(len(self.moving))
        ok = (g >= 0) & (g < len(out))
        np.maximum.at(out, g[ok], speed[ok])
        return out


class Relativity:
    """What the shading of every generation needs for frequency shifts and emitters.

    ``field``: the render's field; ``gravity``: apply its gravitational shift
    (``field.frequency_shift``; a black hole's Frequency Shift setting), ``motion``: a
    :class:`RigidMotion` or None (every surface at rest), ``emitters``: geometry id ->
    emitter (module docstring). :attr:`shift` is False when neither shifts anything: then
    only the emitters' light is drawn, unshifted (g = 1)."""

    def __init__(self, field, gravity: bool = False, motion: Optional[RigidMotion] = None,
                 emitters=None):
        self.field = field
        self.gravity = bool(gravity) and hasattr(field, "frequency_shift")
        self.motion = motion
        self.emitters = dict(emitters or {})
        for gid, em in self.emitters.items():
            if not (isinstance(gid, (int, np.integer)) and gid >= 0):
                raise ValueError(f"emitter geometry ids must be integers >= 0, got {gid!r}")
            if not callable(getattr(em, "light", None)):
                raise ValueError(f"emitter {gid} must have a light(points, momenta, ...) "
                                 "method")
        self.shift = self.gravity or motion is not None

    # ------------------------------------------------------------------ masks
    def emitter_mask(self, result) -> np.ndarray:
        """(N,) rays that ended on an emitter geometry."""
        status = np.asarray(result.status).reshape(-1)
        out = np.zeros(len(status), bool)
        if not self.emitters:
            return out
        geom = np.asarray(result.hit.geometry)
        on = status == Status.HIT
        for gid in self.emitters:
            out |= on & (geom == gid)
        return out

    def _moving_hits(self, result) -> np.ndarray:
        status = np.asarray(result.status).reshape(-1)
        if self.motion is None:
            return np.zeros(len(status), bool)
        return ((status == Status.HIT) & self.motion.is_moving(result.hit.geometry)
                & ~self.emitter_mask(result))

    # ------------------------------------------------------------------ Doppler
    def _emitter_doppler(self, result, rows) -> np.ndarray:
        """D of the moving surfaces at ``rows`` (their hits) for the light they send."""
        q = np.asarray(result.position, float)[rows]
        p = np.asarray(result.momentum, float)[rows]
        beta = self.motion.beta(q, np.asarray(result.hit.geometry)[rows])
        return doppler(beta, self.field.rest_direction(q, p))

    def _observer_doppler(self, origins, directions, observer_geometry, rows):
        """(D (len(rows),), moving mask) of the observers at ``origins[rows]`` that are
        moving surfaces (``observer_geometry``: the geometry each ray left, -1: none)."""
        d = np.ones(len(rows))
        if self.motion is None or observer_geometry is None or not len(rows):
            return d, np.zeros(len(rows), bool)
        og = np.asarray(observer_geometry, np.int64).reshape(-1)[rows]
        moving = self.motion.is_moving(og)
        idx = np.flatnonzero(moving)
        if len(idx):
            o = np.asarray(origins, float).reshape(-1, 3)[rows][idx]
            dirs = np.asarray(directions, float).reshape(-1, 3)[rows][idx]
            n = self.field.rest_direction(o, self.field.momentum(o, dirs))
            d[idx] = doppler(self.motion.beta(o, og[idx]), n)
        return d, moving

    # ------------------------------------------------------------------ shifts
    def camera_shift(self, origins, result) -> np.ndarray:
        """g (N,) of the camera generation, the camera the field's observer at rest:
        ``field.frequency_shift`` (emitters at rest; 1 without gravity), divided by
        D_emitter for rays that end on a moving surface. Rows of emitter geometries are
        meaningless here (they shift themselves)."""
        if self.gravity:
            g = self.field.frequency_shift(origins, result)
        else:
            g = np.ones(len(result.status))
        rows = np.flatnonzero(self._moving_hits(result))
        if len(rows):
            g = np.array(g, float)
            g[rows] = g[rows] / self._emitter_doppler(result, rows)
        return g

    def shift_from(self, origins, directions, result, observer_geometry=None) -> np.ndarray:
        """g (N,) of rays that left surfaces at ``origins`` along ``directions`` (the
        second and later generations): the rest observer at the origin (boosted by the
        velocity of ``observer_geometry`` there, when it moves) to the sky at rest at
        infinity or to the surface hit (at rest, or moving)."""
        n = len(result.status)
        if self.gravity:
            g = np.array(self.field.frequency_shift(origins, result, observer="rest"), float)
        else:
            g = np.ones(n)
        if self.motion is None:
            return g
        rows = np.flatnonzero(self._moving_hits(result))
        if len(rows):
            g[rows] = g[rows] / self._emitter_doppler(result, rows)
        status = np.asarray(result.status).reshape(-1)
        seen = np.flatnonzero((status == Status.HIT) | (status == Status.ESCAPED))
        d, moving = self._observer_doppler(origins, directions, observer_geometry, seen)
        g[seen[moving]] = g[seen[moving]] * d[moving]
        return g

    # ------------------------------------------------------------------ emitters
    def emitter_light(self, result, rows, origins, directions=None, observer_geometry=None,
                      camera: bool = True) -> np.ndarray:
        """(len(rows),3) light of the emitter geometries the rays ``rows`` ended on, as
        their observers see it: the camera (``camera``: the field's observer at rest at
        ``origins``) or the rest observer at the origin boosted by the velocity of
        ``observer_geometry``; unshifted when :attr:`shift` is False."""
        rows = np.asarray(rows, np.int64)
        out = np.zeros((len(rows), 3))
        if not len(rows):
            return out
        q = np.asarray(result.position, float)[rows]
        p = np.asarray(result.momentum, float)[rows]
        geom = np.asarray(result.hit.geometry)[rows]
        if self.shift and origins is None:
            raise ValueError("origins of the rays are needed to shift an emitter's light "
                             "(pass origins= to core.render.shading.shade / radiance)")
        o = None if origins is None else np.broadcast_to(
            np.asarray(origins, float), (len(result.status), 3))[rows]
        energy = None
        if self.shift and not camera:
            energy = np.asarray(self.field.observer_energy(o, q, p, observer="rest"), float)
            d, _ = self._observer_doppler(origins, directions, observer_geometry, rows)
            energy = energy * d
        for gid, em in self.emitters.items():
            sel = np.flatnonzero(geom == gid)
            if not len(sel):
                continue
            if not self.shift:
                out[sel] = em.light(q[sel], p[sel])
            elif energy is None:
                out[sel] = em.light(q[sel], p[sel], self.field, o[sel])
            else:
                out[sel] = em.light(q[sel], p[sel], self.field, o[sel], energy[sel])
        return out
