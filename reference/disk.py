"""Exact references for the accretion disk (core/render/disk.py), computed with scipy and
independent of core: the Page-Thorne flux integral by direct quadrature, and where a
Schwarzschild light ray from a static camera crosses a given swept angle (the images of
the disk's edges). Tests and benchmarks only; never imported by the extension."""
import math

import numpy as np
from scipy import integrate, optimize


# ------------------------------------------------------------------ circular orbits

def _orbit(r, m, a):
    """(E, L, Omega) per unit rest mass of circular equatorial geodesics at
    Boyer-Lindquist r (complex r allowed, for complex-step derivatives), signed spin
    a (a < 0: retrograde; Omega, L then taken about the orbit's own sense)
    (Bardeen, Press & Teukolsky 1972, eqs. 2.12-2.13)."""
    sm = math.sqrt(m)
    den = r ** 0.75 * np.sqrt(r ** 1.5 - 3.0 * m * r ** 0.5 + 2.0 * a * sm)
    e = (r ** 1.5 - 2.0 * m * r ** 0.5 + a * sm) / den
    ang = sm * (r * r - 2.0 * a * sm * r ** 0.5 + a * a) / den
    om = sm / (r ** 1.5 + a * sm)
    return e, ang, om


def _d(fn, r, h=1e-20):
    """Complex-step derivative (exact to round-off for analytic fn)."""
    return fn(r + 1j * h).imag / h


def page_thorne_quadrature(r, r_g, spin=0.0, prograde=True):
    """Page & Thorne (1974) flux, eq. (11b), by quadrature, for Mdot = 1:

        F(r) = -(1 / (4 pi sqrt(-g))) Omega_,r / (E - Omega L)^2
               int_{r_isco}^r (E - Omega L) L_,r dr,      sqrt(-g) = r (equatorial)

    with the ISCO found independently (the minimum of E(r), by scipy)."""
    m = 0.5 * r_g
    a = (spin if prograde else -spin) * m
    r_isco = isco_by_minimum(r_g, spin, prograde)

    def integrand(x):
        e, ang, om = _orbit(x, m, a)
        dl = _d(lambda y: _orbit(y, m, a)[1], x)
        return (e - om * ang) * dl

    out = []
    for rr in np.atleast_1d(r):
        if rr <= r_isco:
            out.append(0.0)
            continue
        val, _ = integrate.quad(integrand, r_isco, rr, epsabs=0, epsrel=1e-13, limit=200)
        e, ang, om = _orbit(rr, m, a)
        dom = _d(lambda y: _orbit(y, m, a)[2], rr)
        out.append(-dom / (e - om * ang) ** 2 * val / (4.0 * math.pi * rr))
    return np.array(out)


def isco_by_minimum(r_g, spin=0.0, prograde=True):
    """The ISCO as the minimum of the circular orbits' energy E(r) (it is where dE/dr = 0:
    the marginally stable orbit), by scipy's bounded scalar minimiser to ~1e-11."""
    m = 0.5 * r_g
    a = (spin if prograde else -spin) * m
    lo = 0.5 * m * (1.0 + 1e-9) if prograde else 3.0 * m
    hi = 12.0 * m
    # dE/dr changes sign at the ISCO: find its root (photon orbit < ISCO < 9M)
    def de(x):
        return _d(lambda y: _orbit(y, m, a)[0], x)
    # start above the photon orbit, where E is real
    r_ph = 2.0 * m * (1.0 + math.cos(2.0 / 3.0 * math.acos(-spin if prograde else spin)))
    lo = r_ph * (1.0 + 1e-6)
    return optimize.brentq(de, lo, hi, xtol=1e-14, rtol=1e-14, maxiter=400)


# ------------------------------------------------------------------ images of the disk

def _w(u, b, r_g):
    return 1.0 / (b * b) - u * u + r_g * u ** 3


def turning_u(b, r_g):
    """u0 = 1/r0 of the periapsis (b > b_c), from numpy roots of r^3 - b^2 r + r_g b^2."""
    roots = np.roots([1.0, 0.0, -b * b, r_g * b * b])
    real = roots[np.abs(roots.imag) < 1e-9].real
    return 1.0 / real.max()


def inward_angle(u_o, u, b, r_g):
    """Swept angle from u_o to u > u_o moving inward before any turning point."""
    def f(x):
        return 1.0 / math.sqrt(max(_w(x, b, r_g), 1e-300))
    val, _ = integrate.quad(f, u_o, u, epsabs=1e-13, epsrel=1e-12, limit=400)
    return val


def _turn_angle(u_o, b, r_g):
    """Swept angle from u_o to the periapsis u0 (u = u0 (1 - t^2) removes the endpoint)."""
    u0 = turning_u(b, r_g)
    t_o = math.sqrt(max(1.0 - u_o / u0, 0.0))

    def f(t):
        x = u0 * (1.0 - t * t)
        return 2.0 * u0 * t / math.sqrt(max(_w(x, b, r_g), 1e-300))
    val, _ = integrate.quad(f, 0.0, t_o, epsabs=1e-13, epsrel=1e-12, limit=400)
    return val, u0


def radius_at_angle(b, target, r_o, r_g=1.0, u_capture=None):
    """Areal radius at which the Schwarzschild ray of impact parameter b from a camera
    at r_o (moving inward) first reaches the swept angle ``target`` (rad); None if it
    is captured (reaches u_capture, default the photon sphere 2/(3 r_g), inward) or
    escapes first. Inverts the orbit integral with brentq."""
    b_c = 1.5 * math.sqrt(3.0) * r_g
    u_o = 1.0 / r_o
    if u_capture is None:
        u_capture = 2.0 / (3.0 * r_g)
    if b < b_c:
        if inward_angle(u_o, u_capture, b, r_g) < target:
            return None
        u = optimize.brentq(lambda x: inward_angle(u_o, x, b, r_g) - target, u_o, u_capture,
                            xtol=1e-15, rtol=1e-14)
        return 1.0 / u
    phi_t, u0 = _turn_angle(u_o, b, r_g)
    if u0 > u_capture:
        return None          # b within round-off of b_c: treated as captured
    if target <= phi_t:
        # inward branch: the angle left to the periapsis from u is phi_t - target
        u = optimize.brentq(lambda x: _turn_angle(x, b, r_g)[0] - (phi_t - target), u_o, u0,
                            xtol=1e-15, rtol=1e-14)
        return 1.0 / u
    # outgoing branch: phi_t + (angle from the periapsis back out to u)
    rest = target - phi_t
    if rest >= _turn_angle(0.0, b, r_g)[0]:
        return None                                  # escaped before reaching it
    u = optimize.brentq(lambda x: _turn_angle(x, b, r_g)[0] - rest, 0.0, u0,
                        xtol=1e-15, rtol=1e-14)
    return 1.0 / u


def impact_of_angle(theta, r_o, r_g=1.0):
    """b of the ray a static camera at r_o sees at angle theta from the hole:
    sin theta = (b / r_o) sqrt(1 - r_g / r_o)."""
    return r_o * math.sin(theta) / math.sqrt(1.0 - r_g / r_o)


def edge_angle(radius, target, r_o, r_g=1.0, lo=1e-6, hi=None):
    """Camera angle theta (rad, from the direction to the hole) of the ray that reaches
    the swept angle ``target`` exactly at areal ``radius``: the image of a circle of
    the disk plane seen along the half-line at ``target`` in the camera's orbital plane.
    The root of radius_at_angle(b(theta)) - radius, bracketed by [lo, hi] (rad)."""
    if hi is None:
        hi = 0.5
    def f(th):
        r = radius_at_angle(impact_of_angle(th, r_o, r_g), target, r_o, r_g)
        return (-1.0 if r is None else r - radius)
    return optimize.brentq(f, lo, hi, xtol=1e-13, rtol=1e-13)
