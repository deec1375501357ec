"""The engine's own panels in the Properties editor's other tabs: View Layer > Passes,
Object > Visibility > Ray Visibility, Light > Settings.

Blender's versions of these belong to EEVEE and draw EEVEE's settings (its passes, its
shadow maps), so :mod:`.builtin_panels` leaves them out; these draw what the engine
reads: the passes it writes, the ray visibility it honours, a light's Cast Shadow and
an area light's Spread.
"""
import bpy

from ..operators.engine import DIAGNOSTIC_PASSES, STANDARD_PASSES, SymplecticRenderEngine
from .panel import property_form

#: object types whose surfaces the engine traces (what Object > Ray Visibility acts on)
TRACED_TYPES = {'MESH', 'CURVE', 'SURFACE', 'FONT', 'META'}


class _EngineTab:
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    COMPAT_ENGINES = {SymplecticRenderEngine.bl_idname}


class SYMPLECTIC_VIEWLAYER_PT_passes(_EngineTab, bpy.types.Panel):
    """The passes the engine writes, where Blender's engines list theirs: each standard
    pass by the view layer's own toggle, the diagnostics by one scene setting."""
    bl_label = "Passes"
    bl_context = "view_layer"

    @classmethod
    def poll(cls, context):
        return (context.engine in cls.COMPAT_ENGINES and context.view_layer is not None
                and hasattr(context.scene, "symplectic"))

    def draw(self, context):
        layout = property_form(self.layout)
        view_layer = context.view_layer
        col = layout.column(heading="Data", align=True)
        col.label(text="Combined is always written")
        for toggle, *_rest in STANDARD_PASSES.values():
            if hasattr(view_layer, toggle):
                col.prop(view_layer, toggle)
        col = layout.column(heading="Diagnostics", align=True)
        col.prop(context.scene.symplectic, "diagnostics", text="Diagnostic Passes")
        note = col.row()
        note.active = context.scene.symplectic.diagnostics
        note.label(text=", ".join(DIAGNOSTIC_PASSES))


class SYMPLECTIC_OBJECT_PT_ray_visibility(_EngineTab, bpy.types.Panel):
    """The Ray Visibility flags the engine honours (Blender's Visibility panel draws
    them for EEVEE only; Volume Scatter has nothing to act on here)."""
    bl_label = "Ray Visibility"
    bl_context = "object"
    bl_parent_id = "OBJECT_PT_visibility"

    @classmethod
    def poll(cls, context):
        ob = context.object
        return (context.engine in cls.COMPAT_ENGINES and ob is not None
                and (ob.type in TRACED_TYPES or ob.type == 'LIGHT'))

    def draw(self, context):
        layout = property_form(self.layout)
        ob = context.object
        col = layout.column()
        if ob.type == 'LIGHT':            # lights are not seen by rays: only what they light
            col.prop(ob, "visible_diffuse", text="Diffuse")
            return
        col.prop(ob, "visible_camera", text="Camera")
        col.prop(ob, "visible_diffuse", text="Diffuse")
        col.prop(ob, "visible_glossy", text="Glossy")
        col.prop(ob, "visible_transmission", text="Transmission")
        col.prop(ob, "visible_shadow", text="Shadow")


class SYMPLECTIC_LIGHT_PT_settings(_EngineTab, bpy.types.Panel):
    """A light's Cast Shadow and an area light's Spread (Cycles' Settings and Beam
    Shape; EEVEE's panels draw its shadow maps instead)."""
    bl_label = "Settings"
    bl_context = "data"
    bl_parent_id = "DATA_PT_EEVEE_light"

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES and context.light is not None

    def draw(self, context):
        layout = property_form(self.layout)
        light = context.light
        layout.prop(light, "use_shadow", text="Cast Shadow")
        if light.type == 'AREA':
            layout.prop(light, "spread")


classes = (
    SYMPLECTIC_VIEWLAYER_PT_passes,
    SYMPLECTIC_OBJECT_PT_ray_visibility,
    SYMPLECTIC_LIGHT_PT_settings,
)

register, unregister = bpy.utils.register_classes_factory(classes)
