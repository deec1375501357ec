"""bridge.embree agrees with the exact numpy intersector (core.paths.intersect)."""
import numpy as np
import pytest

from symplectic_raytracing.core.paths.intersect import TriangleIntersector

pytest.importorskip("embreex")
from symplectic_raytracing.bridge.embree import EmbreeIntersector  # noqa: E402


def _triangles(rng, n=6):
    centres = rng.uniform(-2, 2, (n, 1, 3))
    return centres + rng.uniform(-1, 1, (n, 3, 3))


def _compare(a, b, hit):
    np.testing.assert_array_equal(a.primitive, b.primitive)
    np.testing.assert_array_equal(a.geometry, b.geometry)
    np.testing.assert_allclose(a.t[hit], b.t[hit], rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(a.u[hit], b.u[hit], atol=1e-4)
    np.testing.assert_allclose(a.v[hit], b.v[hit], atol=1e-4)
    na = a.normal[hit] / np.linalg.norm(a.normal[hit], axis=1, keepdims=True)
    nb = b.normal[hit] / np.linalg.norm(b.normal[hit], axis=1, keepdims=True)
    np.testing.assert_allclose(np.abs(np.einsum("ij,ij->i", na, nb)), 1.0, atol=1e-5)


def _robust(exact, rows):
    """Rows whose exact hit is not within float32 noise of a triangle edge or end."""
    t = exact.t
    edge = np.minimum(np.minimum(exact.u, exact.v), 1 - exact.u - exact.v)
    return rows & (~exact.hit | ((edge > 1e-4) & (np.abs(t - 1) > 1e-4)))


def test_random_chords_agree_with_numpy():
    rng = np.random.default_rng(7)
    tri = _triangles(rng)
    geometry = np.array([0, 0, 1, 1, 2, 3], np.int32)
    exact = TriangleIntersector(tri, geometry)
    fast = EmbreeIntersector(tri.astype(np.float32), geometry)
    # Chords aimed near a random triangle's centre, some too short to reach it.
    origins = rng.uniform(-5, 5, (4000, 3))
    targets = tri.mean(axis=1)[rng.integers(0, len(tri), 4000)] + rng.normal(0, 0.3, (4000, 3))
    vectors = (targets - origins) * rng.uniform(0.3, 1.7, (4000, 1))
    tmax = np.ones(4000)
    a, b = exact(origins, vectors, tmax), fast(origins, vectors, tmax)
    assert a.t.dtype == np.float64 and b.geometry.dtype == np.int32
    keep = _robust(a, np.ones(4000, bool))
    assert a.hit.sum() > 500 and (~a.hit).sum() > 1000
    _compare(a.take(keep), b.take(keep), a.hit[keep])


def test_short_chords_miss_and_rays_to_infinity_hit():
    tri = np.array([[[0, 0, 0], [4, 0, 0], [0, 4, 0]]], np.float32)
    fast = EmbreeIntersector(tri)
    origins = np.array([[1, 1, 10], [1, 1, 10], [1, 1, 1e4]], float)
    vectors = np.array([[0, 0, -5], [0, 0, -20], [0, 0, -1e-3]], float)
    h = fast(origins, vectors, np.ones(3))
    np.testing.assert_array_equal(h.geometry, [-1, 0, -1])
    assert h.t[1] == pytest.approx(0.5) and np.isinf(h.t[0])
    far = fast(origins, vectors, np.full(3, np.inf))
    np.testing.assert_array_equal(far.primitive, [0, 0, 0])
    np.testing.assert_allclose(far.t, [2.0, 0.5, 1e7], rtol=1e-6)
    # tmax may be a scalar, mixed finite/infinite rows work
    mixed = fast(origins, vectors, np.array([1.0, 1.0, np.inf]))
    np.testing.assert_array_equal(mixed.geometry, [-1, 0, 0])


def test_random_long_rays_agree_with_numpy():
    rng = np.random.default_rng(3)
    tri = _triangles(rng)
    exact, fast = TriangleIntersector(tri), EmbreeIntersector(tri)
    origins = rng.uniform(-6, 6, (2000, 3))
    vectors = rng.normal(size=(2000, 3)) * rng.uniform(1e-3, 1e3, (2000, 1))
    tmax = np.full(2000, np.inf)
    a, b = exact(origins, vectors, tmax), fast(origins, vectors, tmax)
    keep = _robust(a, np.ones(2000, bool))
    _compare(a.take(keep), b.take(keep), a.hit[keep])


def test_empty_scene_and_empty_query():
    empty = EmbreeIntersector(np.zeros((0, 3, 3), np.float32), np.zeros(0, np.int32))
    h = empty(np.zeros((5, 3)), np.ones((5, 3)), np.ones(5))
    assert np.all(h.geometry == -1) and np.all(np.isinf(h.t))
    fast = EmbreeIntersector(np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], np.float32))
    none = fast(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    assert len(none.t) == 0 and none.normal.shape == (0, 3)


def test_degenerate_vectors_miss():
    fast = EmbreeIntersector(np.array([[[0, 0, 0], [1, 0, 0], [0, 1, 0]]], np.float32))
    h = fast(np.array([[0.2, 0.2, 0.0], [0.2, 0.2, 1.0]]),
             np.array([[0.0, 0.0, 0.0], [np.nan, 0, -1]]), np.ones(2))
    np.testing.assert_array_equal(h.geometry, [-1, -1])


def test_geometry_length_is_checked():
    with pytest.raises(ValueError, match="geometry"):
        EmbreeIntersector(np.zeros((2, 3, 3), np.float32), np.zeros(3, np.int32))


def test_repeated_chord_batches_are_independent():
    """Embree writes hit distances into the tfar array it is given: a batch must not
    see the distances of an earlier one (a reused array cut later chords short)."""
    tri = np.array([[[-1.0, -1.0, 1.0], [1.0, -1.0, 1.0], [0.0, 1.0, 1.0]]])
    e = EmbreeIntersector(tri)
    o = np.array([[0.0, 0.0, 0.0], [5.0, 5.0, 0.0]])
    first = e(o, np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 2.0]]), np.ones(2))
    assert first.t[0] == pytest.approx(0.5) and not first.hit[1]
    second = e(np.array([[0.0, 0.0, -0.25], [5.0, 5.0, 0.0]]),
               np.array([[0.0, 0.0, 2.0], [0.0, 0.0, 2.0]]), np.ones(2))
    assert second.hit[0] and second.t[0] == pytest.approx(0.625)
