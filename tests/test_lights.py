"""Light settings a Cycles user sets (issue 13 item 2): area light Spread, Cast Shadow,
Temperature. Core tests against closed forms; the export ones read them from bpy."""
import numpy as np
import pytest

from symplectic_raytracing.core.paths import intersect as ci
from symplectic_raytracing.core.render import shading as sh


def _lit_scene(*lights):
    return sh.ShadingScene(materials=[sh.Material(base_color=(1.0, 1.0, 1.0))],
                           triangle_material=np.zeros(1, np.int32), lights=list(lights),
                           world=sh.World(color=(0.0, 0.0, 0.0)))


def _cycles_attenuation(cos_a, spread):
    """area.h / light.cpp transcribed line by line (one direction at a time)."""
    half = 0.5 * max(spread, 0.0)
    tan_half = np.finfo(np.float32).max if spread == np.float32(np.pi) else np.tan(half)
    norm = ((1.0 / (tan_half - half) if half > 0.05 else 3.0 / half ** 3) if half > 0
            else np.finfo(np.float32).max)
    if tan_half == 0.0:
        return np.pi if cos_a > 0.9999997 else 0.0
    sin_a = np.sqrt(max(1.0 - cos_a * cos_a, 0.0))
    return max((tan_half - sin_a / cos_a) * norm, 0.0)


# ------------------------------------------------------------------------ Spread

@pytest.mark.parametrize("spread_deg", [0.0, 2.0, 30.0, 90.0, 150.0, 179.0])
def test_spread_attenuation_is_cycles_formula(spread_deg):
    spread = np.radians(spread_deg)
    cos_a = np.cos(np.radians(np.concatenate([[0.0, 0.01, 0.5], np.linspace(1, 89.9, 40)])))
    got = sh.spread_attenuation(cos_a, spread)
    want = np.array([_cycles_attenuation(c, spread) for c in cos_a])
    # the same float64 arithmetic in another order: a few ulps
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_spread_180_is_exactly_the_light_of_before():
    """Blender's 180 deg (float32 pi) is no Spread: Light.spread clamps to pi and both
    light paths take the code of before (same floats, not just close)."""
    rng = np.random.default_rng(3)
    p = np.c_[rng.uniform(-2, 2, (50, 2)), np.zeros(50)]
    n = np.tile([0.0, 0.0, 1.0], (50, 1))
    u1, u2 = rng.random(50), rng.random(50)
    for size in (0.0, 0.7):
        a = sh.Light("AREA", (0.1, 0.2, 1.5), (0.2, 0.0, -1.0), power=80.0, size=size,
                     shape="DISK")
        b = sh.Light("AREA", (0.1, 0.2, 1.5), (0.2, 0.0, -1.0), power=80.0, size=size,
                     shape="DISK", spread=float(np.float32(np.pi)))
        assert b.spread == np.pi and not b.has_spread
        if size:
            ea, va, _ = sh.light_sample(a, p, p, n, u1, u2)
            eb, vb, _ = sh.light_sample(b, p, p, n, u1, u2)
            assert np.array_equal(va, vb)
        else:
            ea, _, _ = sh._light_irradiance(a, p, n)
            eb, _, _ = sh._light_irradiance(b, p, n)
        assert np.array_equal(ea, eb)


def test_spread_rejects_bad_values():
    with pytest.raises(ValueError, match="Light.spread"):
        sh.Light("AREA", spread=-0.1)
    with pytest.raises(ValueError, match="Light.spread"):
        sh.Light("AREA", spread=4.0)


@pytest.mark.parametrize("spread_deg", [20.0, 60.0, 120.0])
def test_spread_keeps_a_point_like_lights_power(spread_deg):
    """Cycles' normalisation keeps the power: a size-0 area light of power P at height D
    above a plane facing it puts all of P on the plane (the integral of (P / pi) cos a
    att over the hemisphere) whatever the Spread; all of it within D tan(spread/2)."""
    spread = np.radians(spread_deg)
    light = sh.Light("AREA", (0.0, 0.0, 2.0), (0.0, 0.0, -1.0), power=100.0, spread=spread)
    reach = 2.0 * np.tan(spread / 2)
    # Gauss-Legendre in rho over [0, reach]: the integrand is smooth there (the
    # attenuation's zero at the edge is simple), 400 nodes: error << 1e-9
    x, w = np.polynomial.legendre.leggauss(400)
    rho = 0.5 * reach * (x + 1)
    p = np.c_[rho, np.zeros_like(rho), np.zeros_like(rho)]
    e, _, _ = sh._light_irradiance(light, p, np.tile([0.0, 0.0, 1.0], (len(rho), 1)))
    total = np.sum(0.5 * reach * w * e[:, 0] * 2 * np.pi * rho)
    assert total == pytest.approx(100.0, rel=1e-7)
    # nothing beyond the spread's cone
    far = np.array([[reach * 1.001, 0.0, 0.0]])
    assert sh._light_irradiance(light, far, np.array([[0.0, 0.0, 1.0]]))[0][0, 0] == 0.0


def test_spread_power_taylor_branch_for_narrow_spreads():
    """Below spread/2 = 0.05 Cycles uses 3 / h^3 for 1 / (tan h - h): the power is then
    high by (tan h - h) h^-3 3 - 1 ~ 2 h^2 / 5, exactly what this gives."""
    h = 0.04
    exact = 1.0 / (np.tan(h) - h)
    assert sh.spread_normalisation(2 * h) == pytest.approx(3.0 / h ** 3, rel=1e-15)
    assert sh.spread_normalisation(2 * h) / exact - 1 == pytest.approx(0.4 * h * h, rel=0.01)


@pytest.mark.parametrize("shape,spread_deg", [("SQUARE", 60.0), ("DISK", 40.0),
                                              ("RECTANGLE", 120.0)])
def test_spread_sampled_light_keeps_its_power(shape, spread_deg):
    """A sampled area light with Spread: irradiance summed over a plane facing it,
    one random sample per point of a fine grid, equals P within 4 standard errors
    (the spread of the per-point estimates); and it is 0 beyond reach."""
    spread = np.radians(spread_deg)
    light = sh.Light("AREA", (0.0, 0.0, 1.0), (0.0, 0.0, -1.0), power=50.0, shape=shape,
                     size=1.0, size_y=0.6, spread=spread)
    half = 0.5 + np.tan(spread / 2) * 1.0 + 0.01
    k = 400
    g = (np.arange(k) + 0.5) / k * 2 * half - half
    xx, yy = np.meshgrid(g, g)
    p = np.c_[xx.ravel(), yy.ravel(), np.zeros(k * k)]
    rng = np.random.default_rng(7)
    e, vec, tmax = sh.light_sample(light, p, p, np.tile([0.0, 0.0, 1.0], (len(p), 1)),
                                   rng.random(len(p)), rng.random(len(p)))
    cell = (2 * half / k) ** 2
    total = e[:, 0].sum() * cell
    sigma = e[:, 0].std() * cell * np.sqrt(len(p))
    assert abs(total - 50.0) < 4 * sigma
    assert sigma < 0.02 * total                     # the test has teeth
    # the shadow segments end on the light
    ends = p + vec
    assert np.allclose(ends[e[:, 0] > 0, 2], 1.0)


def test_spread_zero_is_a_collimated_beam():
    """Spread 0: radiance P / (pi A) times pi straight down below the light (Cycles'
    collimated limit: irradiance P / A), nothing outside its footprint."""
    light = sh.Light("AREA", (0.0, 0.0, 3.0), (0.0, 0.0, -1.0), power=40.0, shape="SQUARE",
                     size=2.0, spread=0.0)
    p = np.array([[0.3, -0.9, 0.0], [1.2, 0.0, 0.0], [0.0, 0.0, 0.0]])
    n = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], [0.0, 0.6, 0.8]])
    e, vec, _ = sh.light_sample(light, p, p, n, np.full(3, 0.3), np.full(3, 0.8))
    want = 40.0 / 4.0
    assert e[:, 0] == pytest.approx([want, 0.0, want * 0.8], rel=1e-12)
    assert np.allclose(vec[0], (0.0, 0.0, 3.0))


# ------------------------------------------------------------------------ shadows

def test_cast_shadow_off_is_not_occluded():
    """A plane between a point light and the shading point: shadowed with Cast Shadow
    on, E = P / (4 pi d^2) with it off, and no shadow ray is cast at all."""
    calls = []

    def blocker(o, v, t):
        calls.append(len(o))
        return ci.PlaneIntersector((0, 0, 1), 1.0)(o, v, t)

    p = np.array([[0.0, 0.0, 0.0]])
    hit = ci.Hits(t=np.ones(1), geometry=np.zeros(1, np.int32),
                  primitive=np.zeros(1, np.int32), u=np.zeros(1), v=np.zeros(1),
                  normal=np.array([[0.0, 0.0, 1.0]]))
    on = sh.Light("POINT", (0, 0, 2.0), power=100.0)
    off = sh.Light("POINT", (0, 0, 2.0), power=100.0, cast_shadow=False)
    d = np.array([[0.0, 0.0, -1.0]])
    assert sh.shade_hits(p, d, hit, _lit_scene(on), blocker)[0, 0] == 0.0
    calls.clear()
    got = sh.shade_hits(p, d, hit, _lit_scene(off), blocker)[0, 0]
    assert got == pytest.approx(100.0 / (4 * np.pi * 4.0) / np.pi, rel=1e-12)
    assert calls == []
    with pytest.raises(ValueError, match="Light.cast_shadow"):
        sh.Light("POINT", cast_shadow="no")
