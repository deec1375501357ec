"""Non-rotating black holes: Schwarzschild in two coordinate forms.

Spacetime coordinates and scene space (the conventions the docs repeat):

* Kerr-Schild form: scene x, y, z are Kerr-Schild Cartesian coordinates centred on
  the hole; ``|x - c|`` is the areal radius r; the horizon is the sphere r = r_g.
* Isotropic form: scene x, y, z are isotropic coordinates; the horizon is the sphere
  rho = r_g/4, the photon sphere rho = (2 + sqrt 3) r_g / 4; angles at the camera are
  exactly the scene's angles (the space is conformally flat).

Both share the exact asymptotics (the orbit integral :func:`swept_angle`) and the
capture rules; :func:`horizon_radius` and :func:`photon_sphere_radius` give the scene
radii of each form without building a field.
"""
from __future__ import annotations

import math

import numpy as np

from .. import regions
from ..dual import variables
from ..dual import gradient as dual_gradient
from .base import Field, check_number, check_vector, hole_deviation, norm, unit

# Gauss-Legendre nodes on [0, 1] for the exact Schwarzschild tails (smooth integrands).
_GL_X, _GL_W = np.polynomial.legendre.leggauss(48)
_GL_X = 0.5 * (_GL_X + 1.0)
_GL_W = 0.5 * _GL_W

#: the automatic max steps never exceed the tracer's limit (a huge influence radius)
MAX_DEFAULT_STEPS = 10_000_000

#: coordinate forms and what a scene radius means in each
FORMS = ("kerr_schild", "isotropic")


def horizon_radius(r_g: float, form: str) -> float:
    """Scene-space radius of the horizon: r_g (Kerr-Schild, areal) or r_g/4 (isotropic)."""
    _check_form(form)
    return float(r_g) if form == "kerr_schild" else 0.25 * float(r_g)


def photon_sphere_radius(r_g: float, form: str) -> float:
    """Scene-space radius of the photon sphere r = 1.5 r_g in each form."""
    _check_form(form)
    return 1.5 * float(r_g) if form == "kerr_schild" else (2.0 + math.sqrt(3.0)) / 4.0 * float(r_g)


def _check_observer_kind(observer):
    if observer not in (None, "camera", "rest"):
        raise ValueError(f"observer must be None, 'camera' or 'rest', got {observer!r}")


def _check_form(form):
    if form not in FORMS:
        raise ValueError(f"form must be 'kerr_schild' or 'isotropic', got {form!r}")


class _Schwarzschild(Field):
    """Shared parts of both coordinate forms (exact asymptotics, capture)."""

    def __init__(self, r_g, center, influence_radius, capture):
        self.r_g = check_number("r_g", r_g, low=0.0)
        self.center = check_vector("center", center)
        if influence_radius is None:
            influence_radius = 40.0 * self.r_g
        self.influence_radius = check_number("influence_radius", influence_radius, low=0.0)
        if self.r_g > 0 and self.influence_radius < 3.0 * self.r_g:
            raise ValueError(f"influence_radius must be >= 3 r_g = {3 * self.r_g}, "
                             f"got {self.influence_radius}")
        if capture not in ("photon_sphere", "horizon"):
            raise ValueError(f"capture must be 'photon_sphere' or 'horizon', got {capture!r}")
        self.capture = capture
        self.region = (regions.Ball(self.center, self.influence_radius) if self.r_g > 0
                       else regions.Nowhere())
        self.b_c = 1.5 * math.sqrt(3.0) * self.r_g

    def path_deviation(self, a, b):
        """Weak-field bound (:func:`core.fields.base.hole_deviation`)."""
        return hole_deviation(a, b, self.center, self.r_g)

    # areal radius of scene points (overridden by the isotropic form)
    def areal_radius(self, rel):
        return norm(rel)

    def frequency_shift(self, origins, result, observer=None):
        """g = nu_observed / nu_emitted per ray, for a static camera at ``origins``
        and emitters at rest in the scene (static): light from infinity (ESCAPED) is
        blueshifted by 1/sqrt(1 - r_g/r_o), light from a surface at areal radius r_e by
        sqrt(1 - r_g/r_e)/sqrt(1 - r_g/r_o) (p_t is conserved; references.md). 1 for
        rays that did not reach an emitter (captured, failed). ``observer``: None,
        "camera" or "rest", all the static observer here (the Kerr field tells them
        apart)."""
        _check_observer_kind(observer)
        o = np.broadcast_to(np.asarray(origins, float), np.shape(result.position))
        n = len(o)
        if self.r_g == 0:
            return np.ones(n)
        lapse_o = np.sqrt(np.clip(1.0 - self.r_g / self.areal_radius(o - self.center), 0, None))
        g = np.ones(n)
        esc = result.status == 2              # Status.ESCAPED
        hit = result.status == 1              # Status.HIT
        with np.errstate(divide="ignore", invalid="ignore"):
            g[esc] = 1.0 / lapse_o[esc]
            r_e = self.areal_radius(np.asarray(result.position, float)[hit] - self.center)
            g[hit] = np.sqrt(np.clip(1.0 - self.r_g / r_e, 0, None)) / lapse_o[hit]
        return np.where(np.isfinite(g), g, 1.0)

    def observer_energy(self, origins, q, p, observer="rest"):
        """-k . u = 1/sqrt(1 - r_g/r_o) (N,) of the static observer at ``origins`` (E = 1:
        p_t is conserved; the same expression as the disk's camera term)."""
        _check_observer_kind(observer)
        o = np.atleast_2d(np.asarray(origins, float))
        if self.r_g == 0:
            return np.ones(len(o))
        r_o = self.areal_radius(o - self.center)
        return 1.0 / np.sqrt(1.0 - self.r_g / r_o)

    def impact_parameter(self, q, p):
        """b = L/E for light (E = 1 in both forms' normalisation)."""
        rel = q - self.center
        return norm(np.cross(rel, p))

    def captured(self, q, p):
        """Inside the horizon, or (capture="photon_sphere") inside the photon sphere
        moving inward: such a photon must reach the horizon. Radii in scene units."""
        if self.r_g == 0:
            return np.zeros(len(q), bool)
        rel = q - self.center
        s = norm(rel)
        inside = s < self.horizon_radius * (1.0 + self._horizon_margin)
        if self.capture == "horizon":
            return inside
        inward = np.einsum("ij,ij->i", rel, self.velocity(q, p)) < 0
        return ((s < self.photon_sphere_radius) & inward) | inside

    _horizon_margin = 0.0

    def enter(self, q, directions, q0, p0):
        """Keep E = 1 and the angular momentum L = (q0 - c) x p0 of the straight approach
        (the camera's photon) at the ball's edge: the impact parameter b = |L| is exact,
        only the bending outside the ball is left out. The radial part of p follows
        from H = 0, pointing inward."""
        if self.r_g == 0 or len(q) == 0:
            return self.momentum(q, directions)
        rel = q - self.center
        s = norm(rel)
        rhat = rel / s[:, None]
        ang = np.cross(q0 - self.center, p0)        # conserved: the camera's photon's L
        lmag = norm(ang)
        phat = np.cross(ang, rhat)
        pn = norm(phat)
        phat = np.where(pn[:, None] > 0, phat / np.where(pn > 0, pn, 1.0)[:, None], 0.0)
        c = lmag / s                                 # tangential component of p
        a = self._inward_radial_momentum(s, c)
        return a[:, None] * rhat + c[:, None] * phat

    def asymptotic_direction(self, q, p):
        """Exact direction at infinity for rays outside the region (no periapsis
        inside the region ahead of them), from the orbit integral of Schwarzschild."""
        rel = q - self.center
        v = self.velocity(q, p)
        if self.r_g == 0:
            return unit(v)
        r = self.areal_radius(rel)
        b = self.impact_parameter(q, p)
        return asymptote(rel, v, r, b, self.r_g)

    def check_observer(self, origins):
        if self.r_g == 0:
            return
        s = norm(np.atleast_2d(origins) - self.center)
        if np.any(s <= self.horizon_radius):
            raise ValueError("camera position is inside the black hole's horizon "
                             f"({float(s.min()):.4g} from the centre, horizon at "
                             f"{self.horizon_radius:.4g} scene units in the {self.form} form); "
                             "a static observer must be outside it")


def swept_angle(u, b, r_g, outgoing):
    """Polar angle a Schwarzschild light ray sweeps from u = 1/r to infinity.

    ``outgoing`` rays go straight out; ingoing ones pass their periapsis first
    (they must have b > b_c). Integrals of dphi/du = 1/sqrt(1/b^2 - u^2 + r_g u^3)
    by Gauss-Legendre after substitutions that make the integrands smooth.
    """
    u = np.asarray(u, float)
    b = np.asarray(b, float)
    beta = b * u
    out = np.zeros_like(u)
    direct = outgoing & (beta < 0.9)
    if np.any(direct):
        bd, gd = beta[direct], r_g * u[direct] * beta[direct] ** 2
        s = _GL_X[:, None]
        f = 1.0 / np.sqrt(1.0 - bd ** 2 * s ** 2 + gd * s ** 3)
        out[direct] = bd * (_GL_W @ f)
    rest = ~direct
    if np.any(rest):
        br, ur = b[rest], u[rest]
        # turning point u0 = 1/r0, r0 the largest root of r^3 - b^2 r + r_g b^2 = 0
        arg = np.clip(-1.5 * math.sqrt(3.0) * r_g / br, -1.0, 1.0)
        r0 = 2.0 * br / math.sqrt(3.0) * np.cos(np.arccos(arg) / 3.0)
        u0 = 1.0 / r0
        t1 = np.sqrt(np.clip(1.0 - ur / u0, 0.0, 1.0))

        def integral(lo, hi):
            # int_lo^hi 2 sqrt(u0/G) dt with u = u0 (1 - t^2), W = u0 t^2 G (exact factor)
            t = lo + (hi - lo) * _GL_X[:, None]
            uu = u0 * (1.0 - t * t)
            g = (uu + u0) - r_g * (uu * uu + uu * u0 + u0 * u0)
            return (hi - lo) * (_GL_W @ (2.0 * np.sqrt(u0 / g)))

        og = outgoing[rest]
        res = np.where(og, integral(t1, 1.0), integral(0.0, 1.0) + integral(0.0, t1))
        out[rest] = res
    return out


def asymptote(rel, v, r, b, r_g):
    """Unit direction at infinity of rays at ``rel`` (from the hole) moving along ``v``."""
    rhat = unit(rel)
    vr = np.einsum("ij,ij->i", v, rhat)
    tang = v - vr[:, None] * rhat
    tn = norm(tang)
    phat = np.where(tn[:, None] > 0, tang / np.where(tn > 0, tn, 1.0)[:, None], 0.0)
    outgoing = vr >= 0
    phi = swept_angle(1.0 / r, b, r_g, outgoing)
    return np.cos(phi)[:, None] * rhat + np.sin(phi)[:, None] * phat


class KerrSchild(_Schwarzschild):
    """Schwarzschild in ingoing Kerr-Schild Cartesian coordinates (the paper's eq. 16
    with the sign of the cross term that goes with future-directed photons, p_t = -1).

    H = -1/2 (1 + r_g/r) p_t^2 + 1/2 sum (delta_ij - r_g x_i x_j / r^3) p_i p_j
        + (r_g / r^2) p_t (x.p)
    Non-separable: implicit symplectic steps. Regular at the horizon: rays cross it.
    The spatial path of the photon emitted from the camera along a direction is the
    path of the photon that arrives from that direction (the metric is static), so
    rays are traced forward from the camera.
    """

    name = "schwarzschild_kerr_schild"
    separable = False
    preferred_method = "split9"     # explicit, no Newton (docs/accuracy.md)
    _horizon_margin = -0.05  # with capture="horizon", stop a little inside r_g

    def __init__(self, r_g, center=(0, 0, 0), influence_radius=None, capture="photon_sphere"):
        super().__init__(r_g, center, influence_radius, capture)
        self.form = "kerr_schild"
        self.horizon_radius = horizon_radius(self.r_g, self.form)
        self.photon_sphere_radius = photon_sphere_radius(self.r_g, self.form)
        self.p_t = -1.0
        self.default_step = 0.02 * self.r_g if self.r_g > 0 else 0.05
        self.default_max_steps = int(min(6 * self.influence_radius / self.default_step + 2000,
                                         MAX_DEFAULT_STEPS)) if self.r_g > 0 else 10
        # nine stages take steps 5x longer for the same deflection error; the explicit
        # exact-sub-flow methods (core.paths.integrators.SPLIT9 / SPLIT4, re-timed by r/r_g):
        # split9 at 0.03 r_g gives 2.6e-8 rad, split4 at 0.01 r_g 1.1e-8 (docs/accuracy.md)
        self.step_scale = {"ninestage4": 5.0, "split9": 1.5, "split4": 0.5}

    def hamiltonian(self, q, p):
        """Poincare-transformed K = g(r) H with g = r^3 / (r_g (r + r_g)^2): fixed
        steps in the new time are steps of 0.54 at the photon sphere, 0.25 at the
        horizon and growing like r/r_g far out, and the flow stays symplectic
        (Hairer-Lubich-Wanner VIII.2). K = 0 where H = 0."""
        h, r = self._h_and_r(q, p)
        if self.r_g == 0:
            return h
        s = r + self.r_g
        return (r * r * r / (self.r_g * s * s)) * h

    def physical(self, q, p):
        return self._h_and_r(tuple(q.T), tuple(p.T))[0]

    # -- explicit symplectic steps without Newton (core.paths.integrators kind "split") --
    def split_hamiltonian(self, q, p):
        """K_s = (r / r_g) H, the re-timing under which H splits into two parts with
        closed-form flows (:meth:`exact_flows`); dual-aware like :meth:`hamiltonian`.
        K_s = 0 where H = 0: the same rays, with path per unit of the new time r/r_g
        (1.5 at the photon sphere, 1 at the horizon)."""
        h, r = self._h_and_r(q, p)
        return (r / self.r_g) * h if self.r_g > 0 else h

    def exact_flows(self):
        """(outer, inner): the exact flows of K_s = K_radial + K_angular, each
        ``flow(q, p, t) -> (q, p)`` on (N, 3) arrays.

        With p_r = rhat.p, L = |x x p|, r_g u = p_r t/2 and p_t = -1,
        (r/r_g) H = [p_r^2 (r - r_g)/(2 r_g) + p_t p_r - p_t^2/2]          (radial)
                  + [L^2 / (2 r r_g) - r p_t^2 / (2 r_g)]                  (angular)
        Both conserve the vector L (functions of r, p_r and L^2 only). Radial: rhat is
        fixed, p_r(t) = p_r / D, r(t) = r_g + D^2 (r - r_g) + p_t t D with
        D = 1 + p_r t / (2 r_g), the tangential momentum scales as r / r(t). Angular:
        r is fixed, rhat and p turn about L by L t / (r r_g) and p_r grows by
        t (L^2 / r^2 + p_t^2) / (2 r_g). A radial flow through D <= 0 or r <= 0 (only
        for negative sub-steps of outgoing rays within ~|t| of the horizon) is NaN:
        the step fails (a value, like a Newton failure)."""
        if self.r_g == 0:
            return (lambda q, p, t: (q, p)), (lambda q, p, t: (q + t * p, p))
        return self._radial_flow, self._angular_flow

    def _polar(self, q, p):
        rel = q - self.center
        r = np.sqrt(np.einsum("ij,ij->i", rel, rel))
        rhat = rel / r[:, None]
        pr = np.einsum("ij,ij->i", rhat, p)
        return r, rhat, pr, p - pr[:, None] * rhat

    def _radial_flow(self, q, p, t):
        r, rhat, pr, perp = self._polar(q, p)
        rg = self.r_g
        d = 1.0 + pr * (0.5 * t / rg)
        r1 = rg + d * d * (r - rg) + (self.p_t * t) * d
        r1 = np.where((d > 0) & (r1 > 0), r1, np.nan)
        return (self.center + r1[:, None] * rhat,
                (pr / d)[:, None] * rhat + (r / r1)[:, None] * perp)

    def _angular_flow(self, q, p, t):
        r, rhat, pr, perp = self._polar(q, p)
        rg = self.r_g
        pn = np.sqrt(np.einsum("ij,ij->i", perp, perp))      # = L / r
        e = perp / np.where(pn > 0, pn, 1.0)[:, None]
        theta = pn * (t / rg)                                  # L t / (r r_g)
        pr1 = pr + (0.5 * t / rg) * (pn * pn + self.p_t * self.p_t)
        c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
        rhat1 = c * rhat + s * e
        e1 = c * e - s * rhat
        return self.center + r[:, None] * rhat1, pr1[:, None] * rhat1 + pn[:, None] * e1

    def _h_and_r(self, q, p):
        x = q[0] - self.center[0]
        y = q[1] - self.center[1]
        z = q[2] - self.center[2]
        r2 = x * x + y * y + z * z
        r = np.sqrt(r2)
        eps = self.r_g / r
        xp = x * p[0] + y * p[1] + z * p[2]
        pp = p[0] * p[0] + p[1] * p[1] + p[2] * p[2]
        pt = self.p_t
        h = (-0.5 * (1.0 + eps) * pt * pt
             + 0.5 * (pp - eps * xp * xp / r2)
             + eps * pt * xp / r)
        return h, r

    def momentum(self, origins, directions):
        """p_i of a photon a static observer at ``origins`` sees moving along
        ``directions`` (unit), normalised to E = -p_t = 1.

        Frame: tangential unit vectors are Euclidean ones; the radial unit vector is
        e_r = (eps/sqrt(1-eps), sqrt(1-eps) rhat) (orthogonal to the observer's
        4-velocity). k = E_loc (u + n), E_loc = 1/sqrt(1-eps); p = g k.
        """
        origins = np.asarray(origins, float)
        d = np.asarray(directions, float)
        if self.r_g == 0:
            return d.copy()
        r, rhat, dr, dt = self._polar(origins, d)
        eps = self.r_g / r
        s = np.sqrt(1.0 - eps)
        e_loc = 1.0 / s
        # contravariant k: time part and spatial part
        kt = e_loc * (1.0 / s + dr * eps / s)
        kx = (e_loc * dr * s)[:, None] * rhat + e_loc[:, None] * dt
        # lower with g_mn = eta_mn + eps l_m l_n, l = (1, rhat)
        lk = kt + np.einsum("ij,ij->i", rhat, kx)
        return kx + (eps * lk)[:, None] * rhat

    def rest_direction(self, q, p):
        """k / E of the received light in the static frame at q (unit, (N,3)): the traced
        photon's local direction is m = sqrt(1 - eps) p_perp + (-eps + (1 - eps) p_r) rhat
        (k . e_i / E_loc with the frame of :meth:`momentum`, E = 1), the received light
        goes the other way, -m (normalised: core.trace's p is a hair off the shell)."""
        q = np.asarray(q, float)
        p = np.asarray(p, float)
        if self.r_g == 0:
            return -unit(p)
        r, rhat, pr, perp = self._polar(q, p)
        eps = self.r_g / r
        m = np.sqrt(1.0 - eps)[:, None] * perp + (-eps + (1.0 - eps) * pr)[:, None] * rhat
        return -unit(m)

    def _inward_radial_momentum(self, r, c):
        # H = 0 with p = a rhat + c phat: (1 - e) a^2 - 2 e a + c^2 - (1 + e) = 0
        e = self.r_g / r
        disc = np.maximum(e * e - (1.0 - e) * (c * c - 1.0 - e), 0.0)
        return (e - np.sqrt(disc)) / (1.0 - e)

    def velocity(self, q, p):
        """dx/dlambda = dH/dp in the untransformed affine parameter (a direction)."""
        r, rhat, rp, _perp = self._polar(q, p)
        eps = self.r_g / r
        return p - (eps * rp)[:, None] * rhat + (eps * self.p_t)[:, None] * rhat


class Isotropic(_Schwarzschild):
    """Schwarzschild in isotropic coordinates: light moves as in a medium with
    n(rho) = (1 + M/2rho)^3 / (1 - M/2rho), M = r_g/2.

    Integrated in a re-timed separable form K = f(|p|) - f(n), f(x) = ln(1 - 1/x):
    K = 0 exactly on the light shell |p| = n, so the rays are those of
    H = (|p|^2 - n^2)/2, but the path advances f'(n) = 1/(n^2 - n) per unit of the new
    time: 0.2 at the photon sphere, growing like rho/r_g far out (a Sundman-type
    transformation that keeps the splitting explicit and symplectic; compare the
    logarithmic Hamiltonian of Mikkola & Tanikawa 1999 and Preto & Tremaine 1999).
    """

    name = "schwarzschild_isotropic"
    separable = True
    preferred_method = "ninestage4"  # 15x smaller error than yoshida4 in 0.6x the time

    def __init__(self, r_g, center=(0, 0, 0), influence_radius=None, capture="photon_sphere"):
        super().__init__(r_g, center, influence_radius, capture)
        self.form = "isotropic"
        self.M = 0.5 * self.r_g
        self.horizon_radius = horizon_radius(self.r_g, self.form)
        self.photon_sphere_radius = photon_sphere_radius(self.r_g, self.form)
        # re-timed steps are 0.2 of this at the photon sphere; this keeps the deflection
        # error <= 1e-6 rad down to b = 1.005 b_c with yoshida4 (tests, docs/accuracy.md)
        self.default_step = 0.018 * self.r_g if self.r_g > 0 else 0.05
        self.default_max_steps = int(min(6 * self.influence_radius / self.default_step + 2000,
                                         MAX_DEFAULT_STEPS)) if self.r_g > 0 else 10
        # nine stages at 0.05 r_g: 15x smaller error than yoshida4 at 0.018 r_g in 0.6x
        # the time (docs/accuracy.md)
        self.step_scale = {"ninestage4": 0.05 / 0.018}
        self._horizon_margin = 0.05

    def index(self, x, y, z):
        return self.index_of_rho(np.sqrt(x * x + y * y + z * z))

    def index_of_rho(self, rho):
        a = self.M / (2.0 * rho)
        b = 1.0 + a
        return b * b * b / (1.0 - a)

    def grad_q(self, q, p):
        """The potential is radial: differentiate V(rho) with one partial and apply
        dV/dq = V'(rho) q/rho (a third of the dual work of three partials)."""
        rel = q - self.center
        rho = norm(rel)
        (r,) = variables(rho)
        v = -self._timing(self.index_of_rho(r))
        return (dual_gradient(v, len(q), 1)[:, 0] / rho)[:, None] * rel

    @staticmethod
    def _timing(x):
        return np.log(1.0 - 1.0 / x)

    def kinetic(self, p):
        return self._timing(np.sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2]))

    def potential(self, q):
        return -self._timing(self.index(q[0] - self.center[0], q[1] - self.center[1],
                                        q[2] - self.center[2]))

    def grad_p(self, q, p):
        """dK/dp = p / (|p|^2 (|p| - 1)), written out (the kinetic part is fixed)."""
        if self.r_g == 0:  # flat: nothing is integrated, rays move along p
            return p
        a = np.sqrt(np.einsum("ij,ij->i", p, p))
        return p / (a * a * (a - 1.0))[:, None]

    def physical(self, q, p):
        """H = (|p|^2 - n^2) / 2, the optical Hamiltonian before re-timing."""
        rel = q - self.center
        n = self.index(rel[:, 0], rel[:, 1], rel[:, 2])
        return 0.5 * (np.einsum("ij,ij->i", p, p) - n * n)

    def areal_radius(self, rel):
        rho = norm(rel)
        return rho * (1.0 + self.M / (2.0 * rho)) ** 2

    def _inward_radial_momentum(self, rho, c):
        # on the light shell |p| = n
        n = self.index_of_rho(rho)
        return -np.sqrt(np.maximum(n * n - c * c, 0.0))

    def momentum(self, origins, directions):
        o = np.asarray(origins, float) - self.center
        n = self.index(o[:, 0], o[:, 1], o[:, 2]) if self.r_g > 0 else 1.0
        return np.asarray(directions, float) * np.reshape(n, (-1, 1))

    def rest_direction(self, q, p):
        """k / E of the received light in the static frame at q: the space is
        conformally flat, local angles are coordinate angles, so -p / |p| ((N,3))."""
        return -unit(np.asarray(p, float))

    def impact_parameter(self, q, p):
        # L = |rho x p| is conserved and |p| -> 1 at infinity on the shell.
        return norm(np.cross(q - self.center, p))


def schwarzschild(r_g, form="kerr_schild", center=(0.0, 0.0, 0.0), influence_radius=None,
                  capture="photon_sphere"):
    """A non-rotating black hole of Schwarzschild radius ``r_g`` (scene units).

    ``form``: "kerr_schild" (non-separable, implicit steps; scene radius = areal
    radius) or "isotropic" (separable, explicit; scene = isotropic coordinates).
    ``influence_radius`` (default 40 r_g): outside it rays are straight for the scene,
    while escaping rays still get the exact asymptotic direction.
    ``capture``: "photon_sphere" stops rays inside r = 1.5 r_g moving inward (they
    must fall in), "horizon" follows them to the horizon.
    """
    _check_form(form)
    cls = KerrSchild if form == "kerr_schild" else Isotropic
    return cls(r_g, center, influence_radius, capture)
