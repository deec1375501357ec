"""Exact Kerr references in closed form (references.md, "Kerr"), in units of M with
Boyer-Lindquist r and theta: Bardeen's (1973) critical curve of the shadow seen from
infinity, the equatorial circular photon orbits, and the ZAMO and static observers.
Shared by tests/test_kerr.py and bench/kerr_shadows.py; independent of core (numpy
only) and never imported by the extension."""
import math

import numpy as np


def photon_orbit(chi, prograde, m=1.0):
    """Boyer-Lindquist radius of the equatorial circular photon orbit,
    2M (1 + cos(2/3 arccos(-/+ chi)))."""
    return 2 * m * (1 + math.cos(2 / 3 * math.acos(-chi if prograde else chi)))


def bardeen(chi, r, m=1.0):
    """(xi, eta) = (L_z / E, Q / E^2) of the spherical photon orbit at Boyer-Lindquist
    r (Bardeen 1973; chi != 0)."""
    a = chi * m
    xi = -(r ** 3 - 3 * m * r ** 2 + a * a * r + a * a * m) / (a * (r - m))
    eta = r ** 3 * (4 * a * a * m - r * (r - 3 * m) ** 2) / (a * a * (r - m) ** 2)
    return xi, eta


def critical_curve(chi, theta_o, n, m=1.0, samples=20001):
    """n points (alpha, beta >= 0) of the shadow's edge for an observer at infinity at
    inclination theta_o (radians from the spin axis; alpha to the observer's right,
    the approaching side at alpha < 0), spread over the visible photon-orbit radii:
    alpha = -xi / sin(theta_o), beta^2 = eta + a^2 cos^2(theta_o) - xi^2 cot^2(theta_o).
    The lower half is the mirror image (beta -> -beta)."""
    a = chi * m
    rs = np.linspace(photon_orbit(chi, True, m), photon_orbit(chi, False, m), samples)[1:-1]
    xi, eta = bardeen(chi, rs, m)
    b2 = eta + a * a * math.cos(theta_o) ** 2 - xi ** 2 / math.tan(theta_o) ** 2
    vis = b2 >= 0
    rs, xi, b2 = rs[vis], xi[vis], b2[vis]
    pick = np.linspace(0, len(rs) - 1, n).round().astype(int)
    return -xi[pick] / math.sin(theta_o), np.sqrt(b2[pick])


def to_constants(chi, theta_o, alpha, beta, m=1.0):
    """(xi, eta) of the light seen at image-plane point (alpha, beta) from infinity."""
    a = chi * m
    return -alpha * math.sin(theta_o), beta ** 2 + (alpha ** 2 - a * a) * math.cos(theta_o) ** 2


def zamo(chi, r, theta, m=1.0):
    """(u^t, Omega) of the zero-angular-momentum observer at Boyer-Lindquist (r, theta):
    u^t = 1/alpha, alpha^2 = Delta Sigma / A, Omega = 2 M a r / A."""
    a = chi * m
    sig = r * r + a * a * np.cos(theta) ** 2
    delta = r * r - 2 * m * r + a * a
    big_a = (r * r + a * a) ** 2 - a * a * delta * np.sin(theta) ** 2
    return np.sqrt(big_a / (delta * sig)), 2 * m * a * r / big_a


def static_ut(chi, r, theta, m=1.0):
    """u^t = 1 / sqrt(1 - 2 M r / Sigma) of the static observer (outside the ergosphere)."""
    a = chi * m
    return 1.0 / np.sqrt(1.0 - 2 * m * r / (r * r + a * a * np.cos(theta) ** 2))


def camera_rays(theta_o, points, r_o=1e4, m=1.0):
    """(origin (3,), directions (N,3)) of a camera at scene distance r_o (hole at the
    origin, spin axis = scene z = image up) at inclination theta_o, looking at
    image-plane points (alpha right, beta up, in M): the direction at angle psi from
    the hole with sin(psi) = b sqrt(1 - 2M/r_o) / r_o, b = |(alpha, beta)| (the
    monopole's exact relation for a static observer; the spin's share is O(a M / r_o^2))."""
    n = np.array([0.0, 0.0, 1.0])
    o_hat = np.array([math.sin(theta_o), 0.0, math.cos(theta_o)])
    e_beta = (n - math.cos(theta_o) * o_hat) / math.sin(theta_o)
    e_alpha = np.cross(n, o_hat) / math.sin(theta_o)     # the camera's right
    pts = np.atleast_2d(np.asarray(points, float))
    b = pts[:, :1] * e_alpha + pts[:, 1:2] * e_beta
    bn = np.linalg.norm(b, axis=1)
    sin_psi = bn * math.sqrt(1 - 2 * m / r_o) / r_o
    with np.errstate(invalid="ignore", divide="ignore"):
        side = np.where(bn[:, None] > 0, b / bn[:, None], 0.0)
    dirs = -np.sqrt(1 - sin_psi ** 2)[:, None] * o_hat + sin_psi[:, None] * side
    return r_o * o_hat, dirs
