"""Render Properties panels of the "Symplectic" render engine.

The same ``scene.symplectic`` settings as the sidebar (drawn by the same functions),
plus Blender's own Film Transparent and Threads, which the engine honours, and the
last F12 render's warnings (Blender shows a report only for a moment in the status bar).
"""
import textwrap

import bpy

from ..operators.engine import SymplecticRenderEngine
from ..pipeline.report import warning_count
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


#: the compositor's render settings, in the order Blender draws them (those that exist)
COMPOSITOR_SETTINGS = ("compositor_device", "compositor_precision",
                       "compositor_denoise_device", "compositor_denoise_preview_quality",
                       "compositor_denoise_final_quality")


class SYMPLECTIC_RENDER_PT_performance_compositor(_EnginePanel, bpy.types.Panel):
    """The compositor runs after our render too (``bl_use_postprocess``): its device,
    precision and Denoise nodes' settings (EEVEE's copy is left out with EEVEE's
    Performance panel)."""
    bl_label = "Compositor"
    bl_parent_id = SYMPLECTIC_RENDER_PT_performance.__name__
    bl_options = {'DEFAULT_CLOSED'}

    @classmethod
    def poll(cls, context):
        return (super().poll(context)
                and hasattr(context.scene.render, COMPOSITOR_SETTINGS[0]))

    def draw(self, context):
        render = context.scene.render
        layout = property_form(self.layout)
        for name in COMPOSITOR_SETTINGS:
            if not hasattr(render, name):
                continue
            row = layout.row()
            row.active = name != "compositor_precision" or render.compositor_device == 'GPU'
            row.prop(render, name, expand=name.endswith("_device"))


#: characters per line of a wrapped warning in Last Render
WARNING_WRAP = 60


class SYMPLECTIC_RENDER_PT_last_render(_EnginePanel, bpy.types.Panel):
    """The warnings of the last F12 render, where an artist looks (its reports flash
    by in the status bar and stay only in the Info editor)."""
    bl_label = "Last Render"

    def draw_header(self, context):
        count = len(warning_lines(context.scene))
        if count:
            self.layout.label(text=warning_count(count), icon='ERROR')

    def draw(self, context):
        lines = warning_lines(context.scene)
        if not lines:
            self.layout.label(text="No warnings", icon='CHECKMARK')
            return
        col = self.layout.column(align=True)
        for warning in lines:
            wrapped = textwrap.wrap(warning, WARNING_WRAP) or [""]
            col.label(text=wrapped[0], icon='ERROR')
            for more in wrapped[1:]:
                col.label(text=more, icon='BLANK1')


def warning_lines(scene) -> list:
    """The last F12 render's warnings, one string each (``scene.symplectic``)."""
    return [line for line in scene.symplectic.last_render_warnings.splitlines() if line]


classes = (
    SYMPLECTIC_RENDER_PT_phenomenon,
    SYMPLECTIC_RENDER_PT_emitters,
    SYMPLECTIC_RENDER_PT_integrator,
    SYMPLECTIC_RENDER_PT_sampling,
    SYMPLECTIC_RENDER_PT_denoise,
    SYMPLECTIC_RENDER_PT_film,
    SYMPLECTIC_RENDER_PT_performance,
    SYMPLECTIC_RENDER_PT_performance_compositor,
    SYMPLECTIC_RENDER_PT_last_render,
)

register, unregister = bpy.utils.register_classes_factory(classes)
