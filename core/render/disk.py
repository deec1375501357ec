"""A geometrically thin, optically thick accretion disk (issue 12, item 3).

The physics core of the disk: where it is (an annulus in the plane through the hole's
centre orthogonal to ``axis``), how hot it is (the relativistic Novikov-Thorne / Page-
Thorne flux profile), how its light is shifted on the way to the camera (gas on circular
geodesic orbits, a static or ZAMO camera) and what colour that light has (a blackbody
seen through the shift). Numpy only; every function is vectorised over rays.

Units and conventions (docs/physics.md, "Accretion disk (issue 12)"):

* Scene units as the fields: ``r_g`` = 2M is the Schwarzschild radius, ``M = r_g / 2``.
  Radii of the disk (``inner``, ``outer``, ``temperature(r)``, ``emission(r, ...)``) are
  **areal** radii (Schwarzschild) / Boyer-Lindquist radii (Kerr), not scene distances:
  the scene distance of a disk point at radius r is r in the Kerr-Schild form at spin 0,
  sqrt(r^2 + a^2) in the Kerr-Schild form of Kerr (equatorial plane), and the isotropic
  rho(r) = (r - M + sqrt(r^2 - 2 M r)) / 2 in the isotropic form
  (:meth:`AccretionDisk.scene_radius`, :meth:`AccretionDisk.areal_radius`).
* Sense of rotation: the hole spins counter-clockwise (right-handed) about ``axis``;
  ``prograde=True`` gas orbits the same way, ``prograde=False`` clockwise. At spin 0 the
  flag only picks the sense of the gas.
* Frequency shift g = nu_observed / nu_emitted; the emitted light is a blackbody, and a
  blackbody of temperature T seen through g is a blackbody of temperature g T.

References: Bardeen, Press & Teukolsky 1972 (ApJ 178, 347: ISCO, circular orbits);
Novikov & Thorne 1973; Page & Thorne 1974 (ApJ 191, 499: the flux); the closed form of
the Page-Thorne integral in x = sqrt(r/M) as in Page & Thorne eq. (15n) / Krolik 1999
(Active Galactic Nuclei, eq. 7.4x) and Zhang, Cui & Chen 1997; here it is tested
against a direct quadrature of the Page-Thorne integral (reference/disk.py).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..paths.fields.base import check_number, check_vector
from ..paths.fields.kerr import Kerr, axis_frame, photon_orbit_radius
from ..paths.fields.schwarzschild import FORMS, Isotropic, KerrSchild
from ..paths.intersect import Hits
from .shading import CHANNEL_NM

__all__ = ["isco_radius", "photon_orbit_radius", "AccretionDisk", "page_thorne_flux",
           "planck", "CHANNEL_HZ", "LUMINANCE", "keplerian_omega", "circular_ut"]

# SI constants (CODATA exact values for h, c, k)
_H = 6.62607015e-34
_C = 299792458.0
_K = 1.380649e-23

#: channel frequencies (Hz) of core.render.shading.CHANNEL_NM (R, G, B)
CHANNEL_HZ = tuple(_C / (nm * 1e-9) for nm in CHANNEL_NM)
#: Rec. 709 / sRGB luminance weights of linear R, G, B (the exposure convention)
LUMINANCE = (0.2126, 0.7152, 0.0722)


# ------------------------------------------------------------------- orbits

def _spin(spin):
    try:
        chi = float(spin)
    except (TypeError, ValueError):
        raise ValueError(f"spin must be a number in [0, 1) (a/M), got {spin!r}") from None
    if not (math.isfinite(chi) and 0.0 <= chi < 1.0):
        raise ValueError(f"spin must be in [0, 1) (a/M), got {spin!r}")
    return chi


def isco_radius(r_g, spin=0.0, prograde=True) -> float:
    """Boyer-Lindquist (areal at spin 0) radius of the innermost stable circular orbit in
    scene units (Bardeen, Press & Teukolsky 1972): with chi = a/M,
    Z1 = 1 + (1 - chi^2)^(1/3) ((1 + chi)^(1/3) + (1 - chi)^(1/3)),
    Z2 = sqrt(3 chi^2 + Z1^2), r = M (3 + Z2 -/+ sqrt((3 - Z1)(3 + Z1 + 2 Z2))), minus
    for prograde orbits. 6M = 3 r_g at chi = 0; -> M prograde and 9M retrograde as
    chi -> 1."""
    r_g = check_number("r_g", r_g, low=0.0, low_open=True)
    chi = _spin(spin)
    m = 0.5 * r_g
    z1 = 1.0 + (1.0 - chi * chi) ** (1.0 / 3.0) * ((1.0 + chi) ** (1.0 / 3.0)
                                                  + (1.0 - chi) ** (1.0 / 3.0))
    z2 = math.sqrt(3.0 * chi * chi + z1 * z1)
    root = math.sqrt(max((3.0 - z1) * (3.0 + z1 + 2.0 * z2), 0.0))
    return m * (3.0 + z2 - root) if prograde else m * (3.0 + z2 + root)


def keplerian_omega(r, m, a_signed):
    """|Omega| = sqrt(M) / (r^1.5 + a_s sqrt(M)) of circular equatorial geodesics at
    Boyer-Lindquist r (Bardeen et al. 1972), a_s = +a prograde, -a retrograde; the gas
    turns with the hole (prograde) or against it: Omega about the spin axis is
    +|Omega| prograde, -|Omega| retrograde (:meth:`AccretionDisk.omega`)."""
    r = np.asarray(r, float)
    return math.sqrt(m) / (r ** 1.5 + a_signed * math.sqrt(m))


def circular_ut(r, m, a_signed):
    """u^t of circular equatorial geodesics (Bardeen et al. 1972):
    (r^1.5 + a_s sqrt(M)) / (r^0.75 sqrt(r^1.5 - 3 M sqrt(r) + 2 a_s sqrt(M))),
    a_s = +a prograde, -a retrograde; 1/sqrt(1 - 3M/r) at a = 0."""
    r = np.asarray(r, float)
    sm = math.sqrt(m)
    with np.errstate(invalid="ignore", divide="ignore"):
        return (r ** 1.5 + a_signed * sm) / (
            r ** 0.75 * np.sqrt(r ** 1.5 - 3.0 * m * np.sqrt(r) + 2.0 * a_signed * sm))


# ------------------------------------------------------------------- the flux

def page_thorne_flux(r, r_g, spin=0.0, prograde=True):
    """Novikov-Thorne flux F(r) emitted per unit proper area from each face, in units of
    3 Mdot / (8 pi M^2) (geometric units), at Boyer-Lindquist radii ``r`` (scene units):

        F = 1 / (x^4 (x^3 - 3 x + 2 a)) [x - x0 - (3/2) a ln(x / x0)
              - sum_i 3 (x_i - a)^2 / (x_i prod_{j != i} (x_i - x_j)) ln((x - x_i)/(x0 - x_i))]

    with x = sqrt(r / M), x0 = sqrt(r_isco / M), a = +/- chi (prograde/retrograde) and
    x_i the three roots of x^3 - 3 x + 2 a = 0: x1 = 2 cos((arccos a - pi)/3),
    x2 = 2 cos((arccos a + pi)/3), x3 = -2 cos((arccos a)/3) (Page & Thorne 1974). At
    a = 0 (x1 = sqrt 3, x2 = 0, x3 = -sqrt 3) this is the Schwarzschild closed form

        F = [x - sqrt 6 + (sqrt 3 / 2) ln((x + sqrt 3)(sqrt 6 - sqrt 3)
              / ((x - sqrt 3)(sqrt 6 + sqrt 3)))] / (x^5 (x^2 - 3)).

    Zero at the ISCO (zero torque there), 0 inside it (no disk), -> x^-6 ~ r^-3 far out.
    """
    r_g = check_number("r_g", r_g, low=0.0, low_open=True)
    chi = _spin(spin)
    m = 0.5 * r_g
    a = chi if prograde else -chi
    r = np.asarray(r, float)
    r_in = isco_radius(r_g, chi, prograde)
    x0 = math.sqrt(r_in / m)
    inside = ~(r > r_in)
    x = np.sqrt(np.where(inside, r_in * 1.5, r) / m)
    if a == 0.0:
        s3, s6 = math.sqrt(3.0), math.sqrt(6.0)
        br = x - s6 + 0.5 * s3 * np.log((x + s3) * (s6 - s3) / ((x - s3) * (s6 + s3)))
        f = br / (x ** 5 * (x * x - 3.0))
    else:
        ac = math.acos(a)
        roots = (2.0 * math.cos((ac - math.pi) / 3.0), 2.0 * math.cos((ac + math.pi) / 3.0),
                 -2.0 * math.cos(ac / 3.0))
        br = x - x0 - 1.5 * a * np.log(x / x0)
        for i, xi in enumerate(roots):
            others = [xj for j, xj in enumerate(roots) if j != i]
            coef = 3.0 * (xi - a) ** 2 / (xi * (xi - others[0]) * (xi - others[1]))
            br = br - coef * np.log((x - xi) / (x0 - xi))
        f = br / (x ** 4 * (x ** 3 - 3.0 * x + 2.0 * a))
    return np.where(inside, 0.0, np.maximum(f, 0.0))


def _flux_peak(r_g, chi, prograde):
    """(r_peak, F_peak): the maximum of :func:`page_thorne_flux` (unimodal on
    (r_isco, inf)), by golden-section search in ln r, to 1e-12 relative in r."""
    r_in = isco_radius(r_g, chi, prograde)
    lo, hi = math.log(r_in), math.log(r_in * 20.0)
    inv = (math.sqrt(5.0) - 1.0) / 2.0

    def f(lr):
        return float(page_thorne_flux(np.array([math.exp(lr)]), r_g, chi, prograde)[0])

    c, d = hi - inv * (hi - lo), lo + inv * (hi - lo)
    fc, fd = f(c), f(d)
    while hi - lo > 1e-13:
        if fc > fd:
            hi, d, fd = d, c, fc
            c = hi - inv * (hi - lo)
            fc = f(c)
        else:
            lo, c, fc = c, d, fd
            d = lo + inv * (hi - lo)
            fd = f(d)
    rp = math.exp(0.5 * (lo + hi))
    return rp, f(math.log(rp))


# ------------------------------------------------------------------- blackbody

def planck(nu, temperature):
    """B_nu(nu, T) = 2 h nu^3 / c^2 / (exp(h nu / k T) - 1) in W m^-2 Hz^-1 sr^-1
    (0 where T <= 0); broadcasts ``nu`` (Hz) against ``temperature`` (K)."""
    nu = np.asarray(nu, float)
    t = np.asarray(temperature, float)
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        x = (_H / _K) * nu / t
        out = (2.0 * _H / _C ** 2) * nu ** 3 / np.expm1(x)
    return np.where(t > 0, np.where(np.isfinite(out), out, 0.0), 0.0)


def _luminance(rgb):
    return np.asarray(rgb, float) @ np.asarray(LUMINANCE)


# ------------------------------------------------------------------- the disk

#: the coldest peak temperature (K) whose visible light is a finite number
MIN_PEAK_TEMPERATURE = 100.0


@dataclass(frozen=True)
class DiskLook:
    """The disk's artistic controls, off by default or neutral (not physics):
    ``brightness`` (a multiplier of the emitted radiance, 1 = the exposure of
    :meth:`AccretionDisk.emission`), and ``texture`` in [0, 1): the depth of a
    deterministic log-spiral modulation of the emission (``texture_seed`` picks its
    phases and pitches, ``texture_arms`` its number of bands, see
    :meth:`AccretionDisk.structure`). Checked where the disk is made."""

    brightness: float = 1.0
    texture: float = 0.0
    texture_seed: int = 0
    texture_arms: int = 3


class AccretionDisk:
    """A thin Novikov-Thorne disk around a Schwarzschild or Kerr hole.

    ``r_g``: the hole's Schwarzschild radius 2M (scene units); ``center``: its centre;
    ``axis``: the disk normal and the hole's spin axis (any non-zero 3-vector, normalised;
    in Blender the hole object's local Z); ``inner`` (default the ISCO) and ``outer``:
    areal / Boyer-Lindquist radii of the annulus, ISCO <= inner < outer; ``peak_temperature``
    (K): the maximum of the temperature profile, the artist's control of colour and, with
    ``brightness``, of exposure (the physical profile fixes the *shape* T(r) / T_peak, the
    peak sets the scale; the physical peak is (3 Mdot c^6 F_peak / (8 pi G^2 M^2 sigma))^(1/4),
    which a user can compute for a given mass and accretion rate). ``spin``: chi = a/M in
    [0, 1) (must match a Kerr field's); ``prograde``: gas orbiting with the hole's spin
    (counter-clockwise about ``axis``); ``form``: the scene coordinates of the field the
    disk is traced in ("kerr_schild", Schwarzschild's or Kerr's; "isotropic", spin 0 only).

    ``look``: the artistic controls (a :class:`DiskLook`, neutral by default).
    """

    def __init__(self, r_g, center=(0.0, 0.0, 0.0), axis=(0.0, 0.0, 1.0), inner=None,
                 outer=None, peak_temperature=1.0e4, spin=0.0, prograde=True,
                 form="kerr_schild", look: "DiskLook | None" = None):
        look = DiskLook() if look is None else look
        if not isinstance(look, DiskLook):
            raise ValueError(f"look must be a DiskLook, got {type(look).__name__}")
        self.look = look
        brightness, texture = look.brightness, look.texture
        texture_seed, texture_arms = look.texture_seed, look.texture_arms
        self.r_g = check_number("r_g", r_g, low=0.0, low_open=True)
        self.M = 0.5 * self.r_g
        self.center = check_vector("center", center)
        ax = check_vector("axis", axis)
        n = float(np.linalg.norm(ax))
        if not n > 0:
            raise ValueError(f"axis must be a non-zero 3-vector (the disk normal), got {axis!r}")
        self.axis = ax / n
        self.e1, self.e2, _ = axis_frame(self.axis)
        self.spin = _spin(spin)
        if not isinstance(prograde, (bool, np.bool_)):
            raise ValueError(f"prograde must be True or False, got {prograde!r}")
        self.prograde = bool(prograde)
        if form not in FORMS:
            raise ValueError(f"form must be 'kerr_schild' or 'isotropic', got {form!r}")
        if form == "isotropic" and self.spin != 0.0:
            raise ValueError(f"form 'isotropic' exists for spin 0 only (Schwarzschild), got "
                             f"spin {self.spin:g}; use form='kerr_schild'")
        self.form = form
        self.a = self.spin * self.M
        self._sense = 1.0 if self.prograde else -1.0
        self._a_signed = self._sense * self.a
        self.isco = isco_radius(self.r_g, self.spin, self.prograde)
        if inner is None:
            inner = self.isco
        self.inner = check_number("inner", inner, low=self.isco * (1.0 - 1e-12),
                                  unit=f"(the ISCO, areal radius; r_g = {self.r_g:g})")
        self.inner = max(self.inner, self.isco)
        if outer is None:
            outer = 12.0 * self.r_g
        self.outer = check_number("outer", outer, low=self.inner, low_open=True,
                                  unit=f"(> inner = {self.inner:g}, areal radius)")
        # below ~40 K a blackbody's visible light underflows double precision (the
        # exposure would divide by 0): refuse what cannot be drawn
        self.peak_temperature = check_number("peak_temperature", peak_temperature,
                                             low=MIN_PEAK_TEMPERATURE,
                                             unit="K")
        self.brightness = check_number("brightness", brightness, low=0.0)
        self.texture = check_number("texture", texture, low=0.0)
        if self.texture >= 1.0:
            raise ValueError(f"texture must be in [0, 1) (modulation depth), got {texture!r}")
        try:
            seed = int(texture_seed)
        except (TypeError, ValueError):
            raise ValueError(f"texture_seed must be an integer >= 0, got {texture_seed!r}") \
                from None
        if seed < 0 or seed != texture_seed:
            raise ValueError(f"texture_seed must be an integer >= 0, got {texture_seed!r}")
        self.texture_seed = seed
        arms = int(texture_arms) if float(texture_arms) == int(texture_arms) else -1
        if not 1 <= arms <= 64:
            raise ValueError(f"texture_arms must be an integer in [1, 64], got {texture_arms!r}")
        self.texture_arms = arms
        rng = np.random.default_rng(self.texture_seed)
        self._tex_m = rng.integers(1, 9, size=arms).astype(float)        # azimuthal orders
        self._tex_pitch = rng.uniform(0.15, 0.6, size=arms)               # radians
        self._tex_phase = rng.uniform(0.0, 2.0 * math.pi, size=arms)
        self._tex_w = rng.uniform(0.5, 1.0, size=arms)
        self._tex_w /= self._tex_w.sum()
        self.photon_orbit = photon_orbit_radius(self.r_g, self.spin, self.prograde)
        self.peak_radius, self._flux_peak = _flux_peak(self.r_g, self.spin, self.prograde)
        # exposure: the peak-temperature blackbody at g = 1 has luminance 1
        self._exposure = 1.0 / float(_luminance(planck(np.array(CHANNEL_HZ),
                                                       self.peak_temperature)))

    # -------------------------------------------------------------- geometry
    def scene_radius(self, r):
        """Scene distance from the centre of disk points at areal / Boyer-Lindquist r."""
        r = np.asarray(r, float)
        if self.form == "isotropic":
            m = self.M
            return 0.5 * (r - m + np.sqrt(np.maximum(r * r - 2.0 * m * r, 0.0)))
        return np.sqrt(r * r + self.a * self.a)

    def areal_radius(self, points):
        """Areal / Boyer-Lindquist radius r of scene points in the disk plane (N,3)
        (the in-plane distance s from the centre: r = sqrt(s^2 - a^2) Kerr-Schild,
        r = s (1 + M / 2s)^2 isotropic)."""
        rel = np.asarray(points, float) - self.center
        s = np.sqrt(np.einsum("ij,ij->i", rel, rel))
        return self._areal_of_scene(s)

    def _areal_of_scene(self, s):
        if self.form == "isotropic":
            with np.errstate(divide="ignore", invalid="ignore"):
                return s * (1.0 + self.M / (2.0 * s)) ** 2
        return np.sqrt(np.maximum(s * s - self.a * self.a, 0.0))

    def azimuth(self, points):
        """Azimuth in [0, 2 pi) of scene points about ``axis``, from ``e1`` towards
        ``e2`` = axis x e1 (counter-clockwise about the axis; e1 = scene X for a Z axis)."""
        rel = np.asarray(points, float) - self.center
        phi = np.arctan2(rel @ self.e2, rel @ self.e1)
        return np.where(phi < 0, phi + 2.0 * math.pi, phi)

    @property
    def bounds(self):
        """(2, 3) box holding the annulus in scene space (for the tracers' ``bounds``)."""
        s = float(self.scene_radius(np.array([self.outer]))[0])
        ext = s * np.sqrt(np.maximum(1.0 - self.axis ** 2, 0.0))
        return np.array([self.center - ext, self.center + ext])

    def intersector(self, geometry=0):
        """An intersector ``(origins, vectors, tmax) -> Hits`` (core/paths/intersect.py) for the
        annulus: the first crossing of the plane axis . (x - center) = 0 on each segment
        origins + t vectors, 0 <= t <= tmax, with inner <= r <= outer (areal radius, converted
        from the scene radius of the form). Hits carry ``t``, ``geometry`` (this argument:
        give it an id no mesh of the scene uses), ``primitive`` 0, ``u`` = (r - inner) /
        (outer - inner) in [0, 1], ``v`` = azimuth / 2 pi in [0, 1) (:meth:`azimuth`), and
        ``normal`` = ``axis`` (whichever side was hit). Compose with the scene's intersector
        through :func:`core.paths.intersect.union`."""
        g = int(geometry)
        if g < 0 or g != geometry:
            raise ValueError(f"geometry must be an integer >= 0 (a geometry id), got {geometry!r}")
        return _DiskIntersector(self, g)

    # -------------------------------------------------------------- emission
    def flux(self, r):
        """The Page-Thorne flux at areal radii r relative to its maximum F_max (0 at and
        inside the ISCO). The profile is physical and fixed by (spin, prograde): a larger
        ``inner`` only truncates the annulus (the intersector), it does not move the
        zero-torque radius."""
        return page_thorne_flux(r, self.r_g, self.spin, self.prograde) / self._flux_peak

    def temperature(self, r):
        """Effective temperature (K) of the gas at areal / Boyer-Lindquist radii r:
        T = peak_temperature (F(r) / F_max)^(1/4) with F the Page-Thorne flux
        (:func:`page_thorne_flux`): 0 at and inside the ISCO, peak_temperature at
        :attr:`peak_radius` (4.88 r_g for a = 0), ~ r^(-3/4) far out."""
        return self.peak_temperature * np.sqrt(np.sqrt(self.flux(r)))

    def structure(self, r, azimuth):
        """The artistic modulation (1 where ``texture`` = 0): 1 + texture * sum_k w_k
        sin(m_k (phi - ln(r / inner) / tan(pitch_k)) + phase_k), sum w_k = 1, so it lies
        in [1 - texture, 1 + texture]: logarithmic spiral bands, trailing for prograde
        gas. Deterministic: the orders m_k (1-8), pitches (0.15-0.6 rad), phases and
        weights are drawn from numpy's default_rng(texture_seed)."""
        r = np.asarray(r, float)
        phi = np.asarray(azimuth, float)
        if self.texture == 0.0:
            return np.ones(np.broadcast(r, phi).shape)
        with np.errstate(divide="ignore", invalid="ignore"):
            lr = np.log(np.maximum(r, 1e-300) / self.inner)
        acc = np.zeros(np.broadcast(r, phi).shape)
        for m, pitch, ph, w in zip(self._tex_m, self._tex_pitch, self._tex_phase, self._tex_w):
            acc += w * np.sin(m * (phi + self._sense * lr / math.tan(pitch)) + ph)
        return 1.0 + self.texture * acc

    def emission(self, r, g, azimuth=None):
        """Observed linear RGB radiance (N,3) of disk gas at areal radii ``r`` seen through
        frequency shifts ``g``: the channels are the blackbody's specific intensity at the
        frequencies of core.render.shading.CHANNEL_NM, observed: g^3 B_nu(nu_c / g, T(r)) =
        B_nu(nu_c, g T(r)) (a blackbody stays one), times the exposure 1 / Y_peak with
        Y_peak the luminance (LUMINANCE weights) of B_nu(nu_c, peak_temperature), so the
        peak-temperature blackbody at g = 1 has luminance exactly 1; times ``brightness``
        and, with ``azimuth`` given and ``texture`` > 0, :meth:`structure`. 0 where
        T = 0 (inside the ISCO) or g <= 0."""
        r = np.asarray(r, float).reshape(-1)
        g = np.asarray(g, float).reshape(-1)
        if r.shape != g.shape:
            raise ValueError(f"r and g must have the same length, got {len(r)} and {len(g)}")
        tg = self.temperature(r) * np.where(g > 0, g, 0.0)
        out = planck(np.asarray(CHANNEL_HZ)[None, :], tg[:, None]) * (
            self._exposure * self.brightness)
        if azimuth is not None and self.texture > 0:
            out = out * self.structure(r, np.asarray(azimuth, float).reshape(-1))[:, None]
        return out

    # -------------------------------------------------------------- frequency shift
    def omega(self, r):
        """Angular velocity d phi / dt of the gas about ``axis`` (positive counter-
        clockwise) at Boyer-Lindquist r: +/- sqrt(M) / (r^1.5 +/- a sqrt(M))."""
        return self._sense * keplerian_omega(r, self.M, self._a_signed)

    def u_t(self, r):
        """u^t of the gas's circular orbits at r (1 / sqrt(1 - 3M/r) at spin 0)."""
        return circular_ut(r, self.M, self._a_signed)

    def check_field(self, field):
        """ValueError unless ``field`` is the hole this disk orbits (same type of form,
        r_g, centre, spin and axis)."""
        if isinstance(field, Kerr):
            ok_form = self.form == "kerr_schild"
            same = (math.isclose(field.r_g, self.r_g, rel_tol=1e-12)
                    and math.isclose(field.spin, self.spin, rel_tol=0, abs_tol=1e-12)
                    and np.allclose(field.axis, self.axis, atol=1e-9))
            what = f"Kerr r_g = {field.r_g:g}, spin {field.spin:g}, axis {field.axis}"
        elif isinstance(field, (KerrSchild, Isotropic)):
            ok_form = field.form == self.form
            same = (math.isclose(field.r_g, self.r_g, rel_tol=1e-12) and self.spin == 0.0)
            what = f"Schwarzschild ({field.form}) r_g = {field.r_g:g}"
        else:
            raise ValueError("field must be a core.fields.schwarzschild or core.fields.kerr "
                             f"field, got {type(field).__name__}")
        if not ok_form:
            raise ValueError(f"field's coordinate form does not match the disk's form "
                             f"{self.form!r}: {what}")
        if not same or not np.allclose(field.center, self.center, atol=1e-9 * self.r_g):
            raise ValueError(f"field must be the disk's hole (r_g = {self.r_g:g}, spin "
                             f"{self.spin:g}, axis {self.axis}, centre {self.center}), got "
                             f"{what}, centre {field.center}")

    def photon_lz(self, points, momenta):
        """b_z = L_z / E of the light arriving at the camera, from the traced state
        (points, momenta) (E = 1 in every field): L_z = -((q - c) x p) . axis. Both
        tracers (core.trace, core.trace_plane) follow the camera's light backwards, and
        their canonical momenta are normalised to E = -p_t = 1: the Schwarzschild
        forms trace the time reverse of the light the camera sees (static metric: same
        path, L_z reversed); the Kerr field's physical covariant momentum is (-1, -p)
        (``Kerr.photon_momentum``). The phi Killing vector is axis x (q - c) in every
        form, so L_z = k . (axis x (q - c))."""
        rel = np.asarray(points, float) - self.center
        p = np.asarray(momenta, float)
        return -np.cross(rel, p) @ self.axis

    def observer_terms(self, field, observer_origins):
        """(u^t, omega) of the camera observer at ``observer_origins`` (N,3): the static
        observer of Schwarzschild (u^t = 1 / sqrt(1 - r_g / r_o), omega 0); for Kerr the
        field's observer (ZAMO by default: omega its frame-dragging angular velocity;
        static: 0), from ``field.observer_frame``. k . u_obs = u^t (-1 + omega b_z)."""
        o = np.atleast_2d(np.asarray(observer_origins, float))
        if isinstance(field, Kerr):
            u, _ = field.observer_frame(o)
            kv = np.cross(field.axis, o - field.center)
            kk = np.einsum("ij,ij->i", kv, kv)
            with np.errstate(invalid="ignore", divide="ignore"):
                om = np.where(kk > 0, np.einsum("ij,ij->i", u[:, 1:], kv)
                              / np.where(kk > 0, kk, 1.0) / u[:, 0], 0.0)
            return u[:, 0], om
        r_o = field.areal_radius(o - field.center)
        return 1.0 / np.sqrt(1.0 - field.r_g / r_o), np.zeros(len(o))

    def frequency_shift(self, points, momenta, field, observer_origins):
        """g = nu_observed / nu_emitted (N,) of light emitted by the disk gas at the hit
        ``points`` (N,3, scene) and received by the camera at ``observer_origins`` (one
        (3,) or (N,3)), from the traced canonical ``momenta`` (N,3) at the hit (a
        ``TraceResult.momentum`` of core.trace or core.trace_plane, in ``field``'s
        convention, E = 1):

            g = (k . u_obs) / (k . u_gas) = u^t_obs (1 - omega_obs b_z) / (u^t_gas (1 - Omega b_z))

        with b_z = :meth:`photon_lz`, Omega, u^t_gas of circular geodesics at the hit's
        radius (:meth:`omega`, :meth:`u_t`). For Schwarzschild and a static camera:
        g = sqrt(1 - 3M/r_e) / (1 - Omega b_z) / sqrt(1 - 2M/r_o), Omega = +/- sqrt(M/r^3).
        Gas moving towards the camera (Omega b_z > 0) gives g > 1. ``points`` are taken
        to lie in the disk plane (their distance from the centre gives r); g is finite
        wherever circular orbits exist (r beyond the photon orbit) and NaN elsewhere."""
        self.check_field(field)
        q = np.asarray(points, float)
        p = np.asarray(momenta, float)
        if q.ndim != 2 or q.shape[1] != 3 or p.shape != q.shape:
            raise ValueError(f"points and momenta must be (N, 3) arrays of the same shape, got "
                             f"{q.shape} and {p.shape}")
        o = np.asarray(observer_origins, float)
        if o.shape == (3,):
            o = np.broadcast_to(o, q.shape)
        if o.shape != q.shape:
            raise ValueError(f"observer_origins must be (3,) or (N, 3) like points, got {o.shape}")
        bz = self.photon_lz(q, p)
        ut_o, om_o = self.observer_terms(field, o)
        r = self.areal_radius(q)
        with np.errstate(invalid="ignore", divide="ignore"):
            g = ut_o * (1.0 - om_o * bz) / (self.u_t(r) * (1.0 - self.omega(r) * bz))
        return np.where(np.isfinite(g) & (g > 0), g, np.nan)

    # -------------------------------------------------------------- an emitter geometry
    def light(self, points, momenta, field=None, origins=None, observer_energy=None):
        """Observed RGB (M,3) of rays that ended on the disk at ``points`` with traced
        ``momenta`` (the emitter hook of core.render.relativity / core.render.shading.radiance):
        ``field`` None: unshifted (g = 1, Frequency Shift off); ``observer_energy`` None:
        seen by the camera (the field's observer) at ``origins``, g =
        :meth:`frequency_shift`; else g = observer_energy / (u^t (1 - Omega b_z)),
        observer_energy the observer's -k . u (E = 1), e.g. of a mirror. g <= 0 or not
        finite (no circular orbit there): black."""
        q = np.asarray(points, float).reshape(-1, 3)
        if field is None:
            g = np.ones(len(q))
        elif observer_energy is None:
            g = self.frequency_shift(q, np.asarray(momenta, float).reshape(-1, 3), field,
                                     np.asarray(origins, float))
            g = np.where(np.isfinite(g), g, 0.0)
        else:
            self.check_field(field)
            bz = self.photon_lz(q, np.asarray(momenta, float).reshape(-1, 3))
            r = self.areal_radius(q)
            e = np.asarray(observer_energy, float).reshape(-1)
            with np.errstate(invalid="ignore", divide="ignore"):
                g = e / (self.u_t(r) * (1.0 - self.omega(r) * bz))
            g = np.where(np.isfinite(g) & (g > 0), g, 0.0)
        return self.emission(self.areal_radius(q), g, self.azimuth(q))

    # -------------------------------------------------------------- one call for a render
    def radiance(self, result, field, observer_origins, geometry=0):
        """Observed RGB (N,3) of every ray of a TraceResult: :meth:`emission` through
        :meth:`frequency_shift` for rays that ended on this disk (status HIT and
        ``result.hit.geometry == geometry``), 0 elsewhere; ``mask`` (N,) of those rays
        is returned too: ``(rgb, mask)``."""
        n = len(result.status)
        rgb = np.zeros((n, 3))
        mask = (np.asarray(result.status) == 1) & (np.asarray(result.hit.geometry) == geometry)
        if not np.any(mask):
            return rgb, mask
        o = np.asarray(observer_origins, float)
        if o.shape != (3,):
            o = np.broadcast_to(o, (n, 3))[mask]
        q = np.asarray(result.position, float)[mask]
        g = self.frequency_shift(q, np.asarray(result.momentum, float)[mask], field, o)
        r = self.areal_radius(q)
        rgb[mask] = self.emission(r, np.where(np.isfinite(g), g, 0.0), self.azimuth(q))
        return rgb, mask


class _DiskIntersector:
    """The annulus of an :class:`AccretionDisk` as an intersector (see
    :meth:`AccretionDisk.intersector`)."""

    def __init__(self, disk, geometry):
        self.disk = disk
        self.geometry = geometry
        self.s_inner = float(disk.scene_radius(np.array([disk.inner]))[0])
        self.s_outer = float(disk.scene_radius(np.array([disk.outer]))[0])

    def __call__(self, origins, vectors, tmax) -> Hits:
        d = self.disk
        o = np.asarray(origins, float)
        v = np.asarray(vectors, float)
        m = len(o)
        tmax = np.broadcast_to(np.asarray(tmax, float), (m,))
        hits = Hits.misses(m)
        if m == 0:
            return hits
        h = (o - d.center) @ d.axis
        dn = v @ d.axis
        with np.errstate(divide="ignore", invalid="ignore"):
            t = -h / dn
        ok = (dn != 0) & np.isfinite(t) & (t >= 0) & (t <= tmax)
        idx = np.flatnonzero(ok)
        if not len(idx):
            return hits
        p = o[idx] + t[idx, None] * v[idx]
        rel = p - d.center
        rel = rel - (rel @ d.axis)[:, None] * d.axis                 # exactly in the plane
        s = np.sqrt(np.einsum("ij,ij->i", rel, rel))
        inside = (s >= self.s_inner) & (s <= self.s_outer)
        idx, rel, s = idx[inside], rel[inside], s[inside]
        r = d._areal_of_scene(s)
        hits.t[idx] = t[idx]
        hits.geometry[idx] = self.geometry
        hits.primitive[idx] = 0
        hits.u[idx] = np.clip((r - d.inner) / (d.outer - d.inner), 0.0, 1.0)
        hits.v[idx] = d.azimuth(d.center + rel) / (2.0 * math.pi)
        hits.normal[idx] = d.axis
        return hits
