"""Writes core/render/principled_tables.npz: the GGX albedo tables the Principled BSDF's
dielectric specular layer needs (core/render/principled.py), on the node grids Cycles 4.x/5.0
tabulates them on, so that the same bilinear / trilinear lookup gives the same layer.

Run from the repository root: ``.venv/bin/python scripts/principled_tables.py``
(about a minute on 2 cores). Every entry is a deterministic quadrature of an integral
over the GGX distribution of visible normals (VNDF), in its own sample space: the
(u1, u2) square that core.render.microfacet.sample_visible_normal maps onto the visible
normals, midpoint rule on ``N x N`` cells (accuracy: docs/cycles.md; a test recomputes
nodes independently, in solid angle).

* ``ggx_E`` (32 mu x 32 roughness): single-scattering albedo of GGX with F = 1,
  E(mu) = mean over the VNDF of G2/G1 (reflections below the horizon count 0).
* ``ggx_Eavg`` (32 roughness): its cosine-weighted mean, int_0^1 2 mu E(mu) dmu
  (Gauss-Legendre in mu).
* ``ggx_gen_schlick_ior_s`` (16 z x 16 mu x 16 roughness): the mean over the VNDF of
  the interpolation factor s = clamp((F(h.v, eta) - F0) / (1 - F0), 0, 1) of the
  real dielectric Fresnel between F0 and 1 (below the horizon: 0), for the index
  eta = ior_from_F0(z^4) (z = sqrt((eta - 1) / (eta + 1))).

Nodes: roughness = i / (n - 1), mu = j / (n - 1), z = k / 15, clamped to [1e-4, 1],
[1e-4, 1], [1e-4, 0.99] as in Cycles.
"""
from __future__ import annotations

import os

import numpy as np

from symplectic_raytracing.core.render import microfacet, principled  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def vndf_terms(rough: float, mu: float, n: int):
    """(G2/G1 with the horizon cut, cos(h, v)) over an n x n midpoint grid of the VNDF's
    sample square, for the view at cosine ``mu`` (flattened)."""
    alpha = rough * rough
    u = (np.arange(n) + 0.5) / n
    u1, u2 = np.meshgrid(u, u, indexing="ij")
    u1, u2 = u1.ravel(), u2.ravel()
    v = np.array([np.sqrt(max(1.0 - mu * mu, 0.0)), 0.0, mu])
    vl = np.broadcast_to(v, (len(u1), 3))
    h = microfacet.sample_visible_normal(vl, alpha, u1, u2)
    cos_vh = np.clip(h @ v, 0.0, 1.0)
    o_z = 2.0 * cos_vh * h[:, 2] - mu
    lam_v = microfacet.smith_lambda(np.full(len(u1), mu), alpha)
    lam_o = microfacet.smith_lambda(np.clip(o_z, 1e-12, 1.0), alpha)
    ratio = np.where(o_z > 0, (1 + lam_v) / (1 + lam_v + lam_o), 0.0)
    return ratio, cos_vh, o_z > 0


def node_values(n_rough: int, n_mu: int):
    rough = np.clip(np.arange(n_rough) / (n_rough - 1), 1e-4, 1.0)
    mu = np.clip(np.arange(n_mu) / (n_mu - 1), 1e-4, 1.0)
    return rough, mu


def main(n: int = 512, n_avg: int = 192, n_gauss: int = 48):
    rough32, mu32 = node_values(32, 32)
    E = np.empty((32, 32))
    for j, m in enumerate(mu32):
        for i, r in enumerate(rough32):
            E[j, i] = vndf_terms(r, m, n)[0].mean()
    x, w = np.polynomial.legendre.leggauss(n_gauss)
    mus, ws = 0.5 * (x + 1.0), 0.5 * w
    Eavg = np.array([sum(wk * 2 * mk * vndf_terms(r, mk, n_avg)[0].mean()
                         for mk, wk in zip(mus, ws)) for r in rough32])
    rough16, mu16 = node_values(16, 16)
    z = np.clip(np.arange(16) / 15, 1e-4, 0.99)
    eta = principled.ior_from_f0(z ** 4)
    f0 = principled.f0_from_ior(eta)
    S = np.empty((16, 16, 16))
    for j, m in enumerate(mu16):
        for i, r in enumerate(rough16):
            _, cos_vh, valid = vndf_terms(r, m, n)
            for k in range(16):
                f = microfacet.fresnel_dielectric(cos_vh, eta[k])
                s = np.clip((f - f0[k]) / (1.0 - f0[k]), 0.0, 1.0)
                S[k, j, i] = np.where(valid, s, 0.0).mean()
    out = os.path.join(ROOT, "core", "principled_tables.npz")
    np.savez_compressed(out, ggx_E=np.clip(E, 0, 1), ggx_Eavg=np.clip(Eavg, 0, 1),
                        ggx_gen_schlick_ior_s=np.clip(S, 0, 1))
    print("wrote", out)


if __name__ == "__main__":
    main()
