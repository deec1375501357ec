"""Forward-mode dual numbers over numpy arrays, vectorised across rays.

A :class:`Dual` carries a value array ``val`` (one entry per ray) and ``k`` partial
derivatives ``parts``: a tuple with one entry per variable, each an array shaped like
``val``, a scalar, a dual of an inner tag, or None for a structural zero (seeds and
early operations are sparse, and skipping zeros is where much of the speed is). One
contiguous array per partial keeps numpy's inner loops long (a trailing axis of
length 3 made them slow). ``der`` stacks the partials, ``val.shape + (k,)``. Arithmetic and the
numpy ufuncs listed in :data:`RULES` apply the chain rule, so a Hamiltonian written as
plain Python/numpy code yields exact derivatives (no finite-difference error).

Derivative rules live in one table, :data:`RULES`: each ufunc maps to the partial
derivatives of its inputs, written with numpy ufuncs themselves. Because those
partials are computed with the same overloaded operations, they work when the
values are duals too, which is how second derivatives come out: a dual whose value
and partials are duals of an *inner* tag (nested duals).

Perturbation confusion (ForwardDiff's name for mixing up the epsilon of an outer
and an inner derivative) is prevented by tags: every call to :func:`variables`
gets a fresh, larger tag; a dual never contains a dual of an equal or larger tag;
combining two duals of different tags treats the smaller-tag one as a constant of
the larger.
"""
from __future__ import annotations

import contextlib
import itertools

import numpy as np

__all__ = ["Dual", "variables", "value", "where", "gradient", "RULES", "new_tag",
           "EVALUATIONS", "EvaluationCounter"]

_tags = itertools.count(1)


def new_tag() -> int:
    """A tag larger than every tag handed out before."""
    return next(_tags)


ONE = object()       # sentinel partial: d(out)/d(in) == 1, skip the multiply
MINUS_ONE = object()  # sentinel partial: -1


def _recip(x):
    """1/x with IEEE semantics for plain numbers too (1/0 = inf, never an exception)."""
    if isinstance(x, (int, float)):
        x = np.float64(x)
    with np.errstate(divide="ignore", invalid="ignore"):
        return 1.0 / x


# The table: ufunc -> one function per input, (inputs..., output) -> the partial of the
# output with respect to that input. Partials are expressions in numpy ufuncs, so they
# are themselves differentiable; only the partials of inputs that are duals are computed.
RULES = {
    np.add: (lambda a, b, out: ONE, lambda a, b, out: ONE),
    np.subtract: (lambda a, b, out: ONE, lambda a, b, out: MINUS_ONE),
    np.multiply: (lambda a, b, out: b, lambda a, b, out: a),
    np.true_divide: (lambda a, b, out: _recip(b), lambda a, b, out: -out / b),
    np.negative: (lambda a, out: MINUS_ONE,),
    np.positive: (lambda a, out: ONE,),
    np.power: (lambda a, b, out: b * a ** (b - 1), lambda a, b, out: out * np.log(a)),
    np.square: (lambda a, out: 2.0 * a,),
    np.sqrt: (lambda a, out: 0.5 / out,),
    np.cbrt: (lambda a, out: out / (3.0 * a),),
    np.exp: (lambda a, out: out,),
    np.expm1: (lambda a, out: out + 1.0,),
    np.log: (lambda a, out: _recip(a),),
    np.log1p: (lambda a, out: _recip(1.0 + a),),
    np.sin: (lambda a, out: np.cos(a),),
    np.cos: (lambda a, out: -np.sin(a),),
    np.tan: (lambda a, out: 1.0 + out * out,),
    np.tanh: (lambda a, out: 1.0 - out * out,),
    np.sinh: (lambda a, out: np.cosh(a),),
    np.cosh: (lambda a, out: np.sinh(a),),
    np.arctan: (lambda a, out: _recip(1.0 + a * a),),
    np.arcsin: (lambda a, out: _recip(np.sqrt(1.0 - a * a)),),
    np.arctan2: (lambda y, x, out: x / (x * x + y * y), lambda y, x, out: -y / (x * x + y * y)),
    np.absolute: (lambda a, out: np.sign(value(a)),),
    np.hypot: (lambda a, b, out: a / out, lambda a, b, out: b / out),
    # min/max select one input; the partial of the other is zero (ties: first input);
    # NaN in either input propagates to the value and every partial, as np.minimum /
    # np.maximum do for plain values (one rule for both paths)
    np.maximum: (lambda a, b, out: _select(_picks_first(np.maximum, a, b), a, b),
                 lambda a, b, out: _select(~_picks_first(np.maximum, a, b), a, b)),
    np.minimum: (lambda a, b, out: _select(_picks_first(np.minimum, a, b), a, b),
                 lambda a, b, out: _select(~_picks_first(np.minimum, a, b), a, b)),
}


def _picks_first(ufunc, a, b):
    """Where np.minimum / np.maximum of the values takes ``a`` (ties: ``a``)."""
    va, vb = value(a), value(b)
    return np.asarray((va <= vb) if ufunc is np.minimum else (va >= vb), bool)


def _nan_mask(a, b):
    """Where either value is NaN (None when neither is anywhere: the common case)."""
    with np.errstate(invalid="ignore"):
        mask = np.isnan(value(a)) | np.isnan(value(b))
    return mask if np.any(mask) else None


def _select(mask, a, b):
    """The 0/1 partial of a min/max input, NaN where either input's value is NaN."""
    out = np.asarray(mask, dtype=float)
    nan = _nan_mask(a, b)
    return out if nan is None else np.where(nan, np.nan, out)


def _min_max(ufunc, a, b):
    """np.minimum / np.maximum of duals: the chosen input with its partials (select,
    not multiply: the branch not taken may be inf beside a finite one and 0 * inf would
    poison the derivative); where either value is NaN the value and every partial are
    NaN, as numpy's own min/max propagate NaN (and the RULES partials say)."""
    out = where(_picks_first(ufunc, a, b), a, b)
    nan = _nan_mask(a, b)
    if nan is None:
        return out
    return out * np.where(nan, np.nan, 1.0)     # x * 1 is x exactly, NaN everywhere else


def value(x):
    """The plain value of a dual (all levels stripped), or ``x`` itself."""
    while isinstance(x, Dual):
        x = x.val
    return x


class Dual:
    """Value plus partial derivatives; see the module docstring."""

    __slots__ = ("val", "parts", "tag")
    __array_priority__ = 1000

    def __init__(self, val, parts, tag: int):
        self.val = val
        self.parts = tuple(parts)
        self.tag = tag

    @property
    def der(self):
        """Partials stacked on a trailing axis (zeros filled in); for nested duals an
        indexable whose ``[..., k]`` is the k-th partial (an inner-tag dual)."""
        if any(isinstance(c, Dual) for c in self.parts):
            return _NestedPartials(self)
        shape = np.shape(self.val)
        return np.stack([np.broadcast_to(0.0 if c is None else c, shape)
                         for c in self.parts], axis=-1).astype(float)

    # --- numpy protocol: every ufunc goes through the rule table -------------
    def __array_ufunc__(self, ufunc, method, *inputs, **kwargs):
        if method != "__call__" or kwargs:
            return NotImplemented
        rule = RULES.get(ufunc)
        if rule is None:
            raise TypeError(f"no derivative rule for numpy.{ufunc.__name__}; "
                            f"supported: {sorted(u.__name__ for u in RULES)}")
        if ufunc is np.power and not (isinstance(inputs[1], Dual)) and np.ndim(inputs[1]) == 0:
            return _power_const(inputs[0], float(inputs[1]))
        if ufunc is np.minimum or ufunc is np.maximum:
            return _min_max(ufunc, *inputs)
        return _apply(ufunc, rule, inputs)

    # --- operators ------------------------------------------------------------
    def __add__(self, o): return _apply(np.add, RULES[np.add], (self, o))
    def __radd__(self, o): return _apply(np.add, RULES[np.add], (o, self))
    def __sub__(self, o): return _apply(np.subtract, RULES[np.subtract], (self, o))
    def __rsub__(self, o): return _apply(np.subtract, RULES[np.subtract], (o, self))
    def __mul__(self, o): return _apply(np.multiply, RULES[np.multiply], (self, o))
    def __rmul__(self, o): return _apply(np.multiply, RULES[np.multiply], (o, self))
    def __truediv__(self, o): return _apply(np.true_divide, RULES[np.true_divide], (self, o))
    def __rtruediv__(self, o): return _apply(np.true_divide, RULES[np.true_divide], (o, self))
    def __neg__(self): return _apply(np.negative, RULES[np.negative], (self,))
    def __pos__(self): return self
    def __abs__(self): return _apply(np.absolute, RULES[np.absolute], (self,))

    def __pow__(self, o):
        if not isinstance(o, Dual) and np.ndim(o) == 0:
            return _power_const(self, float(o))
        return _apply(np.power, RULES[np.power], (self, o))

    def __rpow__(self, o):
        if np.ndim(o) == 0 and not isinstance(o, Dual):  # c**x = exp(x log c)
            return np.exp(self * float(np.log(o)))
        return _apply(np.power, RULES[np.power], (o, self))

    # comparisons act on values, as ForwardDiff's do: the result is a plain boolean
    # array per ray, so branches such as np.where(r == 0, a, b) select per ray
    def __lt__(self, o): return value(self) < value(o)
    def __le__(self, o): return value(self) <= value(o)
    def __gt__(self, o): return value(self) > value(o)
    def __ge__(self, o): return value(self) >= value(o)
    def __eq__(self, o): return value(self) == value(o)
    def __ne__(self, o): return value(self) != value(o)
    __hash__ = None   # compared by value, so not usable as a dict key

    def __array_function__(self, func, types, args, kwargs):
        """``np.where`` selects duals per ray (:func:`where`); every other numpy
        function keeps its plain behaviour."""
        if func is np.where and len(args) == 3 and not kwargs:
            return where(*args)
        return func._implementation(*args, **kwargs)

    def __getitem__(self, index):
        """Index the ray axes of the value and of every partial."""
        return Dual(_take(self.val, index), tuple(_take(c, index) for c in self.parts),
                    self.tag)

    @property
    def shape(self):
        return np.shape(value(self))

    def __repr__(self):
        return f"Dual(tag={self.tag}, val={self.val!r}, parts={self.parts!r})"


class _NestedPartials:
    """``d.der[..., k]`` for a dual whose partials are duals (nested derivatives)."""

    def __init__(self, d):
        self.d = d

    def __getitem__(self, index):
        if not (isinstance(index, tuple) and len(index) == 2 and index[0] is Ellipsis):
            raise IndexError("nested partials are indexed as der[..., k]")
        c = self.d.parts[index[1]]
        return 0.0 if c is None else c


def _take(a, index):
    if a is None or np.ndim(value(a)) == 0:
        return a
    return a[index]


def _power_const(x: Dual, n: float) -> Dual:
    """x**n for a constant exponent, with cheap special cases."""
    if n == 2.0:
        return x * x
    if n == 1.0:
        return x
    if n == 0.5:
        return np.sqrt(x)
    if n == -1.0:
        return 1.0 / x
    out = x.val ** n
    d = n * x.val ** (n - 1.0)
    return Dual(out, tuple(None if c is None else d * c for c in x.parts), x.tag)


def _scale(partial, comp):
    """partial * comp, skipping structural zeros and unit factors."""
    if comp is None:
        return None
    if partial is ONE:
        return comp
    if partial is MINUS_ONE:
        return -comp
    return partial * comp


def _apply(ufunc, rule, inputs):
    """Apply ``ufunc`` to inputs, some of them duals, by the chain rule.

    Only inputs carrying the largest tag present are differentiated at this level;
    smaller-tag duals ride along inside ``val`` (they are constants of this tag).
    """
    tag = max(x.tag for x in inputs if isinstance(x, Dual))
    vals = [x.val if isinstance(x, Dual) and x.tag == tag else x for x in inputs]
    out = ufunc(*vals)
    acc = None
    for x, partial in zip(inputs, rule):
        if isinstance(x, Dual) and x.tag == tag:
            part = partial(*vals, out)
            comps = tuple(_scale(part, c) for c in x.parts)
            if acc is None:
                acc = comps
            else:
                acc = tuple(b if a is None else (a if b is None else a + b)
                            for a, b in zip(acc, comps))
    return Dual(out, acc, tag)


class EvaluationCounter:
    """Process-wide count of dual-number evaluations per ray: the cost axis of the
    work-precision charts (bench/). Off by default (one flag test per seeding).

    Every seeding of variables outside a Hessian is one gradient of n rays (a kick, a
    Newton iteration, an RK stage); the nested-dual Hessian of an implicit step is
    counted once, as a Hessian. A gradient written out in full (a medium's force from
    its profile's ``index_and_gradient``) is counted by its code with
    ``count_gradient``; partly written-out ones count by their duals.
    """

    def __init__(self):
        self.enabled = False
        self.reset()

    def reset(self):
        self.gradients = 0
        self.hessians = 0
        self._depth = 0

    @property
    def total(self) -> int:
        return self.gradients + self.hessians

    def count_gradient(self, n: int) -> None:
        """One gradient of ``n`` rays computed without duals."""
        if self.enabled and self._depth == 0:
            self.gradients += int(n)

    @contextlib.contextmanager
    def hessian(self, n: int):
        """Scope of one nested-dual Hessian of ``n`` rays (its seedings are not gradients)."""
        if self.enabled:
            self.hessians += int(n)
        self._depth += 1
        try:
            yield
        finally:
            self._depth -= 1


EVALUATIONS = EvaluationCounter()


def variables(*arrays, tag: int | None = None):
    """Seed independent variables: one dual per array, partials w.r.t. all of them.

    ``variables(x, y, z)`` returns three duals with ``k = 3`` partials (unit seeds,
    stored as the scalar 1.0 and structural zeros). Arrays may themselves be duals of
    a smaller tag (nesting, for second derivatives).
    """
    k = len(arrays)
    if EVALUATIONS.enabled and EVALUATIONS._depth == 0 and k:
        EVALUATIONS.gradients += int(np.size(value(arrays[0])))
    tag = new_tag() if tag is None else tag
    out = []
    for i, a in enumerate(arrays):
        if isinstance(a, Dual):
            if a.tag >= tag:
                raise ValueError("an inner dual must carry a smaller tag than the outer one")
        else:
            a = np.asarray(a, dtype=float)
        out.append(Dual(a, tuple(1.0 if j == i else None for j in range(k)), tag))
    return tuple(out)


def where(cond, a, b):
    """Elementwise selection of duals or arrays (differentiable in the chosen branch)."""
    if not isinstance(a, Dual) and not isinstance(b, Dual):
        return np.where(cond, a, b)
    tag = max(x.tag for x in (a, b) if isinstance(x, Dual))
    k = len((a if isinstance(a, Dual) and a.tag == tag else b).parts)
    av, ap = (a.val, a.parts) if isinstance(a, Dual) and a.tag == tag else (a, (None,) * k)
    bv, bp = (b.val, b.parts) if isinstance(b, Dual) and b.tag == tag else (b, (None,) * k)
    parts = tuple(None if (x is None and y is None) else
                  where(cond, 0.0 if x is None else x, 0.0 if y is None else y)
                  for x, y in zip(ap, bp))
    return Dual(where(cond, av, bv), parts, tag)


def gradient(out, n: int, k: int) -> np.ndarray:
    """(n, k) array of the partials of ``out`` (zeros where it does not depend)."""
    g = np.zeros((n, k))
    if isinstance(out, Dual):
        for i, c in enumerate(out.parts):
            if c is not None:
                g[:, i] = value(c)
    return g
