"""Blender side of the extension: scene export, Embree, images and demo scenes.

Every module here imports ``bpy`` / ``embreex`` inside its functions, so that
``import bridge`` (and the pure-numpy ``core``) works in a plain Python too.
"""
import importlib


def core_module(name: str = ""):
    """``core`` (or ``core.<name>``) next to this package.

    Inside Blender the extension is ``bl_ext.<repo>.<id>`` and core is
    ``bl_ext.<repo>.<id>.core``; from the repository root (tests, scripts) both
    ``bridge`` and ``core`` are top-level packages.
    """
    parent = (__package__ or "").rpartition(".")[0]
    base = f"{parent}.core" if parent else "core"
    return importlib.import_module(f"{base}.{name}" if name else base)
