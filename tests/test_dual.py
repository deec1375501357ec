"""Dual numbers: every rule of the table against finite differences and known
derivatives; nested derivatives do not confuse their perturbations."""
import numpy as np
import pytest

from symplectic_raytracing.core.paths import dual
from symplectic_raytracing.core.paths.dual import RULES, Dual, variables, value

X = np.linspace(0.3, 0.9, 7)
Y = np.linspace(1.1, 1.7, 7)

UNARY = [u for u in RULES if u.nin == 1]
BINARY = [u for u in RULES if u.nin == 2]


def fd(f, x, h=1e-6):
    return (f(x + h) - f(x - h)) / (2 * h)


@pytest.mark.parametrize("ufunc", UNARY, ids=lambda u: u.__name__)
def test_unary_rule_matches_finite_differences(ufunc):
    (x,) = variables(X)
    out = ufunc(x)
    assert isinstance(out, Dual)
    np.testing.assert_allclose(out.val, ufunc(X), rtol=1e-15)
    np.testing.assert_allclose(out.der[:, 0], fd(ufunc, X), rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("ufunc", BINARY, ids=lambda u: u.__name__)
def test_binary_rule_matches_finite_differences(ufunc):
    x, y = variables(X, Y)
    out = ufunc(x, y)
    np.testing.assert_allclose(out.val, ufunc(X, Y), rtol=1e-15)
    np.testing.assert_allclose(out.der[:, 0], fd(lambda a: ufunc(a, Y), X), rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(out.der[:, 1], fd(lambda b: ufunc(X, b), Y), rtol=1e-7, atol=1e-9)


def test_known_derivatives_of_a_composite():
    x, y = variables(X, Y)
    f = np.sin(x * y) + x ** 3 / y - np.sqrt(x) + np.arctan2(y, x) + abs(-x) + 2.0 ** x
    dfdx = np.cos(X * Y) * Y + 3 * X ** 2 / Y - 0.5 / np.sqrt(X) - Y / (X * X + Y * Y) + 1 \
        + np.log(2.0) * 2.0 ** X
    dfdy = np.cos(X * Y) * X - X ** 3 / Y ** 2 + X / (X * X + Y * Y)
    np.testing.assert_allclose(f.der[:, 0], dfdx, rtol=1e-13)
    np.testing.assert_allclose(f.der[:, 1], dfdy, rtol=1e-13)


def test_powers_special_cases_and_general():
    (x,) = variables(X)
    for n in (2, 0.5, -1, 3.7, -2.5, 1):
        out = x ** n
        np.testing.assert_allclose(out.val, X ** n)
        np.testing.assert_allclose(out.der[:, 0], n * X ** (n - 1), rtol=1e-13)
    b, e = variables(X, Y)
    np.testing.assert_allclose((b ** e).der[:, 0], Y * X ** (Y - 1), rtol=1e-13)
    np.testing.assert_allclose((b ** e).der[:, 1], np.log(X) * X ** Y, rtol=1e-13)


def test_min_max_abs_select_the_right_branch():
    x, y = variables(np.array([1.0, 3.0]), np.array([2.0, 2.0]))
    mx = np.maximum(x, y)
    mn = np.minimum(x, y)
    np.testing.assert_array_equal(mx.der, [[0, 1], [1, 0]])
    np.testing.assert_array_equal(mn.der, [[1, 0], [0, 1]])
    (z,) = variables(np.array([-2.0, 3.0]))
    np.testing.assert_array_equal(abs(z).der[:, 0], [-1, 1])


def test_comparisons_act_on_values():
    x, y = variables(np.array([1.0, 3.0]), np.array([2.0, 2.0]))
    np.testing.assert_array_equal(x < y, [True, False])
    np.testing.assert_array_equal(x >= 2.0, [False, True])


def test_where_keeps_the_chosen_branch_derivative():
    (x,) = variables(np.array([-1.0, 2.0]))
    w = dual.where(x > 0, x * x, -x)
    np.testing.assert_array_equal(w.val, [1.0, 4.0])
    np.testing.assert_array_equal(w.der[:, 0], [-1.0, 4.0])


def test_unsupported_ufunc_is_a_clear_error():
    (x,) = variables(X)
    with pytest.raises(TypeError, match="no derivative rule for numpy.floor"):
        np.floor(x)


def D(f, x):
    """Derivative of scalar f at x (x may itself be a dual): a fresh tag each call."""
    (d,) = variables(x) if not isinstance(x, Dual) else (Dual(x, (1.0,), dual.new_tag()),)
    out = f(d)
    return out.parts[0] if isinstance(out, Dual) and out.tag == d.tag else 0.0


def test_nested_perturbations_are_not_confused():
    # ForwardDiff's confusion test: d/dx [x * d/dy (x + y)] at x = 1 is 1, not 2.
    one = np.array([1.0])
    got = D(lambda x: x * D(lambda y: x + y, one), one)
    np.testing.assert_allclose(value(got), 1.0)
    # and d/dx [x * d/dy (x * y)] = d/dx x^2 = 2x
    got2 = D(lambda x: x * D(lambda y: x * y, one), np.array([3.0]))
    np.testing.assert_allclose(value(got2), 6.0)


def test_second_derivatives_with_nested_duals():
    inner = variables(X, Y)
    outer = variables(*inner)
    f = outer[0] ** 2 * outer[1] ** 3 + np.exp(outer[0] * outer[1])
    e = np.exp(X * Y)
    # outer partial a, then inner partial b: the Hessian
    h = np.array([[value(f.parts[a].parts[b]) for b in range(2)] for a in range(2)])
    np.testing.assert_allclose(h[0, 0], 2 * Y ** 3 + Y * Y * e, rtol=1e-13)
    np.testing.assert_allclose(h[0, 1], 6 * X * Y ** 2 + e + X * Y * e, rtol=1e-13)
    np.testing.assert_allclose(h[1, 0], h[0, 1], rtol=1e-13)
    np.testing.assert_allclose(h[1, 1], 6 * X ** 2 * Y + X * X * e, rtol=1e-13)


def test_inner_tag_must_be_smaller():
    outer = variables(X)[0]
    with pytest.raises(ValueError, match="smaller tag"):
        variables(outer, tag=outer.tag)


def test_unused_variables_are_structural_zeros():
    x, y, z = variables(X, Y, X)
    f = x * 2.0 + 1.0
    assert f.parts[1] is None and f.parts[2] is None
    np.testing.assert_array_equal(dual.gradient(f, len(X), 3)[:, 1:], 0.0)


# --------------------------------------------------------------- comparisons (issue 7)
def test_comparisons_act_on_values_per_ray():
    x, y = variables(np.array([0.0, 2.0, -1.0]), np.array([1.0, 2.0, 3.0]))
    np.testing.assert_array_equal(x == 0, [True, False, False])
    np.testing.assert_array_equal(x != 0, [False, True, True])
    np.testing.assert_array_equal(x == y, [False, True, False])
    np.testing.assert_array_equal(x < y, [True, False, True])
    np.testing.assert_array_equal(x >= 0.0, [True, True, False])
    # nested duals compare by their plain value too
    (inner,) = variables(np.array([1.0, 2.0]))
    (outer,) = variables(inner * inner)
    np.testing.assert_array_equal(outer == 4.0, [False, True])


def test_np_where_selects_duals_per_ray_with_the_chosen_branch_derivative():
    x, y = variables(np.array([0.0, 3.0]), np.array([2.0, 4.0]))
    r = np.sqrt(x * x + y * y)
    f = np.where(x == 0, y * y, x / r)            # ray 0: y^2, ray 1: x/r
    assert isinstance(f, Dual)
    np.testing.assert_allclose(f.val, [4.0, 0.6])
    g = dual.gradient(f, 2, 2)
    np.testing.assert_allclose(g[0], [0.0, 4.0])                    # d(y^2)
    np.testing.assert_allclose(g[1], [16 / 125, -12 / 125])         # d(x/r) at (3, 4)
    # plain arrays still take numpy's own where
    np.testing.assert_array_equal(np.where(np.array([True, False]), 1.0, 2.0), [1.0, 2.0])


def test_a_python_hamiltonian_with_a_per_ray_branch_traces():
    """n = 1 + a r^2 sin(r)/r with the removable singularity at r = 0 branched by
    np.where(r2 == 0, ...): one ray starts at the centre, one off it. (As in any
    forward-mode AD, the branch taken at r = 0 must not differentiate sqrt there.)"""
    from symplectic_raytracing import core

    def index(x, y, z, t):
        r2 = x * x + y * y + z * z
        r = np.sqrt(np.where(r2 == 0, 1.0, r2))
        return 1.0 + 0.01 * np.where(r2 == 0, 0.0, r2 * np.sin(r) / r)

    field = core.fields.medium(core.paths.profiles.from_callable(index))
    res = core.trace(field, [[0.0, 0.0, 0.0], [0.5, 0.0, -1.0]], [[0, 0, 1.0], [0, 0, 1.0]],
                     step=0.05, max_steps=40)
    assert np.all(np.isfinite(res.position)) and np.all(res.status == core.Status.MAX_STEPS)
    assert abs(res.position[0, 0]) < 1e-15          # the radial ray stays on its line
    assert res.position[1, 0] > 0.5 + 1e-3          # the other bends toward higher n (outward)


def test_the_evaluation_counter_counts_what_the_methods_declare():
    """core.paths.dual.EVALUATIONS (the benchmarks' cost axis) sees one gradient of n rays per
    kick of a separable method and one Hessian per implicit step."""
    from symplectic_raytracing import core
    from symplectic_raytracing.core.paths import integrators
    counter = dual.EVALUATIONS
    q = np.array([[0.0, -8.0, 0.5], [0.3, -7.0, 0.0]])
    d = np.array([[0.0, 1.0, 0.0], [0.1, 1.0, 0.0]])
    counter.enabled = True
    try:
        iso = core.fields.schwarzschild(1.0, form="isotropic")
        p = iso.momentum(q, d)
        counter.reset()
        integrators.get("yoshida4").step(iso, q, p, 0.1)
        assert counter.hessians == 0
        assert counter.gradients == 2 * integrators.gradient_evaluations("yoshida4", iso) == 8
        ks = core.fields.schwarzschild(1.0, form="kerr_schild")
        counter.reset()
        integrators.get("strang").step(ks, q, ks.momentum(q, d), 0.1)
        assert counter.hessians == 2                 # one per ray per step
        assert counter.gradients >= 2 * 2            # Newton residuals of both sub-steps
        # a medium's written-out force counts as a gradient too
        hot = core.fields.medium(core.paths.profiles.heat_shimmer())
        counter.reset()
        integrators.get("yoshida4").step(hot, q, hot.momentum(q, d), 0.1)
        assert counter.gradients == 2 * integrators.gradient_evaluations("yoshida4", hot) == 8
    finally:
        counter.enabled = False
        counter.reset()
    integrators.get("yoshida4").step(iso, q, p, 0.1)
    assert counter.total == 0                        # off: nothing is counted
