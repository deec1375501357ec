"""User interface: the "Symplectic" tab of the 3D View sidebar."""


def register():
    from . import panel
    panel.register()


def unregister():
    from . import panel
    panel.unregister()
