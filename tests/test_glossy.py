"""Lamp highlights on metal and glass (core.render.glossy, issue 21 item 4): the lobe
against its closed form at the mirror direction, the metal's multiple-scattering
factor, shadows, roughness 0 and what Principled's layer shares (microfacet.ggx_reflection)."""
import numpy as np
import pytest

from symplectic_raytracing.core.paths.intersect import Hits
from symplectic_raytracing.core.render import glossy, microfacet, principled, shading
from symplectic_raytracing.core.render.shading import Light, Material, ShadingScene, World


def plane_hits(n):
    hits = Hits.misses(n)
    hits.geometry[:] = 0
    hits.primitive[:] = 0
    hits.normal[:] = (0, 0, 1)
    return hits


def sun_over(mat, view, sun_from, strength=2.0, intersect=None):
    scene = ShadingScene([mat], [0], lights=[Light("SUN", direction=-np.asarray(sun_from),
                                                   power=strength)],
                         world=World(color=(0, 0, 0)))
    d = -np.asarray(view, float)[None, :] / np.linalg.norm(view)
    return shading.surface(np.zeros((1, 3)), d, plane_hits(1), scene, intersect)


def lam(c, a):
    return 0.5 * (np.sqrt(1 + a * a * (1 - c * c) / (c * c)) - 1)


@pytest.mark.parametrize("rough", [0.3, 0.6])
def test_metal_highlight_at_the_mirror_direction_is_the_closed_form(rough):
    """View and sun mirrored about the normal: h = n, D = 1 / (pi alpha^2),
    G2 = 1 / (1 + 2 Lambda), F = Schlick(F0, cos), times Cycles' multiscatter factor
    and the sun's irradiance S cos."""
    c = np.cos(np.radians(40))
    s = np.sin(np.radians(40))
    f0 = np.array([0.9, 0.6, 0.3])
    for multi in (True, False):
        mat = Material(base_color=f0, metallic=1.0, roughness=rough,
                       specular_multiscatter=multi)
        surf = sun_over(mat, (0, -s, c), (0, s, c))
        a = rough * rough
        brdf = (1 / (np.pi * a * a)) / (1 + 2 * lam(c, a)) / (4 * c * c) * (
            f0 + (1 - f0) * (1 - c) ** 5)
        energy = principled.metal_energy(np.array([rough]), np.array([c]), f0[None])[0] \
            if multi else 1.0
        np.testing.assert_allclose(surf.glossy[0], brdf * energy * 2.0 * c, rtol=1e-9)
    assert np.all(principled.metal_energy(np.array([rough]), np.array([c]), f0[None]) > 1)


def test_glass_reflection_highlight_uses_the_exact_dielectric_fresnel():
    c = np.cos(np.radians(60))
    s = np.sin(np.radians(60))
    mat = Material(base_color=(1, 1, 1), transmission=1.0, roughness=0.2, ior=1.45)
    surf = sun_over(mat, (s, 0, c), (-s, 0, c))
    a = 0.04
    f = microfacet.fresnel_dielectric(np.array([c]), 1.45)[0]
    brdf = (1 / (np.pi * a * a)) / (1 + 2 * lam(c, a)) / (4 * c * c) * f
    np.testing.assert_allclose(surf.glossy[0], brdf * 2.0 * c, rtol=1e-9)
    # metallic m and transmission t: m metal + (1 - m) t glass
    half = Material(base_color=(1, 1, 1), metallic=0.25, transmission=0.5, roughness=0.2,
                    ior=1.45, specular_multiscatter=False)
    mixed = sun_over(half, (s, 0, c), (-s, 0, c)).glossy[0]
    metal = brdf / f * (1 + 0 * c)          # Schlick of F0 = 1 is 1
    np.testing.assert_allclose(mixed, 0.25 * metal * 2 * c + 0.75 * 0.5 * brdf * 2 * c,
                               rtol=1e-9)


def test_mirror_and_diffuse_get_no_highlight_and_a_shadow_removes_it():
    view, sun = (0, -0.6, 0.8), (0, 0.6, 0.8)
    assert sun_over(Material(metallic=1.0, roughness=0.0), view, sun).glossy is None
    assert sun_over(Material(roughness=0.4), view, sun).glossy is None

    def blocked(origins, vectors, tmax):
        hits = plane_hits(len(origins))
        hits.t[:] = 1.0
        return hits

    lit = sun_over(Material(metallic=1.0, roughness=0.4), view, sun).glossy
    dark = sun_over(Material(metallic=1.0, roughness=0.4), view, sun,
                    intersect=blocked).glossy
    assert lit[0, 0] > 0 and np.all(dark == 0)


def test_principled_layer_shares_the_ggx_evaluation():
    """Layer highlights through microfacet.ggx_reflection: a grey layer's highlight is
    that scalar times the remapped Fresnel, the compensation and the irradiance."""
    rng = np.random.default_rng(3)
    n = 50
    v = rng.normal(size=(n, 3))
    v[:, 2] = np.abs(v[:, 2]) + 0.1
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    w = rng.normal(size=(n, 3))
    normals = np.tile([0.0, 0, 1], (n, 1))
    alpha = np.full(n, 0.25)
    scalar, cos_hv = microfacet.ggx_reflection(v, normals, w, alpha, v[:, 2],
                                               microfacet.smith_lambda(v[:, 2], alpha))
    assert np.all(scalar[w[:, 2] <= 0] == 0) and np.all(scalar[w[:, 2] > 0] > 0)
    lobes = glossy.Lobes(np.arange(n), n, v, normals, alpha, np.ones(n), np.zeros(n),
                         np.full(n, 1.5), np.ones((n, 3)), np.ones((n, 3)))
    lobes.add(w, np.ones((n, 3)))
    np.testing.assert_allclose(lobes.full()[:, 0], scalar, rtol=1e-12)


def test_lamps_seen_by_straight_rays_are_the_radiance_their_sampling_integrates():
    """shading.lamps_seen: an area light's P / (pi A) from its front only, a sphere
    light's I / (pi r^2) d^2 / (d^2 + r^2), a sun's S / (pi sin^2 a) within its cone for
    escaped rays; nothing past tmax, from behind, or for lamps without a size."""
    area = Light("AREA", position=(0, 0, 2), direction=(0, 0, -1), power=100.0, size=1.0,
                 shape="SQUARE")
    o = np.zeros((4, 3))
    d = np.array([[0, 0, 1.0], [0.2, 0, 1.0], [1.0, 0, 1.0], [0, 0, -1.0]])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    got = shading.lamps_seen([area], o, d, np.full(4, np.inf))[:, 0]
    np.testing.assert_allclose(got, [100 / np.pi, 100 / np.pi, 0, 0])
    assert shading.lamps_seen([area], o[:1], d[:1], np.array([1.5]))[0, 0] == 0   # blocked
    above = Light("AREA", position=(0, 0, -2), direction=(0, 0, -1), power=100.0, size=1.0)
    assert shading.lamps_seen([above], o[3:], d[3:], np.full(1, np.inf))[0, 0] == 0  # its back
    sphere = Light("POINT", position=(0, 0, 3), power=400.0, radius=0.5)
    got = shading.lamps_seen([sphere], o[:1], d[:1], np.full(1, np.inf))[0, 0]
    assert got == pytest.approx(400 / (4 * np.pi) / (np.pi * 0.25) * 9 / 9.25)
    sun = Light("SUN", direction=(0, 0, -1), power=3.0, angle=np.radians(10))
    got = shading.lamps_seen([sun], o, d, np.array([np.inf, np.inf, np.inf, np.inf]))[:, 0]
    s2 = np.sin(np.radians(5)) ** 2
    np.testing.assert_allclose(got, [3 / (np.pi * s2), 0, 0, 0])
    assert shading.lamps_seen([sun], o[:1], d[:1], np.array([5.0]))[0, 0] == 0  # a hit first
    hard = [Light("POINT", position=(0, 0, 3)), Light("SUN", direction=(0, 0, -1))]
    assert np.all(shading.lamps_seen(hard, o, d, np.full(4, np.inf)) == 0)
    # the nearest lamp hides the one behind it
    near = Light("AREA", position=(0, 0, 1), direction=(0, 0, -1), power=10.0, size=1.0)
    got = shading.lamps_seen([area, near], o[:1], d[:1], np.full(1, np.inf))[0, 0]
    assert got == pytest.approx(10 / np.pi)
