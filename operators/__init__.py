"""Operators: thin classes that gather settings, call core/bridge and write results.

``settings`` is bpy-free (unit-tested without Blender); ``render`` and ``demo`` hold the
Blender operators and are imported only on registration.
"""


def _modules():
    from . import demo, render
    return (render, demo)


def register():
    for module in _modules():
        module.register()


def unregister():
    for module in reversed(_modules()):
        module.unregister()
