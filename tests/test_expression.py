"""Safe refractive-index expression parser (core.paths.expression)."""
import ast
import time

import numpy as np
import pytest

from symplectic_raytracing.core.paths import dual
from symplectic_raytracing.core.paths.expression import (MAX_DEPTH, MAX_LENGTH, MAX_NODES, CompiledExpression,
                             ExpressionError, compile_expression)

RNG = np.random.default_rng(1234)


def balanced_sum(leaves: int, wrap: bool = False) -> str:
    """``x + x + ...`` as a balanced tree: ``2*leaves - 1`` nodes, depth ~ log2."""
    if leaves == 1:
        return "x"
    half = leaves // 2
    text = balanced_sum(half) + "+" + balanced_sum(leaves - half, True)
    return "(" + text + ")" if wrap else text


X, Y, Z, T = (RNG.uniform(0.1, 2.0, 64) for _ in range(4))


# --------------------------------------------------------------------------- values

VALID = [
    ("1 + 0.0003*exp(-z/0.2)", None, lambda x, y, z, t: 1 + 0.0003 * np.exp(-z / 0.2)),
    ("1 + a*exp(-z/h)", {"a": 2.9e-4, "h": 0.15},
     lambda x, y, z, t: 1 + 2.9e-4 * np.exp(-z / 0.15)),
    ("sqrt(1.5 - 0.25*z**2)", None, lambda x, y, z, t: np.sqrt(1.5 - 0.25 * z ** 2)),
    ("1 + 0.01*sin(3*x + 2*t)*cos(y) - 0.002*tanh(z)", None,
     lambda x, y, z, t: 1 + 0.01 * np.sin(3 * x + 2 * t) * np.cos(y) - 0.002 * np.tanh(z)),
    ("1.0 + 1e-3 * log(1 + x*x) / (2.5E+0 + abs(y - z))", None,
     lambda x, y, z, t: 1.0 + 1e-3 * np.log(1 + x * x) / (2.5 + np.abs(y - z))),
    ("atan2(y, x) + min(x, z) - max(y, 0.5) + pow(z, 1.5)", None,
     lambda x, y, z, t: np.arctan2(y, x) + np.minimum(x, z) - np.maximum(y, 0.5)
     + np.power(z, 1.5)),
    ("-x + +y - -z", None, lambda x, y, z, t: -x + y + z),
    ("2**-2 * x ** 2 ** 0.5", None, lambda x, y, z, t: 0.25 * x ** (2 ** 0.5)),
    ("pi*e + tan(0.1*x)", None, lambda x, y, z, t: np.pi * np.e + np.tan(0.1 * x)),
    ("(1 + k*(x**2 + y**2))\n  / (1 + k)", {"k": 0.5},
     lambda x, y, z, t: (1 + 0.5 * (x ** 2 + y ** 2)) / 1.5),
    ("  1.5 ", None, lambda x, y, z, t: 1.5 + 0 * x),
]


@pytest.mark.parametrize("text, parameters, reference", VALID, ids=[v[0] for v in VALID])
def test_values_match_numpy(text, parameters, reference):
    f = compile_expression(text, parameters)
    assert isinstance(f, CompiledExpression)
    got = f(X, Y, Z, T)
    np.testing.assert_allclose(got, reference(X, Y, Z, T), rtol=1e-14, atol=1e-15)
    # scalars work too and give the same numbers
    assert float(f(X[3], Y[3], Z[3], T[3])) == pytest.approx(
        float(reference(X[3], Y[3], Z[3], T[3])), rel=1e-14)


def test_broadcasting_of_mixed_shapes():
    f = compile_expression("x + 10*y + 100*z + 1000*t")
    x = np.arange(3.0)[:, None]
    y = np.arange(4.0)[None, :]
    out = f(x, y, 0.5, 2.0)
    assert out.shape == (3, 4)
    np.testing.assert_allclose(out, x + 10 * y + 50 + 2000)


def test_constant_expression_broadcasts_to_array_inputs():
    f = compile_expression("1 + 2*3")
    assert f.is_constant
    assert f(0.0, 0.0, 0.0, 0.0) == 7.0
    out = f(np.zeros(5), 0.0, np.zeros((1, 5)), 0.0)
    assert out.shape == (1, 5) and np.all(out == 7.0)
    xd, yd, zd = dual.variables(X, Y, Z)
    out = f(xd, yd, zd, 0.0)
    assert isinstance(out, dual.Dual)
    np.testing.assert_array_equal(out.val, 7.0)
    np.testing.assert_array_equal(out.der, 0.0)
    assert out.der.shape == X.shape + (3,)


def test_metadata():
    f = compile_expression("1 + a*exp(-z/h) + 0.01*sin(x - t)", {"a": 1e-3, "h": 0.2})
    assert f.text == "1 + a*exp(-z/h) + 0.01*sin(x - t)"
    assert f.parameters == {"a": 1e-3, "h": 0.2}
    f.parameters["a"] = 99.0           # a copy: the expression is not changed
    assert f.parameters["a"] == 1e-3
    assert f.variables_used == {"x", "z", "t"}
    assert f.depends_on_time
    g = compile_expression("1.0003 - 0.0001*z")
    assert g.variables_used == {"z"} and not g.depends_on_time
    assert not g.is_constant
    assert "CompiledExpression" in repr(g)


def test_time_defaults_to_zero():
    f = compile_expression("1 + t + x")
    assert f(1.0, 0.0, 0.0) == 2.0


def test_constant_folding():
    f = compile_expression("x * (2 * pi / 4) + (sqrt(16) + max(2, 3))")
    assert f.tree() == f"((x * {np.pi / 2!r}) + 7.0)"
    assert compile_expression("2**10 + 0").tree() == "1024.0"


def test_tree_is_built_from_evaluation_nodes_not_code():
    f = compile_expression("sin(x) + y")
    # no code objects anywhere: the root is one of the module's node objects
    assert not any(isinstance(v, type((lambda: 0).__code__))
                   for v in vars(type(f._root)).values())


def test_accepts_numpy_number_parameters():
    f = compile_expression("a*x + b", {"a": np.float32(2.0), "b": np.int64(3)})
    assert f(1.0, 0.0, 0.0) == 5.0
    assert all(type(v) is float for v in f.parameters.values())


# --------------------------------------------------------------------------- derivatives

DERIVATIVE_CASES = [
    # text, parameters, value, gradient (d/dx, d/dy, d/dz)
    ("1 + a*exp(-z/h)", {"a": 3e-4, "h": 0.2},
     lambda x, y, z: 1 + 3e-4 * np.exp(-z / 0.2),
     lambda x, y, z: (0 * x, 0 * y, -3e-4 / 0.2 * np.exp(-z / 0.2))),
    ("sin(x)*cos(y) + z**3", None,
     lambda x, y, z: np.sin(x) * np.cos(y) + z ** 3,
     lambda x, y, z: (np.cos(x) * np.cos(y), -np.sin(x) * np.sin(y), 3 * z ** 2)),
    ("sqrt(x*x + y*y + z*z)", None,
     lambda x, y, z: np.sqrt(x * x + y * y + z * z),
     lambda x, y, z: tuple(c / np.sqrt(x * x + y * y + z * z) for c in (x, y, z))),
    ("log(x) / y + tanh(z) - tan(0.3*x)", None,
     lambda x, y, z: np.log(x) / y + np.tanh(z) - np.tan(0.3 * x),
     lambda x, y, z: (1 / (x * y) - 0.3 / np.cos(0.3 * x) ** 2, -np.log(x) / y ** 2,
                      1 - np.tanh(z) ** 2)),
    ("atan2(y, x) + pow(z, 1.5) + 2**x", None,
     lambda x, y, z: np.arctan2(y, x) + z ** 1.5 + 2 ** x,
     lambda x, y, z: (-y / (x * x + y * y) + np.log(2) * 2 ** x, x / (x * x + y * y),
                      1.5 * z ** 0.5)),
    ("abs(x - 1) + min(y, z) + max(y, z)*0", None,
     lambda x, y, z: np.abs(x - 1) + np.minimum(y, z),
     lambda x, y, z: (np.sign(x - 1), (y <= z).astype(float), (y > z).astype(float))),
    ("x**y", None,
     lambda x, y, z: x ** y,
     lambda x, y, z: (y * x ** (y - 1), x ** y * np.log(x), 0 * z)),
]


@pytest.mark.parametrize("text, parameters, fn, grad", DERIVATIVE_CASES,
                         ids=[c[0] for c in DERIVATIVE_CASES])
def test_dual_derivatives_match_analytic(text, parameters, fn, grad):
    f = compile_expression(text, parameters)
    xd, yd, zd = dual.variables(X, Y, Z)
    out = f(xd, yd, zd, 0.7)
    assert isinstance(out, dual.Dual)
    np.testing.assert_allclose(out.val, fn(X, Y, Z), rtol=1e-13)
    assert out.der.shape == X.shape + (3,)
    for k, expected in enumerate(grad(X, Y, Z)):
        np.testing.assert_allclose(out.der[..., k], expected, rtol=1e-12, atol=1e-14)


@pytest.mark.parametrize("text, parameters, fn, grad", DERIVATIVE_CASES,
                         ids=[c[0] for c in DERIVATIVE_CASES])
def test_finite_differences_match_analytic(text, parameters, fn, grad):
    f = compile_expression(text, parameters)
    h = 1e-6
    base = np.stack([X, Y, Z])
    for k, expected in enumerate(grad(X, Y, Z)):
        step = np.zeros((3, 1))
        step[k] = h
        plus, minus = base + step, base - step
        fd = (f(*plus, 0.7) - f(*minus, 0.7)) / (2 * h)
        fd = np.broadcast_to(fd, X.shape)
        # min/max/abs kinks are far from the sample points except ties: skip those
        ok = np.abs(base[1] - base[2]) > 1e-4
        np.testing.assert_allclose(fd[ok], np.broadcast_to(expected, X.shape)[ok],
                                   rtol=1e-6, atol=1e-8)


def test_second_derivatives_with_nested_duals():
    f = compile_expression("z*exp(-x) + y**3")
    inner = dual.variables(X, Y, Z)
    outer = dual.variables(*inner)
    out = f(*outer, 0.0)
    # d/dx at the outer level, then d/dx of that at the inner level
    dfdx = out.der[..., 0]
    np.testing.assert_allclose(dual.value(dfdx), -Z * np.exp(-X), rtol=1e-13)
    np.testing.assert_allclose(dfdx.der[..., 0], Z * np.exp(-X), rtol=1e-13)
    np.testing.assert_allclose(dfdx.der[..., 2], -np.exp(-X), rtol=1e-13)
    d2y = out.der[..., 1].der[..., 1]
    np.testing.assert_allclose(d2y, 6 * Y, rtol=1e-13)


def test_dual_with_unused_variables_and_time():
    f = compile_expression("1 + 0.01*sin(z - 2*t)")
    xd, yd, zd = dual.variables(X, Y, Z)
    out = f(xd, yd, zd, 1.5)
    np.testing.assert_allclose(out.der[..., 0], 0.0)
    np.testing.assert_allclose(out.der[..., 2], 0.01 * np.cos(Z - 3.0), rtol=1e-13)


# --------------------------------------------------------------------------- rejections

HOSTILE = [
    ("__import__('os')", "unknown function"),
    ("x.__class__", "attribute"),
    ("x[0]", "subscript"),
    ("lambda: 1", "lambda"),
    ("[i for i in x]", "comprehension"),
    ("open('f')", "unknown function"),
    ("foo + 1", "unknown name 'foo'"),
    ("9**9**9", "exponent"),
    ("10**400", "too large"),
    ("'a'", "string"),
    ("x if y else z", "conditional"),
    ("x < y", "comparison"),
    ("x == y", "comparison"),
    ("x and y", "boolean"),
    ("not x", "not"),
    ("sin(x, y)", "takes exactly 1 argument"),
    ("sin()", "takes exactly 1 argument"),
    ("atan2(x)", "takes exactly 2 arguments"),
    ("x=1", "syntax"),
    ("1 +", "syntax"),
    ("((((" * 2000, "too long"),
    ("x" * (MAX_LENGTH + 1), "too long"),
    ("x ^ 2", "**"),
    ("sin(x=1)", "keyword argument"),
    ("*x", "syntax"),
    ("sin(*x)", "starred"),
    ("", "empty"),
    ("   \n ", "empty"),
    ("True + x", "keyword"),
    ("None", "keyword"),
    ("x % 2", "modulo"),
    ("x // 2", "floor division"),
    ("x @ y", "matrix"),
    ("x | y", "bitwise"),
    ("~x", "unary"),
    ("2j * x", "complex"),
    ("1e999 * x", "too large"),
    ("(x, y)", "tuple"),
    ("{x: 1}", "dictionar"),
    ("{x}", "set"),
    ("(y := 2)", "assignment"),
    ("f'{x}'", "string"),
    ("sin", "must be called"),
    ("x.real", "attribute"),
    ("(lambda: 0)()", "only direct calls"),
    ("exp(x)(y)", "only direct calls"),
    ("1/0 + x", "division by zero"),
    ("log(0) + x", "no finite real value"),
    ("(-8)**(1/3) + x", "no finite real value"),
    ("0**-1 * x", "no finite real value"),
    ("exp(1000) + x", "no finite real value"),
    ("1e300 * 1e300 * x", "no finite real value"),
    ("e**800 + x", "too large"),
    ("pow(10, 5000) + x", "exponent"),
    ("x\x00", "control character"),
    ("import os", "syntax"),
    ("x; y", "syntax"),
    ("print(x)", "unknown function"),
    ("globals()", "unknown function"),
    ("__builtins__", "unknown name"),
    ("-" * 200 + "x", "nested too deeply"),
    ("sin(" * 120 + "x" + ")" * 120, "nested too deeply"),
    ("(" * 400 + "x" + ")" * 400, "nested"),
    ("+".join(["x"] * 400), "nested too deeply"),
    (balanced_sum(300), "too large"),
]


@pytest.mark.parametrize("text, word", HOSTILE, ids=[repr(h[0][:30]) for h in HOSTILE])
def test_rejects_hostile_and_malformed_input(text, word):
    start = time.perf_counter()
    with pytest.raises(ExpressionError) as info:
        compile_expression(text)
    elapsed = time.perf_counter() - start
    assert elapsed < 0.5, f"rejection took {elapsed:.3f} s"
    assert word.lower() in str(info.value).lower()
    error = info.value
    assert isinstance(error, ValueError)
    assert error.text == text
    assert error.column is None or 0 <= error.column <= len(text)
    assert error.message in str(error)


@pytest.mark.parametrize("text, column", [
    ("foo + 1", 0),
    ("1 + foo", 4),
    ("x ^ 2", 2),
    ("(x + 1) ^ 2", 8),
    ("x.__class__", 1),
    ("1 + x < y", 6),
    ("sin(x, y)", 0),
    ("sin(x=1)", 6),
    ("  1 + bar", 6),
    ("(1 +\n bar)", 6),
    ("1 +\r\n  bar", 7),
    ("1 + )", 4),
    ("1 +", 3),
    ("x" * 1001, MAX_LENGTH),
])
def test_error_columns(text, column):
    with pytest.raises(ExpressionError) as info:
        compile_expression(text)
    assert info.value.column == column
    assert f"column {column}" in str(info.value)


def test_unknown_name_lists_allowed_names():
    with pytest.raises(ExpressionError) as info:
        compile_expression("1 + b*z", {"a": 1.0})
    message = str(info.value)
    for name in ("'b'", "x, y, z, t", "pi", "sin", "atan2", "parameters a"):
        assert name in message


def test_hostile_power_rejected_fast():
    start = time.perf_counter()
    for text in ("9**9**9", "9**9**9**9", "pow(9, pow(9, 9))", "(10**10)**(10**10)"):
        with pytest.raises(ExpressionError):
            compile_expression(text)
    assert time.perf_counter() - start < 0.05


def test_variable_power_with_large_constant_is_allowed():
    # bounded folding concerns constants only; a variable base is evaluated by numpy
    f = compile_expression("x**2000")
    assert f(1.0, 0.0, 0.0) == 1.0


def test_limits_are_accepted_up_to_the_bound():
    text = "-" * (MAX_DEPTH - 1) + "x"
    assert compile_expression(text)(2.0, 0, 0) == (-2.0 if (MAX_DEPTH - 1) % 2 else 2.0)
    leaves = (MAX_NODES + 1) // 2          # 2*leaves - 1 <= MAX_NODES nodes
    assert compile_expression(balanced_sum(leaves))(1.0, 0, 0) == float(leaves)
    with pytest.raises(ExpressionError, match="too large"):
        compile_expression(balanced_sum(leaves + 1))


@pytest.mark.parametrize("parameters, word", [
    ({"a": float("nan")}, "finite"),
    ({"a": float("inf")}, "finite"),
    ({"a": -np.inf}, "finite"),
    ({"a": "1.0"}, "real number"),
    ({"a": True}, "real number"),
    ({"a": None}, "real number"),
    ({"a": 1 + 2j}, "real number"),
    ({"x": 1.0}, "clashes"),
    ({"t": 1.0}, "clashes"),
    ({"pi": 3.0}, "clashes"),
    ({"e": 2.0}, "clashes"),
    ({"sin": 1.0}, "clashes"),
    ({"max": 1.0}, "clashes"),
    ({"1a": 1.0}, "identifier"),
    ({"a b": 1.0}, "identifier"),
    ({"lambda": 1.0}, "identifier"),
    ({"": 1.0}, "identifier"),
    ({3: 1.0}, "identifier"),
    ({"__class__": 1.0}, "__"),
    ([("a", 1.0)], "dict"),
])
def test_rejects_bad_parameters(parameters, word):
    with pytest.raises(ExpressionError) as info:
        compile_expression("1 + x", parameters)
    assert word in str(info.value)


def test_rejects_non_string_text():
    with pytest.raises(ExpressionError, match="string"):
        compile_expression(1.0)


def test_module_never_calls_eval_exec_or_compile():
    from symplectic_raytracing.core.paths import expression as module
    source = open(module.__file__, encoding="utf-8").read()
    tree = ast.parse(source)
    called = {node.func.id for node in ast.walk(tree)
              if isinstance(node, ast.Call) and isinstance(node.func, ast.Name)}
    assert not called & {"eval", "exec", "compile", "__import__"}
    imported = {alias.name for node in ast.walk(tree)
                if isinstance(node, (ast.Import, ast.ImportFrom))
                for alias in node.names}
    assert imported <= {"annotations", "ast", "keyword", "math", "re", "numpy"}


def test_error_column_counts_characters_not_bytes():
    with pytest.raises(ExpressionError) as info:
        compile_expression("éa + foo", {"éa": 1.0})
    assert info.value.column == 5


# ------------------------------------------- defined arithmetic semantics (issue 11)
def test_division_by_zero_overflow_and_domain_follow_ieee_for_every_argument_type():
    f = compile_expression("1/x + 0*y")
    assert f(0.0, 0.0, 0.0) == np.inf and f(-0.0, 0.0, 0.0) == -np.inf
    assert compile_expression("exp(1000*x)")(1.0, 0.0, 0.0) == np.inf
    assert np.isnan(compile_expression("sqrt(x)")(-1.0, 0.0, 0.0))
    assert np.isnan(compile_expression("x/x")(0, 0, 0))              # ints too
    out = f(np.array([0.0, 2.0]), np.zeros(2), np.zeros(2))
    np.testing.assert_array_equal(out, [np.inf, 0.5])
    x, y, z = dual.variables(np.array([0.0, 2.0]), np.zeros(2), np.zeros(2))
    d = f(x, y, z)
    assert d.val[0] == np.inf and d.val[1] == 0.5


def test_min_and_max_of_a_singular_branch_keep_a_clean_derivative():
    """min(1.5, 1 + (y*y+1)/0) passed the checks, then failed every render with
    'float division by zero': it is 1.5 everywhere and renders."""
    from symplectic_raytracing import core
    f = compile_expression("min(1.5, 1 + (y*y+1)/0)")
    assert f(0.0, 0.3, 0.0) == 1.5
    x, y, z = dual.variables(np.zeros(2), np.array([0.0, 0.5]), np.zeros(2))
    g = dual.gradient(f(x, y, z), 2, 3)
    np.testing.assert_array_equal(g, np.zeros((2, 3)))
    res = core.trace(core.fields.medium(f), [[0, 0, 0]], [[1, 0, 0]], step=0.1, max_steps=5)
    assert res.status[0] == core.Status.MAX_STEPS and np.all(np.isfinite(res.position))


@pytest.mark.parametrize("text", ["(-2)**(2*z)", "pow(-3, x)", "(-0.5)**(x + y)"])
def test_a_negative_constant_base_to_a_varying_power_is_refused_where_it_is(text):
    with pytest.raises(ExpressionError, match="varying exponent") as info:
        compile_expression(text)
    assert "column" in str(info.value)
    assert compile_expression("(-2)**3 + z")(0.0, 0.0, 1.0) == -7.0    # constant: fine
