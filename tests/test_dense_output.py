"""Chord hits moved onto the step's path (core.paths.dense_output): 4th order, on the surface."""
import numpy as np

from symplectic_raytracing import core
from symplectic_raytracing.core import Status
from symplectic_raytracing.core.paths.dense_output import HermiteStep
from symplectic_raytracing.core.paths.intersect import PlaneIntersector, TriangleIntersector


def _bent_rays():
    """A strongly graded medium (rays curve by ~0.1 rad over 10 m; not a constant force,
    whose parabolas leapfrog and a cubic would trace exactly) and a fan of rays towards
    a wall at y = 10."""
    field = core.fields.medium(core.paths.profiles.expression("1 + 0.05*sin(0.5*z + 0.2*y)"))
    elev = np.radians(np.linspace(-8.0, 8.0, 9))
    d = np.stack([0.1 * np.ones_like(elev), np.cos(elev), np.sin(elev)], axis=1)
    d /= np.linalg.norm(d, axis=1)[:, None]
    return field, np.zeros((len(d), 3)), d


def test_hermite_step_interpolates_ends_and_tangents():
    rng = np.random.default_rng(1)
    qa, qb, ma, mb = (rng.normal(size=(5, 3)) for _ in range(4))
    path = HermiteStep(qa, qb, ma, mb)
    x0, d0 = path.at(np.zeros(5))
    x1, d1 = path.at(np.ones(5))
    np.testing.assert_allclose(x0, qa, atol=1e-15)
    np.testing.assert_allclose(x1, qb, atol=1e-15)
    np.testing.assert_allclose(d0, ma, atol=1e-15)
    np.testing.assert_allclose(d1, mb, atol=1e-15)
    # c' is the derivative of c
    s, e = np.full(5, 0.3), 1e-6
    xp, xm = path.at(s + e)[0], path.at(s - e)[0]
    np.testing.assert_allclose((xp - xm) / (2 * e), path.at(s)[1], atol=1e-8)


def test_hit_points_converge_at_fourth_order_not_the_chords_second():
    field, o, d = _bent_rays()
    wall = PlaneIntersector((0, 1, 0), 10.0)
    ref = core.trace(field, o, d, method="ninestage4", step=0.01, intersect=wall)
    assert np.all(ref.status == Status.HIT)
    errs = []
    for h in (0.8, 0.4):
        r = core.trace(field, o, d, method="ninestage4", step=h, intersect=wall)
        assert np.all(r.status == Status.HIT)
        np.testing.assert_allclose(r.position[:, 1], 10.0, atol=1e-12)   # on the wall
        errs.append(np.abs(r.position - ref.position).max())
    order = np.log2(errs[0] / errs[1])
    assert order > 3.5, (errs, order)
    # the chord's sagitta at 0.8 (what a hit on the chord was off by): ~l^2 kappa / 8
    kappa = 0.025         # about |grad n| / n
    assert errs[0] < 0.01 * 0.8 ** 2 * kappa / 8, errs


def test_moved_hits_carry_the_triangle_and_barycentrics_of_the_moved_point():
    field, o, d = _bent_rays()
    # the wall as two triangles (Embree's barycentrics: P = (1-u-v) A + u B + v C)
    a, b, c, e = (np.array(p, float) for p in
                  ([-5, 10, -5], [5, 10, -5], [5, 10, 5], [-5, 10, 5]))
    tris = np.array([[a, b, c], [a, c, e]])
    r = core.trace(field, o, d, method="yoshida4", step=0.8,
                   intersect=TriangleIntersector(tris))
    assert np.all(r.status == Status.HIT)
    t = tris[r.hit.primitive]
    u, v = r.hit.u[:, None], r.hit.v[:, None]
    p = (1 - u - v) * t[:, 0] + u * t[:, 1] + v * t[:, 2]
    np.testing.assert_allclose(p, r.position, atol=1e-9)
    assert len(set(r.hit.primitive)) == 2      # the fan crosses the diagonal
    # the direction at the hit is the path's tangent, not the chord's
    ref = core.trace(field, o, d, method="ninestage4", step=0.01,
                     intersect=TriangleIntersector(tris))
    assert np.abs(r.direction - ref.direction).max() < 1e-5



def test_the_momentum_at_a_hit_is_the_photons_there():
    """The momentum reported at a hit is interpolated on the step's path too (a cubic
    Hermite in p with slopes -dK/dq), so it is the photon's at the hit point, nearly on
    the light cone (what a frequency shift at the surface reads)."""
    from symplectic_raytracing.core.paths.intersect import SphereIntersector
    field = core.fields.schwarzschild(1.0, form="kerr_schild")
    elev = np.radians(np.linspace(-20.0, 20.0, 9))
    d = np.stack([np.sin(elev), np.cos(elev), 0.3 * np.ones_like(elev)], axis=1)
    d /= np.linalg.norm(d, axis=1)[:, None]
    o = np.tile([1.0, -12.0, 0.0], (len(d), 1))
    ball = SphereIntersector([0.0, 6.0, 1.0], 2.5)
    r = core.trace(field, o, d, method="split9", intersect=ball)
    hit = r.status == Status.HIT
    assert hit.sum() >= 5
    x, p = r.position[hit], r.momentum[hit]
    # measured 3.4e-5 (the cubic in p over a whole default step); the step's end
    # momentum at the hit point gave ~5e-4
    h_hit = np.abs(field.physical(x, p))
    assert h_hit.max() < 1e-4, h_hit.max()
    # and it is tangent to the path
    v = field.velocity(x, p)
    cos = np.einsum("ij,ij->i", v, r.direction[hit]) / np.linalg.norm(v, axis=1)
    assert np.all(cos > 1 - 1e-8), cos
