"""Hamiltonian flows with exact solutions (references.md): the order, stability and
long-run tests of the integrators, and the benchmarks' stability charts."""
import numpy as np

from symplectic_raytracing import core

N0, ELL = 1.2, 0.8
OMEGA = N0 / ELL


def oscillator_field():
    """n^2 = n0^2 (1 - z^2/l^2): harmonic in z with omega = n0/l (references.md)."""
    return core.fields.medium(core.paths.profiles.from_callable(
        lambda x, y, z, t: np.sqrt(N0 * N0 * (1.0 - z * z / (ELL * ELL)))))


def oscillator_exact(q0, p0, tau):
    q = q0 + p0 * tau
    p = p0.copy()
    q[:, 2] = q0[:, 2] * np.cos(OMEGA * tau) + p0[:, 2] / OMEGA * np.sin(OMEGA * tau)
    p[:, 2] = -q0[:, 2] * OMEGA * np.sin(OMEGA * tau) + p0[:, 2] * np.cos(OMEGA * tau)
    return q, p


def rotor_field():
    """Non-separable H = E^2/2, E = (|q|^2 + |p|^2)/2: rotation at omega = E."""
    def h(q, p):
        e = 0.5 * (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + p[0] * p[0] + p[1] * p[1] + p[2] * p[2])
        return 0.5 * e * e
    return core.fields.custom(hamiltonian=h)


def rotor_exact(q0, p0, tau):
    w = 0.5 * (np.sum(q0 ** 2, axis=1) + np.sum(p0 ** 2, axis=1))[:, None]
    c, s = np.cos(w * tau), np.sin(w * tau)
    return q0 * c + p0 * s, -q0 * s + p0 * c
