"""``symplectic.add_demo_scene``: build a demo scene and load its preset.

The numbers of a demo (black-hole radius, temperatures, integrator ...) live in one
place only: the shipped preset file of the same name, read with ``ast`` by
``settings.read_preset`` (never run). The scene objects come from
``bridge.demo_scenes``.
"""
import bpy
from bpy.props import EnumProperty

from ..bridge import demo_scenes
from ..pipeline import settings as settings_mod
from .engine import SymplecticRenderEngine

_ITEMS = []   # Blender needs the enum items kept alive while the menu is open


def demo_items(_self, _context):
    if not _ITEMS:
        module = demo_scenes
        titles = getattr(module, "TITLES", {})
        for name in module.DEMO_NAMES:
            label = titles.get(name, name.replace("_", " ").title())
            _ITEMS.append((name, label, "Build the {} demo as a new scene and load its preset"
                           .format(label)))
    return _ITEMS


def apply_demo_settings(scene, name, built) -> None:
    """Load the demo's preset into ``scene.symplectic``, point it at the demo's objects
    and select the Symplectic engine, so F12 on a new demo renders the curved light."""
    scene.render.engine = SymplecticRenderEngine.bl_idname
    s = scene.symplectic
    settings_mod.apply_values(s, settings_mod.read_preset(settings_mod.preset_path(name)))
    hole = built.get("black_hole")
    if hole is not None:
        s.bh_center = hole


class SYMPLECTIC_OT_add_demo_scene(bpy.types.Operator):
    """Build a demo scene (as a new scene) with the matching Symplectic settings"""
    bl_idname = "symplectic.add_demo_scene"
    bl_label = "Add Demo Scene"
    bl_options = {'REGISTER', 'UNDO'}

    demo: EnumProperty(name="Demo", items=demo_items,
                       description="Which demo scene to build")

    def execute(self, context):
        name = self.demo
        try:
            path = settings_mod.preset_path(name)
            settings_mod.read_preset(path)       # fail before building anything
        except (OSError, SyntaxError, ValueError) as exc:
            self.report({'ERROR'}, "Demo '{}' has no usable preset: {}".format(name, exc))
            return {'CANCELLED'}
        built = demo_scenes.build_demo_scene(name)
        scene = built.get("scene")
        if scene is None:
            scene = built["camera"].users_scene[0]
        apply_demo_settings(scene, name, built)
        if context.window is not None:
            context.window.scene = scene
        self.report({'INFO'}, "Added demo scene '{}'".format(scene.name))
        return {'FINISHED'}


classes = (SYMPLECTIC_OT_add_demo_scene,)

# registers in order, unregisters in reverse
register, unregister = bpy.utils.register_classes_factory(classes)
