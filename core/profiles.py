"""Refractive-index profiles n(x, y, z, t) for :func:`core.fields.medium`.

A profile is a callable in dual arithmetic plus two hints for the tracer: ``top``
(above this height n is constant, rays are straight: the region of influence) and
``default_step`` (scene units of path length that resolve the profile).
"""
from __future__ import annotations

import math

import numpy as np

from .fields.base import check_number as _check_finite

# Air at 0 degC and 1013.25 hPa (visible light): n - 1 = 2.93e-4 (references.md).
N0_MINUS_1 = 2.93e-4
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
    """Hot ground under cooler air: a physical mirage and heat-haze profile.

    Temperature decays exponentially with height over the ground,
    T(h) = T_air + (T_ground - T_air) exp(-h / layer_height), plus optional smooth
    turbulence (a sum of drifting sinusoids of wavelength ~``turbulence_scale`` and
    amplitude ``turbulence_kelvin``, fading with height like the hot layer). The
    index follows Gladstone-Dale: n - 1 = (n0 - 1) (P / P0) (T0 / T).
    """

    label = "heat shimmer"

    def __init__(self, ground_celsius=55.0, air_celsius=25.0, layer_height=0.15,
                 pressure_hpa=1013.25, ground_z=0.0, turbulence_kelvin=0.0,
                 turbulence_scale=0.5, wind=(1.0, 0.0), seed=0, waves=6):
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
        self.t_air = self.air_celsius + T0_KELVIN
        self.dt_ground = self.ground_celsius - self.air_celsius
        self.k = N0_MINUS_1 * (self.pressure_hpa / P0_HPA) * T0_KELVIN
        # above 12 layer heights the hot layer adds < 1e-5 of its ground excess
        self.top = self.ground_z + 12.0 * self.layer_height
        # grazing rays (the ones that show a mirage) cross the layer over L/angle, so
        # 6 L per step leaves hit points within ~1 cm at 300 m (bench/accuracy notes);
        # turbulence needs its wavelength resolved
        step = min(2.0, 6.0 * self.layer_height)
        if self.turbulence_kelvin > 0:
            step = min(step, 0.25 * self.turbulence_scale)
        self.default_step = max(0.02, step)
        self.default_max_steps = 20000
        rng = np.random.default_rng(seed)
        n = int(waves) if self.turbulence_kelvin > 0 else 0
        ang = rng.uniform(0, 2 * np.pi, n)
        tilt = rng.uniform(-0.5, 0.5, n)
        lam = self.turbulence_scale * rng.uniform(0.6, 1.6, n)
        kk = 2 * np.pi / lam
        self.wave_k = np.stack([kk * np.cos(ang), kk * np.sin(ang), kk * tilt], axis=1)
        self.wave_phase = rng.uniform(0, 2 * np.pi, n)
        self.wave_amp = self.turbulence_kelvin / math.sqrt(max(n, 1)) * np.ones(n)

    def temperature(self, x, y, z, t):
        h = z - self.ground_z
        decay = np.exp(-h / self.layer_height)
        temp = self.t_air + self.dt_ground * decay
        if len(self.wave_amp):
            wx, wy = self.wind
            xs, ys = x - wx * t, y - wy * t
            turb = 0.0
            for (kx, ky, kz), ph, a in zip(self.wave_k, self.wave_phase, self.wave_amp):
                turb = turb + a * np.sin(kx * xs + ky * ys + kz * h + ph)
            temp = temp + turb * decay
        return temp

    def __call__(self, x, y, z, t=0.0):
        return 1.0 + self.k / self.temperature(x, y, z, t)

    @property
    def critical_angle(self):
        """Grazing angle (rad) below which rays turn back up: sqrt(2 delta n)."""
        n_air = 1.0 + self.k / self.t_air
        n_ground = 1.0 + self.k / (self.t_air + self.dt_ground)
        return math.sqrt(max(0.0, 2.0 * (n_air - n_ground)))


def heat_shimmer(ground_celsius=55.0, air_celsius=25.0, layer_height=0.15,
                 pressure_hpa=1013.25, ground_z=0.0, turbulence_kelvin=0.0,
                 turbulence_scale=0.5, wind=(1.0, 0.0), seed=0) -> HeatShimmer:
    """Physical heat-shimmer profile over a hot ground plane at height ``ground_z``."""
    return HeatShimmer(ground_celsius, air_celsius, layer_height, pressure_hpa, ground_z,
                       turbulence_kelvin, turbulence_scale, wind, seed)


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
        self.default_step = 0.02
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
    :class:`core.expression.ExpressionError` (a ValueError) on anything that is not
    arithmetic, the listed functions, x, y, z, t, pi, e or a given parameter. The
    region of influence is everywhere; pass ``top=`` to :func:`core.fields.medium`
    to straighten rays above a height.
    """
    return ExpressionProfile(text, parameters)
