"""Mirror, Snell and Fresnel, and the GGX microfacet helpers every specular lobe uses
(metal, glass, Principled's dielectric layer, light sampling frames): pure vector
functions of (N,3) arrays, no scene and no random streams.
"""
from __future__ import annotations

import numpy as np


def dot(a, b) -> np.ndarray:
    """Row-wise dot products of (N,3) arrays."""
    return np.einsum("ij,ij->i", a, b)


def reflect(d, n) -> np.ndarray:
    """Mirror directions ``d`` (N,3) about unit normals ``n`` (N,3)."""
    d = np.asarray(d, float)
    n = np.asarray(n, float)
    return d - 2.0 * dot(d, n)[:, None] * n


def refract(d, n, eta):
    """Snell's law: unit ``d`` crossing into a medium of relative index ``eta``
    (far side over near side) through unit normals ``n`` facing the incoming side
    (d . n < 0). Returns (unit refracted directions, total-internal-reflection mask);
    the direction is meaningless where the mask is set."""
    d = np.asarray(d, float)
    n = np.asarray(n, float)
    eta = np.broadcast_to(np.asarray(eta, float), (len(d),))
    cos_i = np.clip(-dot(d, n), 0.0, 1.0)
    sin2_t = (1.0 - cos_i * cos_i) / (eta * eta)
    tir = sin2_t > 1.0
    cos_t = np.sqrt(np.maximum(1.0 - sin2_t, 0.0))
    t = d / eta[:, None] + (cos_i / eta - cos_t)[:, None] * n
    norm = np.linalg.norm(t, axis=1, keepdims=True)
    return np.where(norm > 0, t / np.where(norm > 0, norm, 1.0), 0.0), tir


def fresnel_dielectric(cos_i, eta) -> np.ndarray:
    """Exact unpolarised Fresnel reflectance for the cosine of incidence ``cos_i`` and
    relative index ``eta`` (far over near); 1 beyond the critical angle."""
    c = np.clip(np.abs(np.asarray(cos_i, float)), 0.0, 1.0)
    eta = np.broadcast_to(np.asarray(eta, float), c.shape)
    g2 = eta * eta - 1.0 + c * c
    g = np.sqrt(np.maximum(g2, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        a = (g - c) / (g + c)
        b = (c * (g + c) - 1.0) / (c * (g - c) + 1.0)
        f = 0.5 * a * a * (1.0 + b * b)
    f = np.where(np.isfinite(f), f, 1.0)          # g = c = 0: grazing at eta = 1
    return np.where(g2 < 0, 1.0, np.clip(f, 0.0, 1.0))


def schlick(f0, cos_i) -> np.ndarray:
    """Schlick's Fresnel (N,3) for reflectance ``f0`` (N,3) at normal incidence."""
    c = np.clip(np.asarray(cos_i, float), 0.0, 1.0)[:, None]
    return f0 + (1.0 - f0) * (1.0 - c) ** 5


def smith_lambda(cos_theta, alpha) -> np.ndarray:
    """GGX Smith Lambda for directions at ``cos_theta`` from the normal."""
    c2 = np.clip(np.asarray(cos_theta, float) ** 2, 1e-12, 1.0)
    return 0.5 * (np.sqrt(1.0 + alpha * alpha * (1.0 - c2) / c2) - 1.0)


def ggx_reflection(v, n, w, alpha, cos_v, lam_v):
    """GGX reflection at unit views ``v`` and normals ``n`` (M,3) towards ``w`` (M,3,
    any length, towards a light): ``(scalar, cos_hv)``, scalar = D G2 / (4 cos_v cos_w)
    (the BRDF without its Fresnel; 0 below either side or at alpha 0, a mirror has no
    lamp highlight) and the half vector's cosine with the view, for the Fresnel.
    ``cos_v`` = v . n and ``lam_v`` = smith_lambda(cos_v, alpha) are the caller's (one
    per hit, shared by every light). Every lamp highlight on a specular lobe (metal,
    glass reflection, Principled's dielectric layer) is this times F times irradiance."""
    w = w / np.sqrt(np.maximum(dot(w, w), 1e-300))[:, None]
    cos_w = dot(w, n)
    h = v + w
    inv = 1.0 / np.sqrt(np.maximum(dot(h, h), 1e-300))
    cos_h = np.clip(dot(h, n) * inv, 0.0, 1.0)
    cos_hv = np.clip(dot(h, v) * inv, 0.0, 1.0)
    a2 = alpha * alpha
    t = 1.0 + (a2 - 1.0) * cos_h * cos_h
    ok = (cos_w > 0) & (cos_v > 0) & (alpha > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        scalar = np.where(ok, a2 / (4.0 * np.pi * t * t * cos_v * cos_w
                                    * (1.0 + lam_v + smith_lambda(cos_w, alpha))), 0.0)
    return scalar, cos_hv


def basis(n):
    """Two unit tangents (N,3) completing unit normals ``n`` to a right-handed frame."""
    n = np.asarray(n, float)
    helper = np.where((np.abs(n[:, 0]) > 0.9)[:, None], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0])
    t = np.cross(helper, n)
    t /= np.linalg.norm(t, axis=1, keepdims=True)
    return t, np.cross(n, t)


def sample_visible_normal(v_local, alpha, u1, u2) -> np.ndarray:
    """GGX microfacet normals (N,3, local frame, z along the normal) drawn from the
    distribution of normals visible from ``v_local`` (unit, z > 0), Heitz 2018."""
    v = np.asarray(v_local, float)
    alpha = np.broadcast_to(np.asarray(alpha, float), (len(v),))
    vh = np.stack([alpha * v[:, 0], alpha * v[:, 1], v[:, 2]], axis=1)
    vh /= np.linalg.norm(vh, axis=1, keepdims=True)
    lensq = vh[:, 0] ** 2 + vh[:, 1] ** 2
    inv = np.where(lensq > 0, 1.0 / np.sqrt(np.where(lensq > 0, lensq, 1.0)), 0.0)
    t1 = np.where((lensq > 0)[:, None],
                  np.stack([-vh[:, 1] * inv, vh[:, 0] * inv, np.zeros(len(v))], axis=1),
                  [1.0, 0.0, 0.0])
    t2 = np.cross(vh, t1)
    r = np.sqrt(u1)
    phi = 2.0 * np.pi * u2
    p1 = r * np.cos(phi)
    p2 = r * np.sin(phi)
    s = 0.5 * (1.0 + vh[:, 2])
    p2 = (1.0 - s) * np.sqrt(np.maximum(1.0 - p1 * p1, 0.0)) + s * p2
    p3 = np.sqrt(np.maximum(1.0 - p1 * p1 - p2 * p2, 0.0))
    nh = p1[:, None] * t1 + p2[:, None] * t2 + p3[:, None] * vh
    ne = np.stack([alpha * nh[:, 0], alpha * nh[:, 1], np.maximum(nh[:, 2], 1e-12)], axis=1)
    return ne / np.linalg.norm(ne, axis=1, keepdims=True)
