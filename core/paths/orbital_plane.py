"""Schwarzschild light rays traced in their orbital plane (issue 8).

Around a non-rotating hole a light ray stays in the plane through the centre spanned
by its start point and direction, and in that plane its path is fixed by the impact
parameter b = |L| (E = 1) and its start point. This module traces every ray in that
plane instead of in 3-D phase space:

* **the orbit**: u = 1/r (r the areal radius) as a function of the swept angle phi obeys
  the Binet equation u'' + u = (3/2) r_g u^2, the flow of the 1-D Hamiltonian
  K(u, w) = (w^2 + u^2)/2 - r_g u^3/2 with phi as time and w = du/dphi; on a light ray
  K = 1/(2 b^2). K is split as harmonic rotation (exact flow, straight lines) plus the
  kick w += (3/2) r_g u^2 dphi (exact flow), composed to sixth order (Yoshida 1990,
  solution A): a Wisdom-Holman-type map, explicit and symplectic, exact for r_g = 0 at
  any step, its error scaling with the strength (3/2) r_g u of the relativistic term;
* **the sky**: the direction at infinity of every escaping ray is the exact orbit
  integral from the camera (:func:`core.fields.schwarzschild.swept_angle`, two pieces for
  rays that pass their periapsis), independent of any integration: exact (~1e-11 rad)
  for cameras at any distance;
* **the scene**: chords are only made where there is geometry (inside the sphere around
  the hole that holds ``bounds``; everywhere for ``bounds=None``); the part of a path
  outside it is skipped with the exact integral. Chords are sized by a sagitta
  tolerance tied to ``pixel_angle``; a chord hit is moved onto the integrated path
  (Newton's method against the hit's tangent plane, then a short chord around the
  root is intersected again for the triangle, barycentrics and normal);
* **3-D**: q = c + s(r) (cos phi e1 + sin phi e2), e1 = unit(q0 - c), e2 = the unit
  start velocity's part orthogonal to e1; s(r) = r (Kerr-Schild) or the isotropic
  radius rho(r) = (r - M + sqrt(r^2 - 2 M r))/2, M = r_g/2.

Entry point: :func:`trace_plane`, with the contract of :func:`core.trace` (see its
docstring and docs/orbital_plane.md).
"""
from __future__ import annotations

import math

import numpy as np

from .fields.schwarzschild import Isotropic, KerrSchild, swept_angle
from .intersect import Hits, no_intersector
from .result import Status, TraceResult
from .tracer import camera_rays, check_bounds

__all__ = ["trace_plane", "ACCURACY", "Plane", "orbit_points", "binet_step"]

# Gauss-Legendre nodes on [0, 1] for the exact angle between two radii (no turning point)
_GL_X, _GL_W = np.polynomial.legendre.leggauss(48)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W

#: settings per accuracy level (measured in docs/orbital_plane.md):
#: ``step``: largest swept-angle step of the orbit integration (rad), divided by
#: (1.5 r_g u)^(1/ORDER) where the relativistic term is weak (capped at ``step_cap``);
#: ``ratio``: largest relative change of u per step (radial and plunging rays);
#: ``sagitta``: chord sagitta tolerance in pixels (angle seen from the camera);
#: ``refine``: Newton iterations moving a chord hit onto the path.
ACCURACY = {
    "default": dict(step=0.2, step_cap=0.6, ratio=0.25, sagitta=0.25, refine=3),
    "high": dict(step=0.05, step_cap=0.3, ratio=0.08, sagitta=0.1, refine=4),
}
DEFAULT_PIXEL_ANGLE = 1e-3     # rad: a 1080p image with a ~60 degree field of view
MAX_STEPS = 200_000
_RADIAL_B = 1e-9               # b / r_g below this: a radial (straight) ray


# ------------------------------------------------------------------- the orbit map

#: Yoshida (1990) sixth-order symmetric composition, "solution A" (7 stages of S2); the
#: weights are the roots of the order conditions as published (no closed form exists),
#: to 15 digits. On the Binet map it is 10^2-10^4 times more accurate than YOSHIDA4 for
#: the same work (docs/orbital_plane.md), which is what sets the steps here.
_Y6_W1, _Y6_W2, _Y6_W3 = -1.17767998417887, 0.235573213359357, 0.784513610477560
YOSHIDA6A = (_Y6_W3, _Y6_W2, _Y6_W1, 1.0 - 2.0 * (_Y6_W1 + _Y6_W2 + _Y6_W3),
             _Y6_W1, _Y6_W2, _Y6_W3)
#: order of the map (the step grows as eps^(-1/ORDER) where the relativistic term is weak)
ORDER = 6


def binet_step(u, w, h, r_g, rotation=False, weights=YOSHIDA6A):
    """One composed step of length ``h`` (per ray) of u'' = -u + 1.5 r_g u^2.

    Composition of S2 = kick(h/2) rotate(h) kick(h/2) with ``weights`` (default Yoshida's
    sixth-order solution A; ``core.paths.integrators.YOSHIDA4`` gives the fourth-order triple
    jump); the rotation is the exact harmonic flow, the kick the exact flow of
    -r_g u^3 / 2, so the map is explicit, symplectic and exact for r_g = 0.
    ``rotation=True`` also returns (cos h, sin h), composed from the sub-rotations.
    """
    a = 1.5 * r_g
    trig = {}
    for c in set(weights):
        trig[c] = (np.cos(c * h), np.sin(c * h))
    cc = ss = None
    kick = 0.5 * weights[0]
    for i, c in enumerate(weights):
        w = w + (kick * a) * h * u * u
        co, si = trig[c]
        u, w = u * co + w * si, w * co - u * si
        if rotation:
            if cc is None:
                cc, ss = co, si
            else:
                cc, ss = cc * co - ss * si, ss * co + cc * si
        kick = 0.5 * (c + (weights[i + 1] if i + 1 < len(weights) else 0.0))
    w = w + (kick * a) * h * u * u
    if rotation:
        return u, w, cc, ss
    return u, w


def binet_energy(u, w, r_g):
    """K = (w^2 + u^2)/2 - r_g u^3/2; 1/(2 b^2) on a light ray of impact parameter b."""
    return 0.5 * (w * w + u * u) - 0.5 * r_g * u * u * u


def _periapsis_u(b, r_g):
    """u0 = 1/r0, r0 the largest root of r^3 - b^2 r + r_g b^2 = 0 (b > b_c)."""
    b_c = 1.5 * math.sqrt(3.0) * r_g
    arg = np.clip(-b_c / b, -1.0, 1.0)
    return 1.0 / (2.0 * b / math.sqrt(3.0) * np.cos(np.arccos(arg) / 3.0))


def _angle_between(u_lo, u_hi, b, r_g):
    """Angle swept between two radii u_lo < u_hi on a branch without a turning point:
    int du / sqrt(1/b^2 - u^2 + r_g u^3), written as b (u_hi - u_lo) int ds / sqrt(G)."""
    s = _GL_X[:, None]
    uu = u_lo + (u_hi - u_lo) * s
    g = 1.0 - (b * uu) ** 2 * (1.0 - r_g * uu)
    return b * (u_hi - u_lo) * (_GL_W @ (1.0 / np.sqrt(np.maximum(g, 1e-300))))


def _direct_angle(u, b, r_g):
    """Angle swept from u to infinity moving outward with no turning point (any b)."""
    return _angle_between(np.zeros_like(u), u, b, r_g)


# ------------------------------------------------------------------- per-ray plane

class Plane:
    """Orbital planes and exact orbit data of a batch of rays.

    ``b`` impact parameter, ``e1``, ``e2`` plane basis, ``u``, ``w`` start state,
    ``outgoing`` start sense, ``escapes`` whether the exact orbit reaches infinity
    (:meth:`sky_angle` its exact direction angle there), ``radial`` b = 0 rays.
    """

    def __init__(self, field, origins, directions):
        self.field = field
        r_g = self.r_g = field.r_g
        c = field.center
        rel = origins - c
        s = np.sqrt(np.einsum("ij,ij->i", rel, rel))
        self.e1 = rel / s[:, None]
        p = field.momentum(origins, directions)
        v = field.velocity(origins, p)
        vr = np.einsum("ij,ij->i", v, self.e1)
        vt = v - vr[:, None] * self.e1
        vtn = np.sqrt(np.einsum("ij,ij->i", vt, vt))
        self.b = field.impact_parameter(origins, p)
        self.radial = self.b < _RADIAL_B * r_g
        safe = np.where(vtn > 0, vtn, 1.0)
        self.e2 = np.where(self.radial[:, None], 0.0, vt / safe[:, None])
        self.r = field.areal_radius(rel)
        self.u = 1.0 / self.r
        self.outgoing = vr >= 0
        bb = np.where(self.radial, 1.0, self.b)
        wsq = 1.0 / (bb * bb) - self.u * self.u + r_g * self.u ** 3
        self.w = np.where(self.outgoing, -1.0, 1.0) * np.sqrt(np.maximum(wsq, 0.0))
        self.w[self.radial] = 0.0
        self.p0 = p
        self.dir0 = directions
        self._exact()

    def _exact(self):
        """Which rays escape (the exact orbit reaches infinity)."""
        r_g, b, u = self.r_g, self.b, self.u
        b_c = 1.5 * math.sqrt(3.0) * r_g
        u_ps = 2.0 / (3.0 * r_g)
        above = b > b_c
        outside = u <= u_ps
        self.escapes = np.where(self.outgoing, outside | ~above, above & outside)
        self.escapes |= self.radial & self.outgoing

    def sky_angle(self, k):
        """Exact direction angle at infinity (from e1 towards e2) of escaping rays k."""
        return sky_angle(self.u[k], self.b[k], self.outgoing[k], self.r_g)

    def direction_at(self, k):
        """Unit direction at infinity of escaping rays ``k``."""
        phi = self.sky_angle(k)
        return np.cos(phi)[:, None] * self.e1[k] + np.sin(phi)[:, None] * self.e2[k]


def sky_angle(u, b, outgoing, r_g):
    """Polar angle swept from the camera state (u = 1/r, b, sense) to infinity, exactly:
    ``swept_angle`` (two pieces past the periapsis) and, for outgoing rays with
    b <= b_c and b u >= 0.9 (inside the photon sphere), the direct integral."""
    b_c = 1.5 * math.sqrt(3.0) * r_g
    phi = np.zeros(len(u))
    sw = (b > b_c) | (b * u < 0.9)
    if np.any(sw):
        phi[sw] = swept_angle(u[sw], b[sw], r_g, outgoing[sw])
    if np.any(~sw):
        phi[~sw] = _direct_angle(u[~sw], b[~sw], r_g)
    return phi


def _scene_radius(field, r):
    """Scene radius of areal radius r: r (Kerr-Schild) or the isotropic rho(r)."""
    if isinstance(field, Isotropic):
        m = field.M
        return 0.5 * (r - m + np.sqrt(np.maximum(r * r - 2.0 * m * r, 0.0)))
    return r


def _dscene_dr(field, r):
    if isinstance(field, Isotropic):
        m = field.M
        rho = _scene_radius(field, r)
        a = m / (2.0 * rho)
        return 1.0 / ((1.0 + a) * (1.0 - a))
    return np.ones_like(r)


def _areal_of_scene(field, s):
    if isinstance(field, Isotropic):
        return s * (1.0 + field.M / (2.0 * s)) ** 2
    return s


def orbit_points(field, plane_e1, plane_e2, u, phi):
    """Scene points of in-plane states (u, phi)."""
    s = _scene_radius(field, 1.0 / u)
    return field.center + s[:, None] * (np.cos(phi)[:, None] * plane_e1
                                        + np.sin(phi)[:, None] * plane_e2)


def _tangent(field, e1, e2, u, w, phi):
    """Unit scene tangent of the orbit at (u, w, phi), pointing along increasing phi."""
    r = 1.0 / u
    s = _scene_radius(field, r)
    dsdphi = _dscene_dr(field, r) * (-w * r * r)
    c, sn = np.cos(phi)[:, None], np.sin(phi)[:, None]
    er = c * e1 + sn * e2
    ep = -sn * e1 + c * e2
    t = dsdphi[:, None] * er + s[:, None] * ep
    return t / np.linalg.norm(t, axis=1)[:, None]


def _momentum(field, q, tangent, u, w, b, ep):
    """Canonical momentum (E = 1) of the light at q moving along the unit tangent."""
    rel = q - field.center
    if isinstance(field, Isotropic):
        rho = np.linalg.norm(rel, axis=1)
        return field.index_of_rho(rho)[:, None] * tangent
    r = np.linalg.norm(rel, axis=1)         # of q itself: H = 0 holds there exactly
    rhat = rel / r[:, None]
    e = field.r_g / r
    c = b / r
    disc = np.sqrt(np.maximum(e * e - (1.0 - e) * (c * c - 1.0 - e), 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        a_in = (c * c - 1.0 - e) / (e + disc)
        a_out = (e + disc) / (1.0 - e)
    a = np.where(w > 0, a_in, a_out)
    ep = ep - np.einsum("ij,ij->i", ep, rhat)[:, None] * rhat       # exactly tangential
    ep = ep / np.linalg.norm(ep, axis=1)[:, None]
    return a[:, None] * rhat + c[:, None] * ep


# ------------------------------------------------------------------- entry point

def trace_plane(field, origins, directions, intersect=None, bounds=None, accuracy="default",
                pixel_angle=None, progress=None, chunk_size=8192,
                path_offset=None, stop_length=None, refine=True) -> TraceResult:
    """Trace rays of a Schwarzschild field in their orbital planes.

    Same contract as :func:`core.trace` (a :class:`TraceResult`, statuses HIT, ESCAPED,
    CAPTURED; ESCAPED rays carry the exact direction at infinity, HIT rays the path's
    tangent at the refined hit point), for ``field`` a ``core.fields.schwarzschild``
    field of either form. ``bounds``: (2, 3) box holding every triangle of the scene
    (chords are only made inside the sphere about the hole that holds it; None: the
    geometry may be anywhere). ``accuracy``: "default" or "high" (:data:`ACCURACY`).
    ``pixel_angle``: the angular pixel footprint (rad) that sizes the chords (default
    :data:`DEFAULT_PIXEL_ANGLE`). ``path_offset`` (scalar or (N,), scene units, >= 0):
    how far the light has come from the camera to the rays' origins (secondary and
    shadow rays): the chords are sized as seen from the camera, which is that much
    farther away (default 0: the origins are the camera). ``stop_length`` (scalar or
    (N,), > 0, inf allowed): a ray whose integrated path reaches it without a hit ends
    there, ESCAPED, with its tangent as direction (a shadow test needs the path only
    up to the light). ``refine=False`` reports chord hits as they are (on the chord
    within the sagitta tolerance; direction and momentum along the chord): enough for
    an occlusion test, which needs no point on the surface. ``progress(done, total)``
    is called per chunk.
    ``hamiltonian_error`` is the largest relative drift |2 b^2 K - 1| of the orbit
    energy K along the integrated part (0 for rays that needed no integration).
    """
    if not isinstance(field, (KerrSchild, Isotropic)):
        raise ValueError("trace_plane needs a core.fields.schwarzschild field, got "
                         f"{type(field).__name__}")
    if accuracy not in ACCURACY:
        raise ValueError(f"accuracy must be one of {sorted(ACCURACY)}, got {accuracy!r}")
    if pixel_angle is None:
        pixel_angle = DEFAULT_PIXEL_ANGLE
    pixel_angle = float(pixel_angle)
    if not (math.isfinite(pixel_angle) and pixel_angle > 0):
        raise ValueError(f"pixel_angle must be a finite angle > 0 (rad), got {pixel_angle}")
    if intersect is not None and not callable(intersect):
        raise ValueError("intersect must be a callable (origins, vectors, tmax) -> Hits")
    origins, directions = camera_rays(field, origins, directions)
    bounds = check_bounds(bounds)
    n = len(origins)
    offset = np.zeros(n) if path_offset is None else np.broadcast_to(
        np.asarray(path_offset, float), (n,)).copy()
    if not np.all(np.isfinite(offset) & (offset >= 0)):
        raise ValueError("path_offset must be finite distances >= 0 (scene units)")
    stop = None
    if stop_length is not None:
        stop = np.broadcast_to(np.asarray(stop_length, float), (n,)).copy()
        if not np.all(stop > 0):
            raise ValueError("stop_length must be lengths > 0 (scene units; inf: none)")
    res = TraceResult.empty(n)
    # an empty scene (no intersector, or one that reports no triangles, as the Embree
    # intersector of a scene without geometry does) needs no path at all
    geometry = (intersect is not None and intersect is not no_intersector
                and getattr(intersect, "triangle_count", 1) != 0)
    run = _PlaneRun(field, intersect if geometry else no_intersector, geometry, bounds,
                    ACCURACY[accuracy], pixel_angle, res, offset, stop, refine)
    for start in range(0, n, chunk_size):
        sl = slice(start, min(n, start + chunk_size))
        run.chunk(np.arange(sl.start, sl.stop), origins[sl], directions[sl])
        if progress is not None:
            progress(sl.stop, n)
    return res.never_nan(origins, directions)


class _PlaneRun:
    def __init__(self, field, intersect, geometry, bounds, acc, pixel_angle, res,
                 offset=None, stop=None, refine=True):
        self.field, self.intersect, self.geometry = field, intersect, geometry
        self.acc, self.res = acc, res
        # (N,) camera -> origin distance (None: all 0, the camera's own rays)
        self.offset = offset if offset is not None and offset.any() else None
        self.refine = bool(refine)                     # False: chord hits as they are
        self.stop = stop                               # (N,) path length to stop at
        self.tol = acc["sagitta"] * pixel_angle        # angular sagitta tolerance
        r_g = field.r_g
        if bounds is None:
            self.u_geom = 0.0                          # geometry anywhere
        else:
            corners = np.array([[x, y, z] for x in bounds[:, 0] for y in bounds[:, 1]
                                for z in bounds[:, 2]]) - field.center
            s_max = float(np.max(np.linalg.norm(corners, axis=1)))
            r_max = float(_areal_of_scene(field, np.array([max(s_max, 1e-300)]))[0])
            self.u_geom = 1.0 / (r_max * (1.0 + 1e-9) + 1e-12 * r_g)
        # capture rules of the general tracer (_Schwarzschild.captured)
        self.s_capture = field.horizon_radius * (1.0 + field._horizon_margin)
        self.photon_sphere = field.capture == "photon_sphere"

    # ------------------------------------------------------------ one chunk
    def chunk(self, idx, origins, directions):
        field, res = self.field, self.res
        if field.r_g == 0:
            self._straight(idx, origins, directions, field.momentum(origins, directions))
            return
        pl = Plane(field, origins, directions)
        r_g = field.r_g
        todo = np.ones(len(idx), bool)
        # radial rays: straight lines through the centre
        rad = pl.radial
        if np.any(rad):
            self._radial(idx[rad], origins[rad], directions[rad], pl.p0[rad])
            todo &= ~rad
        if not self.geometry:
            self._analytic(idx, pl, todo)
            return
        # where does the path meet the sphere u = u_geom holding the geometry?
        above = pl.b > 1.5 * math.sqrt(3.0) * r_g
        u0 = np.full(len(idx), np.inf)
        u0[above] = _periapsis_u(pl.b[above], r_g)
        inside = pl.u >= self.u_geom
        reaches = ~pl.outgoing & (u0 > self.u_geom)
        integrate = todo & (inside | reaches)
        self._analytic(idx, pl, todo & ~integrate)
        if not np.any(integrate):
            return
        k = np.flatnonzero(integrate)
        u = pl.u[k].copy()
        w = pl.w[k].copy()
        phi = np.zeros(len(k))
        length = np.zeros(len(k))
        skip = ~inside[k]
        if np.any(skip):
            # exact approach from the camera to the sphere holding the geometry
            ks = k[skip]
            ug = np.full(len(ks), self.u_geom)
            bs = pl.b[ks]
            phi[skip] = _angle_between(pl.u[ks], ug, bs, r_g)
            u[skip] = ug
            ws = 1.0 / (bs * bs) - ug * ug + r_g * ug ** 3
            w[skip] = np.sqrt(np.maximum(ws, 0.0))
            q_in = orbit_points(field, pl.e1[ks], pl.e2[ks], ug, phi[skip])
            length[skip] = np.linalg.norm(q_in - origins[ks], axis=1)
        self._integrate(idx[k], pl, k, u, w, phi, length, origins[k])

    # ------------------------------------------------------------ no geometry
    def _analytic(self, idx, pl, sel):
        """Rays that meet no geometry: the exact sky direction, or the capture point."""
        if not np.any(sel):
            return
        field, res, r_g = self.field, self.res, self.field.r_g
        k = np.flatnonzero(sel)
        esc = pl.escapes[k]
        ke, kc = k[esc], k[~esc]
        if len(ke):
            res.status[idx[ke]] = Status.ESCAPED
            res.direction[idx[ke]] = pl.direction_at(ke)
            res.position[idx[ke]] = field.center + _scene_radius(
                field, pl.r[ke])[:, None] * pl.e1[ke]
            res.momentum[idx[ke]] = res.direction[idx[ke]]      # |p| -> 1 at infinity
        if len(kc):
            # the point where the falling ray meets the capture surface, exactly
            if self.photon_sphere:
                u_cap = np.full(len(kc), 2.0 / (3.0 * r_g))
            else:
                u_cap = np.full(len(kc), 1.0 / float(_areal_of_scene(
                    field, np.array([self.s_capture]))[0]))
            u_c = np.maximum(u_cap, pl.u[kc])
            b = pl.b[kc]
            phi = np.where(pl.outgoing[kc], 0.0, _angle_between(pl.u[kc], u_c, b, r_g))
            out = pl.outgoing[kc]
            # outgoing inside the photon sphere with b > b_c: it turns back there
            # (reported at the camera)
            u_c[out] = pl.u[kc][out]
            ww = np.sqrt(np.maximum(1.0 / (b * b) - u_c ** 2 + r_g * u_c ** 3, 0.0))
            q = orbit_points(field, pl.e1[kc], pl.e2[kc], u_c, phi)
            ep = -np.sin(phi)[:, None] * pl.e1[kc] + np.cos(phi)[:, None] * pl.e2[kc]
            t = _tangent(field, pl.e1[kc], pl.e2[kc], u_c, ww, phi)
            res.status[idx[kc]] = Status.CAPTURED
            res.position[idx[kc]] = q
            res.direction[idx[kc]] = t
            res.momentum[idx[kc]] = _momentum(field, q, t, u_c, ww, b, ep)

    def _straight(self, idx, q, d, p):
        res = self.res
        hits = self.intersect(q, d, np.full(len(idx), np.inf))
        hit = hits.hit
        res.status[idx] = np.where(hit, Status.HIT, Status.ESCAPED)
        t = np.where(hit, hits.t, 0.0)
        res.position[idx] = q + t[:, None] * d
        res.direction[idx] = d
        res.momentum[idx] = p
        res.path_length[idx] = t
        if np.any(hit):
            res.hit.put(idx[hit], hits.take(hit))

    def _radial(self, idx, q, d, p):
        """b = 0: straight in (to the capture surface) or straight out."""
        field, res = self.field, self.res
        rel = q - field.center
        s = np.linalg.norm(rel, axis=1)
        inward = np.einsum("ij,ij->i", rel, d) < 0
        out = ~inward
        if np.any(out):
            self._straight(idx[out], q[out], d[out], p[out])
        if np.any(inward):
            ii = np.flatnonzero(inward)
            s_cap = field.photon_sphere_radius if self.photon_sphere else self.s_capture
            tmax = np.maximum(s[ii] - s_cap, 0.0)
            hits = self.intersect(q[ii], d[ii], tmax)
            hit = hits.hit
            t = np.where(hit, hits.t, tmax)
            j = idx[ii]
            res.status[j] = np.where(hit, Status.HIT, Status.CAPTURED)
            res.position[j] = q[ii] + t[:, None] * d[ii]
            res.direction[j] = d[ii]
            res.momentum[j] = p[ii]
            res.path_length[j] = t
            if np.any(hit):
                res.hit.put(j[hit], hits.take(hit))

    # ------------------------------------------------------------ integration
    def _step_size(self, u, w, length):
        """Largest step in phi allowed by accuracy, radial change and chord sagitta."""
        acc, r_g = self.acc, self.field.r_g
        # the map's error per unit angle scales as eps h^ORDER, eps = 1.5 r_g u the
        # strength of the relativistic term: h = step / eps^(1/ORDER) keeps it uniform
        strength = np.cbrt(np.sqrt(1.5 * r_g * u))            # eps^(1/6)
        h = np.minimum(acc["step"] / np.maximum(strength, 1e-300), acc["step_cap"])
        aw = np.abs(w)
        h = np.minimum(h, acc["ratio"] * u / np.maximum(aw, 1e-300))
        # chord sagitta: curvature k of the scene curve, chord length l; seen from the
        # camera at distance D: k l / 2 (first chord), k l^2 / (8 D) (later ones).
        # Kerr-Schild (areal): the polar curve u(phi), k = 1.5 r_g u^5 / (u^2 + w^2)^1.5;
        # isotropic: light in the medium n(rho), k = |d ln n / d rho| sin(ray, radial).
        g2 = u * u + w * w
        r = 1.0 / u
        if isinstance(self.field, Isotropic):
            sr = _scene_radius(self.field, r)
            ds = _dscene_dr(self.field, r) * np.abs(w) * r * r        # |d rho / d phi|
            a = self.field.M / (2.0 * sr)
            kappa = (a / sr) * (3.0 / (1.0 + a) + 1.0 / (1.0 - a)) * sr / np.sqrt(
                sr * sr + ds * ds)
            dsdphi = np.sqrt(sr * sr + ds * ds)
        else:
            kappa = 1.5 * r_g * u ** 5 / g2 ** 1.5
            dsdphi = np.sqrt(g2) / (u * u)
        kappa = 1.5 * kappa       # the curvature grows along the chord of an ingoing ray
        tol = self.tol
        lmax = 2.0 * tol / kappa + np.sqrt(8.0 * tol * length / kappa)
        return np.minimum(h, lmax / dsdphi)

    # packed per-ray state of the integration (one array: cheap compaction)
    _U, _W, _PHI, _LEN, _B, _HERR, _K0, _C, _S, _UC, _OUT, _J = range(12)
    _E1, _E2, _Q = slice(12, 15), slice(15, 18), slice(18, 21)

    def _integrate(self, idx, pl, k, u, w, phi, length, origins):
        field, res = self.field, self.res
        r_g = field.r_g
        n = len(k)
        st = np.empty((n, 21))
        st[:, self._U], st[:, self._W], st[:, self._PHI], st[:, self._LEN] = u, w, phi, length
        st[:, self._B] = pl.b[k]
        st[:, self._HERR] = 0.0
        st[:, self._K0] = binet_energy(u, w, r_g) * 2.0 * pl.b[k] ** 2
        st[:, self._C], st[:, self._S] = np.cos(phi), np.sin(phi)
        st[:, self._UC], st[:, self._OUT] = pl.u[k], pl.outgoing[k]
        st[:, self._J] = idx
        st[:, self._E1], st[:, self._E2] = pl.e1[k], pl.e2[k]
        st[:, self._Q] = self._points(st[:, self._U], st[:, self._C], st[:, self._S],
                                      st[:, self._E1], st[:, self._E2])[0]
        steps = np.zeros(n, np.int32)
        alive = np.ones(n, bool)
        pending = []          # chord hits, refined together at the end
        u_ps = 2.0 / (3.0 * r_g)
        while len(st):
            u, w, b = st[:, self._U], st[:, self._W], st[:, self._B]
            seen = st[:, self._LEN]
            if self.offset is not None:
                seen = seen + self.offset[st[:, self._J].astype(np.int64)]
            h = np.where(alive, self._step_size(u, w, seen), 0.0)  # dead: frozen
            with np.errstate(over="ignore", invalid="ignore"):
                un, wn, ch, sh = binet_step(u, w, h, r_g, rotation=True)
            c, s_ = st[:, self._C], st[:, self._S]
            cn, sn = c * ch - s_ * sh, s_ * ch + c * sh
            q = st[:, self._Q]
            qn, s_n = self._points(un, cn, sn, st[:, self._E1], st[:, self._E2])
            steps += 1
            b2 = 2.0 * b * b
            st[:, self._HERR] = np.maximum(st[:, self._HERR],
                                           np.abs(binet_energy(un, wn, r_g) * b2
                                                  - st[:, self._K0]))
            chord = qn - q
            clen = np.sqrt(np.einsum("ij,ij->i", chord, chord))
            if alive.all():
                hits = self.intersect(q, chord, np.ones(len(st)))
            else:                 # finished rows wait for compaction: not intersected
                ia = np.flatnonzero(alive)
                hits = Hits.misses(len(st))
                hits.put(ia, self.intersect(q[ia], chord[ia], np.ones(len(ia))))
            hit = hits.hit & alive
            done = hit.copy()
            if np.any(hit):
                pending.append((st[hit].copy(), h[hit], qn[hit], hits.take(hit)))
                res.steps[st[hit, self._J].astype(np.int64)] = steps[hit]
            st[:, self._LEN] += clen
            rest = alive & ~done
            cap = rest & (s_n < self.s_capture)
            if self.photon_sphere:
                cap |= rest & (un > u_ps) & (wn > 0)
            # commit the step
            st[:, self._U], st[:, self._W] = un, wn
            st[:, self._PHI] += h
            st[:, self._C], st[:, self._S] = cn, sn
            st[:, self._Q] = qn
            if np.any(cap):
                self._end(st[cap], Status.CAPTURED, steps[cap])
                done |= cap
            rest = alive & ~done
            if self.u_geom == 0.0:
                leave = rest & (wn < 0) & self._straight_enough(un, wn, b)
            else:
                leave = rest & (wn < 0) & (un < self.u_geom)
            if np.any(leave):
                self._leave(st[leave], steps[leave])
                done |= leave
            if self.stop is not None:
                far = alive & ~done & (st[:, self._LEN]
                                       >= self.stop[st[:, self._J].astype(np.int64)])
                if np.any(far):
                    self._end(st[far], Status.ESCAPED, steps[far])
                    done |= far
            limit = alive & ~done & (steps >= MAX_STEPS)
            if np.any(limit):
                self._end(st[limit], Status.MAX_STEPS, steps[limit])
                done |= limit
            alive &= ~done
            # compact once an eighth of the pool has finished
            if np.count_nonzero(alive) <= 0.875 * len(st):
                st, steps = st[alive], steps[alive]
                alive = np.ones(len(st), bool)
        if pending:
            finish = self._refine if self.refine else self._chord_hits
            finish(*(np.concatenate([p[i] for p in pending]) for i in range(3)),
                   _concat_hits([p[3] for p in pending]))

    def _chord_hits(self, st, h, q1, hits):
        """Chord hits as they are (``refine=False``: occlusion tests)."""
        res = self.res
        j = st[:, self._J].astype(np.int64)
        q0 = st[:, self._Q]
        chord = q1 - q0
        pos = q0 + hits.t[:, None] * chord
        d = chord / np.linalg.norm(chord, axis=1, keepdims=True)
        res.status[j] = Status.HIT
        res.position[j] = pos
        res.direction[j] = d
        res.momentum[j] = d
        res.hit.put(j, hits)
        res.path_length[j] = st[:, self._LEN] + np.linalg.norm(pos - q0, axis=1)
        res.hamiltonian_error[j] = st[:, self._HERR]

    def _points(self, u, c, s, e1, e2):
        """Scene points (and scene radii) of in-plane states (u, cos phi, sin phi)."""
        sr = _scene_radius(self.field, 1.0 / u)
        return (self.field.center + (sr * c)[:, None] * e1 + (sr * s)[:, None] * e2), sr

    def _straight_enough(self, u, w, b):
        """Outgoing rays whose tangent is within a hundredth of the sagitta tolerance
        of the asymptote. The weak-field bending left beyond a point at polar angle
        psi = asin(b u) from the end of the path is (r_g / b)(1 - cos psi); it is
        doubled for the bound, and doubled again for the isotropic scene curve (its
        tangent differs from the areal one by ~ M b / r^2, the same order)."""
        r_g = self.field.r_g
        bu = np.minimum(b * u, 1.0)
        left = (r_g / b) * (bu * bu) / (1.0 + np.sqrt(1.0 - bu * bu))
        factor = 4.0 if isinstance(self.field, Isotropic) else 2.0
        return (1.5 * r_g * u < 1e-2) & (factor * left < 0.01 * self.tol)

    def _end(self, st, status, steps):
        field, res = self.field, self.res
        j = st[:, self._J].astype(np.int64)
        u, w, phi, b = st[:, self._U], st[:, self._W], st[:, self._PHI], st[:, self._B]
        e1, e2, q = st[:, self._E1], st[:, self._E2], st[:, self._Q]
        t = _tangent(field, e1, e2, u, w, phi)
        ep = -np.sin(phi)[:, None] * e1 + np.cos(phi)[:, None] * e2
        res.status[j] = status
        res.position[j] = q
        res.direction[j] = t
        res.momentum[j] = _momentum(field, q, t, u, w, b, ep)
        res.path_length[j] = st[:, self._LEN]
        res.steps[j] = steps
        res.hamiltonian_error[j] = st[:, self._HERR]

    def _leave(self, st, steps):
        """Rays past the geometry: the sky in the exact direction at infinity (or, for
        ``bounds=None``, a last straight half-line along the tangent first)."""
        field, res = self.field, self.res
        j = st[:, self._J].astype(np.int64)
        res.steps[j] = steps
        res.hamiltonian_error[j] = st[:, self._HERR]
        q, length = st[:, self._Q], st[:, self._LEN]
        e1, e2 = st[:, self._E1], st[:, self._E2]
        if self.u_geom == 0.0:
            u, w, phi = st[:, self._U], st[:, self._W], st[:, self._PHI]
            t = _tangent(field, e1, e2, u, w, phi)
            hits = self.intersect(q, t, np.full(len(j), np.inf))
            hit = hits.hit
            if np.any(hit):
                th = hits.t[hit]
                pos = q[hit] + th[:, None] * t[hit]
                ep = -np.sin(phi[hit])[:, None] * e1[hit] + np.cos(phi[hit])[:, None] * e2[hit]
                res.status[j[hit]] = Status.HIT
                res.position[j[hit]] = pos
                res.direction[j[hit]] = t[hit]
                res.momentum[j[hit]] = _momentum(field, pos, t[hit], u[hit], w[hit],
                                                 st[hit, self._B], ep)
                res.hit.put(j[hit], hits.take(hit))
                res.path_length[j[hit]] = length[hit] + th
            keep = ~hit
            st, j, q, length, e1, e2 = st[keep], j[keep], q[keep], length[keep], e1[keep], \
                e2[keep]
        phi_inf = sky_angle(st[:, self._UC], st[:, self._B], st[:, self._OUT] > 0.5,
                            field.r_g)
        d = np.cos(phi_inf)[:, None] * e1 + np.sin(phi_inf)[:, None] * e2
        res.status[j] = Status.ESCAPED
        res.position[j] = q
        res.direction[j] = d
        res.momentum[j] = d
        res.path_length[j] = length

    def _refine(self, st, h, q1, hits):
        """Move chord hits onto the integrated path.

        Newton's method on g(delta) = n . (X(phi + delta) - x_hit) (n the hit's normal,
        X the orbit from the state at the chord's start, g' = n . dX/dphi exactly), kept
        inside the chord's step; then a short chord along the path's tangent about the
        root is intersected again for the triangle, barycentrics and normal there. Where
        that misses (the path crosses the plane off the triangle: near an edge, the
        chord and the path meet different faces), the step is split into 8 sub-chords on
        the path and the first one that hits is refined the same way; a ray whose
        sub-chords all miss keeps the chord's hit (it grazes the surface within the
        chord tolerance). Every reported point is on a surface."""
        field, res = self.field, self.res
        j = st[:, self._J].astype(np.int64)
        u, w, phi, b = st[:, self._U], st[:, self._W], st[:, self._PHI], st[:, self._B]
        e1, e2, q0 = st[:, self._E1], st[:, self._E2], st[:, self._Q]
        xh = q0 + hits.t[:, None] * (q1 - q0)
        lo, hi = np.zeros(len(j)), h
        d, pos, rec, ok = self._newton_short(u, w, phi, e1, e2, lo, hi, hits.t * h,
                                             hits.normal, xh, hits)
        miss = np.flatnonzero(~ok)
        if len(miss):
            m = miss
            parts = 8
            nodes = [q0[m]] + [self._path(u[m], w[m], phi[m], e1[m], e2[m],
                                          h[m] * (k / parts))[0] for k in range(1, parts + 1)]
            found = np.zeros(len(m), bool)
            for k in range(parts):
                todo = np.flatnonzero(~found)
                if not len(todo):
                    break
                seg = self.intersect(nodes[k][todo], nodes[k + 1][todo] - nodes[k][todo],
                                     np.ones(len(todo)))
                hk = seg.hit
                if not np.any(hk):
                    continue
                i = m[todo[hk]]
                a = h[i] * (k / parts)
                c = h[i] * ((k + 1) / parts)
                sub = seg.take(hk)
                xs = nodes[k][todo[hk]] + sub.t[:, None] * (nodes[k + 1][todo[hk]]
                                                           - nodes[k][todo[hk]])
                dd, pp, rr, kk = self._newton_short(u[i], w[i], phi[i], e1[i], e2[i], a, c,
                                                    a + sub.t * (c - a), sub.normal, xs, sub)
                # the sub-chord's own hit is on the surface: keep it where the short
                # chord misses again
                pp = np.where(kk[:, None], pp, xs)
                d[i], pos[i] = dd, pp
                rec.put(i, rr)
                found[todo[hk]] = True
            # all sub-chords missed: the chord's hit (on the surface) stands
            left = m[~found]
            d[left] = hits.t[left] * h[left]
            pos[left] = xh[left]
            rec.put(left, hits.take(left))
        xd, dx, ud, wd = self._path(u, w, phi, e1, e2, d)
        tang = dx / np.linalg.norm(dx, axis=1)[:, None]
        ep = -np.sin(phi + d)[:, None] * e1 + np.cos(phi + d)[:, None] * e2
        res.status[j] = Status.HIT
        res.position[j] = pos
        res.direction[j] = tang
        res.momentum[j] = _momentum(field, pos, tang, ud, wd, b, ep)
        res.hit.put(j, rec)
        res.path_length[j] = st[:, self._LEN] + np.linalg.norm(pos - q0, axis=1)
        res.hamiltonian_error[j] = st[:, self._HERR]

    def _path(self, u, w, phi, e1, e2, delta):
        """Scene point X, dX/dphi and the state (u, w) at phi + delta on the orbit."""
        field = self.field
        uu, ww = binet_step(u, w, delta, field.r_g)
        ph = phi + delta
        r = 1.0 / uu
        sr = _scene_radius(field, r)
        c, sn = np.cos(ph)[:, None], np.sin(ph)[:, None]
        er, ep = c * e1 + sn * e2, -sn * e1 + c * e2
        ds = _dscene_dr(field, r) * (-ww * r * r)
        return field.center + sr[:, None] * er, ds[:, None] * er + sr[:, None] * ep, uu, ww

    def _newton_short(self, u, w, phi, e1, e2, lo, hi, d, nrm, xh, hits):
        """Newton on the hit's plane inside [lo, hi], then the short chord along the
        tangent: (delta, position, Hits record, short chord hit?)."""
        for _ in range(self.acc["refine"]):
            x, dx, _, _ = self._path(u, w, phi, e1, e2, d)
            g = np.einsum("ij,ij->i", nrm, x - xh)
            gp = np.einsum("ij,ij->i", nrm, dx)
            with np.errstate(invalid="ignore", divide="ignore"):
                step = np.where(gp != 0, g / gp, 0.0)
            d = np.clip(d - np.where(np.isfinite(step), step, 0.0), lo, hi)
        xd, dx, _, _ = self._path(u, w, phi, e1, e2, d)
        half = (1e-3 * np.maximum(hi - lo, 1e-12))[:, None] * dx
        xl = xd - half
        short = self.intersect(xl, 2.0 * half, np.ones(len(d)))
        ok = short.hit
        pos = np.where(ok[:, None], xl + np.where(ok, short.t, 0.0)[:, None] * (2.0 * half),
                       xd)
        rec = hits.take(slice(None))
        if np.any(ok):
            rec.put(ok, short.take(ok))
        return d, pos, rec, ok


def _concat_hits(records):
    return Hits(*(np.concatenate([getattr(r, f) for r in records])
                  for f in ("t", "geometry", "primitive", "u", "v", "normal")))


#: trace_plane takes ``path_offset`` (core.render.secondary and core.render.indirect pass the camera ->
#: origin distance of their rays to tracers that have this mark)
trace_plane.accepts_path_offset = True
