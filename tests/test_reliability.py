"""Reliability suite (issue 11): hostile input never crashes, never runs code, never
ends in NaN, and every refusal names what is wrong.

- a grammar fuzzer for refractive-index expressions (hypothesis, bounded in time): an
  expression is refused with an ExpressionError at entry, or it evaluates for floats,
  arrays and duals without raising, and traces without NaN;
- the settings matrix at min / max / just outside / absurd values: a plan or a
  SettingsError naming the setting, never another exception;
- faults inside a render: an exception in the intersector reaches the caller, a render
  with every ray failing still gives finite, visibly marked pixels.
"""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from symplectic_raytracing import core
from symplectic_raytracing.core.paths import dual
from symplectic_raytracing.core.paths.expression import ExpressionError, compile_expression
from symplectic_raytracing.pipeline import settings as settings_mod
from symplectic_raytracing.core.paths.tracer import Tracing
from symplectic_raytracing.core.render.records import Frame, Scene

# ------------------------------------------------------------------ expression fuzzer
_atoms = st.one_of(
    st.sampled_from(["x", "y", "z", "t", "pi", "e", "0", "1", "-1", "0.5", "1e300", "1e-300",
                     "2", "1e308"]),
    st.floats(allow_nan=False, allow_infinity=False, width=32).map(lambda v: repr(float(v))),
    st.sampled_from(["__import__", "os", "open", "q", "nan", "inf", "x.real", "'a'", "[1]"]),
)
_functions = ["sin", "cos", "tan", "tanh", "exp", "log", "sqrt", "abs", "atan2", "min", "max",
              "pow", "evil", "getattr"]


def _expressions():
    return st.recursive(
        _atoms,
        lambda inner: st.one_of(
            st.tuples(inner, st.sampled_from(["+", "-", "*", "/", "**", "^", "//", "%", "<"]),
                      inner).map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
            st.tuples(st.sampled_from(_functions), st.lists(inner, min_size=1, max_size=3))
            .map(lambda t: f"{t[0]}({', '.join(t[1])})"),
            inner.map(lambda s: f"-{s}"),
        ),
        max_leaves=12)


def _evaluations(f):
    x = np.array([0.0, 0.3, -2.0, 1e3])
    yield f(0.0, 0.0, 0.0, 0.0)
    yield f(x, x[::-1], x * 0.5, 1.0)
    d = dual.variables(x, x[::-1], x * 0.5)
    yield f(d[0], d[1], d[2], 0.0)


@pytest.mark.slow
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_expressions())
def test_fuzzed_expressions_are_refused_or_evaluate_and_trace(text):
    try:
        f = compile_expression(text)
    except ExpressionError as exc:
        assert str(exc).startswith("expression") and len(str(exc)) < 600
        return
    for value in _evaluations(f):              # never an exception, IEEE values only
        v = np.asarray(dual.value(value), float)
        assert v.dtype == float
    field = core.fields.medium(f)
    try:
        res = core.trace(field, [[0.1, 0.2, 0.3]], [[1.0, 0.0, 0.0]], step=0.1, max_steps=8)
    except ValueError as exc:                  # e.g. n <= 0 at the camera: said in words
        assert "refractive index" in str(exc)
        return
    for a in (res.position, res.direction, res.momentum):
        assert not np.any(np.isnan(a))
    assert res.status[0] in (core.Status.MAX_STEPS, core.Status.FAILED, core.Status.ESCAPED,
                             core.Status.HIT)


def test_hostile_expressions_never_run_code():
    for text in ("__import__('os').system('true')", "open('x').read()", "().__class__",
                 "getattr(x, 'real')", "x.real", "[1][0]", "lambda: 1", "x if y else z"):
        with pytest.raises(ExpressionError):
            compile_expression(text)


# ------------------------------------------------------------------ settings matrix
def _base(**changes):
    s = {"phenomenon": "BLACK_HOLE", "bh_radius": 1.0, "bh_form": "ISOTROPIC",
         "bh_tracer": "GENERAL", "bh_influence": 0.0, "profile": "HEAT_SHIMMER",
         "ground_celsius": 55.0, "air_celsius": 25.0, "layer_height": 0.15,
         "pressure_hpa": 1013.25, "ground_z": 0.0, "turbulence_kelvin": 0.0,
         "turbulence_scale": 0.5, "wind": (1.0, 0.0), "mirage_camera_height": 0.0,
         "expression": "1 + 0.01*exp(-z)", "integrator": "AUTO", "step": 0.0,
         "max_steps": 0, "samples": 1, "seed": 0, "image_name": "Symplectic Render",
         "diagnostics": False, "center": (0.0, 0.0, 0.0), "time": 0.0}
    s.update(changes)
    return s


_VALUES = [-1e308, -1.0, -1e-12, 0.0, 1e-12, 0.5, 1.0, 3.0, 1e6, 1e308, math.nan, math.inf,
           -math.inf, "text", None, (1, 2)]
_KEYS = ["bh_radius", "bh_spin", "bh_influence", "step", "max_steps", "samples", "seed", "ground_celsius",
         "air_celsius", "layer_height", "pressure_hpa", "turbulence_kelvin",
         "turbulence_scale", "mirage_camera_height", "time"]


@pytest.mark.parametrize("phenomenon", ["BLACK_HOLE", "MEDIUM"])
@pytest.mark.parametrize("key", _KEYS)
def test_every_setting_at_every_extreme_gives_a_plan_or_a_named_refusal(key, phenomenon):
    for value in _VALUES:
        s = _base(phenomenon=phenomenon, **{key: value})
        try:
            settings_mod.plan_render(s, resolution=(64, 48), camera_location=(0.0, -8.0, 1.0),
                                     camera_height=1.0)
        except ValueError as exc:
            message = str(exc)
            assert message and "\n" not in message and len(message) < 400, (key, value, message)
        except (TypeError, OverflowError) as exc:            # not a number at all
            pytest.fail(f"{key}={value!r}: {type(exc).__name__}: {exc}")


@pytest.mark.parametrize("key, value", [("bh_form", "BOYER_LINDQUIST"), ("bh_tracer", "FAST"),
                                        ("integrator", "LEAPFROG"), ("phenomenon", "WORM"),
                                        ("profile", "SOUP")])
def test_unknown_choices_a_blend_can_carry_are_named(key, value):
    s = _base(phenomenon="MEDIUM" if key == "profile" else "BLACK_HOLE")
    s[key] = value
    message = settings_mod.check_settings(s)
    assert message and repr(value) in message and "choose one of" in message


# ------------------------------------------------------------------ faults mid-render
def test_an_exception_inside_the_intersector_reaches_the_caller():
    def broken(o, v, t):
        raise RuntimeError("intersector exploded")
    field = core.fields.medium(core.paths.profiles.expression("1 + 0.01*z"))
    with pytest.raises(RuntimeError, match="intersector exploded"):
        core.trace(field, [[0, 0, 1.0]], [[1, 0, 0]], step=0.1, max_steps=5, intersect=broken)


def test_a_render_where_every_ray_fails_is_finite_and_marked():
    from symplectic_raytracing.core.render.camera import CameraModel
    from symplectic_raytracing.core.render.shading import Material, ShadingScene, World
    from symplectic_raytracing.pipeline.job import RenderJob
    m = np.eye(4)
    m[2, 3] = 1.0
    cam = CameraModel(matrix_world=m, resolution_x=8, resolution_y=6)
    o, d = cam.rays(1, 0)
    field = core.fields.medium(core.paths.profiles.expression("sqrt(x - 100)"))   # NaN everywhere
    scene = ShadingScene([Material()], np.zeros(0, np.int32), None, [], World())
    job = RenderJob(Tracing(field, None, {"method": "strang", "step": 0.1, "max_steps": 5}), Scene(scene, core.paths.intersect.no_intersector), Frame((o, d), 8, 6, samples=1))
    with pytest.raises(ValueError, match="refractive index"):
        field.check_observer(o)                 # the operator refuses it up front...
    job.field = core.fields.medium(core.paths.profiles.expression("1 + 0*sqrt(z - 0.5)"))
    job.trace_options["max_steps"] = 20         # the rays reach z < 0.5 after 5 steps
    job.run()                                   # ... and NaN mid-path fails rays visibly
    img = job.image()
    assert np.all(np.isfinite(img))
    assert job.stats()["failed_rays"] == 48
    np.testing.assert_array_equal(img[..., :3].reshape(-1, 3), [[1.0, 0.0, 1.0]] * 48)
