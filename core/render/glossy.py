"""Lamp highlights on the metallic and glass reflection lobes (issue 21: next-event
estimation). Lamps are not geometry, so the reflected rays :mod:`core.render.secondary`
traces never reach one: without this a rough metal floor under an area light was
0.3 % of Cycles' (tests/test_cycles.py) and glass had no glint. Each light sample of :func:`core.render.shading.surface`
(the same samples, through the same shadow test, as the diffuse base and Principled's
dielectric layer) adds, at every hit whose material is metallic or transmissive with a
roughness > 0:

* metal (weight m): GGX D G2 / (4 cos_v cos_w) x Schlick's Fresnel with F0 = the base
  colour (as the traced rays) x Cycles' multiple-scattering factor
  (:func:`core.render.principled.metal_energy`, Multiscatter GGX only), times the
  irradiance;
* glass reflection (weight (1 - m) t): the same lobe with the exact dielectric Fresnel
  at the half vector, index ``ior`` entering and ``1 / ior`` leaving; and its
  refraction lobe for lamps on the far side (tinted by the base colour).

There is no double count: a traced ray finds emitting meshes, NEE finds lamps only.
A roughness-0 lobe is a mirror: a point lamp (a delta) gives it nothing, as in Cycles;
a lamp with a size is seen in it instead (:func:`core.render.shading.lamps_seen`: the
mirror's traced ray meets the lamp's shape, as Cycles' glossy rays do). Glass also lets a lamp on the far side of its surface through its
refraction lobe (:meth:`Lobes.add_transmission`, a second shadow ray from that side):
a closed glass object's own surface blocks it on the way in (Cycles' shadow rays stop
at glass too), but from inside, at an exit surface, the lamp is seen through it (the
glint a glass ball shows where its internal reflection meets the sun).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .microfacet import dot, fresnel_dielectric, ggx_reflection, schlick, smith_lambda


@dataclass
class Lobes:
    """The metallic and glass reflection lobes at the M hit rows ``rows`` (into the N
    hits) that have a rough one: unit view ``v`` and shading normal ``n`` (M,3),
    ``alpha``, ``metal`` (m), ``glass`` ((1 - m) t), ``eta`` (M,), ``f0`` (M,3: the base
    colour), ``energy`` (M,3, the metal's multiple-scattering factor); :meth:`add`
    gathers the highlights of the light samples."""

    rows: np.ndarray
    n_hits: int
    v: np.ndarray
    n: np.ndarray
    alpha: np.ndarray
    metal: np.ndarray
    glass: np.ndarray
    eta: np.ndarray
    f0: np.ndarray
    energy: np.ndarray

    def __post_init__(self):
        self.cos_v = dot(self.v, self.n)
        self.lam_v = smith_lambda(self.cos_v, self.alpha)
        self.highlights = np.zeros((len(self.rows), 3))
        glass = np.flatnonzero(self.glass > 0)
        self._glass = glass if len(glass) else None
        #: (K,) hit rows (into the N hits) with a rough glass lobe, whose lamps on the
        #: far side of the surface shine through it (:meth:`add_transmission`), or None
        self.through = None if self._glass is None else self.rows[glass]

    def add(self, vectors, irradiance) -> None:
        """Gather one light sample per hit: ``vectors`` (N,3) towards the light,
        ``irradiance`` (N,3) on the shading normal, shadow test done."""
        e = np.asarray(irradiance, float)[self.rows]
        lit = np.flatnonzero(np.any(e > 0, axis=1))
        if not len(lit):
            return
        scalar, cos_hv = ggx_reflection(self.v[lit], self.n[lit],
                                        np.asarray(vectors, float)[self.rows[lit]],
                                        self.alpha[lit], self.cos_v[lit], self.lam_v[lit])
        f_metal = schlick(self.f0[lit], cos_hv) * self.energy[lit]
        f_glass = fresnel_dielectric(cos_hv, self.eta[lit])
        fres = (self.metal[lit, None] * f_metal
                + (self.glass[lit] * f_glass)[:, None])
        self.highlights[lit] += e[lit] * scalar[:, None] * fres

    def add_transmission(self, vectors, irradiance) -> None:
        """Gather one light sample per :attr:`through` row from the far side of the
        surface: ``vectors`` (K,3) towards the light, ``irradiance`` (K,3) on the
        reversed shading normal, shadow test done (its segment from the far side). The
        GGX refraction lobe, as the traced refractions weigh it (so that its sampled
        weight is (1 - F) G2 / G1, Cycles' convention, no eta^2 radiance scaling):
        (1 - F(v.h)) D(h) G2 |v.h| |w.h| eta^2 / (|v.n| |w.n| (v.h + eta w.h)^2)
        times the base colour, h = the unit of v + eta w turned to the normal's side,
        eta the far side's index over the view side's; 0 unless v.h > 0 > w.h."""
        g = self._glass
        e = np.asarray(irradiance, float)
        lit = np.flatnonzero(np.any(e > 0, axis=1))
        if not len(lit):
            return
        rows = g[lit]
        v, n, alpha, eta = self.v[rows], self.n[rows], self.alpha[rows], self.eta[rows]
        w = np.asarray(vectors, float)[lit]
        w = w / np.sqrt(np.maximum(dot(w, w), 1e-300))[:, None]
        h = v + eta[:, None] * w
        h = h / np.sqrt(np.maximum(dot(h, h), 1e-300))[:, None]
        h = h * np.where(dot(h, n) < 0, -1.0, 1.0)[:, None]
        cos_vh, cos_wh = dot(v, h), dot(w, h)
        cos_v, cos_w = self.cos_v[rows], -dot(w, n)
        cos_h = np.clip(dot(h, n), 0.0, 1.0)
        a2 = alpha * alpha
        t = 1.0 + (a2 - 1.0) * cos_h * cos_h
        ok = (cos_vh > 0) & (cos_wh < 0) & (cos_v > 0) & (cos_w > 0) & (alpha > 0)
        with np.errstate(divide="ignore", invalid="ignore"):
            d = a2 / (np.pi * t * t)
            g2 = 1.0 / (1.0 + self.lam_v[rows] + smith_lambda(cos_w, alpha))
            f = fresnel_dielectric(cos_vh, eta)
            btdf = ((1.0 - f) * d * g2 * cos_vh * -cos_wh * eta * eta
                    / (cos_v * cos_w * (cos_vh + eta * cos_wh) ** 2))
        btdf = np.where(ok & np.isfinite(btdf), btdf, 0.0) * self.glass[rows]
        self.highlights[rows] += e[lit] * btdf[:, None] * self.f0[rows]

    def full(self) -> np.ndarray:
        """(N,3) the gathered highlights at every hit (0 where no rough lobe)."""
        out = np.zeros((self.n_hits, 3))
        out[self.rows] = self.highlights
        return out


def lobes(scene, mat_index, directions, normals, geometric, albedo,
          outward) -> Optional["Lobes"]:
    """The rough metallic and glass lobes at N hits (``mat_index`` into
    ``scene.materials``, unit ray ``directions``, shading and geometric ``normals``
    (N,3) on the ray's side, ``albedo`` (N,3), ``outward`` a callable giving the
    outward normals of hit rows, for the glass's side), or None when no hit has one. The
    normal is the one :meth:`core.render.secondary.SecondaryRays.spawn` reflects about:
    the shading normal, the geometric one where the shading normal faces away."""
    mats = scene.materials
    rough = np.array([m.roughness for m in mats])
    metallic = np.array([m.metallic for m in mats])
    transmission = np.array([m.transmission for m in mats])
    wanted = (rough > 0) & ((metallic > 0) | (transmission > 0))
    if not wanted.any() or not len(mat_index):
        return None
    rows = np.flatnonzero(wanted[mat_index])
    if not len(rows):
        return None
    k = mat_index[rows]
    d = directions[rows]
    v = -d
    n = normals[rows].copy()
    back = dot(v, n) <= 1e-9
    n[back] = geometric[rows][back]
    ior = np.array([m.ior for m in mats])[k]
    entering = dot(outward(rows), d) < 0
    m = metallic[k]
    f0 = np.clip(albedo[rows], 0.0, None)
    energy = np.ones((len(rows), 3))
    multi = np.array([mat.specular_multiscatter for mat in mats])[k] & (m > 0)
    if multi.any():
        from .principled import metal_energy
        mu = np.clip(dot(v[multi], n[multi]), 0.0, 1.0)
        energy[multi] = metal_energy(rough[k][multi], mu, f0[multi])
    return Lobes(rows, len(mat_index), v, n, rough[k] ** 2, m,
                 (1.0 - m) * transmission[k], np.where(entering, ior, 1.0 / ior), f0,
                 energy)

