"""Symplectic Ray Tracing: render curved light in Blender.

Rays follow Hamilton's equations (black holes, mirages, heat shimmer), are integrated
with symplectic methods, and their chords are intersected with the scene by Embree.

The repository root is the package: Blender loads it as
``bl_ext.<repo>.symplectic_raytracing``, the development venv as
``symplectic_raytracing`` (scripts/setup.sh), and every module imports its siblings
relatively. Importing this file is cheap; registration imports the operators, which
import ``core`` (numpy) and ``bridge`` (whose bpy/embreex imports wait until used).
From the repository root ``import core`` never runs this file.
"""
import os

bl_info = {  # legacy add-on installs (Blender < 4.2); 4.2+ reads blender_manifest.toml
    "name": "Symplectic Ray Tracing",
    "description": "Render curved light: black holes, mirages and heat shimmer",
    "author": "Symplectic Ray Tracing developers",
    "version": (0, 1, 0),
    "blender": (4, 2, 0),
    "location": "3D Viewport > Sidebar > Symplectic",
    "category": "Render",
}

_PRESET_ROOT = os.path.dirname(os.path.abspath(__file__))  # holds presets/symplectic_raytracing


def _modules():
    from . import operators, properties, ui
    return (properties, operators, ui)   # registration order; unregistered in reverse


def register():
    import bpy
    for module in _modules():
        module.register()
    register_preset_path = getattr(bpy.utils, "register_preset_path", None)  # 4.2+
    if register_preset_path is not None:
        register_preset_path(_PRESET_ROOT)


def unregister():
    import bpy
    unregister_preset_path = getattr(bpy.utils, "unregister_preset_path", None)
    if unregister_preset_path is not None:
        unregister_preset_path(_PRESET_ROOT)
    for module in reversed(_modules()):
        module.unregister()
