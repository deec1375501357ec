"""Refractive-index profiles n(x, y, z, t) for :func:`core.fields.medium`.

A profile is a callable in dual arithmetic plus two hints for the tracer: ``top``
(above this height n is constant, rays are straight: the region of influence) and
``default_step`` (scene units of path length that resolve the profile).
"""
from __future__ import annotations

import math
import threading

import numpy as np

from .dual import Dual, value
from .fields.base import check_number as _check_finite

# Air at 0 degC and 1013.25 hPa (visible light): n - 1 = 2.93e-4 (references.md).
N0_MINUS_1 = 2.93e-4
_TWO_PI = 2.0 * math.pi
T0_KELVIN = 273.15
P0_HPA = 1013.25


class Profile:
    """A callable n(x, y, z, t) with the tracer's hints; subclasses set ``fn``."""

    top = None
    default_step = 0.05
    default_max_steps = 4000
    label = "profile"

    def __call__(self, x, y, z, t):
        raise NotImplementedError

    def __repr__(self):
        return f"<{type(self).__name__} {self.label}>"


class HeatShimmer(Profile):
    """Hot ground under cooler air: a physical mirage and heat-shimmer profile.

    Mean temperature: T(h) = T_air + (T_ground - T_air) exp(-h / layer_height) over the
    ground plane (h = z - ground_z). The index follows Gladstone-Dale:
    n - 1 = (n0 - 1) (P / P0) (T0 / T).

    Turbulence (``turbulence_kelvin`` > 0): temperature fluctuations
    T' = sigma(h) S(x - wx t, y - wy t, h), frozen and carried by the ``wind``
    (Taylor's hypothesis; ``t`` in seconds). ``S`` is a sum of ``waves`` plane waves of
    unit variance and ``sigma(h) = turbulence_kelvin E(h)``, E(h) = exp(-h / 2L) below
    4 L faded out by a C1 smoothstep to 0 at 6 L (above, the waves are not evaluated):
    the variance follows the mean excess exp(-h/L), and ``turbulence_kelvin`` is the
    rms fluctuation at the ground. The waves are thin sheets ("pancakes") as near a hot
    wall: horizontal wavelengths log-spaced from ``turbulence_scale`` (the shortest) to
    32 ``turbulence_scale`` in evenly spread directions, vertical wavelengths from L/4
    to 2 L (centimetres for a 15 cm layer), variance per wave ~ |k|^(-2/3) (a
    Kolmogorov-like spectrum on logarithmic spacing). Rays are nearly horizontal, so the
    integration step has to resolve only the horizontal wavelengths: ``default_step``
    is min(6 L, a third of ``turbulence_scale``). docs/physics.md ("Heat shimmer")
    derives the angular jitter this gives a distant edge and measures it.

    The index and its gradient are written out (``index_and_gradient``); dual-number
    inputs of one level get them through the chain rule, nested duals go through the
    generic dual arithmetic of the same formulas (``index_generic``).
    """

    label = "heat shimmer"
    #: vertical wavelengths span [VERTICAL_MIN, VERTICAL_MAX] layer heights
    VERTICAL_MIN, VERTICAL_MAX = 0.25, 2.0
    #: horizontal wavelengths span [1, HORIZONTAL_SPAN] turbulence scales
    HORIZONTAL_SPAN = 32.0
    #: the fluctuations end (value and slope zero) at this many layer heights
    CUTOFF_LAYERS = 6.0
    #: ... faded out (C1 smoothstep) from this many layer heights on
    FADE_LAYERS = 4.0
    #: the rms fluctuation decays over this many layer heights (its variance follows
    #: the mean excess temperature)
    ENVELOPE_LAYERS = 2.0
    #: the layered step grows to at most this multiple of ``default_step``
    MAX_STEP_FACTOR = 64

    def __init__(self, ground_celsius=55.0, air_celsius=25.0, layer_height=0.15,
                 pressure_hpa=1013.25, ground_z=0.0, turbulence_kelvin=0.0,
                 turbulence_scale=0.5, wind=(1.0, 0.0), seed=0, waves=12):
        self.ground_celsius = _check_finite("ground_celsius", ground_celsius, -80.0, 400.0)
        self.air_celsius = _check_finite("air_celsius", air_celsius, -80.0, 100.0)
        self.layer_height = _check_finite("layer_height", layer_height, 0.0, 100.0, low_open=True)
        self.pressure_hpa = _check_finite("pressure_hpa", pressure_hpa, 1.0, 2000.0)
        self.ground_z = _check_finite("ground_z", ground_z)
        self.turbulence_kelvin = _check_finite("turbulence_kelvin", turbulence_kelvin, 0.0, 50.0)
        self.turbulence_scale = _check_finite("turbulence_scale", turbulence_scale, 1e-3, 1e3)
        wind = np.asarray(wind, float)
        if wind.shape != (2,) or not np.all(np.isfinite(wind)):
            raise ValueError(f"wind must be two finite numbers (m/s along x, y), got {wind!r}")
        self.wind = wind
        waves = int(waves)
        if waves < 1:
            raise ValueError(f"waves must be >= 1, got {waves}")
        self.t_air = self.air_celsius + T0_KELVIN
        self.dt_ground = self.ground_celsius - self.air_celsius
        self.k = N0_MINUS_1 * (self.pressure_hpa / P0_HPA) * T0_KELVIN
        L = self.layer_height
        # above 12 layer heights the hot layer adds < 1e-5 of its ground excess
        self.top = self.ground_z + 12.0 * L
        # grazing rays (the ones that show a mirage) cross the layer over L/angle, so
        # 6 L per step leaves hit points within ~1 cm at 300 m (bench/accuracy notes);
        # turbulence needs its shortest horizontal wavelength resolved (k h <= 2.1)
        step = min(2.0, 6.0 * L)
        if self.turbulence_kelvin > 0:
            step = min(step, self.turbulence_scale / 3.0)
        self.default_step = max(0.02, step)
        self.default_max_steps = 20000
        self.cutoff = self.CUTOFF_LAYERS * L
        # n depends on the height alone above this (no waves), and tends to n_air
        self.stratified_above = self.ground_z + (self.cutoff if self.turbulence_kelvin > 0
                                                 else 0.0)
        self.index_at_infinity = 1.0 + self.k / self.t_air
        self._lt = self.ENVELOPE_LAYERS * L
        self.fade = self.FADE_LAYERS * L
        self._fade_width = self.cutoff - self.fade
        rng = np.random.default_rng(seed)
        n = waves if self.turbulence_kelvin > 0 else 0
        frac = np.linspace(0.0, 1.0, n) if n > 1 else np.zeros(n)
        lam_h = self.turbulence_scale * self.HORIZONTAL_SPAN ** frac
        lam_z = L * self.VERTICAL_MIN * (self.VERTICAL_MAX / self.VERTICAL_MIN) ** frac
        # evenly spread horizontal directions (half a turn: the phases are random),
        # handed to the wavelengths in random order; vertical sense random
        ang = np.pi * (rng.permutation(n) + rng.uniform(0, 1, n)) / max(n, 1)
        kh = 2 * np.pi / lam_h
        kz = 2 * np.pi / lam_z * rng.choice([-1.0, 1.0], n)
        self.wave_k = np.stack([kh * np.cos(ang), kh * np.sin(ang), kz], axis=1)
        self.wave_phase = rng.uniform(0, 2 * np.pi, n)
        kmag = np.linalg.norm(self.wave_k, axis=1)
        var = kmag ** (-2.0 / 3.0)
        # unit variance of S (each wave a sin: variance a^2 / 2), times the rms at h = 0
        self.wave_unit = np.sqrt(2.0 * var / var.sum()) if n else np.zeros(0)
        self.sigma_ground = self.turbulence_kelvin
        self.wave_amp = self.sigma_ground * self.wave_unit     # kelvin at the ground
        self._k_t = np.ascontiguousarray(np.vstack([self.wave_k.T, self.wave_phase]))
        self._unit32 = self.wave_unit.astype(np.float32)
        self._unit_k32 = (self.wave_unit[:, None] * self.wave_k).astype(np.float32)
        self.sin_evaluations = 0      # count of sinusoid values computed (bench/tests)
        self._local = threading.local()

    def step_layer(self, z, order):
        """k of the layer at heights ``z`` for a method of ``order``: steps there may be
        2^k times ``default_step``.

        The mean index gradient falls as exp(-h/L) with the height h over the ground,
        and a method's error per metre of path goes as step^order times it. The step
        doubles every 2 ``order`` ln 2 L of height, so that error per metre still falls
        with height, as the square root of the bending: rays that leave upwards run for
        hundreds of metres through the upper layers (measured on the demo: equal or
        smaller hit and sky errors than one step everywhere, with half the steps; a
        doubling every ``order`` ln 2 L gave 6x larger sky errors). At most
        ``MAX_STEP_FACTOR``. With turbulence, the waves below its cutoff (6 L) need the
        step that resolves them: layer 0 there."""
        h = np.maximum(np.asarray(z, float) - self.ground_z, 0.0)
        k = np.floor(h / (2.0 * order * math.log(2.0) * self.layer_height))
        k = np.minimum(k, math.log2(self.MAX_STEP_FACTOR))
        if len(self.wave_amp):
            k = np.where(h < self.cutoff, 0.0, k)
        return k

    def step_factor(self, z, dz, order):
        """Per-ray multiples 2^k of ``default_step`` for rays at heights ``z`` that a
        step of the default length moves by ``dz`` vertically: the largest k whose step
        neither starts nor ends below the layer that allows it (a descending ray does
        not reach into finer layers, the turbulence above all, with a long step).

        The multiple is constant within a layer, so there the method's map is its
        symplectic map; it changes where a ray passes from one layer to the next (a
        few times per ray), and the global error keeps the method's order."""
        z = np.asarray(z, float)
        dz = np.asarray(dz, float)
        k = self.step_layer(z, order)
        # only descending rays above layer 0 can reach into a finer layer
        idx = np.flatnonzero((k > 0) & (dz < 0))
        if len(idx):
            zi, di, top = z[idx], dz[idx], k[idx]
            ki = np.zeros(len(idx))
            for j in range(int(top.max()), 0, -1):
                fits = (ki == 0) & (top >= j)
                if fits.any():
                    fits &= self.step_layer(zi + di * (2.0 ** j), order) >= j
                    ki = np.where(fits, float(j), ki)
            k[idx] = ki
        return np.exp2(k)

    # -- the pieces, plain numpy --------------------------------------------------
    def _envelope_value(self, h):
        """E(h) = exp(-h/2L) w(h): w = 1 below 4 L, a C1 smoothstep to 0 at 6 L."""
        h = np.asarray(h, float)
        env, _ = self._envelope(h, np.exp(-h / self._lt))
        return env

    def _envelope(self, h, e2):
        """E(h) and dE/dh at plain arrays, given e2 = exp(-h/2L)."""
        env = e2.copy()
        denv = e2 * (-1.0 / self._lt)
        fading = np.flatnonzero(h > self.fade)
        if len(fading):
            u = np.minimum((h[fading] - self.fade) / self._fade_width, 1.0)
            w = 1.0 - u * u * (3.0 - 2.0 * u)
            dw = (-6.0 / self._fade_width) * u * (1.0 - u)
            e = e2[fading]
            env[fading] = e * w
            denv[fading] = e * (dw - w / self._lt)
        return env, denv

    def _frozen(self, x, y, t):
        wx, wy = self.wind
        return x - wx * t, y - wy * t

    def _buffers(self, m):
        """Work arrays for ``m`` points (per thread; grown, never shrunk): phases, their
        reduction, float32 phases and sinusoids."""
        local = self._local
        n = len(self.wave_k)
        if getattr(local, "size", 0) < m:
            local.size = max(m, 2 * getattr(local, "size", 0))
            local.arrays = (np.empty((local.size, n)), np.empty((local.size, n)),
                            np.empty((local.size, n), np.float32),
                            np.empty((local.size, n), np.float32))
        return tuple(a[:m] for a in local.arrays)

    def index_and_gradient(self, x, y, z, t=0.0, gradient=True):
        """n and (dn/dx, dn/dy, dn/dz) at plain arrays, derivatives written out.

        The waves are summed only where h < 6 L; returns ``n`` and, with ``gradient``,
        a tuple of three arrays (None without).
        """
        x, y, z = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float),
                                      np.asarray(z, float))
        shape = x.shape
        x, y, z = x.ravel(), y.ravel(), z.ravel()
        L = self.layer_height
        h = z - self.ground_z
        e = np.exp(-h / L)
        temp = self.t_air + self.dt_ground * e
        if gradient:
            gx = np.zeros_like(h)
            gy = np.zeros_like(h)
            gz = (-self.dt_ground / L) * e
        if len(self.wave_amp):
            inside = h < self.cutoff
            idx = None if inside.all() else np.flatnonzero(inside)
            if idx is None or len(idx):
                xs, ys = self._frozen(x, y, t)
                hs = h if idx is None else h[idx]
                if idx is not None:
                    xs, ys = xs[idx], ys[idx]
                env, denv = self._envelope(hs, np.exp(hs * (-1.0 / self._lt)))
                env *= self.sigma_ground
                denv *= self.sigma_ground
                q = np.stack([xs, ys, hs, np.ones_like(hs)], axis=1)
                phase, red, p32, sc32 = self._buffers(len(hs))
                np.matmul(q, self._k_t, out=phase)          # k . xi + phase
                # reduced to [-pi, pi] in float64 (in place: fresh large arrays cost
                # more than the arithmetic), then float32 sinusoids (SIMD, ~30x numpy's
                # float64 ones): the turbulent part of n to ~1e-7 of itself (< 1e-12
                # in n), value and gradient from the same phases
                np.multiply(phase, 1.0 / _TWO_PI, out=red)
                np.rint(red, out=red)
                red *= -_TWO_PI
                red += phase
                # (values alone too: the H error is sampled every few steps, and
                # float64 sinusoids there cost more than the step's gradient)
                np.copyto(p32, red, casting="same_kind")
                s = np.sin(p32, out=sc32)
                turb = (s @ self._unit32).astype(float)
                self.sin_evaluations += s.size
                dtemp = env * turb
                if gradient:
                    c = np.cos(p32, out=sc32)
                    self.sin_evaluations += c.size
                    g = (c @ self._unit_k32).astype(float)           # (m, 3)
                    g *= env[:, None]
                    tx, ty, tz = g[:, 0], g[:, 1], g[:, 2] + denv * turb
                if idx is None:
                    temp = temp + dtemp
                    if gradient:
                        gx, gy, gz = tx, ty, gz + tz
                else:
                    temp[idx] += dtemp
                    if gradient:
                        gx[idx] = tx
                        gy[idx] = ty
                        gz[idx] += tz
        n = 1.0 + self.k / temp
        if not gradient:
            return n.reshape(shape), None
        f = -self.k / (temp * temp)
        return n.reshape(shape), ((f * gx).reshape(shape), (f * gy).reshape(shape),
                                  (f * gz).reshape(shape))

    def temperature(self, x, y, z, t=0.0):
        """T in kelvin (plain arrays or duals, through the generic formulas)."""
        h = z - self.ground_z
        e = np.exp(-h / self.layer_height)
        temp = self.t_air + self.dt_ground * e
        if len(self.wave_amp):
            xs, ys = self._frozen(x, y, t)
            et = np.exp(-h / self._lt)
            hv = value(h)
            # the smoothstep in dual arithmetic (u is 0 below 4 L and 1 above 6 L)
            u = np.where(hv < self.fade, 0.0 * h,
                         np.where(hv > self.cutoff, 0.0 * h + 1.0, (h - self.fade) / self._fade_width))
            env = self.sigma_ground * et * (1.0 - u * u * (3.0 - 2.0 * u))
            turb = 0.0
            for (kx, ky, kz), ph, a in zip(self.wave_k, self.wave_phase, self.wave_unit):
                turb = turb + a * np.sin(kx * xs + ky * ys + kz * h + ph)
            temp = temp + env * turb
        return temp

    def index_generic(self, x, y, z, t=0.0):
        """n through generic dual arithmetic (any nesting): the reference for the
        written-out derivatives."""
        return 1.0 + self.k / self.temperature(x, y, z, t)

    def __call__(self, x, y, z, t=0.0):
        duals = [a for a in (x, y, z) if isinstance(a, Dual)]
        if isinstance(t, Dual) or any(isinstance(a.val, Dual) for a in duals) or \
                len({a.tag for a in duals}) > 1:
            return self.index_generic(x, y, z, t)
        if not duals:
            return self.index_and_gradient(x, y, z, t, gradient=False)[0]
        n, grad = self.index_and_gradient(value(x), value(y), value(z), t)
        k = len(duals[0].parts)
        parts = [None] * k
        for a, g in zip((x, y, z), grad):
            if not isinstance(a, Dual):
                continue
            for j, c in enumerate(a.parts):
                if c is None:
                    continue
                term = g if (np.ndim(c) == 0 and c == 1.0) else g * c
                parts[j] = term if parts[j] is None else parts[j] + term
        return Dual(n, tuple(parts), duals[0].tag)

    @property
    def critical_angle(self):
        """Grazing angle (rad) below which rays turn back up: sqrt(2 delta n)."""
        n_air = 1.0 + self.k / self.t_air
        n_ground = 1.0 + self.k / (self.t_air + self.dt_ground)
        return math.sqrt(max(0.0, 2.0 * (n_air - n_ground)))


def heat_shimmer(ground_celsius=55.0, air_celsius=25.0, layer_height=0.15,
                 pressure_hpa=1013.25, ground_z=0.0, turbulence_kelvin=0.0,
                 turbulence_scale=0.5, wind=(1.0, 0.0), seed=0, waves=12) -> HeatShimmer:
    """Physical heat-shimmer profile over a hot ground plane at height ``ground_z``
    (turbulence: see :class:`HeatShimmer`)."""
    return HeatShimmer(ground_celsius, air_celsius, layer_height, pressure_hpa, ground_z,
                       turbulence_kelvin, turbulence_scale, wind, seed, waves)


class PaperMirage(Profile):
    """The paper's exaggerated mirage, eq. 18, for demonstration (not physical).

    The paper writes H = 1/2 m |p|^2 with m = 0.85 - 0.3 z'^3 + 0.03 cos(3 pi x) and
    z' = 0 at the camera height; that is the optics Hamiltonian |p|^2 / (2 n^2) with
    n = m^(-1/2). Above z' = 0.5 the preset stops bending rays (the formula has no
    upper bound and m turns negative at z' = 1.4).
    """

    label = "paper mirage (eq. 18, exaggerated)"

    def __init__(self, camera_height=1.0, ground_z=0.0):
        self.camera_height = _check_finite("camera_height", camera_height, 0.0, 1.3,
                                           low_open=True)
        self.ground_z = _check_finite("ground_z", ground_z)
        self.z_camera = self.ground_z + self.camera_height
        self.top = self.z_camera + 0.5
        # yoshida4 at 0.05 (2.5x the former 0.02, measured on the demo at 960x540 against
        # ninestage4 at 0.0025): escaped directions within 0.02 px, hit points within
        # 0.01 px now that chord hits are moved onto the path (core.paths.dense_output)
        self.default_step = 0.05
        self.default_max_steps = 20000

    def __call__(self, x, y, z, t=0.0):
        zr = z - self.z_camera
        m = 0.85 - 0.3 * zr * zr * zr + 0.03 * np.cos(3.0 * np.pi * x)
        return m ** -0.5


def paper_mirage(camera_height=1.0, ground_z=0.0) -> PaperMirage:
    return PaperMirage(camera_height, ground_z)


class CallableProfile(Profile):
    """A Python callable n(x, y, z, t) written with numpy ufuncs / dual arithmetic."""

    label = "python callable"

    def __init__(self, fn, top=None, default_step=0.05):
        if not callable(fn):
            raise ValueError(f"profile function must be callable, got {type(fn).__name__}")
        self.fn = fn
        self.top = None if top is None else _check_finite("top", top)
        self.default_step = _check_finite("default_step", default_step, 0.0, low_open=True)

    def __call__(self, x, y, z, t=0.0):
        return self.fn(x, y, z, t)


def from_callable(fn, top=None, default_step=0.05) -> CallableProfile:
    return CallableProfile(fn, top, default_step)


class ExpressionProfile(Profile):
    """A profile typed by a user, parsed safely (never evaluated as Python)."""

    def __init__(self, text, parameters=None, top=None, default_step=0.05):
        from .expression import compile_expression
        self.compiled = compile_expression(text, dict(parameters or {}))
        self.label = text
        self.top = None if top is None else _check_finite("top", top)
        self.default_step = _check_finite("default_step", default_step, 0.0, low_open=True)

    def __call__(self, x, y, z, t=0.0):
        return self.compiled(x, y, z, t)


def expression(text, **parameters) -> ExpressionProfile:
    """n(x, y, z, t) from text such as ``1 + 0.0003*exp(-z/0.2)``.

    Named ``parameters`` are numbers the text may use. Raises
    :class:`core.paths.expression.ExpressionError` (a ValueError) on anything that is not
    arithmetic, the listed functions, x, y, z, t, pi, e or a given parameter. The
    region of influence is everywhere; pass ``top=`` to :func:`core.fields.medium`
    to straighten rays above a height.
    """
    return ExpressionProfile(text, parameters)
