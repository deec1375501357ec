"""Integrators for Hamilton's equations dq/dl = dH/dp, dp/dl = -dH/dq over batches.

Every symplectic method here is a composition of one base step:

* separable H = T(p) + V(q): kicks p -= c h dV/dq and drifts q += c h dT/dp, both
  exact flows; symplectic Euler (the paper's eq. 9) is kick-then-drift and the
  symmetric Strang step is kick(h/2) drift(h) kick(h/2) (eq. 11);
* non-separable H: symplectic Euler is implicit in p (eq. 9), solved per ray by
  Newton's method with the mixed second derivatives from nested duals; its adjoint
  is implicit in q. Euler(h/2) then adjoint(h/2) is the generalised Stormer-Verlet
  (leapfrog) step, symmetric and of order 2 (Hairer, Lubich, Wanner, GNI, VI.3).

Fourth order comes from composing the symmetric step with weights (eq. 12-15):
Yoshida's triple jump and the paper's nine-stage method. A base step that is not
symmetric (plain Euler) would not reach order 4, so compositions always use Strang.
RK4 is the non-symplectic baseline of the paper's Fig. 4.

Kind "split" composes the same symmetric step from a field's *exact* sub-flows
(``field.exact_flows()``: two closed-form Hamiltonian flows whose sum is the field's
split Hamiltonian). It is explicit and symplectic for a non-separable H without Newton
or any derivative of H; for a separable field it is the explicit kick/drift program.

Each ``step`` returns (q, p, ok); ``ok`` is False for rays whose Newton iteration
did not converge or whose state stopped being finite: failures are values.
"""
from __future__ import annotations

from dataclasses import dataclass, field as dc_field

import numpy as np

from .dual import EVALUATIONS, Dual, gradient, variables

# --- composition weights, from closed forms ---------------------------------
_CBRT2 = 2.0 ** (1.0 / 3.0)
#: Yoshida (1990) / the paper's eq. 13: d1 = 1/(2 - 2^(1/3)), d2 = -2^(1/3)/(2 - 2^(1/3))
YOSHIDA4 = (1.0 / (2.0 - _CBRT2), -_CBRT2 / (2.0 - _CBRT2), 1.0 / (2.0 - _CBRT2))
#: the paper's eq. 14-15: S2(h/6)^4 S2(-h/3) S2(h/6)^4 (sum 1, sum of cubes 0)
NINESTAGE4 = (1.0 / 6.0,) * 4 + (-1.0 / 3.0,) + (1.0 / 6.0,) * 4

NEWTON_MAX_ITER = 20
# Converged: residual below NEWTON_TOL (relative), or below NEWTON_TOL_FLOOR once it
# stops shrinking (the round-off floor). 1e-12 alone capped Kerr-Schild deflections at
# ~2e-8 rad (docs/accuracy.md); 1e-14 alone rejects good steps whose floor is higher.
NEWTON_TOL = 1e-14
NEWTON_TOL_FLOOR = 1e-11


@dataclass(frozen=True)
class Integrator:
    """One method, declared by its facts; :func:`register` puts it in :data:`METHODS`.

    ``kind`` says how a step is built: "composition" composes the symmetric Strang /
    generalised-leapfrog step with ``weights`` (explicit kick/drift for separable H,
    implicit Euler + adjoint solved by Newton otherwise); "euler" is symplectic Euler
    (eq. 9); "rk4" the classical non-symplectic Runge-Kutta. ``name`` is what
    ``core.trace(method=)`` and ``scripts/render.py --method`` take; the UI's enum
    identifier is ``name.upper()`` and shows ``label``.
    """

    name: str
    label: str
    order: int
    symplectic: bool
    description: str
    citation: str
    weights: tuple | None = None        # S2 composition weights (None: not a composition)
    kind: str = "composition"           # "euler" | "composition" | "split" | "rk4"
    _program: tuple = dc_field(default=(), repr=False, compare=False)

    def __post_init__(self):
        if self.kind not in ("euler", "composition", "split", "rk4"):
            raise ValueError(f"kind must be 'euler', 'composition', 'split' or 'rk4', got "
                             f"{self.kind!r}")
        if not (self.name.isidentifier() and self.name == self.name.lower()):
            raise ValueError(f"name must be a lower-case identifier, got {self.name!r}")
        if self.kind in ("composition", "split"):
            if not self.weights:
                raise ValueError(f"{self.name}: a composition needs its weights")
            if abs(sum(self.weights) - 1.0) > 1e-14:
                raise ValueError(f"{self.name}: composition weights must sum to 1, got "
                                 f"{sum(self.weights)!r}")
        object.__setattr__(self, "_program", _split_program(self.kind, self.weights)
                           if self.kind != "rk4" else ())

    @property
    def stages(self) -> int:
        return len(self.weights) if self.weights else 1

    @property
    def implicit(self) -> bool:
        """Whether a step is implicit (Newton) for a non-separable Hamiltonian; every
        method is explicit for a separable one."""
        return self.kind not in ("rk4", "split")

    @property
    def identifier(self) -> str:
        """The UI enum identifier (``scene.symplectic.integrator``)."""
        return self.name.upper()

    def reuses_force(self, field) -> bool:
        """Whether a step on ``field`` starts and ends with a kick (separable H): the
        force at the end of one step is the force at the start of the next (first
        same as last), so a tracer can hand it on instead of evaluating it twice."""
        prog = self._program
        return bool(field.separable and prog and prog[0][0] == "kick"
                    and prog[-1][0] == "kick")

    def step_reusing_force(self, field, q, p, h, force):
        """A step on a separable ``field`` given ``force`` = dH/dq at ``q``; returns
        (q, p, ok, dH/dq at the new q) for the next step (see ``reuses_force``)."""
        return _run_split(field, q, p, h, self._program, force)

    def step(self, field, q, p, h):
        if self.kind == "rk4":
            return _rk4(field, q, p, h)
        if field.separable:
            return _run_split(field, q, p, h, self._program)
        if self.kind == "split":
            return _run_exact_flows(self, field, q, p, h)
        # one Hessian per step serves the Newton iterations of every sub-step; its
        # gradients are the first Newton residual of the first sub-step
        gq, gp, cross = _mixed(field, False, p, q)
        jac = _Jacobians(cross)
        if self.kind == "euler":
            return _euler_implicit_p(field, q, p, h, jac, first=(h * gq, gp))
        ok = np.ones(len(q), bool)
        first = (0.5 * self.weights[0] * h * gq, gp)
        for w in self.weights:
            q, p, ok1 = _euler_implicit_p(field, q, p, 0.5 * w * h, jac, first)
            q, p, ok2 = _euler_implicit_q(field, q, p, 0.5 * w * h, jac)
            ok &= ok1 & ok2
            first = None
        return q, p, ok


def _split_program(kind, weights):
    """Kick/drift coefficients of a separable method, adjacent kicks merged."""
    if kind == "euler":
        return (("kick", 1.0), ("drift", 1.0))
    # "composition" and "split": S2 = outer(w/2) inner(w) outer(w/2) per weight
    seq = []
    for w in weights:
        for op in (("kick", 0.5 * w), ("drift", w), ("kick", 0.5 * w)):
            if seq and seq[-1][0] == op[0]:
                seq[-1] = (op[0], seq[-1][1] + op[1])
            else:
                seq.append(op)
    return tuple(seq)


#: The registry: name -> Integrator, in the order the UI lists them.
METHODS: dict = {}


def register(method: Integrator) -> Integrator:
    """Add a method to :data:`METHODS` (the UI enum, ``--method`` and the docs table
    are generated from it); returns it."""
    if not isinstance(method, Integrator):
        raise TypeError(f"register() takes an Integrator, got {type(method).__name__}")
    if method.name in METHODS:
        raise ValueError(f"an integrator named {method.name!r} is already registered")
    METHODS[method.name] = method
    return method


def unregister(name: str) -> None:
    """Remove a registered method (tests, scripts that registered their own)."""
    METHODS.pop(name)


register(Integrator("euler", "1st order", 1, True,
                    "Symplectic (semi-implicit) Euler: cheapest, first order",
                    "Satoh, eq. 9", kind="euler"))
register(Integrator("strang", "2nd order", 2, True,
                    "Strang splitting / generalised leapfrog: symplectic, second order",
                    "Satoh, eq. 11; Hairer, Lubich, Wanner, GNI VI.3", weights=(1.0,)))
register(Integrator("yoshida4", "4th order (triple jump)", 4, True,
                    "Yoshida's triple jump of the Strang step: symplectic, fourth order",
                    "Satoh, eq. 12-13; Yoshida, Phys. Lett. A 150 (1990)", weights=YOSHIDA4))
register(Integrator("ninestage4", "4th order, 9 stages", 4, True,
                    "Nine Strang stages (1/6 x4, -1/3, 1/6 x4): fourth order, smaller "
                    "error constant, wider stable step", "Satoh, eq. 14-15", weights=NINESTAGE4))
register(Integrator("rk4", "RK4 reference (not symplectic)", 4, False,
                    "Classical Runge-Kutta: accurate per step but the Hamiltonian drifts; "
                    "the baseline of the paper's Fig. 4", "Satoh, Fig. 4", kind="rk4"))


#: Explicit symplectic nine-stage method for the Kerr-Schild black hole (the paper's
#: eq. 14-15 weights over the field's exact sub-flows, no Newton); docs/accuracy.md,
#: "Kerr-Schild without Newton": 33x faster than yoshida4 with Newton at half the error.
SPLIT9 = Integrator("split9", "4th order, 9 stages, exact sub-flows", 4, True,
                    "Nine stages (1/6 x4, -1/3, 1/6 x4) of a Strang step made of the field's "
                    "exact sub-flows: explicit and symplectic for the Kerr-Schild black hole, "
                    "no Newton; for separable fields the same as ninestage4; refused for other "
                    "non-separable fields", "Satoh, eq. 14-15; McLachlan & Quispel, Acta "
                    "Numerica 11 (2002), splitting into integrable parts",
                    weights=NINESTAGE4, kind="split")
#: The triple jump over the same sub-flows (compared in bench/kerr_schild_methods.py).
SPLIT4 = Integrator("split4", "4th order (triple jump), exact sub-flows", 4, True,
                    "Yoshida's triple jump of a Strang step made of the field's exact "
                    "sub-flows: explicit and symplectic for the Kerr-Schild black hole; for "
                    "separable fields the same as yoshida4", "Yoshida, Phys. Lett. A 150 "
                    "(1990); McLachlan & Quispel, Acta Numerica 11 (2002)",
                    weights=YOSHIDA4, kind="split")
register(SPLIT9)
register(SPLIT4)

#: The UI's "Automatic" choice: each field's ``preferred_method`` (measured best).
AUTOMATIC = ("AUTO", "Automatic",
             "The method measured best for the field: ninestage4 for the isotropic black "
             "hole, split9 (explicit, no Newton) for Kerr-Schild, yoshida4 for media")


def get(method) -> Integrator:
    if isinstance(method, Integrator):
        return method
    try:
        return METHODS[method]
    except (KeyError, TypeError):
        raise ValueError(f"method must be one of {list(METHODS)}, got {method!r}") from None


def from_identifier(identifier: str) -> Integrator:
    """The method behind a UI enum identifier ('YOSHIDA4' -> yoshida4)."""
    for m in METHODS.values():
        if m.identifier == identifier:
            return m
    raise ValueError(f"Integrator must be one of {[m.identifier for m in METHODS.values()]}, "
                     f"got {identifier!r}")


def enum_items(automatic: bool = False) -> list:
    """(identifier, label, description) per method: the UI's Integrator menu
    (``automatic``: led by the "Automatic" choice, :data:`AUTOMATIC`)."""
    items = [(m.identifier, m.label, m.description) for m in METHODS.values()]
    return [AUTOMATIC] + items if automatic else items


def markdown_table() -> str:
    """The docs table of the registered methods (README, docs/design.md)."""
    rows = ["| method | UI | order | symplectic | steps for non-separable H | stages | source |",
            "|---|---|---|---|---|---|---|"]
    for m in METHODS.values():
        steps = ("implicit (Newton)" if m.implicit else
                 "explicit (the field's exact sub-flows)" if m.kind == "split" else "explicit")
        rows.append(f"| `{m.name}` | {m.label} | {m.order} | {'yes' if m.symplectic else 'no'} "
                    f"| {steps} | {m.stages} "
                    f"| {m.citation} |")
    return "\n".join(rows)


def _finite(*arrays):
    ok = np.ones(len(arrays[0]), bool)
    for a in arrays:
        ok &= np.all(np.isfinite(a), axis=1)
    return ok


# --- separable: explicit kick/drift ---------------------------------------------
def _run_split(field, q, p, h, program, force=None):
    """Kicks and drifts; with ``force`` (dH/dq at ``q``) the first kick uses it and the
    force of the last kick (at the new q) is returned as well."""
    given = force is not None
    last = len(program) - 1
    for i, (op, c) in enumerate(program):
        if op == "kick":
            if force is None:
                force = field.grad_q(q, p)
            p = p - (c * h) * force
            if given and i == last:
                return q, p, _finite(q, p), force
            force = None
        else:
            q = q + (c * h) * field.grad_p(q, p)
    return q, p, _finite(q, p)


# --- non-separable with exact sub-flows: explicit, symplectic ----------------------
def _run_exact_flows(method, field, q, p, h):
    """The kick/drift program with the field's two exact flows in the roles of kick
    (outer) and drift (inner); a field without them is refused."""
    flows = getattr(field, "exact_flows", None)
    if flows is None:
        raise ValueError(f"method {method.name!r} needs a separable field or one with exact "
                         f"sub-flows (field.exact_flows, e.g. the Kerr-Schild black hole); "
                         f"{type(field).__name__} has neither: use an implicit method")
    outer, inner = flows()
    for op, c in method._program:
        q, p = (outer if op == "kick" else inner)(q, p, c * h)
    return q, p, _finite(q, p)


# --- non-separable: implicit Euler and its adjoint (Newton, nested duals) ---------
def _mixed(field, outer_first, outer, inner):
    """H with nested duals: outer variables (tag larger) and inner variables.

    Returns (dH/d inner, dH/d outer, d2H/d outer d inner [..., a, b]).
    ``outer_first`` says whether the outer variables are q (True) or p.
    """
    n = len(outer)
    with EVALUATIONS.hessian(n):
        xi = variables(inner[:, 0], inner[:, 1], inner[:, 2])
        xo = variables(outer[:, 0], outer[:, 1], outer[:, 2])  # newer tag: outer
        h = field.hamiltonian(xo, xi) if outer_first else field.hamiltonian(xi, xo)
    g_inner = np.zeros((n, 3))
    g_outer = np.zeros((n, 3))
    cross = np.zeros((n, 3, 3))
    if isinstance(h, Dual) and h.tag == xo[0].tag:
        g_inner = gradient(h.val, n, 3)
        g_outer = gradient(h, n, 3)
        for a, c in enumerate(h.parts):
            cross[:, a, :] = gradient(c, n, 3)
    elif isinstance(h, Dual):  # depends on the inner variables only
        g_inner = gradient(h, n, 3)
    return g_inner, g_outer, cross


def _grad_both(field, q, p):
    """(dH/dq, dH/dp): the field's (one dual evaluation with six partials unless it
    writes them out)."""
    return field.grad_both(q, p)


def _inverse3(m):
    """Batched 3x3 inverse by the adjugate (LAPACK's per-matrix overhead dominates
    for 8k tiny matrices). Returns (inverse, determinant)."""
    a, b, c = m[:, 0, 0], m[:, 0, 1], m[:, 0, 2]
    d, e, f = m[:, 1, 0], m[:, 1, 1], m[:, 1, 2]
    g, h, i = m[:, 2, 0], m[:, 2, 1], m[:, 2, 2]
    co = np.empty_like(m)
    co[:, 0, 0] = e * i - f * h
    co[:, 0, 1] = c * h - b * i
    co[:, 0, 2] = b * f - c * e
    co[:, 1, 0] = f * g - d * i
    co[:, 1, 1] = a * i - c * g
    co[:, 1, 2] = c * d - a * f
    co[:, 2, 0] = d * h - e * g
    co[:, 2, 1] = b * g - a * h
    co[:, 2, 2] = a * e - b * d
    det = a * co[:, 0, 0] + b * co[:, 1, 0] + c * co[:, 2, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        return co / det[:, None, None], det


class _Jacobians:
    """Inverse Newton matrices of one step, one per kind of sub-step and step length
    (compositions repeat a few weights: nine stages have two distinct ones).

    ``cross[a, b] = d2H/dp_a dq_b`` at the start of the step. Implicit in p:
    dR_i/dP_j = delta_ij + h cross[j, i]; implicit in q: delta_ij - h cross[i, j].
    """

    def __init__(self, cross):
        self.cross = cross
        self.cache = {}

    def inverse(self, kind, h):
        key = (kind, h)
        if key not in self.cache:
            m = (np.eye(3) + h * np.swapaxes(self.cross, 1, 2) if kind == "p"
                 else np.eye(3) - h * self.cross)
            inv, det = _inverse3(m)
            usable = (np.abs(det) > 1e-300) & np.all(np.isfinite(inv), axis=(1, 2))
            self.cache[key] = (inv, usable)
        return self.cache[key]


def _newton(residual, inverse, x0, first=None):
    """Solve R(x) = 0 per ray by Newton's method with a Jacobian taken at the start of
    the step (simplified Newton: one nested-dual Hessian per step, cheap gradients
    per iteration; it converges to the same solution, linearly at a rate ~ h^2).

    ``residual(x, idx) -> (R, extra)``; ``inverse = (J^-1, usable)`` per ray;
    ``first``: (R, extra) at ``x0`` when already known. Returns (x, extra at the
    accepted iterate, converged mask); a ray that does not reach the tolerance in
    NEWTON_MAX_ITER iterations, or goes non-finite, is not converged (its step is
    reported failed).
    """
    n = len(x0)
    x = x0.copy()
    ok = np.zeros(n, bool)
    extra = np.zeros((n, 3))
    inv, usable = inverse
    live = np.flatnonzero(usable)
    inv = inv[live]
    previous = np.full(len(live), np.inf)
    for it in range(NEWTON_MAX_ITER + 1):
        if it == 0 and first is not None:
            r, ex = first[0][live], first[1][live]
        else:
            r, ex = residual(x[live], live)
        extra[live] = ex
        size = np.max(np.abs(r) / (1.0 + np.abs(x[live])), axis=1)
        done = (size <= NEWTON_TOL) | ((size <= NEWTON_TOL_FLOOR) & (size > 0.5 * previous))
        ok[live[done]] = True
        keep = ~done & np.isfinite(size)
        if not np.any(keep) or it == NEWTON_MAX_ITER:
            break
        live, r, inv, previous = live[keep], r[keep], inv[keep], size[keep]
        x[live] -= np.einsum("nij,nj->ni", inv, r)
    return x, extra, ok


def _euler_implicit_p(field, q, p, h, jac, first=None):
    """p' = p - h dH/dq(q, p'),  q' = q + h dH/dp(q, p')   (paper eq. 9)."""
    def residual(P, idx):
        gq, gp = _grad_both(field, q[idx], P)
        return P - p[idx] + h * gq, gp

    P, gp, ok = _newton(residual, jac.inverse("p", h), p, first)
    qn = q + h * gp
    return qn, P, ok & _finite(qn, P)


def _euler_implicit_q(field, q, p, h, jac):
    """The adjoint: q' = q + h dH/dp(q', p),  p' = p - h dH/dq(q', p)."""
    def residual(Q, idx):
        gq, gp = _grad_both(field, Q, p[idx])
        return Q - q[idx] - h * gp, gq

    Q, gq, ok = _newton(residual, jac.inverse("q", h), q)
    pn = p - h * gq
    return Q, pn, ok & _finite(Q, pn)


# --- RK4 ----------------------------------------------------------------------
def derivatives(field, q, p):
    """(dq/dl, dp/dl) = (dH/dp, -dH/dq) at (N, 3) arrays: the right-hand side of
    Hamilton's equations (RK4 and the benchmarks' ODE references use it)."""
    if field.separable:
        return field.grad_p(q, p), -field.grad_q(q, p)
    gq, gp = _grad_both(field, q, p)
    return gp, -gq


def _rk4(field, q, p, h):
    k1q, k1p = derivatives(field, q, p)
    k2q, k2p = derivatives(field, q + 0.5 * h * k1q, p + 0.5 * h * k1p)
    k3q, k3p = derivatives(field, q + 0.5 * h * k2q, p + 0.5 * h * k2p)
    k4q, k4p = derivatives(field, q + h * k3q, p + h * k3p)
    qn = q + (h / 6.0) * (k1q + 2 * k2q + 2 * k3q + k4q)
    pn = p + (h / 6.0) * (k1p + 2 * k2p + 2 * k3p + k4p)
    return qn, pn, _finite(qn, pn)


def gradient_evaluations(method, field) -> int:
    """Gradient evaluations per step (half-gradients for separable kicks/drifts),
    not counting Newton iterations, for cost charts."""
    m = get(method)
    if m.kind == "rk4":
        return 4
    if field.separable:
        return sum(1 for op, _ in m._program if op == "kick")
    if m.kind == "split":
        return 0        # closed-form sub-flows: no derivative of H
    return 2 * m.stages if m.kind != "euler" else 1
