"""Operators: thin classes that gather settings, call core/bridge and write results.

``settings`` and ``job`` are bpy-free (unit-tested without Blender); ``render`` and
``demo`` hold the Blender operators, ``engine`` the "Symplectic" render engine; they are
imported on registration.
"""


def _modules():
    from . import demo, engine, presets, render
    return (render, demo, presets, engine)


def register():
    for module in _modules():
        module.register()


def unregister():
    for module in reversed(_modules()):
        module.unregister()
