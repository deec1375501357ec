"""User interface: the "Symplectic" tab of the 3D View sidebar and the render engine's
panels in the Render Properties."""


def _modules():
    from . import panel, render_properties
    return (panel, render_properties)


def register():
    for module in _modules():
        module.register()


def unregister():
    for module in reversed(_modules()):
        module.unregister()
