"""Render Properties panels of the "Symplectic" render engine.

The same ``scene.symplectic`` settings as the sidebar (drawn by the same functions),
plus Blender's own Film Transparent and Threads, which the engine honours.
"""
import bpy

from ..operators.engine import SymplecticRenderEngine
from .panel import draw_denoise, draw_emitters, draw_integrator, draw_phenomenon, property_form


class _EnginePanel:
    bl_space_type = 'PROPERTIES'
    bl_region_type = 'WINDOW'
    bl_context = "render"
    COMPAT_ENGINES = {SymplecticRenderEngine.bl_idname}

    @classmethod
    def poll(cls, context):
        return (context.engine in cls.COMPAT_ENGINES and context.scene is not None
                and hasattr(context.scene, "symplectic"))


class SYMPLECTIC_RENDER_PT_phenomenon(_EnginePanel, bpy.types.Panel):
    bl_label = "Curved Light"

    def draw(self, context):
        draw_phenomenon(self.layout, context.scene)


class SYMPLECTIC_RENDER_PT_emitters(_EnginePanel, bpy.types.Panel):
    bl_label = "Moving Emitters"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        draw_emitters(self.layout, context.scene)


class SYMPLECTIC_RENDER_PT_integrator(_EnginePanel, bpy.types.Panel):
    bl_label = "Integrator"

    def draw(self, context):
        draw_integrator(self.layout, context.scene)


class SYMPLECTIC_RENDER_PT_sampling(_EnginePanel, bpy.types.Panel):
    bl_label = "Sampling"

    def draw(self, context):
        s = context.scene.symplectic
        layout = property_form(self.layout)
        layout.prop(s, "samples")
        layout.prop(s, "indirect_light")
        row = layout.row()
        row.active = s.indirect_light
        row.prop(s, "diffuse_bounces")
        layout.prop(s, "coat_reflections")
        layout.prop(s, "seed")
        layout.prop(s, "diagnostics", text="Diagnostic Passes")


class SYMPLECTIC_RENDER_PT_denoise(_EnginePanel, bpy.types.Panel):
    bl_label = "Denoise"
    bl_parent_id = "SYMPLECTIC_RENDER_PT_sampling"

    def draw_header(self, context):
        self.layout.prop(context.scene.symplectic, "use_denoising", text="")

    def draw(self, context):
        layout = property_form(self.layout)
        draw_denoise(layout, context.scene, header=False)
        layout.prop(context.scene.symplectic, "denoising_store_passes")


class SYMPLECTIC_RENDER_PT_film(_EnginePanel, bpy.types.Panel):
    bl_label = "Film"

    def draw(self, context):
        layout = property_form(self.layout)
        layout.prop(context.scene.render, "film_transparent", text="Transparent")


class SYMPLECTIC_RENDER_PT_performance(_EnginePanel, bpy.types.Panel):
    bl_label = "Performance"
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        render = context.scene.render
        layout = property_form(self.layout)
        layout.prop(render, "threads_mode")
        sub = layout.column()
        sub.enabled = render.threads_mode == 'FIXED'
        sub.prop(render, "threads")


classes = (
    SYMPLECTIC_RENDER_PT_phenomenon,
    SYMPLECTIC_RENDER_PT_emitters,
    SYMPLECTIC_RENDER_PT_integrator,
    SYMPLECTIC_RENDER_PT_sampling,
    SYMPLECTIC_RENDER_PT_denoise,
    SYMPLECTIC_RENDER_PT_film,
    SYMPLECTIC_RENDER_PT_performance,
)

register, unregister = bpy.utils.register_classes_factory(classes)
