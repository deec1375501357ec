"""Rotating black holes: Kerr in Kerr-Schild Cartesian coordinates.

Conventions (docs/physics.md, "Kerr"):

* ``M = r_g / 2``, spin ``chi = a / M`` in [0, 1), spin axis the unit vector ``axis``
  (scene space; in Blender the centre object's local Z): the hole's angular momentum
  is ``J = a M axis``, frame dragging turns counter-clockwise about ``axis``.
* r is the Boyer-Lindquist radius, the positive root of
  r^4 - (rho^2 - a^2) r^2 - a^2 Z^2 = 0 (rho = |x - c|, Z = axis . (x - c)), in closed
  form r^2 = (rho^2 - a^2 + sqrt((rho^2 - a^2)^2 + 4 a^2 Z^2)) / 2; the outer horizon is
  r_+ = M (1 + sqrt(1 - chi^2)) (an oblate spheroid in scene space).
* Scene space = the *outgoing* Kerr-Schild Cartesian coordinates of the hole: regular
  on the past horizon, which is where the light the camera sees comes from when it is
  traced back from the camera. The tracer follows that light backwards in time; the
  time reversal t -> -t maps it onto future-directed light (p_t = -1) of the *ingoing*
  Kerr-Schild metric with the spin reversed, which is what is integrated:

      H = 1/2 g^{mn} p_m p_n = 1/2 (|p|^2 - 1 - f (1 + l.p)^2),
      f = 2 M r^3 / (r^4 + a^2 Z^2),
      l = (r (x - Z n) - a (x x n)) / (r^2 + a^2) + (Z / r) n     (spin -a about n)

  (x relative to the centre, n = axis). Both the ingoing and the outgoing forms are the
  Kerr metric of spin a; they differ by a twist about the axis that vanishes at
  infinity and at a = 0, where this is exactly the Schwarzschild Kerr-Schild field
  (core.fields.schwarzschild(form="kerr_schild")): the same Hamiltonian, re-timing,
  camera frame, capture and asymptotics, so the same rays.
* Re-timing K = g(r) H with g = r^3 / (r_g (r + r_g)^2) (as the Schwarzschild field,
  with the Boyer-Lindquist r): fixed steps in the new time grow like r / r_g far out,
  and the flow stays symplectic. Non-separable: implicit (Newton) steps.
* Camera = the locally non-rotating (zero angular momentum, ZAMO) observer by default,
  defined everywhere outside r_+ (inside the ergosphere too) and equal to the static
  observer at a = 0 and far away; ``observer="static"`` takes the static observer
  (u along the Killing vector d/dt), refused inside the ergosphere. Pixel directions
  are the observer's orthonormal frame e_i = gamma^{-1/2} (scene axes): gamma is the
  metric of the observer's rest space written with spatial coordinate components,
  gamma^{-1/2} its symmetric inverse square root (the orthonormal frame closest to the
  scene axes; the static frame of the Schwarzschild field at a = 0).
"""
from __future__ import annotations

import math

import numpy as np

from .. import regions
from .base import Field, check_number, check_vector, hole_deviation, norm, unit
from .schwarzschild import asymptote

OBSERVERS = ("zamo", "static")


def photon_orbit_radius(r_g: float, spin: float, prograde: bool = True) -> float:
    """Boyer-Lindquist radius of the equatorial circular photon orbit (scene units):
    r = 2M (1 + cos(2/3 arccos(-/+ chi))), minus prograde; 1.5 r_g at chi = 0."""
    m = 0.5 * float(r_g)
    chi = float(spin)
    return 2.0 * m * (1.0 + math.cos(2.0 / 3.0 * math.acos(-chi if prograde else chi)))


def outer_horizon_radius(r_g: float, spin: float) -> float:
    """r_+ = M (1 + sqrt(1 - chi^2)) (Boyer-Lindquist, scene units)."""
    m = 0.5 * float(r_g)
    return m * (1.0 + math.sqrt(max(1.0 - float(spin) ** 2, 0.0)))


def axis_frame(axis):
    """Orthonormal (e1, e2, n) with n = the unit ``axis`` (rows of the rotation scene ->
    hole frame); e1 is the part of scene X orthogonal to the axis (scene Y if the axis
    is within ~25 degrees of X), e2 = n x e1. The accretion disk uses it too."""
    n = axis
    t = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = t - np.dot(t, n) * n
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    return np.array([e1, e2, n])


class Kerr(Field):
    """A Kerr black hole of Schwarzschild radius ``r_g`` = 2M and spin ``chi`` = a/M
    about the unit ``axis`` (module docstring: coordinates, observer, Hamiltonian)."""

    name = "kerr"
    separable = False
    #: explicit and 9x faster than Newton's yoshida4 at a smaller error (see kerr())
    preferred_method = "rk4"

    def __init__(self, r_g, spin, center=(0, 0, 0), axis=(0, 0, 1), influence_radius=None,
                 capture="photon_sphere", observer="zamo"):
        self.r_g = check_number("r_g", r_g, low=0.0, low_open=True)
        try:
            chi = float(spin)
        except (TypeError, ValueError):
            raise ValueError(f"spin must be a number in [0, 1) (a/M), got {spin!r}") from None
        if not (math.isfinite(chi) and 0.0 <= chi < 1.0):
            raise ValueError(f"spin must be in [0, 1) (a/M, the hole's dimensionless "
                             f"angular momentum), got {spin!r}")
        self.spin = chi
        self.center = check_vector("center", center)
        ax = check_vector("axis", axis)
        if abs(np.linalg.norm(ax) - 1.0) > 1e-6:
            raise ValueError(f"axis must be a unit 3-vector (the spin axis), got {axis!r} "
                             f"of length {np.linalg.norm(ax):.6g}")
        self.axis = ax / np.linalg.norm(ax)
        self._rot = axis_frame(self.axis)
        self._aligned = bool(np.array_equal(self.axis, [0.0, 0.0, 1.0]))
        if influence_radius is None:
            # the spin's bending beyond R falls as 1/R^2 (asymptotic_direction)
            influence_radius = (40.0 if chi == 0.0 else 120.0) * self.r_g
        self.influence_radius = check_number("influence_radius", influence_radius, low=0.0)
        if self.influence_radius < 3.0 * self.r_g:
            raise ValueError(f"influence_radius must be >= 3 r_g = {3 * self.r_g}, "
                             f"got {self.influence_radius}")
        if capture not in ("photon_sphere", "horizon"):
            raise ValueError(f"capture must be 'photon_sphere' or 'horizon', got {capture!r}")
        if observer not in OBSERVERS:
            raise ValueError(f"observer must be 'zamo' or 'static', got {observer!r}")
        self.capture = capture
        self.observer = observer
        self.M = 0.5 * self.r_g
        self.a = self.spin * self.M
        self.horizon_radius = outer_horizon_radius(self.r_g, self.spin)
        self.inner_horizon_radius = self.M * (1.0 - math.sqrt(1.0 - self.spin ** 2))
        self.photon_sphere_radius = photon_orbit_radius(self.r_g, self.spin, True)
        self.retrograde_photon_radius = photon_orbit_radius(self.r_g, self.spin, False)
        # horizon capture stops a little inside r_+ (rays cross it), as Schwarzschild's
        self._capture_radius = self.horizon_radius - 0.05 * (self.horizon_radius -
                                                              self.inner_horizon_radius)
        self.region = regions.Ball(self.center, self.influence_radius)
        self.p_t = -1.0
        self.default_step = 0.02 * self.r_g
        self.default_max_steps = int(6 * self.influence_radius / self.default_step) + 2000
        # yoshida4 at 0.02 r_g: 8e-6 rad on escaping camera rays at chi = 0.9 (most of
        # it where the ray leaves the ball); nine stages need 2.5x for the same
        self.step_scale = {"ninestage4": 2.5}

    def path_deviation(self, a, b):
        """Weak-field bound (:func:`core.fields.base.hole_deviation`; the spin's own
        bending is O(a r_g / d^2), inside its margin)."""
        return hole_deviation(a, b, self.center, self.r_g)

    # -- geometry ----------------------------------------------------------------
    def _hole(self, c):
        """Hole-frame components (e1, e2, n) of scene components ``c`` (duals allowed)."""
        if self._aligned:
            return c
        out = []
        for row in self._rot:
            acc = None
            for w, v in zip(row, c):
                if w != 0.0:
                    acc = w * v if acc is None else acc + w * v
            out.append(acc if acc is not None else 0.0 * c[0])
        return tuple(out)

    def _radius(self, x, y, z):
        """(r, r^2) of hole-frame components (closed form of the quartic)."""
        a2 = self.a * self.a
        rho2 = x * x + y * y + z * z
        if a2 == 0.0:
            return np.sqrt(rho2), rho2
        w = rho2 - a2
        r2 = 0.5 * (w + np.sqrt(w * w + (4.0 * a2) * (z * z)))
        return np.sqrt(r2), r2

    def _h_and_r(self, q, p):
        """The physical H (before re-timing) and r; q, p tuples of scene components."""
        x, y, z = self._hole((q[0] - self.center[0], q[1] - self.center[1],
                              q[2] - self.center[2]))
        px, py, pz = self._hole(p)
        r, r2 = self._radius(x, y, z)
        pp = px * px + py * py + pz * pz
        if self.a == 0.0:
            f = self.r_g / r
            lp = (x * px + y * py + z * pz) / r
        else:
            a = self.a
            f = self.r_g * r * r2 / (r2 * r2 + (a * a) * (z * z))
            # l.p with spin -a: (r (x px + y py) + a (x py - y px)) / (r^2 + a^2) + z pz / r
            lp = ((r * (x * px + y * py) + a * (x * py - y * px)) / (r2 + a * a)
                  + z * pz / r)
        u = 1.0 + lp
        return 0.5 * (pp - 1.0 - f * (u * u)), r

    def hamiltonian(self, q, p):
        """Poincare-transformed K = g(r) H, g = r^3 / (r_g (r + r_g)^2), as the
        Schwarzschild Kerr-Schild field (K = 0 where H = 0)."""
        h, r = self._h_and_r(q, p)
        s = r + self.r_g
        return (r * r * r / (self.r_g * s * s)) * h

    def physical(self, q, p):
        return self._h_and_r(tuple(q.T), tuple(p.T))[0]

    def _arrays(self, q):
        """Plain-array geometry at (N,3) scene points: hole-frame rel (N,3), r, r^2, f,
        and l (N,3) in scene components (the integrated, spin-reversed ingoing form)."""
        rel = (q - self.center) @ self._rot.T
        x, y, z = rel.T
        r, r2 = self._radius(x, y, z)
        a = self.a
        f = self.r_g * r * r2 / (r2 * r2 + a * a * z * z)
        den = r2 + a * a
        lh = np.stack([(r * x - a * y) / den, (r * y + a * x) / den, z / r], axis=1)
        return rel, r, r2, f, lh @ self._rot

    def grad_both(self, q, p):
        """(dK/dq, dK/dp) of the integrated K = g(r) H, written out (the dual-number
        path costs ~4x more; tests/test_field_contract.py checks it against duals).

        In the hole frame: r from r^4 - (rho^2 - a^2) r^2 - a^2 z^2 = 0, so
        grad r = (r^2 x, r^2 y, (r^2 + a^2) z) / (r (2 r^2 - rho^2 + a^2));
        H = (|p|^2 - 1 - f u^2)/2 with f = r_g r^3 / (r^4 + a^2 z^2), u = 1 + l.p."""
        rot = self._rot
        rel = (q - self.center) @ rot.T
        ph = p @ rot.T
        x, y, z = rel[:, 0], rel[:, 1], rel[:, 2]
        px, py, pz = ph[:, 0], ph[:, 1], ph[:, 2]
        a, rg = self.a, self.r_g
        a2 = a * a
        r, r2 = self._radius(x, y, z)
        rho2 = x * x + y * y + z * z
        dr = 1.0 / (r * (2.0 * r2 - rho2 + a2))
        grad_r = np.stack([r2 * x * dr, r2 * y * dr, (r2 + a2) * z * dr], axis=1)
        den = r2 * r2 + a2 * z * z
        f = rg * r * r2 / den
        f_r = rg * r2 * (3.0 * a2 * z * z - r2 * r2) / (den * den)
        f_z = -2.0 * rg * r * r2 * a2 * z / (den * den)
        dn = r2 + a2
        s1 = x * px + y * py
        n1 = r * s1 + a * (x * py - y * px)
        lp = n1 / dn + z * pz / r
        lp_r = (s1 * dn - 2.0 * r * n1) / (dn * dn) - z * pz / r2
        u = 1.0 + lp
        fu = f * u
        grad_lp = np.stack([(r * px + a * py) / dn, (r * py - a * px) / dn, pz / r], axis=1)
        grad_lp += lp_r[:, None] * grad_r
        grad_f = f_r[:, None] * grad_r
        grad_f[:, 2] += f_z
        dh_dq = (-0.5 * u * u)[:, None] * grad_f - fu[:, None] * grad_lp
        ell = np.stack([(r * x - a * y) / dn, (r * y + a * x) / dn, z / r], axis=1)
        dh_dp = ph - fu[:, None] * ell
        h = 0.5 * (np.einsum("ij,ij->i", ph, ph) - 1.0 - fu * u)
        s = r + rg
        g = r * r2 / (rg * s * s)
        g_r = r2 * (r + 3.0 * rg) / (rg * s * s * s)
        dk_dq = g[:, None] * dh_dq + (g_r * h)[:, None] * grad_r
        dk_dp = g[:, None] * dh_dp
        return dk_dq @ rot, dk_dp @ rot

    def grad_q(self, q, p):
        return self.grad_both(q, p)[0]

    def grad_p(self, q, p):
        return self.grad_both(q, p)[1]

    def velocity(self, q, p):
        """dx/dlambda = dH/dp = p - f (1 + l.p) l in the untransformed parameter."""
        _, _, _, f, l = self._arrays(q)
        u = 1.0 + np.einsum("ij,ij->i", l, p)
        return p - (f * u)[:, None] * l

    def boyer_lindquist_radius(self, q):
        """r of (N,3) scene points."""
        return self._arrays(q)[1]

    # -- the camera ---------------------------------------------------------------
    def metric(self, q, physical=True):
        """g_mn (N,4,4) at scene points, index 0 = t. ``physical``: the scene's
        outgoing Kerr-Schild metric of spin +a (the frame the camera and any emitter
        live in); otherwise the integrated ingoing form of spin -a (its time reverse)."""
        q = np.atleast_2d(np.asarray(q, float))
        _, _, _, f, l = self._arrays(q)
        l4 = np.concatenate([np.ones((len(q), 1)), -l if physical else l], axis=1)
        g = f[:, None, None] * l4[:, :, None] * l4[:, None, :]
        g += np.diag([-1.0, 1.0, 1.0, 1.0])
        return g

    def _killing_phi(self, q):
        """d/dphi = axis x (x - c), spatial components (N,3)."""
        return np.cross(self.axis, q - self.center)

    def _frame_internal(self, q, observer=None):
        """(u, e, G): the camera's 4-velocity u (N,4), frame e (N,3,4) (e[:, i] the
        image of scene axis i) and the metric, in the integrated (time-reversed) form
        (``observer``: "zamo" or "static", default the field's)."""
        g = self.metric(q, physical=False)
        n = len(q)
        u = np.zeros((n, 4))
        u[:, 0] = 1.0
        if (self.observer if observer is None else observer) == "zamo" and self.a != 0.0:
            rel, r, r2, f, _ = self._arrays(q)
            s = -self.a                     # the integrated form's spin
            den = r2 + s * s
            w2 = rel[:, 0] ** 2 + rel[:, 1] ** 2
            omega = (f * s / den) / (1.0 + f * s * s * w2 / (den * den))
            u[:, 1:] = omega[:, None] * self._killing_phi(q)
        norm2 = np.einsum("ni,nij,nj->n", u, g, u)
        with np.errstate(invalid="ignore"):
            u /= np.sqrt(-norm2)[:, None]
        ul = np.einsum("nij,nj->ni", g, u)
        c = -ul[:, 1:] / ul[:, :1]          # w^t = c . w for rest-space vectors
        gam = (g[:, 1:, 1:] + g[:, 1:, :1] * c[:, None, :] + c[:, :, None] * g[:, :1, 1:]
               + g[:, :1, :1] * c[:, :, None] * c[:, None, :])
        lam, vec = np.linalg.eigh(gam)
        esp = np.einsum("nij,nj,nkj->nik", vec, 1.0 / np.sqrt(lam), vec)   # gamma^-1/2
        e = np.zeros((n, 3, 4))
        e[:, :, 1:] = np.swapaxes(esp, 1, 2)                # e[:, i] = column i
        e[:, :, 0] = np.einsum("nj,nij->ni", c, e[:, :, 1:])
        return u, e, g

    def observer_frame(self, origins):
        """The camera observer at ``origins`` in the scene's (physical) coordinates:
        ``(u, e)``, u (N,4) its 4-velocity, e (N,3,4) its orthonormal spatial frame,
        e[:, i] the image of scene axis i; light seen along the unit scene direction d
        arrives with 4-momentum proportional to u - sum_i d_i e[:, i]."""
        q = np.atleast_2d(np.asarray(origins, float))
        u, e, _ = self._frame_internal(q)
        u[:, 1:] *= -1.0                   # time reversal: (u^t, u^i) -> (u^t, -u^i)
        e[:, :, 0] *= -1.0                 # spatial vectors: (e^t, e^i) -> (-e^t, e^i)
        return u, e

    def rest_frame(self, q):
        """``(u, e)`` as :meth:`observer_frame`, of the observer *at rest* at scene points
        ``q``: the static observer where one exists (g_tt < 0), the ZAMO inside the
        ergosphere (core.render.relativity: the frame of emitters and of mirrors at rest)."""
        q = np.atleast_2d(np.asarray(q, float))
        inside = ~(self.metric(q, physical=False)[:, 0, 0] < 0)
        u, e = np.zeros((len(q), 4)), np.zeros((len(q), 3, 4))
        for rows, kind in ((~inside, "static"), (inside, "zamo")):
            if np.any(rows):
                u[rows], e[rows], _ = self._frame_internal(q[rows], kind)
        u[:, 1:] *= -1.0                   # physical coordinates, as observer_frame
        e[:, :, 0] *= -1.0
        return u, e

    def rest_direction(self, q, p):
        """k / E (N,3) of the received light (k = (-1, -p), :meth:`photon_momentum`) in
        the orthonormal frame of the observer at rest at q (:meth:`rest_frame`):
        components k . e_i over the energy -k . u."""
        q = np.atleast_2d(np.asarray(q, float))
        u, e = self.rest_frame(q)
        k = self.photon_momentum(q, p)
        energy = -np.einsum("ni,ni->n", k, u)
        return np.einsum("ni,nji->nj", k, e) / energy[:, None]

    def observer_energy(self, origins, q, p, observer="rest"):
        """-k . u = u^t (1 - Omega b_z) (N,) at ``origins`` of the observer "rest" (static,
        the ZAMO inside the ergosphere) or "camera" (the field's observer), for the light
        whose traced state is (q, p) elsewhere on the ray (b_z is conserved; E = 1)."""
        o = np.atleast_2d(np.asarray(origins, float))
        bz = -np.cross(np.asarray(q, float) - self.center, np.asarray(p, float)) @ self.axis
        return self._seen(o, bz, observer)

    def _seen(self, o, bz, observer):
        if observer not in (None, "camera", "rest"):
            raise ValueError(f"observer must be None, 'camera' or 'rest', got {observer!r}")
        if observer == "rest":
            ut, om = self.killing_observer(o, zamo=False)
            inside = ~np.isfinite(ut)
            if np.any(inside):
                ut_z, om_z = self.killing_observer(o[inside], zamo=True)
                ut, om = ut.copy(), om.copy()
                ut[inside], om[inside] = ut_z, om_z
        else:
            ut, om = self.killing_observer(o, zamo=self.observer == "zamo")
        with np.errstate(invalid="ignore"):
            return ut * (1.0 - om * bz)

    def momentum(self, origins, directions):
        """Canonical p (E = -p_t = 1) of the ray traced from a camera at ``origins``
        looking along unit scene ``directions`` (see the module docstring: ZAMO or
        static observer, frame gamma^{-1/2}). Origins are grouped, so a camera's
        frame is built once."""
        origins = np.asarray(origins, float)
        d = np.asarray(directions, float)
        uq, inv = np.unique(origins, axis=0, return_inverse=True)
        inv = np.reshape(inv, -1)
        u, e, g = self._frame_internal(uq)
        k = u[inv] + np.einsum("ni,nij->nj", d, e[inv])
        pl = np.einsum("nij,nj->ni", g[inv], k)
        return pl[:, 1:] / (-pl[:, :1])

    def enter(self, q, directions, q0, p0):
        """Keep the angular-momentum vector L = (q0 - c) x p0 of the straight approach
        at the ball's edge (its component along the axis, L_z, is conserved exactly;
        the rest up to the bending outside the ball, O(r_g / influence_radius)); the
        radial part of p from H = 0, inward (as the Schwarzschild field)."""
        if len(q) == 0:
            return self.momentum(q, directions)
        rel = q - self.center
        s = norm(rel)
        rhat = rel / s[:, None]
        ang = np.cross(q0 - self.center, p0)
        phat = unit(np.cross(ang, rhat))
        phat = np.where(np.isfinite(phat), phat, 0.0)
        t = (norm(ang) / s)[:, None] * phat
        _, _, _, f, l = self._arrays(q)
        lr = np.einsum("ij,ij->i", l, rhat)
        u = 1.0 + np.einsum("ij,ij->i", l, t)
        qa = 1.0 - f * lr * lr
        qb = f * lr * u
        qc = np.einsum("ij,ij->i", t, t) - 1.0 - f * u * u
        disc = np.maximum(qb * qb - qa * qc, 0.0)
        radial = (qb - np.sqrt(disc)) / qa
        return radial[:, None] * rhat + t

    def check_observer(self, origins):
        r = self.boyer_lindquist_radius(np.atleast_2d(np.asarray(origins, float)))
        if np.any(r <= self.horizon_radius):
            raise ValueError("camera position is inside the black hole's outer horizon "
                             f"(Boyer-Lindquist r = {float(r.min()):.4g}, r_+ = "
                             f"{self.horizon_radius:.4g} scene units at spin {self.spin:g}); "
                             "an observer must be outside it")
        if self.observer == "static":
            q = np.atleast_2d(np.asarray(origins, float))
            g = self.metric(q)
            if np.any(g[:, 0, 0] >= 0):
                raise ValueError("camera position is inside the ergosphere, where no "
                                 "static observer exists; use observer='zamo'")

    # -- frequency shift -------------------------------------------------------------------
    def killing_observer(self, q, zamo=True):
        """(u^t, Omega) (N,) of the observers u = u^t (d/dt + Omega d/dphi) at scene
        points ``q`` (N,3), in the scene's (physical, spin +a) coordinates: the ZAMO
        (``zamo``: Omega = -g_tphi / g_phiphi, the frame dragging; 0 on the axis) or
        the static observer (Omega = 0, NaN u^t inside the ergosphere, where
        g_tt >= 0). d/dt and d/dphi = axis x (x - c) are the Killing vectors, the same
        as Boyer-Lindquist's, so these are the textbook u^t = 1/alpha,
        Omega = 2 M a r / A (ZAMO) and u^t = 1/sqrt(1 - 2 M r / Sigma) (static)."""
        q = np.atleast_2d(np.asarray(q, float))
        g = self.metric(q)
        kv = self._killing_phi(q)
        gtt = g[:, 0, 0]
        gtp = np.einsum("ni,ni->n", g[:, 0, 1:], kv)
        gpp = np.einsum("ni,nij,nj->n", kv, g[:, 1:, 1:], kv)
        om = np.zeros(len(q))
        if zamo:
            on = gpp > 0
            om[on] = -gtp[on] / gpp[on]
        norm2 = gtt + 2.0 * om * gtp + om * om * gpp
        with np.errstate(invalid="ignore", divide="ignore"):
            ut = np.where(norm2 < 0, 1.0 / np.sqrt(np.where(norm2 < 0, -norm2, 1.0)), np.nan)
        return ut, om

    def frequency_shift(self, origins, result, observer=None):
        """g = nu_camera / nu_emitter (N,) per ray of a TraceResult traced from a camera
        at ``origins`` ((3,) or (N,3)), the camera this field's observer (ZAMO by
        default, or static). With the light's conserved E = -k_t = 1 and
        b_z = L_z / E = k_phi = -((x - c) x p) . axis (k = (-1, -p) in the scene's
        coordinates, :meth:`photon_momentum`; read from the ray's last state, where
        ``result.momentum`` is the photon's momentum at the end or hit point), an
        observer u = u^t (d/dt + Omega d/dphi) measures -k . u = u^t (1 - Omega b_z):

        * ESCAPED: the emitter is at rest at infinity (-k . u = E = 1):
          g = u^t_o (1 - Omega_o b_z);
        * HIT: the emitter is at rest in the scene, the static observer at the hit,
          g = u^t_o (1 - Omega_o b_z) sqrt(1 - 2 M r_e / Sigma_e); inside the
          ergosphere, where nothing can be at rest, the ZAMO at the hit instead:
          g = u^t_o (1 - Omega_o b_z) / (u^t_e (1 - Omega_e b_z));
        * CAPTURED: 0 (no light reaches the camera); MAX_STEPS, FAILED: 1.

        ``observer``: None or "camera" (the field's observer, as above) or "rest" (the
        observer at rest at ``origins``: static, the ZAMO inside the ergosphere; the
        observer of a mirror's reflected rays, core.render.relativity).

        At spin 0 this is the Schwarzschild field's frequency_shift (static camera,
        g = sqrt(1 - r_g/r_e) / sqrt(1 - r_g/r_o), 1/sqrt(1 - r_g/r_o) for the sky)."""
        pos = np.asarray(result.position, float)
        mom = np.asarray(result.momentum, float)
        n = len(pos)
        o = np.broadcast_to(np.asarray(origins, float), pos.shape)
        status = np.asarray(result.status)
        g = np.ones(n)
        g[status == 3] = 0.0                         # Status.CAPTURED
        esc = status == 2                            # Status.ESCAPED
        hit = status == 1                            # Status.HIT
        use = esc | hit
        if not np.any(use):
            return g
        bz = -np.cross(pos[use] - self.center, mom[use]) @ self.axis
        if observer == "rest":
            seen = self._seen(o[use], bz, observer)
        else:
            if observer not in (None, "camera"):
                raise ValueError(f"observer must be None, 'camera' or 'rest', got "
                                 f"{observer!r}")
            ut_o, om_o = self.killing_observer(o[use], zamo=self.observer == "zamo")
        with np.errstate(invalid="ignore", divide="ignore"):
            if observer != "rest":
                seen = ut_o * (1.0 - om_o * bz)      # -k . u_camera
            emitted = np.ones(len(bz))               # -k . u_emitter (1 at infinity)
            h = hit[use]
            if np.any(h):
                ut_s, _ = self.killing_observer(pos[use][h], zamo=False)
                ut_z, om_z = self.killing_observer(pos[use][h], zamo=True)
                static = np.isfinite(ut_s)
                emitted[h] = np.where(static, ut_s, ut_z * (1.0 - om_z * bz[h]))
            shift = seen / emitted
        g[use] = np.where(np.isfinite(shift), shift, 1.0)
        return g

    # -- termination ----------------------------------------------------------------
    def captured(self, q, p):
        """Inside r_+ (a little, capture="horizon"), or (capture="photon_sphere")
        inside the prograde equatorial photon orbit, the innermost spherical photon
        orbit, moving to smaller r: such a photon has no radial turning point left
        outside the horizon (Boyer-Lindquist r, dr/dlambda from r^2 (x.v) + a^2 Z v_Z)."""
        rel, r, _, _, _ = self._arrays(q)
        inside = r < self._capture_radius
        if self.capture == "horizon":
            return inside
        v = self.velocity(q, p) @ self._rot.T
        drdl = r * r * np.einsum("ij,ij->i", rel, v) + self.a * self.a * rel[:, 2] * v[:, 2]
        return ((r < self.photon_sphere_radius) & (drdl < 0)) | inside

    def asymptotic_direction(self, q, p):
        """Direction at infinity from the exact Schwarzschild orbit integral of the
        monopole (M) with r the Boyer-Lindquist radius and b = |(x - c) x p|: exact at
        a = 0; the spin's share of the bending beyond the influence radius R is left
        out: for chi = 0.9 camera rays 3.2e-4 rad at R = 40 r_g and 2.9e-5 at the default
        R = 120 r_g against R = 400 r_g (1.3e-3 at 20 r_g), falling as 1/R^2
        (tests/test_kerr.py, the far-field test)."""
        rel = q - self.center
        v = self.velocity(q, p)
        r = self.boyer_lindquist_radius(q)
        b = norm(np.cross(rel, p))
        return asymptote(rel, v, r, b, self.r_g)

    # -- conserved quantities (tests, frequency shifts) --------------------------------
    def photon_momentum(self, q, p):
        """Covariant 4-momentum k_m (N,4) of the light the camera sees, at a tracer
        state (q, p), in the scene's (physical) coordinates: (-1, -p) (E = 1)."""
        p = np.asarray(p, float)
        return np.concatenate([np.full((len(p), 1), -1.0), -p], axis=1)

    def constants(self, q, p):
        """(E, L_z, Q) of the light the camera sees, at tracer states (q, p): energy
        E = -k_t = 1, angular momentum about the spin axis L_z = k_phi, Carter's
        constant Q = k_theta^2 - a^2 E^2 cos^2(theta) + L_z^2 cot^2(theta) with
        k_theta = cot(theta) (x k_x + y k_y) - r sin(theta) k_z (hole frame,
        cos(theta) = z / r)."""
        q = np.asarray(q, float)
        k = -(np.asarray(p, float) @ self._rot.T)
        rel, r, _, _, _ = self._arrays(q)
        x, y, z = rel.T
        lz = x * k[:, 1] - y * k[:, 0]
        ct = z / r
        st = np.sqrt(np.maximum(1.0 - ct * ct, 0.0))
        cot = ct / st
        kth = cot * (x * k[:, 0] + y * k[:, 1]) - r * st * k[:, 2]
        qc = kth * kth - self.a ** 2 * ct * ct + lz * lz * cot * cot
        return np.ones(len(q)), lz, qc

    def canonical_momentum(self, q, xi, eta, theta_sign=1.0, radial_sign=-1.0):
        """Tracer momenta p at scene points ``q`` of the light with constants
        L_z / E = ``xi`` and Q / E^2 = ``eta`` (E = 1, as the camera sees it); the traced
        ray moves with sign(d theta / d lambda) = ``theta_sign`` and sign(dr/dlambda) =
        ``radial_sign``. NaN where Theta(theta) < 0 (no such light there)."""
        q = np.atleast_2d(np.asarray(q, float))
        n = len(q)
        xi = np.broadcast_to(np.asarray(xi, float), (n,))
        eta = np.broadcast_to(np.asarray(eta, float), (n,))
        ts = np.broadcast_to(np.asarray(theta_sign, float), (n,))
        rs = np.broadcast_to(np.asarray(radial_sign, float), (n,))
        rel, r, _, f, l = self._arrays(q)
        x, y, z = rel.T
        ct = z / r
        st = np.sqrt(1.0 - ct * ct)
        cot = ct / st
        with np.errstate(invalid="ignore"):
            theta_pot = eta + self.a ** 2 * ct * ct - xi * xi * cot * cot
            # at a theta turning point round-off may leave Theta a hair below zero
            tiny = 1e-12 * (np.abs(eta) + self.a ** 2 + xi * xi * cot * cot)
            theta_pot = np.where((theta_pot < 0) & (theta_pot > -tiny), 0.0, theta_pot)
            pth = ts * np.sqrt(theta_pot)          # the traced ray's p_theta (= -k_theta)
        zero = np.zeros(n)
        phi = np.stack([-y, x, zero], axis=1)                 # hole frame
        th = np.stack([cot * x, cot * y, -r * st], axis=1)
        m = np.cross(phi, th)
        a11 = np.einsum("ij,ij->i", phi, phi)
        a12 = np.einsum("ij,ij->i", phi, th)
        a22 = np.einsum("ij,ij->i", th, th)
        b1, b2 = -xi, pth                                     # traced L_z = -xi
        det = a11 * a22 - a12 * a12
        c1 = (b1 * a22 - b2 * a12) / det
        c2 = (a11 * b2 - a12 * b1) / det
        p0 = (c1[:, None] * phi + c2[:, None] * th) @ self._rot   # scene components
        m = unit(m @ self._rot)
        u0 = 1.0 + np.einsum("ij,ij->i", l, p0)
        lm = np.einsum("ij,ij->i", l, m)
        qa = 1.0 - f * lm * lm
        qb = np.einsum("ij,ij->i", p0, m) - f * u0 * lm
        qc = np.einsum("ij,ij->i", p0, p0) - 1.0 - f * u0 * u0
        root = np.sqrt(np.maximum(qb * qb - qa * qc, 0.0))
        out = []
        for sgn in (1.0, -1.0):
            s = (-qb + sgn * root) / qa
            out.append(p0 + s[:, None] * m)
        # pick the root whose dr/dlambda has the requested sign
        drdl = []
        for pc in out:
            v = self.velocity(q, pc) @ self._rot.T
            drdl.append(r * r * np.einsum("ij,ij->i", rel, v) + self.a ** 2 * z * v[:, 2])
        first = np.sign(drdl[0]) == np.sign(rs)
        both_ok = np.sign(drdl[0]) == np.sign(drdl[1])
        pick = np.where(both_ok, (drdl[0] * rs) >= (drdl[1] * rs), first)
        return np.where(pick[:, None], out[0], out[1])


def kerr(r_g, spin, center=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0), capture="photon_sphere",
         influence_radius=None, observer="zamo"):
    """A Kerr black hole: Schwarzschild radius ``r_g`` = 2M (scene units), spin
    ``chi`` = a/M in [0, 1) about the unit ``axis`` (Blender: the centre object's local
    Z), centred at ``center``. ``capture``: "photon_sphere" stops rays inside the
    prograde equatorial photon orbit moving inward (they must fall in), "horizon"
    follows them to r_+. ``influence_radius`` (default 120 r_g, 40 r_g at spin 0 as
    Schwarzschild's): the ball outside which rays are straight. ``observer``: the
    camera, "zamo" (default, anywhere outside r_+) or "static" (outside the
    ergosphere). spin = 0 is the Schwarzschild Kerr-Schild field, ray for ray. The
    explicit split9/split4 methods are refused (no exact sub-flows): rk4 is the
    ``preferred_method`` (explicit, with the written-out gradient: 1000 rays/s at
    chi = 0.9 from 15 r_g, max error 1e-5 rad against ninestage4 at a quarter step,
    where the Newton-implicit yoshida4 gives 110 rays/s and 1.4e-4 rad); yoshida4 and
    ninestage4 stay for very long (orbiting) rays."""
    return Kerr(r_g, spin, center=center, axis=axis, influence_radius=influence_radius,
                capture=capture, observer=observer)
