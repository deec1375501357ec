"""The tracer: chords reach the intersector, statuses, chunks, and argument errors."""
import numpy as np
import pytest

from symplectic_raytracing import core
from symplectic_raytracing.core import Status
from symplectic_raytracing.core.paths.intersect import Hits, PlaneIntersector, SphereIntersector


def test_flat_field_is_the_classical_ray_tracer():
    plane = PlaneIntersector([0, 0, 1], -1.0, geometry=7)
    o = np.zeros((3, 3))
    d = np.array([[0.0, 0.6, -0.8], [0.0, 0.0, 1.0], [1.0, 0.0, -1.0]])
    res = core.trace(core.fields.flat(), o, d, intersect=plane)
    np.testing.assert_array_equal(res.status, [Status.HIT, Status.ESCAPED, Status.HIT])
    np.testing.assert_allclose(res.position[0], [0, 0.75, -1.0], atol=1e-15)
    np.testing.assert_allclose(res.position[2], [1.0, 0, -1.0], atol=1e-15)
    assert res.hit.geometry[0] == 7 and res.hit.geometry[1] == -1
    assert np.all(res.steps == 0)


def test_chords_are_consecutive_and_cover_the_path():
    seen = []

    def spy(origins, vectors, tmax):
        seen.append((origins.copy(), vectors.copy(), np.array(tmax, float)))
        return Hits.misses(len(origins))

    field = core.fields.schwarzschild(1.0, form="isotropic", influence_radius=6.0)
    res = core.trace(field, [[0.0, -5.0, 0.0]], [[0.5, 1.0, 0.0]], intersect=spy, step=0.05)
    chords = [s for s in seen if np.all(s[2] == 1.0)]
    assert len(chords) == res.steps[0]
    for (o1, v1, _), (o2, _, _) in zip(chords, chords[1:]):
        np.testing.assert_allclose(o1 + v1, o2, atol=1e-14)
    # the final straight segment leaves from the last point to infinity
    assert np.isinf(seen[-1][2]).all()
    total = sum(np.linalg.norm(v) for _, v, _ in chords)
    np.testing.assert_allclose(res.path_length[0], total, rtol=1e-12)


def test_hit_on_a_sphere_behind_a_black_hole_records_the_point():
    field = core.fields.schwarzschild(1.0, form="isotropic", influence_radius=8.0)
    target = SphereIntersector([0.0, 6.0, 0.0], 1.0, geometry=2)
    res = core.trace(field, [[0.0, -6.0, 0.0], [0.0, -6.0, 0.0]],
                     [[0.35, 1.0, 0.0], [0.0, 1.0, 0.0]], intersect=target)
    assert res.status[1] == Status.CAPTURED
    if res.status[0] == Status.HIT:
        np.testing.assert_allclose(np.linalg.norm(res.position[0] - [0, 6, 0]), 1.0, atol=1e-12)
        assert res.hit.geometry[0] == 2


def test_chunking_does_not_change_results():
    field = core.fields.schwarzschild(1.0, form="isotropic", influence_radius=10.0)
    rng = np.random.default_rng(0)
    d = rng.normal(size=(37, 3))
    o = np.tile([[0.0, -6.0, 0.0]], (37, 1))
    a = core.trace(field, o, d, chunk_size=8192)
    b = core.trace(field, o, d, chunk_size=5)
    np.testing.assert_array_equal(a.status, b.status)
    np.testing.assert_allclose(a.direction, b.direction, atol=1e-14)
    np.testing.assert_array_equal(a.steps, b.steps)


def test_progress_is_reported_per_chunk():
    calls = []
    core.trace(core.fields.flat(), np.zeros((10, 3)), np.ones((10, 3)), chunk_size=4,
               progress=lambda done, total: calls.append((done, total)))
    assert calls == [(4, 10), (8, 10), (10, 10)]


def test_max_steps_and_hamiltonian_error_are_reported():
    field = core.fields.medium(core.paths.profiles.expression("1 + 0.01*sin(x)"))  # everywhere
    res = core.trace(field, [[0.0, 0.0, 0.0]], [[1.0, 0.0, 0.0]], max_steps=25, step=0.1)
    assert res.status[0] == Status.MAX_STEPS and res.steps[0] == 25
    assert 0 < res.hamiltonian_error[0] < 1e-6


def test_nan_from_the_field_is_a_failed_ray_not_an_exception():
    # n^2 < 0 past x = 1: sqrt gives NaN; the ray must end FAILED, never a NaN position
    field = core.fields.medium(core.paths.profiles.from_callable(
        lambda x, y, z, t: np.sqrt(1.0 - x)))
    res = core.trace(field, [[0.0, 0.0, 0.0]], [[1.0, 0.0, 0.0]], max_steps=500, step=0.1)
    assert res.status[0] == Status.FAILED
    assert np.all(np.isfinite(res.position)) and np.all(np.isfinite(res.direction))


@pytest.mark.parametrize("kwargs, word", [
    (dict(step=0.0), "step must be finite and > 0"),
    (dict(step=float("nan")), "step must be finite and > 0"),
    (dict(step=-0.1), "step must be finite and > 0"),
    (dict(step="big"), "step must be a number"),
    (dict(max_steps=0), r"max_steps must be an integer in \[1, 10000000\]"),
    (dict(max_steps=2.5), "max_steps must be an integer"),
    (dict(method="rk45"), "method must be one of"),
    (dict(chunk_size=0), "chunk_size must be an integer >= 1"),
    (dict(intersect=3), "intersect must be a callable"),
])
def test_bad_arguments_name_the_argument_and_range(kwargs, word):
    with pytest.raises(ValueError, match=word):
        core.trace(core.fields.flat(), np.zeros((2, 3)), np.ones((2, 3)), **kwargs)


def test_mismatched_and_malformed_arrays():
    f = core.fields.flat()
    with pytest.raises(ValueError, match="same length"):
        core.trace(f, np.zeros((2, 3)), np.ones((3, 3)))
    with pytest.raises(ValueError, match=r"directions must have shape \(N, 3\)"):
        core.trace(f, np.zeros((2, 3)), np.ones((2, 2)))
    with pytest.raises(ValueError, match="origins must be finite"):
        core.trace(f, [[np.nan, 0, 0]], [[1.0, 0, 0]])
    with pytest.raises(ValueError, match="non-zero"):
        core.trace(f, [[0.0, 0, 0]], [[0.0, 0, 0]])
    with pytest.raises(ValueError, match="q0 and p0 must have the same shape"):
        core.trace_canonical(f, np.zeros((2, 3)), np.ones((3, 3)))


def test_core_imports_with_numpy_only():
    import os
    import subprocess
    import sys
    code = ("import sys; import core; "
            "bad = [m for m in ('bpy', 'embreex', 'scipy', 'matplotlib') if m in sys.modules]; "
            "assert not bad, bad")
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    subprocess.run([sys.executable, "-c", code], cwd=root, check=True)


def test_rays_leaving_the_scene_bounds_finish_straight():
    # a medium everywhere: without bounds the ray runs to max_steps; with a box around
    # the scene it finishes as soon as it is outside and moving away
    field = core.fields.medium(core.paths.profiles.expression("1 + 0.001*z"))
    o, d = np.array([[0.0, 0.0, 1.0]]), np.array([[1.0, 0.0, 0.0]])
    free = core.trace(field, o, d, step=0.1, max_steps=200)
    boxed = core.trace(field, o, d, step=0.1, max_steps=200, bounds=[[-1, -1, -1], [2, 1, 3]])
    assert free.status[0] == Status.MAX_STEPS
    assert boxed.status[0] == Status.ESCAPED and boxed.steps[0] == 20  # x passes 2 after 20 steps of 0.1 n
    with pytest.raises(ValueError, match="bounds must be"):
        core.trace(field, o, d, bounds=[[0, 0, 0], [-1, 1, 1]])


def test_rays_never_end_in_nan():
    """Issue 11: a vanishing index (n ~ 1e-170) and a Kerr-Schild camera 1e-9 r_g outside
    the horizon used to leave NaN positions; such rays are FAILED, finite."""
    field = core.fields.medium(core.paths.profiles.expression("1e-170 + 0*z"))
    res = core.trace(field, [[0.0, 0.0, 0.0]], [[1.0, 0.0, 0.0]], step=0.1, max_steps=5)
    ks = core.fields.schwarzschild(1.0, form="kerr_schild")
    res2 = core.trace(ks, [[1 + 1e-9, 0, 0]] * 3, [[1, 0, 0], [0, 1, 0], [-1, 0, 0]],
                      method="yoshida4", max_steps=50)
    for r in (res, res2):
        for a in (r.position, r.direction, r.momentum, r.hamiltonian_error, r.path_length):
            assert not np.any(np.isnan(a))
    assert res.status[0] == Status.FAILED
    np.testing.assert_array_equal(res.position[0], [0.0, 0.0, 0.0])
