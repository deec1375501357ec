"""3D View sidebar, tab "Symplectic": presets, Render button, demo scenes, settings."""
import textwrap

import bpy
from bl_operators.presets import AddPresetBase

from ..operators.demo import SYMPLECTIC_OT_add_demo_scene
from ..operators.render import SYMPLECTIC_OT_render
from ..pipeline.settings import PRESET_PROPERTIES, PRESET_SUBDIR, PRESET_VARIABLE


class SYMPLECTIC_MT_presets(bpy.types.Menu):
    """Shipped and user presets of the Symplectic settings"""
    bl_label = "Symplectic Presets"
    preset_subdir = PRESET_SUBDIR
    preset_operator = "symplectic.load_preset"    # read as data, never run (operators/presets.py)
    draw = bpy.types.Menu.draw_preset


class SYMPLECTIC_OT_add_preset(AddPresetBase, bpy.types.Operator):
    """Add or remove a preset of the Symplectic settings"""
    bl_idname = "symplectic.add_preset"
    bl_label = "Add Symplectic Preset"
    preset_menu = "SYMPLECTIC_MT_presets"
    preset_subdir = PRESET_SUBDIR
    preset_defines = ["{} = bpy.context.scene.symplectic".format(PRESET_VARIABLE)]
    preset_values = ["{}.{}".format(PRESET_VARIABLE, name) for name in PRESET_PROPERTIES]


class SYMPLECTIC_MT_demo_scenes(bpy.types.Menu):
    """Build one of the demo scenes as a new scene"""
    bl_label = "Add Demo Scene"

    def draw(self, _context):
        self.layout.operator_enum(SYMPLECTIC_OT_add_demo_scene.bl_idname, "demo")


def property_form(layout):
    """``layout`` set up as a two-column property form (labels left, no decorators)."""
    layout.use_property_split = True
    layout.use_property_decorate = False
    return layout


class _SidebarPanel:
    bl_space_type = 'VIEW_3D'
    bl_region_type = 'UI'
    bl_category = "Symplectic"

    @classmethod
    def poll(cls, context):
        return context.scene is not None and hasattr(context.scene, "symplectic")


class SYMPLECTIC_PT_main(_SidebarPanel, bpy.types.Panel):
    bl_label = "Symplectic Ray Tracing"

    def draw(self, context):
        layout = self.layout
        row = layout.row(align=True)
        row.menu(SYMPLECTIC_MT_presets.__name__, text=SYMPLECTIC_MT_presets.bl_label)
        row.operator(SYMPLECTIC_OT_add_preset.bl_idname, text="", icon='ADD')
        row.operator(SYMPLECTIC_OT_add_preset.bl_idname, text="", icon='REMOVE').remove_active = True

        col = layout.column()
        col.scale_y = 1.4
        col.operator(SYMPLECTIC_OT_render.bl_idname, icon='RENDER_STILL')
        if context.scene.camera is None:
            layout.label(text="The scene has no camera", icon='ERROR')
        layout.menu(SYMPLECTIC_MT_demo_scenes.__name__, icon='SCENE_DATA')


def draw_phenomenon(layout, scene):
    """The Phenomenon settings (sidebar and Render Properties)."""
    s = scene.symplectic
    layout = property_form(layout)
    layout.prop(s, "phenomenon")
    if s.phenomenon == 'BLACK_HOLE':
        col = layout.column()
        col.prop(s, "bh_radius")
        col.prop(s, "bh_center")
        col.prop(s, "bh_spin")
        sub = col.column()
        sub.active = s.bh_spin == 0.0          # Kerr is in Kerr-Schild coordinates
        sub.prop(s, "bh_form")
        col.prop(s, "bh_tracer")
        col.prop(s, "bh_frequency_shift")
        sub = col.column()
        sub.active = s.bh_tracer == 'GENERAL'
        sub.prop(s, "bh_influence")
        col.prop(s, "bh_disk")
        if s.bh_disk:
            sub = col.column(align=True)
            sub.prop(s, "bh_disk_outer")
            row = sub.row()
            row.active = s.bh_spin > 0.0       # without spin both senses are the same
            row.prop(s, "bh_disk_retrograde")
            sub = col.column(align=True)       # the artistic controls
            sub.prop(s, "bh_disk_temperature")
            sub.prop(s, "bh_disk_brightness")
            sub.prop(s, "bh_disk_texture")
    elif s.phenomenon == 'MEDIUM':
        layout.prop(s, "profile")
        col = layout.column()
        if s.profile == 'HEAT_SHIMMER':
            sub = col.column(align=True)
            sub.prop(s, "ground_celsius", text="Ground °C")
            sub.prop(s, "air_celsius", text="Air °C")
            col.prop(s, "layer_height")
            col.prop(s, "pressure_hpa", text="Pressure hPa")
            col.prop(s, "ground_z")
            sub = col.column(align=True)
            sub.prop(s, "turbulence_kelvin", text="Turbulence K")
            sub.prop(s, "turbulence_scale", text="Scale")
            sub.prop(s, "turbulence_seed", text="Pattern Seed")
            col.prop(s, "wind", text="Wind m/s")
        elif s.profile == 'PAPER_MIRAGE':
            col.prop(s, "mirage_camera_height")
            col.prop(s, "ground_z")
        else:
            col.prop(s, "expression", text="n")
            if s.expression_error:
                box = layout.box()
                box.alert = True
                lines = textwrap.wrap(s.expression_error, 40) or [""]
                box.label(text=lines[0], icon='ERROR')
                for line in lines[1:]:
                    box.label(text=line)


def draw_emitters(layout, scene):
    """Emitter Velocity and Light Speed (sidebar and Render Properties); a lowered
    Light Speed is labelled artistic."""
    s = scene.symplectic
    layout = property_form(layout)
    layout.prop(s, "emitter_velocity")
    col = layout.column()
    col.active = s.emitter_velocity == 'OBJECT'
    col.prop(s, "light_speed")
    if s.emitter_velocity == 'OBJECT':
        from ..core.render.relativity import SPEED_OF_LIGHT
        physical = SPEED_OF_LIGHT / (scene.unit_settings.scale_length or 1.0)
        if 0.0 < s.light_speed < physical:
            col.label(text="Artistic: slower than light", icon='INFO')
        elif s.light_speed == 0.0:
            col.label(text="Physical: {:.4g} units/s".format(physical))


class SYMPLECTIC_PT_phenomenon(_SidebarPanel, bpy.types.Panel):
    bl_label = "Phenomenon"
    bl_parent_id = SYMPLECTIC_PT_main.__name__

    def draw(self, context):
        draw_phenomenon(self.layout, context.scene)


class SYMPLECTIC_PT_emitters(_SidebarPanel, bpy.types.Panel):
    bl_label = "Moving Emitters"
    bl_parent_id = SYMPLECTIC_PT_main.__name__
    bl_options = {'DEFAULT_CLOSED'}

    def draw(self, context):
        draw_emitters(self.layout, context.scene)


def draw_integrator(layout, scene):
    """The Integrator settings (sidebar and Render Properties); greyed out where the
    orbital-plane tracer does not use them."""
    s = scene.symplectic
    layout = property_form(layout)
    layout.active = not (s.phenomenon == 'BLACK_HOLE' and s.bh_tracer == 'ORBITAL_PLANE')
    layout.prop(s, "integrator", text="Method")
    layout.prop(s, "step")
    layout.prop(s, "max_steps")


class SYMPLECTIC_PT_integrator(_SidebarPanel, bpy.types.Panel):
    bl_label = "Integrator"
    bl_parent_id = SYMPLECTIC_PT_main.__name__

    def draw(self, context):
        draw_integrator(self.layout, context.scene)


def draw_denoise(layout, scene, header=True):
    """Cycles' Denoise settings (the engine's Sampling > Denoise and the sidebar)."""
    s = scene.symplectic
    if header:
        layout.prop(s, "use_denoising")
    col = layout.column()
    col.active = s.use_denoising
    col.prop(s, "denoising_input_passes")
    row = col.row()
    row.active = s.denoising_input_passes != 'RGB'
    row.prop(s, "denoising_prefilter")
    col.prop(s, "denoising_quality")


class SYMPLECTIC_PT_output(_SidebarPanel, bpy.types.Panel):
    bl_label = "Output"
    bl_parent_id = SYMPLECTIC_PT_main.__name__

    def draw(self, context):
        scene = context.scene
        s = scene.symplectic
        layout = property_form(self.layout)
        col = layout.column(align=True)
        col.prop(scene.render, "resolution_x", text="Resolution X")
        col.prop(scene.render, "resolution_y", text="Y")
        col.prop(scene.render, "resolution_percentage", text="%")
        layout.prop(s, "samples")
        layout.prop(s, "indirect_light")
        row = layout.row()
        row.active = s.indirect_light
        row.prop(s, "diffuse_bounces")
        layout.prop(s, "coat_reflections")
        layout.prop(s, "seed")
        draw_denoise(layout, scene)
        layout.prop(s, "image_name")
        layout.prop(s, "diagnostics")


classes = (
    SYMPLECTIC_MT_presets,
    SYMPLECTIC_OT_add_preset,
    SYMPLECTIC_MT_demo_scenes,
    SYMPLECTIC_PT_main,
    SYMPLECTIC_PT_phenomenon,
    SYMPLECTIC_PT_emitters,
    SYMPLECTIC_PT_integrator,
    SYMPLECTIC_PT_output,
)

# registers in order, unregisters in reverse
register, unregister = bpy.utils.register_classes_factory(classes)
