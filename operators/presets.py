"""``symplectic.load_preset``: apply a preset file as data, never running it.

Blender's preset menus normally use ``script.execute_preset``, which runs the .py file:
any file on the preset paths (one downloaded with someone's .blend, say) would run when
picked. This operator reads the same format with the project's own parser
(``settings.read_preset``: ``ast``, literals only) and assigns only the preset
properties (``settings.PRESET_PROPERTIES``); anything else is refused with a message,
and a line that is not ``symplectic.<setting> = <value>`` is named in a warning.
"""
import os

import bpy
from bpy.props import StringProperty

from ..pipeline import settings as settings_mod


def load_preset_values(path: str) -> dict:
    """The preset's values, or ValueError with a one-line reason (file and setting)."""
    return load_preset(path)[0]


def load_preset(path: str) -> tuple[dict, str | None]:
    """The preset's values and a one-line warning naming the lines skipped as not
    ``symplectic.<setting> = <value>`` (or None); ValueError with a one-line reason
    when the file cannot be used."""
    name = os.path.basename(path)
    try:
        values, skipped = settings_mod.read_preset_lines(path)
    except (OSError, SyntaxError, ValueError, TypeError) as exc:
        reason = "not a literal value" if isinstance(exc, ValueError) else str(exc).splitlines()[0]
        raise ValueError(f"Preset '{name}' cannot be read ({reason}): only "
                         "'symplectic.<setting> = <number, text or list>' lines are allowed")
    unknown = sorted(set(values) - set(settings_mod.PRESET_PROPERTIES))
    if unknown:
        raise ValueError(f"Preset '{name}' sets {', '.join(unknown)}, which presets do not "
                         f"carry (allowed: {', '.join(settings_mod.PRESET_PROPERTIES)})")
    return values, settings_mod.skipped_lines_warning(name, skipped)


class SYMPLECTIC_OT_load_preset(bpy.types.Operator):
    """Apply a Symplectic preset (read as data, never run)"""
    bl_idname = "symplectic.load_preset"
    bl_label = "Load Symplectic Preset"
    bl_options = {'REGISTER', 'UNDO'}

    filepath: StringProperty(subtype='FILE_PATH', options={'SKIP_SAVE'})
    menu_idname: StringProperty(options={'SKIP_SAVE'})   # set by Menu.draw_preset

    def execute(self, context):
        try:
            values, warning = load_preset(self.filepath)
        except ValueError as exc:
            self.report({'ERROR'}, str(exc))
            return {'CANCELLED'}
        target = context.scene.symplectic
        before = {key: getattr(target, key) for key in values}
        try:
            settings_mod.apply_values(target, values)
        except ValueError as exc:    # a value the property refuses (SettingsError, named)
            for key, value in before.items():     # nothing half-applied
                setattr(target, key, value)
            self.report({'ERROR'}, "Preset '{}': {}".format(os.path.basename(self.filepath),
                                                            str(exc).splitlines()[0]))
            return {'CANCELLED'}
        if warning:
            self.report({'WARNING'}, warning)
        preset_menu = getattr(bpy.types, self.menu_idname, None)
        if preset_menu is not None:     # the menu shows the preset's name, as Blender's do
            preset_menu.bl_label = bpy.path.display_name(os.path.basename(self.filepath),
                                                         title_case=False)
        return {'FINISHED'}


classes = (SYMPLECTIC_OT_load_preset,)

register, unregister = bpy.utils.register_classes_factory(classes)
