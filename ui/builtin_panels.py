"""Blender's own Properties panels shown for the "Symplectic" engine.

Blender shows a panel with ``COMPAT_ENGINES`` only for the engines listed there. As in
Blender's RenderEngine template (Text Editor > Templates > Python > Custom Render
Engine), the engine adds itself to every panel that lists ``BLENDER_RENDER`` (the id
Blender keeps for external engines) or EEVEE (``BLENDER_EEVEE``; ``BLENDER_EEVEE_NEXT``
in 4.2-4.4), so an artist keeps the camera's Lens, the mesh's UV Maps and Shape Keys,
the light, world and material surfaces, Output's format, encoding, metadata and post
processing, the View Layer, ... Panels without ``COMPAT_ENGINES`` (Object > Transform)
show for every engine anyway. Left out is :data:`EXCLUDED`: settings of EEVEE (and of
features) that this engine does not read, so nothing shown is silently ignored. A
setting the engine does not support but that a file may hold (Stereoscopy) keeps its
panel, so the warning that names it can be acted on.
"""
from fnmatch import fnmatchcase

import bpy

from ..operators.engine import SymplecticRenderEngine

#: the engines whose panels suit ours (an external engine's id; EEVEE's before and after 4.2)
SOURCE_ENGINES = frozenset({"BLENDER_RENDER", "BLENDER_EEVEE", "BLENDER_EEVEE_NEXT"})

#: panel name patterns (fnmatch, EEVEE's names of 4.2-4.4 and 5.0) left out, with why; a
#: panel whose parent is left out is too (it could never draw), and a set of
#: COMPAT_ENGINES that a left-out panel shares with another (the Node Editor's copies of
#: the light and material panels) is left alone
EXCLUDED = {
    "RENDER_PT_eevee_*": "EEVEE's render settings (sampling, raytracing, volumes, "
                         "shadows, film, motion blur, curves, performance)",
    "*lightprobe*": "light probes are EEVEE's",
    "*light_probe*": "light probes are EEVEE's",
    "*freestyle*": "Freestyle is not supported",
    "RENDER_PT_gpencil": "Grease Pencil is not ray traced",
    "RENDER_PT_simplify_greasepencil": "Grease Pencil is not ray traced",
    "DATA_PT_light": "only the light type: DATA_PT_EEVEE_light has it and the rest",
    "DATA_PT_EEVEE_light_*": "EEVEE's cut-off distance, per-ray-kind factors and shadow "
                             "maps, not read (Cast Shadow: SYMPLECTIC_LIGHT_PT_settings)",
    "EEVEE_*WORLD_PT_settings": "EEVEE's world light probe and sun extraction",
    "EEVEE_*WORLD_PT_mist": "no Mist pass is written",
    "EEVEE_*WORLD_PT_volume": "volumes are not rendered",
    "EEVEE_*MATERIAL_PT_volume": "volumes are not rendered",
    "EEVEE_*MATERIAL_PT_displacement": "displacement is not read",
    "EEVEE_*MATERIAL_PT_thickness": "EEVEE's thickness approximation",
    "EEVEE_*MATERIAL_PT_settings_*": "EEVEE's render method, culling, transparency",
    "OBJECT_PT_shading": "the shadow terminator offsets, not read",
    "VIEWLAYER_PT_layer_passes": "EEVEE's passes: ours are SYMPLECTIC_VIEWLAYER_PT_passes",
    "VIEWLAYER_PT_filter": "the view layer's filter (sky, surfaces, ...) is not read",
    "VIEWLAYER_PT_override": "material / world override and samples are not read",
    "VIEW3D_PT_shading_render_pass": "the viewport's Rendered mode has no passes",
}

#: the panels whose COMPAT_ENGINES :func:`register` added our engine to
_ADDED = []


def panel_classes(cls=bpy.types.Panel):
    """Every registered subclass of ``cls``, recursively (a panel may derive from
    another; an unregistered class lives on while something refers to it)."""
    for sub in cls.__subclasses__():
        if getattr(sub, "is_registered", False):
            yield sub
        yield from panel_classes(sub)


def panel_id(panel) -> str:
    """The name a panel is registered by (``bpy.types``, ``bl_parent_id``)."""
    return getattr(panel, "bl_idname", "") or panel.__name__


def excluded(name: str) -> bool:
    """Whether :data:`EXCLUDED` names the panel ``name``."""
    return any(fnmatchcase(name, pattern) for pattern in EXCLUDED)


def compatible_panels() -> list:
    """The panel classes our engine belongs in, unique, by name (see the module)."""
    by_name = {}
    for panel in panel_classes():
        engines = getattr(panel, "COMPAT_ENGINES", None)
        if isinstance(engines, set) and engines & SOURCE_ENGINES:
            by_name.setdefault(panel_id(panel), panel)

    def left_out(name, depth=0):
        if excluded(name):
            return True
        parent = getattr(by_name.get(name), "bl_parent_id", "")
        return bool(parent) and depth < 16 and left_out(parent, depth + 1)
    shared_with_excluded = {id(p.COMPAT_ENGINES) for n, p in by_name.items() if left_out(n)}
    return [panel for name, panel in sorted(by_name.items())
            if not left_out(name) and id(panel.COMPAT_ENGINES) not in shared_with_excluded]


def register():
    """Add our engine to the :func:`compatible_panels` that lack it, remembering which."""
    _ADDED.clear()
    engine = SymplecticRenderEngine.bl_idname
    for panel in compatible_panels():
        if engine not in panel.COMPAT_ENGINES:
            panel.COMPAT_ENGINES.add(engine)
            _ADDED.append(panel)


def unregister():
    """Take our engine out of exactly the panels :func:`register` put it in."""
    engine = SymplecticRenderEngine.bl_idname
    for panel in _ADDED:
        panel.COMPAT_ENGINES.discard(engine)
    _ADDED.clear()
