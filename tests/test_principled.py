"""The Principled BSDF's dielectric specular layer (core/render/principled.py): its tables
against direct integrations in solid angle, the lobe's normalisation, the white
furnace, Cycles' IOR mapping, and Specular IOR Level 0 as the Lambert of before."""
import numpy as np
import pytest

from symplectic_raytracing.core.render import principled as P
from symplectic_raytracing.core.render import microfacet, secondary, shading
from symplectic_raytracing.core.paths.intersect import Hits
from symplectic_raytracing.core.render.shading import Light, Material, ShadingScene, World
from symplectic_raytracing.core.paths.tracer import Tracing
from symplectic_raytracing.core.render.records import Transport


def hemisphere(n=240):
    """Unit directions (M,3) about +z and their solid-angle weights: Gauss-Legendre in
    cos(theta), midpoint in phi."""
    x, w = np.polynomial.legendre.leggauss(n)
    c, wc = 0.5 * (x + 1.0), 0.5 * w
    phi = (np.arange(2 * n) + 0.5) / (2 * n) * 2 * np.pi
    C, PH = np.meshgrid(c, phi, indexing="ij")
    weight = np.broadcast_to(wc[:, None] * (np.pi / n), C.shape).ravel()
    s = np.sqrt(1.0 - C ** 2)
    d = np.stack([s * np.cos(PH), s * np.sin(PH), C], axis=-1).reshape(-1, 3)
    return d, weight


def view(mu):
    return np.array([np.sqrt(1.0 - mu * mu), 0.0, mu])


def lobe_albedo(rough, mu, f0=1.0, eta=1.5, n=240):
    """int brdf(v, w) cos_w dw over the hemisphere (the layer's analytic lobe,
    Layer.reflect, without energy compensation): with F = 1 (f0 = 1) the
    single-scattering albedo E."""
    d, w = hemisphere(n)
    m = len(d)
    lobe = P.Layer(None, np.broadcast_to(view(mu), (m, 3)),
                   np.broadcast_to([0.0, 0, 1], (m, 3)), np.full(m, rough * rough),
                   np.full(m, eta), np.full((m, 3), f0), np.ones((m, 3)), np.zeros((m, 3)),
                   np.ones(m))
    f_cos = lobe.reflect(d, np.repeat(d[:, 2:3], 3, axis=1))    # brdf * cos_w
    return float(np.sum(f_cos[:, 0] * w))


def fresnel_factor_solid_angle(rough, mu, eta, n=240):
    """The VNDF mean of s = (F(h.v) - F0) / (1 - F0) (reflections below the horizon: 0),
    integrated over microfacet normals h in solid angle: D_v(h) = G1(v) max(h.v, 0)
    D(h) / cos_v."""
    h, w = hemisphere(n)
    v = view(mu)
    a2 = rough ** 4
    cos_vh = np.clip(h @ v, 0.0, 1.0)
    d = a2 / (np.pi * (1.0 + (a2 - 1.0) * h[:, 2] ** 2) ** 2)
    g1 = 1.0 / (1.0 + microfacet.smith_lambda(np.full(len(h), mu), rough * rough))
    dv = g1 * cos_vh * d / mu
    o_z = 2.0 * cos_vh * h[:, 2] - mu
    f0 = P.f0_from_ior(eta)
    s = np.clip((microfacet.fresnel_dielectric(cos_vh, eta) - f0) / (1 - f0), 0, 1)
    return float(np.sum(np.where(o_z > 0, s, 0.0) * dv * w))


# Table nodes (Cycles' grids: k / (n - 1)); rough lobes only, where a 240 x 480 solid
# angle grid resolves the peak (at roughness 0.2 the lobe is ~0.04 rad wide).
E_NODES = [(7, 31), (16, 31), (16, 10), (31, 20), (25, 4), (10, 16)]


@pytest.mark.parametrize("i_rough, j_mu", E_NODES)
def test_albedo_table_is_the_lobe_integrated_in_solid_angle(i_rough, j_mu):
    """ggx_E at its nodes (our VNDF quadrature, scripts/principled_tables.py) against
    the layer's lobe with F = 1 integrated over the hemisphere: two independent
    quadratures of the same integral. 1e-3: the two quadratures' error (measured
    <= 2e-4 on these nodes)."""
    rough, mu = i_rough / 31, j_mu / 31
    assert P.ggx_E(rough, mu) == pytest.approx(lobe_albedo(rough, mu), abs=1e-3)


def test_mean_albedo_table_is_the_cosine_weighted_mean():
    """ggx_Eavg(r) = int_0^1 2 mu E(mu) dmu, with E from the solid-angle integration
    (Gauss-Legendre in mu); 1.5e-3: the quadratures' error."""
    x, w = np.polynomial.legendre.leggauss(16)
    for i in (10, 20, 31):
        rough = i / 31
        eavg = sum(wk * mk * lobe_albedo(rough, mk, n=160)
                   for mk, wk in zip(0.5 * (x + 1), w))       # 2 mu dmu * 0.5 = mu w
        assert P.ggx_Eavg(rough) == pytest.approx(eavg, abs=1.5e-3)


@pytest.mark.parametrize("i_rough, j_mu, k_z", [(5, 15, 7), (10, 6, 7), (15, 10, 4),
                                                 (8, 3, 11)])
def test_fresnel_factor_table_against_solid_angle_integration(i_rough, j_mu, k_z):
    """ggx_gen_schlick_ior_s at its nodes (z = k / 15, eta = ior_from_F0(z^4)) against
    the VNDF mean integrated over microfacet normals; 1e-3: quadrature error."""
    rough, mu, z = i_rough / 15, j_mu / 15, k_z / 15
    eta = float(P.ior_from_f0(z ** 4))
    assert P.fresnel_factor_mean(rough, mu, eta) == pytest.approx(
        fresnel_factor_solid_angle(rough, mu, eta), abs=1e-3)


def test_lookup_is_cycles_multilinear_read():
    """Nodes are read exactly, midpoints are the mean of their neighbours, coordinates
    outside [0, 1] are clamped (Cycles' lookup_table_read)."""
    t = P.tables()["ggx_E"]
    assert P.ggx_E(10 / 31, 5 / 31) == t[5, 10]
    assert P.ggx_E(10.5 / 31, 5 / 31) == pytest.approx(0.5 * (t[5, 10] + t[5, 11]))
    assert P.ggx_E(2.0, -1.0) == t[0, 31]


def test_layer_index_from_ior_and_specular_ior_level():
    """Cycles: level 0.5 keeps the IOR (F0 = 0.04 at 1.5); otherwise F0 * 2 level and
    eta = ior_from_F0; level 0 or IOR 1 give eta = 1: no layer."""
    eta, f0 = P.layer_ior(1.5, 0.5)
    assert eta == 1.5 and f0 == pytest.approx(0.04)
    eta, f0 = P.layer_ior(1.5, 1.0)
    assert f0 == pytest.approx(0.08) and P.f0_from_ior(eta) == pytest.approx(0.08)
    eta, f0 = P.layer_ior(1.5, 0.25)
    assert f0 == pytest.approx(0.02) and P.f0_from_ior(eta) == pytest.approx(0.02)
    eta, _ = P.layer_ior(1 / 1.5, 0.25)                 # an index below 1 stays below
    assert eta < 1 and P.f0_from_ior(eta) == pytest.approx(0.02)
    assert P.layer_ior(1.5, 0.0)[0] == 1.0
    assert not Material(specular_ior_level=0.0).coat
    assert not Material(specular_ior_level=0.5, ior=1.0).coat
    assert not Material(specular_ior_level=0.5, metallic=1.0).coat
    assert Material(specular_ior_level=0.5).coat


def test_fresnel_mean_fit():
    """Kulla-Conty's fit of the cosine-weighted mean dielectric Fresnel (the one Cycles
    uses, so ours) against the integral itself: 7e-3, the fit's error at IOR 1.1-3
    (measured 2e-3 at 1.5, 6e-3 at 1.1 and 3)."""
    x, w = np.polynomial.legendre.leggauss(200)
    mu, wm = 0.5 * (x + 1), 0.5 * w
    for eta in (1.1, 1.5, 2.0, 3.0):
        exact = np.sum(2 * mu * microfacet.fresnel_dielectric(mu, eta) * wm)
        assert P.fresnel_mean(eta) == pytest.approx(exact, abs=7e-3)


def coat_layer(rough, mu, base=(1.0, 1.0, 1.0), n=1, **fields):
    mat = Material(base_color=base, roughness=rough, specular_ior_level=0.5, **fields)
    scene = ShadingScene([mat], [0])
    return P.layer(scene, np.zeros(n, np.int64), np.broadcast_to(-view(mu), (n, 3)).copy(),
                   np.broadcast_to([0.0, 0.0, 1.0], (n, 3)).copy())


@pytest.mark.parametrize("rough", [0.2, 0.5, 1.0])
def test_white_furnace(rough):
    """A white base under uniform light of radiance 1: the layered BRDF's albedo, base
    weight (1 - A) plus the compensated specular lobe (Layer.reflect, as surface() calls
    it, over a solid-angle grid of light directions), is <= 1 (+5e-4: the tables'
    interpolation) and = 1 within 1.1 %: what Cycles' compensation leaves (its albedo
    estimate A averages the Fresnel factor over the visible normals rather than
    weighting it by G2/G1; measured 0.990-1.0003 at these roughnesses and cosines).
    A coloured base reflects less in every channel."""
    d, w = hemisphere(200)
    # at roughness 0.2 the grid resolves the lobe down to mu = 0.3 only
    for mu in (1.0, 0.7, 0.3) if rough < 0.5 else (1.0, 0.7, 0.3, 0.1):
        lay = coat_layer(rough, mu, n=len(d))
        spec = lay.reflect(d, np.repeat(d[:, 2:3], 3, axis=1))
        total = lay.base[0] + np.sum(spec * w[:, None], axis=0)
        assert np.all(total <= 1.0 + 5e-4) and np.all(total >= 0.989), (mu, total)
        dim = coat_layer(rough, mu, base=(0.8, 0.3, 0.1), n=len(d))
        coloured = dim.base[0] * np.array([0.8, 0.3, 0.1]) + np.sum(spec * w[:, None], 0)
        assert np.all(coloured < total)


def test_ambient_furnace_through_surface():
    """No lights, a uniform world of radiance 0.7: a white base with the layer reflects
    exactly 0.7 (base (1 - A) + layer A), a grey one less, and the Lambert of before at
    level 0."""
    def shade(level, base):
        scene = ShadingScene([Material(base_color=base, specular_ior_level=level)], [0],
                             world=World(color=(0.7, 0.7, 0.7)))
        hits = Hits.misses(3)
        hits.geometry[:] = 0
        hits.primitive[:] = 0
        hits.normal[:] = (0, 0, 1)
        dirs = -np.array([view(1.0), view(0.5), view(0.1)])
        return shading.surface(np.zeros((3, 3)), dirs, hits, scene).diffuse
    assert shade(0.5, (1, 1, 1)) == pytest.approx(np.full((3, 3), 0.7), abs=1e-12)
    grey = shade(0.5, (0.5, 0.5, 0.5))
    assert np.all(grey > 0.35) and np.all(grey < 0.7)
    assert grey[2, 0] > grey[0, 0]                  # more of the layer at grazing view
    assert np.array_equal(shade(0.0, (0.5, 0.5, 0.5)), np.full((3, 3), 0.35))


def test_highlight_at_normal_incidence_closed_form():
    """Camera and point light straight above a coated floor: h = n, so D = 1 / (pi
    alpha^2), G2 = 1, F = F0 = 0.04, and the radiance is the Lambert base times (1 - A)
    plus energy * F0 D / 4 * E_irradiance, E_irr = P / (4 pi d^2)."""
    rough, d, power = 0.4, 2.0, 500.0
    mat = Material(base_color=(0.6, 0.6, 0.6), roughness=rough, specular_ior_level=0.5)
    scene = ShadingScene([mat], [0], lights=[Light("POINT", position=(0, 0, d),
                                                   power=power)],
                         world=World(color=(0, 0, 0)))
    hits = Hits.misses(1)
    hits.geometry[:] = 0
    hits.primitive[:] = 0
    hits.normal[:] = (0, 0, 1)
    out = shading.surface(np.zeros((1, 3)), np.array([[0.0, 0.0, -1.0]]), hits,
                          scene).diffuse[0]
    irr = power / (4 * np.pi * d * d)
    alpha = rough ** 2
    lay = coat_layer(rough, 1.0)
    E = P.ggx_E(rough, 1.0)
    fss = P.fresnel_mean(1.5)                      # tint 1: s_mean maps back to Fss
    fms = fss * P.ggx_Eavg(rough) / (1 - fss * (1 - P.ggx_Eavg(rough)))
    energy = (E + fms * (1 - E)) / E
    a = (E + fms * (1 - E)) * (0.04 + 0.96 * P.fresnel_factor_mean(rough, 1.0, 1.5))
    expected = 0.6 / np.pi * irr * (1 - a) + energy * 0.04 / (4 * np.pi * alpha ** 2) * irr
    assert lay.energy[0, 0] == pytest.approx(energy, rel=1e-12)
    assert out == pytest.approx(np.full(3, expected), rel=1e-9)


def test_level_zero_is_the_lambert_of_before_bit_for_bit():
    """Specular IOR Level 0 (and the core default) shades exactly as before the layer
    existed: albedo / pi * irradiance + albedo * world mean; next to a coated material
    in the same scene, its hits are untouched too."""
    lights = [Light("POINT", position=(0.3, -0.2, 2.0), power=300.0),
              Light("SUN", direction=(0.2, 0.1, -1.0), power=2.0),
              Light("AREA", position=(0, 0, 2), direction=(0, 0, -1), power=100.0,
                    size=0.5)]
    world = World(color=(0.1, 0.2, 0.3))
    plain = Material(base_color=(0.8, 0.5, 0.2), roughness=0.3)
    zero = Material(base_color=(0.8, 0.5, 0.2), roughness=0.3, specular_ior_level=0.0)
    coat = Material(base_color=(0.8, 0.5, 0.2), roughness=0.3, specular_ior_level=0.5)
    n = 64
    rng = np.random.default_rng(3)
    points = np.c_[rng.uniform(-1, 1, (n, 2)), np.zeros(n)]
    dirs = points - np.array([0.0, -3.0, 2.0])
    hits = Hits.misses(n)
    hits.geometry[:] = 0
    hits.primitive[:] = np.arange(n) % 2
    hits.normal[:] = (0, 0, 1)

    def diffuse(mats):
        scene = ShadingScene(mats, [0, 1], lights=lights, world=world)
        return shading.surface(points, dirs, hits, scene, keys=np.arange(n, dtype=np.uint64))
    before = diffuse([plain, plain]).diffuse
    assert np.array_equal(diffuse([zero, zero]).diffuse, before)
    mixed = diffuse([zero, coat]).diffuse
    assert np.array_equal(mixed[0::2], before[0::2])
    assert not np.allclose(mixed[1::2], before[1::2])
    # and the Lambert closed form for the hard lights alone
    scene = ShadingScene([zero], [0, 0], lights=lights[:2], world=world)
    s = shading.surface(points, dirs, hits, scene)
    irr = sum(shading._light_irradiance(light, points, s.normal)[0] for light in lights[:2])
    assert np.array_equal(s.diffuse, s.albedo / np.pi * irr + s.albedo * world.mean_radiance())


def test_single_scattering_ggx_has_no_compensation():
    """The node's plain GGX: no energy factor, A = mix(F0, 1, s) (Cycles' estimate, no
    E factor); Multiscatter GGX: energy > 1 and A = (E + Fms (1 - E)) mix(F0, 1, s)."""
    multi = coat_layer(0.8, 0.6)
    single = coat_layer(0.8, 0.6, specular_multiscatter=False)
    assert single.energy[0].tolist() == [1.0, 1.0, 1.0]
    s = P.fresnel_factor_mean(0.8, 0.6, 1.5)
    assert single.albedo[0] == pytest.approx(np.full(3, 0.04 + 0.96 * s), rel=1e-12)
    E = P.ggx_E(0.8, 0.6)
    assert np.all(multi.energy[0] > 1.0)
    assert multi.albedo[0] == pytest.approx(multi.energy[0] * E * single.albedo[0],
                                            rel=1e-12)


def test_tint_colours_the_layer_at_normal_incidence_only():
    """Specular Tint scales F0 (Cycles): a red tint keeps the layer white at grazing
    angles (F90 = 1) and colours it near the normal."""
    tinted = coat_layer(0.3, 1.0, specular_tint=(1.0, 0.0, 0.0))
    assert tinted.albedo[0, 0] > 10 * tinted.albedo[0, 1] and tinted.albedo[0, 1] > 0
    grazing = coat_layer(0.3, 0.05, specular_tint=(1.0, 0.0, 0.0))
    assert grazing.albedo[0, 1] > 0.5 * grazing.albedo[0, 0]


def test_bad_layer_fields():
    with pytest.raises(ValueError, match="specular_ior_level"):
        Material(specular_ior_level=-0.1)
    with pytest.raises(ValueError, match="specular_tint"):
        Material(specular_tint=(1.0, -0.5, 1.0))
    with pytest.raises(ValueError, match="specular_tint"):
        Material(specular_tint=(1.0, 1.0))
    with pytest.raises(ValueError, match="specular_multiscatter"):
        Material(specular_multiscatter="yes")


def test_metallic_mix_weights_the_layer_like_the_base():
    """Metallic m < 1: Cycles puts the dielectric layer and its base under weight
    1 - m; secondary.surface with no generations left shows (1 - m) times the layered
    dielectric (plus emission)."""
    mat = Material(base_color=(0.5, 0.5, 0.5), roughness=0.4, specular_ior_level=0.5,
                   metallic=0.3)
    scene = ShadingScene([mat], [0], lights=[Light("POINT", position=(0, 0, 2),
                                                   power=300.0)],
                         world=World(color=(0.1, 0.1, 0.1)))
    hits = Hits.misses(2)
    hits.geometry[:] = 0
    hits.primitive[:] = 0
    hits.normal[:] = (0, 0, 1)
    points = np.array([[0.0, 0, 0], [0.4, 0.2, 0]])
    dirs = np.array([[0.0, 0.3, -1.0], [0.1, 0.5, -1.0]])
    surf = shading.surface(points, dirs, hits, scene)
    rays = secondary.SecondaryRays(Tracing(None, lambda *a, **k: None), None, Transport(max_depth=0))
    colour = rays.surface(points, dirs, hits, scene)
    # plus the lamp's highlight on the metallic lobe (core.render.glossy, issue 21)
    assert colour == pytest.approx(0.7 * surf.diffuse + surf.glossy, rel=1e-12)


# ------------------------------------------- the layer's reflection, traced (issue 13)

@pytest.mark.parametrize("rough,mu", [(0.5, 0.7), (0.3, 0.4), (0.8, 1.0)])
def test_sampled_reflection_weight_averages_to_the_lobes_albedo(rough, mu):
    """Layer.sample (a GGX visible normal, the view mirrored about it, weighted by the
    remapped Fresnel, G2/G1 and the multiple-scattering factor) is an unbiased estimate
    of the light the lobe reflects: its mean weight under uniform light is the
    compensated lobe (Layer.reflect, what the highlights use) integrated over the
    hemisphere in solid angle."""
    d, w = hemisphere(200)
    lay = coat_layer(rough, mu, n=len(d))
    quadrature = np.sum(lay.reflect(d, np.repeat(d[:, 2:3], 3, axis=1)) * w[:, None], axis=0)
    k = 700                                            # a stratified k x k grid of (u1, u2)
    u1, u2 = np.meshgrid((np.arange(k) + 0.5) / k, (np.arange(k) + 0.5) / k)
    sampler = coat_layer(rough, mu, n=k * k)
    dirs, weight = sampler.sample(u1.ravel(), u2.ravel())
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=1), 1.0, rtol=1e-12)
    assert np.all(weight[dirs[:, 2] <= 0] == 0)        # nothing below the surface
    np.testing.assert_allclose(weight.mean(axis=0), quadrature, rtol=3e-3)
    # and it is close to the albedo estimate A that the base's weight 1 - A uses
    np.testing.assert_allclose(weight.mean(axis=0), sampler.albedo[0], rtol=0.02)


def coated_floor_rays(mu, n):
    """Camera rays from above onto the z = 0 floor at view cosine ``mu``."""
    d = -view(mu)
    points = np.zeros((n, 3))
    return points - 5.0 * d, np.tile(d, (n, 1))


def floor_scene(material, world):
    from symplectic_raytracing.core.paths.intersect import TriangleIntersector
    tri = np.array([[[-50, -50, 0], [50, -50, 0], [50, 50, 0]],
                    [[-50, -50, 0], [50, 50, 0], [-50, 50, 0]]], float)
    scene = ShadingScene([material], [0, 0], world=world)
    return scene, TriangleIntersector(tri)


def test_a_traced_mirror_layer_reflects_the_world_in_its_mirror_direction():
    """A black base under a roughness 0 layer (IOR 1.5) seen at a grazing cosine 0.2
    (A = F = 0.25 or more: every hit sends its ray, no roulette): the pixel is exactly
    F(mu) times the world's radiance in the mirror direction; with the reflection not
    traced it is the layer's albedo estimate A (F within 1 %) times the world's mean
    radiance instead."""
    from symplectic_raytracing import core
    h, w = 8, 16
    sky = np.ones((h, w, 4), np.float32)
    sky[:, :, 0] = np.linspace(0.1, 2.0, h)[:, None]       # redder towards the zenith
    sky[:, :, 1] = np.linspace(0.0, 1.0, w)[None, :]
    world = World(color=(0, 0, 0), texture=sky)
    mat = Material(base_color=(0, 0, 0), roughness=0.0, specular_ior_level=0.5)
    scene, tris = floor_scene(mat, world)
    mu = 0.2
    o, d = coated_floor_rays(mu, 4)
    flat = core.fields.flat()
    res = core.trace(flat, o, d, intersect=tris)
    traced = secondary.SecondaryRays(Tracing(flat), tris, Transport(coat_reflections=True))
    rgb = shading.shade(res, scene, tris, secondary=traced)[:, :3].astype(float)
    f = float(microfacet.fresnel_dielectric(np.array([mu]), 1.5)[0])
    assert f > 0.25
    mirror = d * [1, 1, -1]
    np.testing.assert_allclose(rgb, f * world.radiance(mirror), rtol=1e-6)
    mean = shading.shade(res, scene, tris, secondary=secondary.SecondaryRays(Tracing(flat), tris))[:, :3].astype(float)
    a = coat_layer(0.0, mu, base=(0, 0, 0)).albedo[0]      # the tables' A: F within 1 %
    assert abs(a[0] / f - 1) < 0.01
    np.testing.assert_allclose(mean, a * world.mean_radiance()[None, :].repeat(4, 0),
                               rtol=1e-6)


def test_traced_rough_layer_under_a_uniform_world_averages_to_the_layers_light():
    """Roughness 0.4, view cosine 0.8 (A about 0.05: one hit in five sends a ray, its
    weight raised five-fold): under a uniform world of radiance 1 the pixels average
    the base (1 - A) x albedo plus the sampled lobe's albedo, which is the world-mean
    path's value within the 1 % of Cycles' albedo estimate."""
    from symplectic_raytracing import core
    mat = Material(base_color=(0.5, 0.5, 0.5), roughness=0.4, specular_ior_level=0.5)
    scene, tris = floor_scene(mat, World(color=(1.0, 1.0, 1.0)))
    o, d = coated_floor_rays(0.8, 40000)
    flat = core.fields.flat()
    res = core.trace(flat, o, d, intersect=tris)
    traced = secondary.SecondaryRays(Tracing(flat), tris, Transport(coat_reflections=True))
    keys = traced.keys(len(o))
    rgb = shading.shade(res, scene, tris, secondary=traced, keys=keys)[:, 0].astype(float)
    lay = coat_layer(0.4, 0.8, base=(0.5, 0.5, 0.5))
    mean_path = float(lay.base[0] * 0.5 + lay.albedo[0, 0])
    se = rgb.std() / np.sqrt(len(rgb))
    picked = np.mean(rgb > np.median(rgb) + 1e-6)
    assert 0.1 < picked < 0.35                                # the roulette's share
    assert abs(rgb.mean() - mean_path) < 4.5 * se + 0.01 * lay.albedo[0, 0], (
        rgb.mean(), mean_path, se)


@pytest.mark.parametrize("bounces", [None, 0])
def test_at_the_depth_limit_the_layer_keeps_the_worlds_mean(bounces):
    """Where no reflection may be spawned (max_depth 0, or the last generation), a
    traced layer reflects the world's mean as an untraced one does, rather than nothing
    (with and without diffuse bounces: both shading paths)."""
    from symplectic_raytracing import core
    mat = Material(base_color=(0.5, 0.5, 0.5), roughness=0.4, specular_ior_level=0.5)
    scene, tris = floor_scene(mat, World(color=(1.0, 1.0, 1.0)))
    o, d = coated_floor_rays(0.8, 8)
    flat = core.fields.flat()
    res = core.trace(flat, o, d, intersect=tris)
    out = {}
    for traced in (True, False):
        sec = secondary.SecondaryRays(Tracing(flat), tris, Transport(max_depth=0, diffuse_bounces=bounces, coat_reflections=traced))
        out[traced] = shading.shade(res, scene, tris, secondary=sec, keys=sec.keys(8))
    np.testing.assert_array_equal(out[True], out[False])
    lay = coat_layer(0.4, 0.8, base=(0.5, 0.5, 0.5))
    if bounces is None:                                # the ambient path: base + layer
        np.testing.assert_allclose(out[True][:, 0], lay.base[0] * 0.5 + lay.albedo[0, 0],
                                   rtol=1e-6)
