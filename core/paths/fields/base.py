"""The field contract: what every Hamiltonian for light provides to the tracer.

A *field* is one phenomenon that bends light. The tracer (:mod:`core.paths.tracer`) and the
integrators (:mod:`core.paths.integrators`) code against :class:`Field` and nothing else:

Physics (``q``, ``p`` are tuples of three components, arrays or duals):

* ``hamiltonian(q, p)`` -- the H that is integrated (possibly re-timed, K = g H);
  derivatives come from :mod:`core.paths.dual`. Separable fields (``separable = True``)
  give ``kinetic(p)`` and ``potential(q)`` instead and H = T + V.
* ``physical(q, p)`` on ``(N, 3)`` arrays -- the H before any re-timing: the value
  whose drift the tracer reports as the Hamiltonian error.
* ``grad_q(q, p)``, ``grad_p(q, p)``, ``grad_both(q, p)`` on ``(N, 3)`` arrays -- dH/dq
  and dH/dp (one or both). The
  defaults differentiate ``hamiltonian`` with duals; a field may write one out (the
  generic test ``tests/test_field_contract.py`` checks every written-out derivative
  against the dual-number one).
* ``velocity(q, p)`` -- dq/dlambda in the untransformed parameter (a direction).

Camera and scene:

* ``momentum(origins, directions)`` -- canonical momenta of the light a camera at rest
  (a static observer) at ``origins`` sees along unit scene ``directions``;
* ``check_observer(origins)`` -- raises ``ValueError`` for a camera that cannot be
  such an observer (inside a horizon, where n <= 0 ...), before any work;
* ``region`` -- where the field bends light (:mod:`core.paths.regions`); straight outside;
* ``enter(q, d, q0, p0)`` -- the momentum where a straight ray enters the region
  (fields with conserved quantities keep them);
* ``straight_beyond_scene`` -- whether a ray outside the scene's box moving away from
  it can be finished straight (``trace(bounds=)``).

Termination:

* ``captured(q, p)`` -- rays that can only fall in (a black hole);
* ``asymptotic_direction(q, p)`` -- the direction at infinity of a ray leaving the
  region, what the sky is looked up with (exact for Schwarzschild).

Step control: ``default_step``, ``step_for(method)`` (the measured per-method default)
and ``default_max_steps``; optionally ``step_factor(q, p, order, h)``, a per-ray
multiple of the step that is constant within layers of the field (None: one step
everywhere; see :mod:`core.fields.medium`).
"""
from __future__ import annotations

import abc
import math

import numpy as np

from .. import regions
from ..dual import value, variables
from ..dual import gradient as dual_gradient


def check_number(name, value_, low=None, high=None, low_open=False, unit=""):
    """``value_`` as a float, or ``ValueError`` naming ``name`` and the allowed range."""
    suffix = f" {unit}" if unit else ""
    try:
        v = float(value_)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value_!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    if low is not None and (v < low or (low_open and v == low)):
        bound = ">" if low_open else ">="
        raise ValueError(f"{name} must be {bound} {low:g}{suffix}, got {v:g}{suffix}")
    if high is not None and v > high:
        raise ValueError(f"{name} must be <= {high:g}{suffix}, got {v:g}{suffix}")
    return v


def check_vector(name, v):
    a = np.asarray(v, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be three finite numbers, got {v!r}")
    return a


def norm(a):
    """Row norms of an ``(N, 3)`` array."""
    return np.sqrt(np.einsum("ij,ij->i", a, a))


def unit(a):
    """Rows of ``a`` scaled to length 1 (zero rows give NaN)."""
    n = norm(a)
    with np.errstate(invalid="ignore", divide="ignore"):
        return a / n[:, None]


def gradient(fn, xs):
    """Value and gradient of ``fn(components)`` w.r.t. the (N,3) array ``xs``."""
    d = variables(xs[:, 0], xs[:, 1], xs[:, 2])
    out = fn(d)
    v = np.broadcast_to(np.asarray(value(out), float), (len(xs),))
    return v, dual_gradient(out, len(xs), 3)


#: a segment passing nearer a hole than this (multiples of r_g) is always traced: the
#: weak-field bound of :func:`hole_deviation` is not trusted there
WEAK_FIELD_RADIUS = 10.0
#: :func:`hole_deviation`'s margin over the first-order deflection 2 r_g / b: covers the
#: second-order term (< 0.15 of the first at b >= 10 r_g), the spin's frame dragging,
#: and the tilt of the static observer's frame against the Kerr-Schild coordinates
#: (<= r_g / 2r); tests/test_indirect.py measures the traced paths below it
HOLE_DEVIATION_FACTOR = 1.5


def hole_deviation(a, b, center, r_g) -> np.ndarray:
    """(N,) bound on the sideways stray of a ray leaving ``a`` along the chord to ``b``
    near a hole of Schwarzschild radius ``r_g``: it turns by at most the whole line's
    deflection 2 r_g / d (d: the chord's closest distance to the centre), so it strays
    by at most that angle times the length L, with the margin HOLE_DEVIATION_FACTOR:
    ``1.5 * 2 r_g L / d``; inf nearer than WEAK_FIELD_RADIUS r_g (always traced)."""
    a = np.asarray(a, float).reshape(-1, 3)
    b = np.asarray(b, float).reshape(-1, 3)
    if not r_g > 0:
        return np.zeros(len(a))
    seg = b - a
    length2 = np.einsum("ij,ij->i", seg, seg)
    rel = np.asarray(center, float) - a
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.clip(np.einsum("ij,ij->i", rel, seg) / length2, 0.0, 1.0)
    t = np.where(np.isfinite(t), t, 0.0)
    closest = np.linalg.norm(a + t[:, None] * seg - np.asarray(center, float), axis=1)
    length = np.sqrt(length2)
    with np.errstate(invalid="ignore", divide="ignore"):
        dev = HOLE_DEVIATION_FACTOR * 2.0 * r_g * length / closest
    return np.where((closest >= WEAK_FIELD_RADIUS * r_g) & np.isfinite(dev), dev, np.inf)


class Field(abc.ABC):
    """A Hamiltonian for light and what the tracer needs around it (module docstring)."""

    name = "field"
    separable = False
    kinetic_form = None  # "quadratic": T = |p|^2/2, drift gradient is p itself
    H0 = 0.0
    default_step = 0.05
    default_max_steps = 4000
    #: method -> multiple of ``default_step`` that reaches the same accuracy (measured,
    #: docs/accuracy.md); methods not listed use ``default_step``
    step_scale: dict = {}
    #: rays outside the scene's box and moving away never come back (see trace(bounds=))
    straight_beyond_scene = False
    #: the integrator measured best for this field (the UI's "Automatic")
    preferred_method = "yoshida4"
    #: None, or a callable (q, p, order, h) -> per-ray step multiples (layered steps)
    step_factor = None

    def __init__(self):
        self.region = regions.Everywhere()

    def step_for(self, method: str) -> float:
        """The default step for ``method`` (scene units of the integration parameter)."""
        return self.default_step * self.step_scale.get(method, 1.0)

    # -- physics ---------------------------------------------------------------
    def hamiltonian(self, q, p):
        if self.separable:
            return self.kinetic(p) + self.potential(q)
        raise NotImplementedError(f"{type(self).__name__} must define hamiltonian(q, p)")

    def kinetic(self, p):
        raise NotImplementedError(f"{type(self).__name__} is not separable")

    def potential(self, q):
        raise NotImplementedError(f"{type(self).__name__} is not separable")

    # -- evaluation helpers used by integrators and the tracer -------------------
    def value(self, q, p):
        """H at (N,3) arrays, plain floats (no derivatives)."""
        out = self.hamiltonian(tuple(q.T), tuple(p.T))
        return np.broadcast_to(np.asarray(value(out), float), (len(q),))

    def physical(self, q, p):
        """The Hamiltonian the tracer reports errors of (H before any re-timing)."""
        return self.value(q, p)

    def grad_p(self, q, p):
        """dH/dp only (a drift needs no more)."""
        if self.kinetic_form == "quadratic":
            return p
        if self.separable:
            return gradient(self.kinetic, p)[1]
        qc = tuple(q.T)
        return gradient(lambda pd: self.hamiltonian(qc, pd), p)[1]

    def grad_q(self, q, p):
        """dH/dq only (a kick needs no more)."""
        if self.separable:
            return gradient(self.potential, q)[1]
        pc = tuple(p.T)
        return gradient(lambda qd: self.hamiltonian(qd, pc), q)[1]

    def grad_both(self, q, p):
        """(dH/dq, dH/dp) together: what RK4 stages and Newton residuals need. The
        default is one dual evaluation with six partials; a field may write it out."""
        d = variables(*q.T, *p.T)
        g = dual_gradient(self.hamiltonian(d[:3], d[3:]), len(q), 6)
        return g[:, :3], g[:, 3:]

    def velocity(self, q, p):
        """dq/dlambda = dH/dp."""
        return self.grad_p(q, p)

    # -- camera and termination ------------------------------------------------
    @abc.abstractmethod
    def momentum(self, origins, directions):
        """Canonical p of light a static observer at ``origins`` sees along ``directions``."""

    def enter(self, q, directions, q0, p0):
        """Momentum at ``q`` (the region's edge) of a ray that came straight from ``q0``
        with momentum ``p0``; fields with conserved quantities keep them."""
        return self.momentum(q, directions)

    def captured(self, q, p):
        return np.zeros(len(q), bool)

    def asymptotic_direction(self, q, p):
        """Direction at infinity of a ray that has left the region (straight there)."""
        return unit(self.velocity(q, p))

    # -- observers and emitters (core.render.relativity) ---------------------------------
    def rest_direction(self, q, p):
        """(N,3) spatial momentum over energy, k / E, of the light received along the
        traced state (q, p), in the orthonormal frame of the observer at rest at q
        (axes: the scene's): its propagation direction, of length n in a medium. The
        tracer follows light backwards with p = n (unit tangent), so it is -p here
        (flat space and optical media: a static observer's frame is the scene's)."""
        return -np.asarray(p, float)

    def observer_energy(self, origins, q, p, observer="rest"):
        """-k . u (N,) of an observer at rest at ``origins`` for the light whose traced
        state is (q, p) at the other end of the ray, in the tracer's normalisation
        E = 1: 1 without gravity (:mod:`core.render.relativity`)."""
        return np.ones(len(np.atleast_2d(np.asarray(q, float))))

    def path_deviation(self, a, b) -> np.ndarray:
        """(N,) bound on how far a ray leaving ``a`` along the chord to ``b`` strays
        sideways from the chord before it has come that far (scene units): what decides
        whether a shadow or bounce segment may be tested straight (``core.render.indirect``).
        A field that cannot bound it says inf: its segments are always traced."""
        return np.full(len(np.asarray(a).reshape(-1, 3)), np.inf)

    def check_observer(self, origins):
        """Raise ``ValueError`` if a camera position is not allowed."""
