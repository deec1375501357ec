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

from .. import core

#: Integrator enum identifier -> ``core.integrators.METHODS`` key.
METHODS = {
    "EULER": "euler",
    "STRANG": "strang",
    "YOSHIDA4": "yoshida4",
    "NINESTAGE4": "ninestage4",
    "RK4": "rk4",
}

#: Largest image side the operator accepts (Blender itself allows 65536).
MAX_RESOLUTION = 16384

#: Properties a preset stores: the physics and the integration, not where the output goes
#: (image name, diagnostics, seed) nor the centre object (a pointer to scene data).
PRESET_PROPERTIES = (
    "phenomenon",
    "bh_radius", "bh_form", "bh_influence",
    "profile",
    "ground_celsius", "air_celsius", "layer_height", "pressure_hpa", "ground_z",
    "turbulence_kelvin", "turbulence_scale", "wind",
    "mirage_camera_height", "expression",
    "integrator", "step", "max_steps", "samples",
)

#: The variable a preset file binds to ``bpy.context.scene.symplectic``.
PRESET_VARIABLE = "symplectic"
PRESET_SUBDIR = "symplectic_raytracing"
PRESET_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                          "presets", PRESET_SUBDIR)

_SKIP = {"rna_type", "name", "bh_center", "expression_error"}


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
    fps = scene.render.fps / (scene.render.fps_base or 1.0)
    settings["time"] = scene.frame_current / fps if fps > 0 else 0.0
    return settings


def expression_error(text: str) -> str:
    """Why ``text`` is not a usable refractive-index expression ("" when it is)."""
    try:
        core.profiles.expression(text)
    except ValueError as exc:        # core.ExpressionError is a ValueError
        return str(exc)
    return ""


# -----------------------------------------------------------------------------
# Meaning of the settings

def build_field(settings: dict, camera_height: float | None = None):
    """The ``core.fields`` Hamiltonian the settings describe.

    ``camera_height`` is the scene camera's height above ``ground_z``; the paper mirage
    uses it when ``mirage_camera_height`` is 0. Raises ``ValueError`` with a message
    for the user when the settings make no sense.
    """
    phenomenon = settings.get("phenomenon", "NONE")
    if phenomenon == "NONE":
        return core.fields.flat()
    if phenomenon == "BLACK_HOLE":
        r_g = float(settings["bh_radius"])
        if r_g < 0:
            raise ValueError("Black hole radius r_g must be >= 0, got {:g}".format(r_g))
        influence = float(settings.get("bh_influence", 0.0))
        if influence < 0:
            raise ValueError("Influence radius must be >= 0 (0 = automatic), got {:g}".format(influence))
        form = "isotropic" if settings.get("bh_form") == "ISOTROPIC" else "kerr_schild"
        return core.fields.schwarzschild(
            r_g, form=form, center=tuple(settings.get("center", (0.0, 0.0, 0.0))),
            influence_radius=influence * r_g if influence > 0 else None)
    if phenomenon == "MEDIUM":
        return core.fields.medium(build_profile(settings, camera_height),
                                  time=float(settings.get("time", 0.0)))
    raise ValueError("Unknown phenomenon {!r}".format(phenomenon))


def build_profile(settings: dict, camera_height: float | None = None):
    """The ``core.profiles`` refractive-index profile of a MEDIUM setting."""
    kind = settings.get("profile", "HEAT_SHIMMER")
    ground_z = float(settings.get("ground_z", 0.0))
    if kind == "HEAT_SHIMMER":
        return core.profiles.heat_shimmer(
            ground_celsius=float(settings["ground_celsius"]),
            air_celsius=float(settings["air_celsius"]),
            layer_height=float(settings["layer_height"]),
            pressure_hpa=float(settings["pressure_hpa"]),
            ground_z=ground_z,
            turbulence_kelvin=float(settings["turbulence_kelvin"]),
            turbulence_scale=float(settings["turbulence_scale"]),
            wind=tuple(float(w) for w in settings["wind"]),
            seed=int(settings.get("seed", 0)),
        )
    if kind == "PAPER_MIRAGE":
        height = float(settings.get("mirage_camera_height", 0.0))
        if height <= 0:
            if camera_height is None or not camera_height > 0:
                raise ValueError("Paper mirage: the camera must be above Ground Z "
                                 "(or set Camera Height)")
            height = float(camera_height)
        return core.profiles.paper_mirage(camera_height=height, ground_z=ground_z)
    if kind == "EXPRESSION":
        message = expression_error(settings.get("expression", ""))
        if message:
            raise ValueError(message)
        return core.profiles.expression(settings["expression"])
    raise ValueError("Unknown profile {!r}".format(kind))


def method_name(settings: dict) -> str:
    return METHODS[settings.get("integrator", "YOSHIDA4")]


def trace_options(settings: dict) -> dict:
    """Keyword arguments of ``core.trace`` besides the field and the rays."""
    step = float(settings.get("step", 0.0))
    max_steps = int(settings.get("max_steps", 0))
    return {
        "method": method_name(settings),
        "step": step if step > 0 else None,
        "max_steps": max_steps if max_steps > 0 else None,
    }


def padded_bounds(triangles, pad_fraction=1e-3):
    """Axis-aligned box around the scene's triangles, padded a little (scene units)."""
    import numpy as np
    pts = np.asarray(triangles, float).reshape(-1, 3)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = pad_fraction * float(np.linalg.norm(hi - lo)) + 1e-6
    return np.stack([lo - pad, hi + pad])


def horizon_radius(settings: dict) -> float:
    """Scene-space radius of the horizon: r_g (Kerr-Schild) or r_g/4 (isotropic)."""
    r_g = float(settings.get("bh_radius", 0.0))
    return r_g / 4.0 if settings.get("bh_form") == "ISOTROPIC" else r_g


def check_settings(settings: dict, resolution=None, camera_location=None) -> str | None:
    """First reason the settings cannot be rendered, or None. Cheap: run before any work.

    ``resolution`` is the effective (width, height) in pixels; ``camera_location`` the
    camera's world position (a static observer cannot be inside the horizon). The field
    checks the rest when it is built (``build_field``, ``field.check_observer``).
    """
    if resolution is not None:
        w, h = resolution
        if not (1 <= w <= MAX_RESOLUTION and 1 <= h <= MAX_RESOLUTION):
            return ("Resolution {}x{} is out of range: each side must be 1 to {} pixels "
                    "(check resolution and %)".format(w, h, MAX_RESOLUTION))
    step = float(settings.get("step", 0.0))
    if not (math.isfinite(step) and step >= 0):
        return "Step must be >= 0 (0 = automatic), got {:g}".format(step)
    if int(settings.get("max_steps", 0)) < 0:
        return "Max steps must be >= 0 (0 = automatic), got {}".format(settings["max_steps"])
    if int(settings.get("samples", 1)) < 1:
        return "Samples must be >= 1, got {}".format(settings["samples"])
    phenomenon = settings.get("phenomenon", "NONE")
    if phenomenon == "MEDIUM" and settings.get("profile") == "EXPRESSION":
        message = expression_error(settings.get("expression", ""))
        if message:
            return "Invalid refractive-index " + message
    if phenomenon == "BLACK_HOLE" and camera_location is not None:
        horizon = horizon_radius(settings)
        distance = math.dist(tuple(camera_location), tuple(settings.get("center", (0, 0, 0))))
        if horizon > 0 and distance <= horizon:
            return ("The camera is inside the black hole's horizon ({:.3g} from the centre, "
                    "horizon at {:.3g}): move it out or make r_g smaller".format(distance, horizon))
    if settings.get("integrator", "YOSHIDA4") not in METHODS:
        return "Unknown integrator {!r}".format(settings.get("integrator"))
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
    with open(path, encoding="utf-8") as fh:
        tree = ast.parse(fh.read(), filename=path)
    values = {}
    for node in tree.body:
        if not isinstance(node, ast.Assign) or len(node.targets) != 1:
            continue
        target = node.targets[0]
        if (isinstance(target, ast.Attribute) and isinstance(target.value, ast.Name)
                and target.value.id == PRESET_VARIABLE):
            value = ast.literal_eval(node.value)
            values[target.attr] = tuple(value) if isinstance(value, list) else value
    return values


def apply_values(target, values: dict) -> None:
    """Assign preset values to ``scene.symplectic`` (or anything with those attributes)."""
    for key, value in values.items():
        setattr(target, key, value)
