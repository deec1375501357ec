"""Exact Schwarzschild light deflection (references.md), computed with scipy, and the
helpers that build and measure rays of known impact parameter: shared by the tests and
the benchmarks (never imported by the extension at run time)."""
import math

import numpy as np
from scipy import integrate

from symplectic_raytracing import core


def closest_approach(b, r_g=1.0):
    """Largest root of r^3 - b^2 r + r_g b^2 = 0 (numpy roots, independent of core)."""
    roots = np.roots([1.0, 0.0, -b * b, r_g * b * b])
    real = roots[np.abs(roots.imag) < 1e-9].real
    return real.max()


def deflection(b, r_g=1.0):
    """alpha(b) = 2 int_0^u0 du / sqrt(1/b^2 - u^2 + r_g u^3) - pi, with u = u0 (1 - t^2)."""
    u0 = 1.0 / closest_approach(b, r_g)

    def f(t):
        u = u0 * (1.0 - t * t)
        w = 1.0 / b ** 2 - u * u + r_g * u ** 3
        return 2.0 * u0 * t / math.sqrt(max(w, 1e-300))

    val, err = integrate.quad(f, 0.0, 1.0, epsabs=1e-13, epsrel=1e-13, limit=500)
    return 2.0 * val - math.pi


def impact_ray(field, b, r):
    """(q0, p0) on the sphere |q| = r moving inward with exact impact parameter b
    (in the plane z = 0), for either coordinate form of core.fields.schwarzschild."""
    q0 = np.array([[r, 0.0, 0.0]])
    if field.name.endswith("isotropic"):
        n = field.index(r, 0.0, 0.0)
        s = b / (r * n)                       # L = r n sin(theta) = b
        d = np.array([[-math.sqrt(1 - s * s), s, 0.0]])
        return q0, d * n
    eps = field.r_g / r
    c = b / r
    a = (eps - math.sqrt(eps * eps - (1 - eps) * (c * c - 1 - eps))) / (1 - eps)
    return q0, np.array([[a, c, 0.0]])


def fan(field, impacts):
    """Rays of the given impact parameters, started just inside the influence radius
    (or at 3 b for rays that never enter it), stacked as (q0, p0)."""
    qs, ps = [], []
    for b in impacts:
        r0 = 0.999 * field.influence_radius if b < field.influence_radius else 3.0 * b
        q, p = impact_ray(field, b, r0)
        qs.append(q)
        ps.append(p)
    return np.concatenate(qs), np.concatenate(ps)


def measured_deflection(field, q0, p0, result):
    """Angle from the incoming asymptote to the outgoing one (unwrapped to the
    reference's branch), plus the incoming asymptote itself.

    ``result`` needs only ``direction`` (the asymptotic direction of escaped rays).
    """
    b = field.impact_parameter(q0, p0)
    v0 = field.velocity(q0, p0)
    d_in = -core.fields.asymptote(q0 - field.center, -v0, field.areal_radius(q0 - field.center),
                                  b, field.r_g)
    cross = np.cross(d_in, result.direction)[:, 2]
    return np.arctan2(cross, np.einsum("ij,ij->i", d_in, result.direction))


def wrapped_error(got, exact):
    """got - exact on (-pi, pi]: deflections beyond pi (rays that loop) compare mod 2 pi."""
    return (np.asarray(got) - np.asarray(exact) + math.pi) % (2 * math.pi) - math.pi
