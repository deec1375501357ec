"""Render settings as plain data, and their meaning in terms of core objects.

No bpy here: the operators turn ``scene.symplectic`` into a dict with
:func:`settings_from_scene` (duck-typed, so it also reads any object with the same
attributes) and everything else works on that dict, which is what the unit tests use.

Keys of a settings dict are the property names of ``scene.symplectic`` (see
``properties.py``) plus ``center`` (world location of the centre object, or the
origin) and ``time`` (scene time in seconds).
"""
from __future__ import annotations

import ast
import math
import os

import numpy as np

from .. import core
from ..bridge import denoise as bridge_denoise
from ..core.render import indirect as core_indirect

#: Largest image side the operator accepts (Blender itself allows 65536).
MAX_RESOLUTION = 16384

#: Properties a preset stores: the physics and the integration, not where the output goes
#: (image name, diagnostics, seed) nor the centre object (a pointer to scene data).
PRESET_PROPERTIES = (
    "phenomenon",
    "bh_radius", "bh_spin", "bh_form", "bh_tracer", "bh_influence", "bh_frequency_shift",
    "bh_disk", "bh_disk_outer", "bh_disk_retrograde", "bh_disk_temperature",
    "bh_disk_brightness", "bh_disk_texture",
    "profile",
    "ground_celsius", "air_celsius", "layer_height", "pressure_hpa", "ground_z",
    "turbulence_kelvin", "turbulence_scale", "turbulence_seed", "wind",
    "mirage_camera_height", "expression",
    "emitter_velocity", "light_speed",
    "integrator", "step", "max_steps", "samples", "indirect_light", "diffuse_bounces",
    "coat_reflections", "use_denoising", "denoising_input_passes", "denoising_prefilter",
    "denoising_quality",
)

#: The variable a preset file binds to ``bpy.context.scene.symplectic``.
PRESET_VARIABLE = "symplectic"
PRESET_SUBDIR = "symplectic_raytracing"
PRESET_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                          "presets", PRESET_SUBDIR)

_SKIP = {"rna_type", "name", "bh_center", "expression_error", "last_render_warnings"}


# -----------------------------------------------------------------------------
# Reading the scene

def settings_from_scene(scene) -> dict:
    """``scene.symplectic`` as a plain dict (plus ``center`` and ``time``)."""
    props = scene.symplectic
    settings = {}
    for key in props.bl_rna.properties.keys():
        if key in _SKIP:
            continue
        value = getattr(props, key)
        if not isinstance(value, (str, int, float, bool)):
            value = tuple(value)          # vectors
        settings[key] = value
    center = props.bh_center
    settings["center"] = tuple(center.matrix_world.translation) if center else (0.0, 0.0, 0.0)
    settings["axis"] = spin_axis(center.matrix_world) if center else (0.0, 0.0, 1.0)
    fps = scene.render.fps / (scene.render.fps_base or 1.0)
    settings["time"] = scene.frame_current / fps if fps > 0 else 0.0
    return settings


# -----------------------------------------------------------------------------
# Meaning of the settings: the one validation layer

#: the largest step accepted, as a multiple of the field's measured default for the method
#: (beyond it rays only oscillate to max steps: a minute spent on nothing)
STEP_LIMIT = 20


class SettingsError(ValueError):
    """A setting the render cannot use. The message names the setting as the UI shows
    it, its value and the allowed range."""


#: Numeric settings checked here, as the UI labels them: key -> (label, low, high, unit).
#: (Physical profile parameters are checked by core.paths.profiles, which names them.)
LIMITS = {
    "bh_radius": ("Black hole radius r_g", 0.0, None, " scene units"),
    "step": ("Step", 0.0, None, " (0 = automatic)"),
    "max_steps": ("Max steps", 0, 10_000_000, " (0 = automatic)"),
    "samples": ("Samples", 1, 1 << 16, ""),
    "seed": ("Seed", 0, 2 ** 31 - 1, ""),
    "turbulence_seed": ("Turbulence Seed", 0, 2 ** 31 - 1, ""),
    "diffuse_bounces": ("Diffuse Bounces", 0, core_indirect.MAX_DIFFUSE_BOUNCES, ""),
}


def _number(settings, key, default=0.0):
    label, low, high, unit = LIMITS[key]
    raw = settings.get(key, default)
    try:
        v = float(raw)
    except (TypeError, ValueError):
        raise SettingsError(f"{label} must be a number, got {raw!r}") from None
    rng = f">= {low:g}" if high is None else f">= {low:g} and <= {high}"
    if not (math.isfinite(v) and v >= low and (high is None or v <= high)):
        raise SettingsError(f"{label} must be {rng}{unit}, got {v:g}")
    return v


#: UI labels of the other numeric settings (their ranges are checked by core, which
#: names its own parameter; a value that is not a number at all is refused here)
LABELS = {"ground_celsius": "Ground °C", "air_celsius": "Air °C",
          "layer_height": "Layer Height", "pressure_hpa": "Pressure hPa",
          "ground_z": "Ground Z", "turbulence_kelvin": "Turbulence K",
          "turbulence_scale": "Turbulence Scale", "mirage_camera_height": "Camera Height",
          "time": "scene time", "wind": "Wind"}


def _float(settings, key, default=None):
    raw = settings.get(key, default)
    try:
        v = float(raw)
    except (TypeError, ValueError, OverflowError):
        raise SettingsError(f"{LABELS.get(key, key)} must be a number, got {raw!r}") from None
    if not math.isfinite(v):
        raise SettingsError(f"{LABELS.get(key, key)} must be finite, got {v:g}")
    return v


def _choice(settings, key, label, allowed, default):
    v = settings.get(key, default)
    if v not in allowed:
        raise SettingsError(f"Unknown {label} {v!r}: choose one of {', '.join(allowed)}")
    return v


def spin_axis(matrix_world) -> tuple:
    """The centre object's local Z in the world: a Kerr hole's spin axis."""
    try:
        m = np.array(matrix_world, float)[:3, 2]
    except (TypeError, ValueError, IndexError):    # not a 4x4 matrix (a stand-in object)
        return (0.0, 0.0, 1.0)
    n = float(np.linalg.norm(m))
    return tuple(m / n) if n > 0 and np.all(np.isfinite(m)) else (0.0, 0.0, 1.0)


def expression_error(text: str) -> str:
    """Why ``text`` is not a usable refractive-index expression ("" when it is)."""
    try:
        core.paths.profiles.expression(text)
    except ValueError as exc:        # core.ExpressionError is a ValueError
        return str(exc)
    return ""


def build_field(settings: dict, camera_height: float | None = None):
    """The ``core.fields`` Hamiltonian the settings describe.

    ``camera_height`` is the scene camera's height above ``ground_z``; the paper mirage
    uses it when ``mirage_camera_height`` is 0. Raises ``ValueError`` (a
    :class:`SettingsError` where the settings are to blame) with a message for the user.
    """
    phenomenon = _choice(settings, "phenomenon", "phenomenon",
                         ("NONE", "BLACK_HOLE", "MEDIUM"), "NONE")
    if phenomenon == "NONE":
        return core.fields.flat()
    if phenomenon == "BLACK_HOLE":
        r_g = _number(settings, "bh_radius")
        form = _choice(settings, "bh_form", "black hole form", ("KERR_SCHILD", "ISOTROPIC"),
                       "KERR_SCHILD")
        raw = settings.get("bh_influence", 0.0)
        influence = float(raw) if isinstance(raw, (int, float)) else math.nan
        if not (math.isfinite(influence) and (influence == 0 or 3.0 <= influence <= 1e6)):
            raise SettingsError(f"Influence radius (influence_radius) must be 0 (automatic) "
                                f"or >= 3 and <= 1e6 (multiples of r_g), got {raw!r}")
        spin = _float(settings, "bh_spin", 0.0)
        if not 0.0 <= spin < 1.0:
            raise SettingsError(f"Spin a/M must be >= 0 and < 1, got {spin:g}")
        center = tuple(settings.get("center", (0.0, 0.0, 0.0)))
        if spin > 0 and r_g > 0:
            return core.fields.kerr(r_g, spin, center=center,
                                    axis=tuple(settings.get("axis", (0.0, 0.0, 1.0))),
                                    influence_radius=influence * r_g if influence > 0 else None)
        return core.fields.schwarzschild(
            r_g, form=form.lower(), center=center,
            influence_radius=influence * r_g if influence > 0 else None)
    return core.fields.medium(build_profile(settings, camera_height),
                              time=_float(settings, "time", 0.0))


def build_profile(settings: dict, camera_height: float | None = None):
    """The ``core.paths.profiles`` refractive-index profile of a MEDIUM setting."""
    kind = _choice(settings, "profile", "profile", ("HEAT_SHIMMER", "PAPER_MIRAGE", "EXPRESSION"),
                   "HEAT_SHIMMER")
    ground_z = _float(settings, "ground_z", 0.0)
    if kind == "HEAT_SHIMMER":
        wind = settings.get("wind", (1.0, 0.0))
        try:
            wind = tuple(float(w) for w in wind)
        except (TypeError, ValueError):
            raise SettingsError(f"Wind must be two numbers (m/s), got {wind!r}") from None
        if len(wind) != 2 or not all(math.isfinite(w) for w in wind):
            raise SettingsError(f"Wind must be two finite numbers (m/s), got {wind!r}")
        return core.paths.profiles.heat_shimmer(
            ground_celsius=_float(settings, "ground_celsius"),
            air_celsius=_float(settings, "air_celsius"),
            layer_height=_float(settings, "layer_height"),
            pressure_hpa=_float(settings, "pressure_hpa"),
            ground_z=ground_z,
            turbulence_kelvin=_float(settings, "turbulence_kelvin"),
            turbulence_scale=_float(settings, "turbulence_scale"),
            wind=wind,
            # the air is part of the scene: its pattern follows the scene time and its
            # own seed, never the render's Seed or samples (issue 21)
            seed=int(_number(settings, "turbulence_seed", 0)),
        )
    if kind == "PAPER_MIRAGE":
        height = _float(settings, "mirage_camera_height", 0.0)
        if height <= 0:
            if camera_height is None or not camera_height > 0:
                raise SettingsError("Paper mirage: the camera must be above Ground Z "
                                    "(or set Camera Height)")
            height = float(camera_height)
        return core.paths.profiles.paper_mirage(camera_height=height, ground_z=ground_z)
    message = expression_error(settings.get("expression", ""))
    if message:
        raise SettingsError("Invalid refractive-index " + message)
    return core.paths.profiles.expression(settings["expression"])


def method_name(settings: dict, field=None) -> str:
    """The ``core.paths.integrators`` method of the Integrator setting ("AUTO": the field's
    ``preferred_method``, yoshida4 without a field)."""
    identifier = settings.get("integrator", "AUTO")
    if identifier == core.paths.integrators.AUTOMATIC[0]:
        return field.preferred_method if field is not None else "yoshida4"
    try:
        return core.paths.integrators.from_identifier(identifier).name
    except ValueError:
        raise SettingsError("Unknown integrator {!r}: choose one of {}".format(
            settings.get("integrator"), ", ".join(i[0] for i in core.paths.integrators.enum_items(
                automatic=True)))) from None


def trace_options(settings: dict, field=None) -> dict:
    """Keyword arguments of ``core.trace`` besides the field and the rays."""
    step = _number(settings, "step")
    max_steps = int(_number(settings, "max_steps", 0))
    return {
        "method": method_name(settings, field),
        "step": step if step > 0 else None,
        "max_steps": max_steps if max_steps > 0 else None,
    }


def diffuse_bounces(settings: dict) -> int | None:
    """The Diffuse Bounces setting (``core.render.indirect``; default
    ``core_indirect.DEFAULT_DIFFUSE_BOUNCES``), checked: an integer in [0, 16]; None
    while Indirect Light is off (the occluded ambient world, no bounce rays)."""
    raw = settings.get("diffuse_bounces", core_indirect.DEFAULT_DIFFUSE_BOUNCES)
    v = _number(settings, "diffuse_bounces", core_indirect.DEFAULT_DIFFUSE_BOUNCES)
    if isinstance(raw, bool) or not float(v).is_integer():
        raise SettingsError(f"Diffuse Bounces must be a whole number >= 0 and <= "
                            f"{core_indirect.MAX_DIFFUSE_BOUNCES}, got {raw!r}")
    on = settings.get("indirect_light", core_indirect.DEFAULT_INDIRECT_LIGHT)
    return int(v) if on else None


def indirect_warnings(settings: dict) -> list:
    """The warning for a Diffuse Bounces that Indirect Light off does not use."""
    if settings.get("indirect_light", core_indirect.DEFAULT_INDIRECT_LIGHT) or settings.get(
            "diffuse_bounces", core_indirect.DEFAULT_DIFFUSE_BOUNCES) == \
            core_indirect.DEFAULT_DIFFUSE_BOUNCES:
        return []
    return ["Diffuse Bounces: not used while Indirect Light is off (the world lights "
            "surfaces as an ambient term, occluded by one ray per sample); turn Indirect "
            "Light on to use it"]


def padded_bounds(triangles, pad_fraction=1e-3):
    """Axis-aligned box around the scene's triangles, padded a little on each axis by
    its own extent (scene units): a 4 km road 1.5 m high gets a box 1.5 m high, not one
    padded by a thousandth of its 4 km diagonal (rays above it are finished there)."""
    pts = np.asarray(triangles, float).reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = pad_fraction * (hi - lo) + 1e-6 * (1.0 + np.maximum(np.abs(lo), np.abs(hi)))
    return np.stack([lo - pad, hi + pad])


class RenderPlan:
    """What a render needs from the settings, validated once: the field, the tracer
    (``core.trace``, or ``core.paths.orbital_plane.trace_plane`` for a black hole), its keyword
    options, samples, seed, and one warning per setting that does not apply."""

    def __init__(self, field, options, samples, seed, trace=None, warnings=(), disk=None):
        self.field, self.options, self.samples, self.seed = field, options, samples, seed
        self.trace = core.trace if trace is None else trace
        self.warnings = list(warnings)
        self.disk = disk            # a core.render.disk.AccretionDisk, or None
        self.moving_emitters = False   # Emitter Velocity: Object Motion, and it applies
        self.light_speed = None        # c in scene units per second (moving emitters)

    @property
    def orbital_plane(self) -> bool:
        return self.trace is core.paths.orbital_plane.trace_plane


def plan_render(settings: dict, resolution=None, camera_location=None,
                camera_height=None) -> RenderPlan:
    """Check every setting and turn them into core objects, or raise ``ValueError``
    (:class:`SettingsError` for the settings' own faults) with the message for the user.

    ``resolution`` is the effective (width, height) in pixels; ``camera_location`` the
    camera's world position (a static observer cannot be inside a horizon, nor stand
    where n <= 0); ``camera_height`` its height above Ground Z (the paper mirage).
    """
    plan = _plan_render(settings, resolution, camera_location, camera_height)
    plan_emitters(plan, settings)
    return plan


#: physical light speed, m/s
SPEED_OF_LIGHT = core.render.relativity.SPEED_OF_LIGHT


def denoise_options(settings: dict):
    """Cycles' Denoise settings as ``bridge.denoise.DenoiseOptions``, or None when
    Denoise is off (a settings dict without it: off, as scripts made before it)."""
    if not bool(settings.get("use_denoising", False)):
        return None
    try:
        return bridge_denoise.DenoiseOptions(
            input_passes=settings.get("denoising_input_passes", "RGB_ALBEDO_NORMAL"),
            prefilter=settings.get("denoising_prefilter", "ACCURATE"),
            quality=settings.get("denoising_quality", "HIGH"))
    except ValueError as exc:
        raise SettingsError(str(exc)) from None


def light_speed(settings: dict) -> float:
    """c in scene units per second: Light Speed, or (0) the physical 299 792 458 m/s in
    scene units (``unit_scale``: metres per scene unit, the scene's Unit Scale)."""
    c = _float(settings, "light_speed", 0.0)
    if c < 0:
        raise SettingsError(f"Light Speed must be >= 0 scene units per second (0 = physical), "
                            f"got {c:g}")
    scale = _float(settings, "unit_scale", 1.0)
    if not scale > 0:
        raise SettingsError(f"Unit Scale must be > 0 (metres per scene unit), got {scale:g}")
    return c if c > 0 else SPEED_OF_LIGHT / scale


def plan_emitters(plan: RenderPlan, settings: dict) -> None:
    """Emitter Velocity and Light Speed into ``plan`` (``moving_emitters``,
    ``light_speed``), with a warning for each that does not apply: a Light Speed with
    emitters at rest, moving emitters under a black hole whose Frequency Shift is off
    (nothing is shifted then)."""
    kind = _choice(settings, "emitter_velocity", "emitter velocity", ("REST", "OBJECT"), "REST")
    c = light_speed(settings)
    if kind == "REST":
        if _float(settings, "light_speed", 0.0) != 0:
            plan.warnings.append("Light Speed: used only with Emitter Velocity: Object "
                                 "Motion (every emitter is at rest)")
        return
    if (hasattr(plan.field, "frequency_shift")
            and not settings.get("bh_frequency_shift", False)):
        plan.warnings.append("Emitter Velocity: Frequency Shift is off, so the light of "
                             "moving objects is not shifted either")
        return
    plan.moving_emitters, plan.light_speed = True, c


def _plan_render(settings, resolution, camera_location, camera_height) -> RenderPlan:
    if resolution is not None:
        w, h = resolution
        if not (1 <= w <= MAX_RESOLUTION and 1 <= h <= MAX_RESOLUTION):
            raise SettingsError(
                "Resolution {}x{} is out of range: each side must be 1 to {} pixels "
                "(check resolution and %)".format(w, h, MAX_RESOLUTION))
    samples = int(_number(settings, "samples", 1))
    seed = int(_number(settings, "seed", 0))
    diffuse_bounces(settings)
    trace_options(settings)                 # the integration settings first
    field = build_field(settings, camera_height=camera_height)
    options = trace_options(settings, field)
    if camera_location is not None:
        if settings.get("phenomenon") == "BLACK_HOLE" and field.r_g > 0:
            distance = float(np.linalg.norm(np.subtract(camera_location, field.center)))
            if distance <= field.horizon_radius:
                raise SettingsError(
                    "The camera is inside the black hole's horizon ({:.3g} from the centre, "
                    "horizon at {:.3g}): move it out or make r_g smaller".format(
                        distance, field.horizon_radius))
        field.check_observer(np.asarray(camera_location, float)[None, :])
    tracer = settings.get("bh_tracer", "ORBITAL_PLANE")
    orbital = (settings.get("phenomenon") == "BLACK_HOLE" and field.r_g > 0
               and tracer != "GENERAL" and not isinstance(field, core.fields.Kerr))
    disk = build_disk(settings, field)
    if not orbital:        # the integration settings matter only to the general tracer
        _integ, default_step, _ = core.check_options(field, method=options["method"])
        if options["step"] is not None and options["step"] > STEP_LIMIT * default_step:
            raise SettingsError(
                "Step must be <= {:.4g} for this field and method ({}x its measured default "
                "{:.4g}; 0 = automatic), got {:g}".format(
                    STEP_LIMIT * default_step, STEP_LIMIT, default_step, options["step"]))
        core.check_options(field, **options)
    spinning = isinstance(field, core.fields.Kerr)
    if spinning:
        _choice(settings, "bh_tracer", "tracer", ("ORBITAL_PLANE", "GENERAL"), "ORBITAL_PLANE")
        notes = []
        if tracer != "GENERAL":
            notes.append("Tracer: a spinning hole is traced by the General 3-D tracer (the "
                         "orbital plane is exact for non-rotating holes only)")
        if settings.get("bh_form", "KERR_SCHILD") != "KERR_SCHILD":
            notes.append("Coordinates: a spinning hole is in Kerr-Schild coordinates (the "
                         "isotropic form exists for spin 0 only)")
        return RenderPlan(field, options, samples, seed, warnings=notes, disk=disk)
    if settings.get("phenomenon") == "BLACK_HOLE" and field.r_g > 0 and tracer != "GENERAL":
        _choice(settings, "bh_tracer", "tracer", ("ORBITAL_PLANE", "GENERAL"), "ORBITAL_PLANE")
        unused = [label for key, label, default in (
            ("integrator", "Integrator", "AUTO"), ("step", "Step", 0.0),
            ("max_steps", "Max Steps", 0), ("bh_influence", "Influence Radius", 0.0))
            if settings.get(key, default) != default]
        warnings = ([f"{', '.join(unused)}: not used by the Orbital Plane tracer (exact at any "
                     "distance, its own 6th-order Binet map); pick Tracer: General 3-D to use "
                     "them"] if unused else [])
        return RenderPlan(field, {}, samples, seed, trace=core.paths.orbital_plane.trace_plane,
                          warnings=warnings, disk=disk)
    notes = []
    if settings.get("phenomenon") == "BLACK_HOLE" and settings.get("bh_disk", False) \
            and disk is None:
        notes.append("Accretion Disk: there is no hole to orbit (r_g = 0); not rendered")
    return RenderPlan(field, options, samples, seed, disk=disk, warnings=notes)


def build_disk(settings: dict, field):
    """The accretion disk of a BLACK_HOLE setting with Accretion Disk on (a
    ``core.render.disk.AccretionDisk`` about the field's centre and spin axis), or None."""
    if settings.get("phenomenon") != "BLACK_HOLE" or not settings.get("bh_disk", False) \
            or not getattr(field, "r_g", 0) > 0:
        return None
    spinning = isinstance(field, core.fields.Kerr)
    r_g = field.r_g
    outer = _float(settings, "bh_disk_outer", 12.0)
    prograde = not bool(settings.get("bh_disk_retrograde", False))
    spin = field.spin if spinning else 0.0
    isco = core.render.disk.isco_radius(r_g, spin, prograde)
    if not outer * r_g > isco:
        raise SettingsError(f"Disk Outer Radius must be > {isco / r_g:.4g} r_g (the innermost "
                            f"stable circular orbit for this spin), got {outer:g}")
    labels = {"peak_temperature": "Disk Peak Temperature", "brightness": "Disk Brightness",
              "texture": "Disk Texture"}
    try:
        return core.render.disk.AccretionDisk(
            r_g, center=field.center,
            axis=tuple(field.axis) if spinning else tuple(settings.get("axis", (0.0, 0.0, 1.0))),
            outer=outer * r_g, spin=spin, prograde=prograde,
            form="kerr_schild" if spinning else field.form,
            peak_temperature=_float(settings, "bh_disk_temperature", 8000.0),
            look=core.render.disk.DiskLook(
                brightness=_float(settings, "bh_disk_brightness", 1.0),
                texture=_float(settings, "bh_disk_texture", 0.0)))
    except ValueError as exc:
        text = str(exc)
        for key, label in labels.items():
            if text.startswith(key):
                text = label + text[len(key):]
        raise SettingsError(text) from None


def check_settings(settings: dict, resolution=None, camera_location=None) -> str | None:
    """First reason the settings cannot be rendered, or None (:func:`plan_render`'s
    checks, for the panel and tests). The camera height is not known here, so a paper
    mirage without its own Camera Height is checked at render time only."""
    probe = dict(settings)
    if probe.get("profile") == "PAPER_MIRAGE" and float(probe.get("mirage_camera_height", 0)) <= 0:
        probe["mirage_camera_height"] = 1.0
    try:
        plan_render(probe, resolution=resolution, camera_location=camera_location)
    except ValueError as exc:
        return str(exc)
    return None


# -----------------------------------------------------------------------------
# Presets: the shipped files are the single source of truth

def preset_path(name: str) -> str:
    return os.path.join(PRESET_DIR, name + ".py")


def preset_names() -> list[str]:
    return sorted(f[:-3] for f in os.listdir(PRESET_DIR) if f.endswith(".py"))


def read_preset(path: str) -> dict:
    """The values a preset file assigns, read with ``ast`` (the file is never run).

    Accepts the format Blender's AddPresetBase writes:
    ``symplectic = bpy.context.scene.symplectic`` then ``symplectic.<prop> = <literal>``.
    """
    return read_preset_lines(path)[0]


#: The header lines AddPresetBase writes, which bind the preset variable (no warning).
PRESET_HEADER = ("import bpy", f"{PRESET_VARIABLE} = bpy.context.scene.{PRESET_VARIABLE}")


def read_preset_lines(path: str) -> tuple[dict, list[str]]:
    """:func:`read_preset`'s values and the statements it skips, each as
    ``'line N: <its text>'``: everything that is neither the header nor
    ``symplectic.<name> = <literal>`` (a preset is data: a skipped line is named in a
    warning, never run)."""
    with open(path, encoding="utf-8") as fh:
        source = fh.read()
    tree = ast.parse(source, filename=path)
    values, skipped = {}, []
    for node in tree.body:
        target = node.targets[0] if isinstance(node, ast.Assign) and len(node.targets) == 1 \
            else None
        if (isinstance(target, ast.Attribute) and isinstance(target.value, ast.Name)
                and target.value.id == PRESET_VARIABLE):
            value = ast.literal_eval(node.value)
            values[target.attr] = tuple(value) if isinstance(value, list) else value
            continue
        text = " ".join((ast.get_source_segment(source, node) or "").split())
        if text not in PRESET_HEADER:
            skipped.append(f"line {node.lineno}: {text[:60]}{'...' if len(text) > 60 else ''}")
    return values, skipped


def skipped_lines_warning(name: str, skipped: list[str], shown: int = 3) -> str | None:
    """One line naming the statements a preset's reading skipped (the first ``shown``
    of them), or None when there are none."""
    if not skipped:
        return None
    more = f" and {len(skipped) - shown} more" if len(skipped) > shown else ""
    return (f"Preset '{name}': skipped {len(skipped)} line(s) that are not "
            f"'{PRESET_VARIABLE}.<setting> = <value>' (presets are data, never run): "
            + "; ".join(skipped[:shown]) + more)


def apply_values(target, values: dict) -> None:
    """Assign preset values to ``scene.symplectic`` (or anything with those attributes).
    A value the property refuses (a wrong type, an unknown choice, an integer it cannot
    hold) is a SettingsError naming the setting and the value; the values before it stay
    assigned (the operator puts them back)."""
    for key, value in values.items():
        try:
            setattr(target, key, value)
        except (TypeError, ValueError, OverflowError) as exc:
            reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            reason = reason.replace("bpy_struct: item.attr = val: ", "")
            raise SettingsError(f"{key} = {value!r} is refused: {reason}") from None
