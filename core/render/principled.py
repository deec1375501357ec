"""The Principled BSDF's dielectric specular layer over its diffuse base, as Cycles
4.x/5.0 builds it (issue 13): every default material has it, so without it the same
material would not look the same.

Cycles' Principled BSDF (metallic m, transmission t; the layer's weight is
(1 - m)(1 - t), :mod:`core.render.secondary` applies it):

* the layer's index: F0 = ((ior - 1) / (ior + 1))^2, scaled by 2 * Specular IOR
  Level unless the level is exactly 0.5, and eta = ior_from_F0(F0) (F0 clamped to
  0.99 there). eta = 1 (level 0, or IOR 1) means no layer at all: plain Lambert,
  bit for bit;
* its Fresnel: the real dielectric Fresnel F(h.v, eta) remapped from [F0, 1] onto
  [F0 * Specular Tint, 1] (Cycles' generalized Schlick with a negative exponent);
* GGX, alpha = roughness^2, Smith G2, with Cycles' multiple-scattering compensation
  (Multiscatter GGX, the Principled default; none for the node's plain GGX,
  ``Material.specular_multiscatter`` False): the single-scattering BRDF times
  (E + Fms (1 - E)) / E, E = ggx_E(roughness, mu) the albedo of GGX with F = 1 at
  the view cosine mu, Fms = Fss E_avg / (1 - Fss (1 - E_avg)), Fss the layer's mean
  Fresnel (Kulla-Conty fit of the dielectric's, remapped as above);
* the diffuse base under it is weighted by clamp(1 - max_channel(A), 0, 1), A the
  layer's albedo as Cycles estimates it: (E + Fms (1 - E)) * mix(F0 tint, 1, s), s
  = ggx_gen_schlick_ior_s(roughness, mu, eta) the VNDF-mean Fresnel factor.

E, E_avg and s come from core/render/principled_tables.npz (scripts/principled_tables.py:
our quadrature on Cycles' node grids), read with Cycles' bilinear / trilinear lookup.

Light: each light sample is evaluated analytically (no extra rays). What the layer
reflects of the world and the scene is traced by ``core.render.secondary`` when asked
(``SecondaryRays(coat_reflections=True)``, Blender's Specular Reflections, on by
default): :meth:`Layer.sample` draws the reflected ray from the lobe. Without it (the
core's default) the layer reflects the world's mean radiance times A
(docs/cycles.md says what that misses).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .microfacet import (basis, dot, fresnel_dielectric, ggx_reflection, reflect,
                         sample_visible_normal, smith_lambda)

_TABLES = os.path.join(os.path.dirname(os.path.abspath(__file__)), "principled_tables.npz")


def f0_from_ior(ior) -> np.ndarray:
    """Normal-incidence reflectance of a dielectric of relative index ``ior``."""
    k = (np.asarray(ior, float) - 1.0) / (np.asarray(ior, float) + 1.0)
    return k * k


def ior_from_f0(f0) -> np.ndarray:
    """The index whose F0 is ``f0`` (clamped to [0, 0.99], as Cycles)."""
    r = np.sqrt(np.clip(np.asarray(f0, float), 0.0, 0.99))
    return (1.0 + r) / (1.0 - r)


def layer_ior(ior, level):
    """(eta, F0) of the specular layer for a material's IOR and Specular IOR Level."""
    ior = np.maximum(np.asarray(ior, float), 1e-5)
    level = np.maximum(np.asarray(level, float), 0.0)
    f0 = f0_from_ior(ior)
    scaled = level != 0.5
    f0 = np.where(scaled, f0 * 2.0 * level, f0)
    eta = ior_from_f0(f0)
    eta = np.where(scaled, np.where(ior < 1.0, 1.0 / eta, eta), ior)
    return eta, f0


def fresnel_mean(eta) -> np.ndarray:
    """Cosine-weighted hemispherical mean of the dielectric Fresnel (Kulla-Conty fit,
    the one Cycles uses for its multiple-scattering Fresnel)."""
    eta = np.asarray(eta, float)
    below = 0.997118 + eta * (0.1014 - eta * (0.965241 + eta * 0.130607))
    return np.where(eta < 1.0, below, (eta - 1.0) / (4.08567 + 1.00071 * eta))


@lru_cache(maxsize=1)
def tables() -> dict:
    """The tabulated E (mu, roughness), E_avg (roughness), s (z, mu, roughness)."""
    with np.load(_TABLES) as data:
        return {k: np.asarray(data[k], np.float64) for k in data.files}


def _axis(x, size):
    x = np.clip(np.nan_to_num(np.asarray(x, float)), 0.0, 1.0) * (size - 1)
    i = np.minimum(x.astype(np.int64), size - 1)
    return i, np.minimum(i + 1, size - 1), x - i


def lookup(table, *coords) -> np.ndarray:
    """Cycles' lookup_table_read: multilinear between nodes at k / (n - 1); coords in
    the table's axis order reversed (x = last axis first)."""
    table = np.asarray(table)
    axes = [_axis(c, n) for c, n in zip(coords, table.shape[::-1])]
    out = 0.0
    for corner in range(2 ** len(axes)):
        index, weight = [], 1.0
        for d, (i0, i1, t) in enumerate(axes):
            hi = (corner >> d) & 1
            index.append(i1 if hi else i0)
            weight = weight * (t if hi else 1.0 - t)
        out = out + weight * table[tuple(index[::-1])]
    return out


def ggx_E(rough, mu):
    return lookup(tables()["ggx_E"], rough, mu)


def ggx_Eavg(rough):
    return lookup(tables()["ggx_Eavg"], rough)


def fresnel_factor_mean(rough, mu, eta):
    """VNDF-mean interpolation factor between F0 and 1 (Cycles' albedo estimate)."""
    z = np.sqrt(np.abs((eta - 1.0) / (eta + 1.0)))
    return lookup(tables()["ggx_gen_schlick_ior_s"], rough, mu, z)


def metal_energy(rough, mu, f0) -> np.ndarray:
    """(M,3) Cycles' multiple-scattering factor of a Multiscatter GGX metal
    (``microfacet_ggx_preserve_energy`` with the F82-tint Fresnel at a white tint, which
    is Schlick's): 1 + Fms (1 - E) / E, E = ggx_E(rough, mu), Fms = Fss E_avg /
    (1 - Fss (1 - E_avg)), Fss = F0 + (1 - F0) / 21 (Schlick's hemispherical mean); 1 at
    roughness 0. Without it a rough metal is darker than Cycles' (18 % at roughness 0.6)."""
    rough = np.asarray(rough, float)
    E = np.maximum(ggx_E(rough, mu), 1e-12)[:, None]
    E_avg = np.asarray(ggx_Eavg(rough), float).reshape(-1, 1)
    f0 = np.asarray(f0, float)
    fss = f0 + (1.0 - f0) / 21.0
    fms = fss * E_avg / (1.0 - fss * (1.0 - E_avg))
    return 1.0 + fms * (1.0 - E) / E


@dataclass
class Layer:
    """The specular layer at the M hit rows ``rows`` that have one (None: every hit):
    unit view ``v``, shading normal ``n`` (M,3), ``alpha``, ``eta`` (M,), ``f0`` (M,3:
    F0 times tint, clamped), ``energy`` (M,3) the multiple-scattering factor
    (E + Fms (1 - E)) / E, ``albedo`` (N,3) the layer's estimated albedo A at every hit
    (0 without a layer) and ``base`` (N,) the weight of the diffuse base under it (1
    without a layer). :meth:`add` gathers the light samples' highlights, :meth:`over`
    puts the layer over the diffuse base."""

    rows: "np.ndarray | None"
    v: np.ndarray
    n: np.ndarray
    alpha: np.ndarray
    eta: np.ndarray
    f0: np.ndarray
    energy: np.ndarray
    albedo: np.ndarray
    base: np.ndarray

    def __post_init__(self):
        self.cos_v = dot(self.v, self.n)
        self.lam_v = smith_lambda(self.cos_v, self.alpha)
        self.f0_real = f0_from_ior(self.eta)
        self.highlights = np.zeros_like(self.f0)
        # a white (or grey) tint: F and the compensation are one number per row
        self.grey = bool(np.all(self.f0 == self.f0[:, :1]))

    def take(self, idx) -> "Layer":
        """The layer at hit rows ``idx`` (indices into the N hits), for sampling its
        reflection (:meth:`sample`; the gathered highlights are not carried)."""
        idx = np.asarray(idx, np.int64)
        if self.rows is None:
            sub, rows = idx, None
        else:
            pos = np.full(len(self.base), -1, np.int64)
            pos[self.rows] = np.arange(len(self.rows))
            sub = pos[idx]
            rows = None if np.all(sub >= 0) else np.flatnonzero(sub >= 0)
            if rows is not None:
                sub = sub[rows]
        return Layer(rows, self.v[sub], self.n[sub], self.alpha[sub], self.eta[sub],
                     self.f0[sub], self.energy[sub], self.albedo[idx], self.base[idx])

    def sample(self, u1, u2):
        """One sample of the layer's reflection per layer row: (M,3) unit directions and
        (M,3) weights. The microfacet normal is drawn from GGX's visible normals (Heitz
        2018, as ``core.render.secondary``'s rough mirrors; roughness 0: the shading normal),
        the view mirrored about it, weighted by the remapped dielectric Fresnel at it
        (as the highlights), Smith's G2/G1 and the multiple-scattering factor, so the
        weight's mean over the lobe is the layer's albedo (Cycles' model; the same
        estimate of the light it reflects that Cycles' glossy sampling makes). A sample
        below the shading normal carries nothing. ``u1``, ``u2``: (M,) uniforms."""
        n, v = self.n, self.v
        h = n.copy()
        rough = np.flatnonzero(self.alpha > 0)
        if len(rough):
            tx, ty = basis(n[rough])
            vr = v[rough]
            v_local = np.stack([dot(vr, tx), dot(vr, ty), dot(vr, n[rough])], axis=1)
            hl = sample_visible_normal(v_local, self.alpha[rough], np.asarray(u1)[rough],
                                       np.asarray(u2)[rough])
            h[rough] = hl[:, :1] * tx + hl[:, 1:2] * ty + hl[:, 2:] * n[rough]
        cos_vh = np.clip(dot(v, h), 0.0, 1.0)
        d = reflect(-v, h)
        cos_d = dot(d, n)
        with np.errstate(divide="ignore", invalid="ignore"):
            g = np.where(self.alpha > 0, (1.0 + self.lam_v) / (
                1.0 + self.lam_v + smith_lambda(cos_d, self.alpha)), 1.0)
            f = fresnel_dielectric(cos_vh, self.eta)
            s = np.clip(np.where(self.f0_real < 1, (f - self.f0_real) / (1.0 - self.f0_real),
                                 1.0), 0.0, 1.0)
        g = np.where((cos_d > 0) & (self.cos_v > 0), g, 0.0)
        fres = self.f0 + (1.0 - self.f0) * s[:, None]
        return d, fres * self.energy * g[:, None]

    def _take(self, a):
        a = np.asarray(a, float)
        return a if self.rows is None else a[self.rows]

    def _lobe(self, vectors, irradiance) -> np.ndarray:
        """(M,3) highlight of one light sample per layer row (see :meth:`reflect`)."""
        scalar, cos_hv = ggx_reflection(self.v, self.n, self._take(vectors), self.alpha,
                                        self.cos_v, self.lam_v)
        with np.errstate(divide="ignore", invalid="ignore"):
            f = fresnel_dielectric(cos_hv, self.eta)
            s = np.clip(np.where(self.f0_real < 1, (f - self.f0_real) / (1.0 - self.f0_real),
                                 1.0), 0.0, 1.0)
        if self.grey:
            f0 = self.f0[:, 0]
            k = scalar * (f0 + (1.0 - f0) * s) * self.energy[:, 0]
            return self._take(irradiance) * k[:, None]
        fres = self.f0 + (1.0 - self.f0) * s[:, None]
        return self._take(irradiance) * (scalar[:, None] * fres * self.energy)

    def add(self, vectors, irradiance) -> None:
        """Gather the highlight of one light sample per hit: ``vectors`` (N,3) towards
        the light (any length), ``irradiance`` (N,3) on the shading normal (the light's
        cosine included), as :func:`core.render.shading.surface`'s light loop has them."""
        self.highlights += self._lobe(vectors, irradiance)

    def reflect(self, vectors, irradiance) -> np.ndarray:
        """(N,3) light the layer reflects to the viewer from one light sample per hit
        (the compensated GGX lobe times the irradiance; 0 where there is no layer)."""
        lobe = self._lobe(vectors, irradiance)
        if self.rows is None:
            return lobe
        out = np.zeros((len(self.base), 3))
        out[self.rows] = lobe
        return out

    def over(self, diffuse, world_mean) -> np.ndarray:
        """(N,3) the layer over the ``diffuse`` base (N,3): base * (1 - max A) plus the
        gathered highlights plus the world's mean radiance times A."""
        out = diffuse * self.base[:, None] + self.albedo * world_mean
        if self.rows is None:
            out += self.highlights
        else:
            out[self.rows] += self.highlights
        return out


def layer(scene, mat_index, directions, normals) -> "Layer | None":
    """The specular layer at hits (``mat_index`` (N,) into ``scene.materials``, unit
    ray ``directions`` and shading ``normals`` (N,3)); None when no hit has one (then
    shading is the Lambert of before, bit for bit). What depends on the material alone
    (index, F0, E_avg, Fms, the Fresnel table's slice at its index) is computed once
    per material, the view-dependent E and s per hit."""
    mats = scene.materials
    coated = [k for k, m in enumerate(mats) if m.coat]
    n_hits = len(mat_index)
    if not coated or not n_hits:
        return None
    has = np.zeros(len(mats), bool)
    has[coated] = True
    rows = np.flatnonzero(has[mat_index])
    if not len(rows):
        return None
    every = len(rows) == n_hits
    v = -directions if every else -directions[rows]
    n = normals if every else normals[rows]
    mu = np.clip(np.einsum("ij,ij->i", v, n), 0.0, 1.0)
    k_rows = mat_index[rows]
    m_rows = len(rows)
    alpha, eta = np.empty(m_rows), np.empty(m_rows)
    f0t, energy, a = np.empty((m_rows, 3)), np.empty((m_rows, 3)), np.empty((m_rows, 3))
    s_table = tables()["ggx_gen_schlick_ior_s"]
    for k in coated:
        sel = slice(None) if len(coated) == 1 else np.flatnonzero(k_rows == k)
        mat = mats[k]
        rough = mat.roughness
        eta_k, f0 = layer_ior(mat.ior, mat.specular_ior_level)
        f0_k = np.clip(f0 * mat.specular_tint, 0.0, 1.0)
        f0_real = f0_from_ior(eta_k)
        z = float(np.sqrt(abs((eta_k - 1.0) / (eta_k + 1.0))))
        i0, i1, t = _axis(z, s_table.shape[0])
        s_k = lookup((1.0 - t) * s_table[i0] + t * s_table[i1], rough, mu[sel])
        if mat.specular_multiscatter:
            E = lookup(tables()["ggx_E"], rough, mu[sel])
            E_avg = float(ggx_Eavg(rough))
            s_mean = np.clip((fresnel_mean(eta_k) - f0_real) / max(1.0 - f0_real, 1e-12),
                             0.0, 1.0)
            fss = f0_k + (1.0 - f0_k) * s_mean
            fms = fss * E_avg / (1.0 - fss * (1.0 - E_avg))
            dark = E[:, None] + fms * (1.0 - E[:, None])      # Cycles' weight * darkening
            energy[sel] = dark / np.maximum(E, 1e-12)[:, None]
        else:                                                  # GGX: no compensation
            dark = 1.0
            energy[sel] = 1.0
        alpha[sel], eta[sel], f0t[sel] = rough * rough, eta_k, f0_k
        a[sel] = dark * (f0_k + (1.0 - f0_k) * s_k[:, None])
    if every:
        albedo, base = a, np.clip(1.0 - np.max(a, axis=1), 0.0, 1.0)
    else:
        albedo = np.zeros((n_hits, 3))
        albedo[rows] = a
        base = np.ones(n_hits)
        base[rows] = np.clip(1.0 - np.max(a, axis=1), 0.0, 1.0)
    return Layer(None if every else rows, v, n, alpha, eta, f0t, energy, albedo, base)
