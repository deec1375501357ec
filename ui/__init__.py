"""User interface: the "Symplectic" tab of the 3D View sidebar, the render engine's
panels in the Render Properties and the other Properties tabs, and Blender's own
panels that show for the engine (``builtin_panels``: last, as it adds the engine to
panels that exist by then)."""


def _modules():
    from . import builtin_panels, panel, properties_tabs, render_properties
    return (panel, render_properties, properties_tabs, builtin_panels)


def register():
    for module in _modules():
        module.register()


def unregister():
    for module in reversed(_modules()):
        module.unregister()
