"""Blender depsgraph -> world-space triangle soup, shading scene and camera.

The tracer needs three things from Blender: the triangles to intersect chords with
(``triangles``, fed to ``bridge.embree.EmbreeIntersector``), what those triangles
look like (``shading``, a ``core.render.shading.ShadingScene``) and the camera
(``camera_model``). Everything is read from an *evaluated* depsgraph so modifiers,
collection instances and geometry nodes are what the user sees, and read with
``foreach_get`` into numpy (see the "fast" recipe), never vertex by vertex.

bpy is imported inside the functions: ``import bridge.scene_export`` works without it.

What is read, and what is not (each gap is reported in ``SceneExport.warnings``):

* Materials: a Principled BSDF's Base Color (its default value, or an Image Texture
  node linked into it, directly or through reroutes), Emission Color * Emission
  Strength, and the default values of Metallic, Roughness, Transmission Weight and IOR
  (traced by core.render.secondary), Specular IOR Level and Specular Tint (the dielectric
  specular layer, core.render.principled, with the node's GGX / Multiscatter GGX choice); a
  linked one is named in a warning and read as its neutral value; its Alpha (the default value, or an Image Texture's Alpha output
  linked into it: cut-outs) and a Normal Map node linked into its Normal (Tangent space
  with the UV map it names, else the active render one, from the evaluated mesh's
  MikkTSpace tangents, read only for meshes whose materials need them; Object and
  World space, Blender's too;
  its Strength, and its Color as a value or an Image Texture); a Diffuse BSDF's
  Color; an Emission shader. Any other surface shader uses
  the material's viewport display colour. Objects without material are grey 0.8
  (what Cycles shows).
* Lights: point, sun, spot, area, with their world matrices (instanced lights too),
  power * 2^exposure, and their sizes for soft shadows: point/spot Radius, sun Angle,
  area shape and Size / Size Y (times the object's scale), an area light's Spread, the
  Temperature (Blender's ``temperature_color`` times the colour, as Cycles) and Cast
  Shadow. Light node trees are not read.
* World: the Background node's Color (or an Environment Texture feeding it, with an
  optional Mapping node's rotation and scale) and Strength are read exactly; any other
  set-up is flattened and listed in ``SceneExport.world_flattened``, and the render path
  has Cycles bake it into an equirectangular map instead (``bridge.world_bake``).
* Not rendered, named one warning line each: a material output's linked Volume or
  Displacement, a world output's linked Volume, and the view layer's Mist, Ambient
  Occlusion and Diffuse Color passes when enabled.
* Ray visibility: each mesh instance's Camera, Diffuse, Glossy, Transmission and
  Shadow flags (``SceneExport.visibility``, see ``SceneExport.ray_intersectors``); a
  light's Diffuse flag (off: it lights nothing). Holdout objects' triangles
  (``ShadingScene.triangle_holdout``: holes for camera rays); Shadow Catcher is named.
* Visibility: a RENDER depsgraph (the one ``RenderEngine.render`` gets) already leaves
  out ``hide_render`` objects. For a VIEWPORT depsgraph, objects hidden in the
  viewport are also skipped here; ``for_render=True`` additionally skips objects (or
  instancers) with ``hide_render`` set, which is what a "render" from an operator wants.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Dict, List, Optional

import numpy as np

from ..core.render.camera import CameraModel
from ..core.paths.intersect import RAY_TYPES, RayIntersectors, RayVisibility
from ..core.render.shading import EXTENSIONS, Light, Material, ShadingScene, World

DEFAULT_GREY = (0.8, 0.8, 0.8)
DEFAULT_MATERIAL_NAME = "Default (no material)"
# Evaluated objects of these types have no mesh of their own; ob.to_mesh() gives one.
CONVERTIBLE_TYPES = {"CURVE", "FONT", "SURFACE", "META"}
# Geometry we cannot triangulate: reported, not silently dropped.
UNSUPPORTED_TYPES = {"CURVES", "POINTCLOUD", "VOLUME", "GREASEPENCIL", "GPENCIL"}
LIGHT_KINDS = {"POINT", "SUN", "SPOT", "AREA"}


@dataclass
class SceneExport:
    """The scene as the tracer and the shader see it (all world space)."""

    triangles: np.ndarray            # (T,3,3) float32
    triangle_geometry: np.ndarray    # (T,) int32 into object_names
    triangle_material: np.ndarray    # (T,) int32 into shading.materials
    triangle_uv: np.ndarray          # (T,3,2) float32 (zeros without a UV map)
    object_names: List[str]
    shading: ShadingScene
    warnings: List[str] = field(default_factory=list)
    #: per mesh instance: its object's Pass Index (Object Properties > Relations)
    object_pass_index: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    #: per triangle: its material's Pass Index (0 without a material)
    triangle_material_pass: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    #: per mesh instance: a key that finds it again at another time (instance_matrices)
    instance_keys: List[tuple] = field(default_factory=list)
    #: per mesh instance: its (4, 4) world matrix at the exported time
    instance_matrices: np.ndarray = field(default_factory=lambda: np.zeros((0, 4, 4)))
    #: the warnings (also in ``warnings``) of a world set-up that is not read exactly;
    #: empty when the world is read exactly (``bridge.world_bake`` bakes the others)
    world_flattened: List[str] = field(default_factory=list)
    #: per mesh instance: which kinds of ray see it (Object > Visibility > Ray
    #: Visibility, and'ed with its instancer's, as Cycles); None: all of them
    visibility: Optional[RayVisibility] = None

    @property
    def triangle_count(self) -> int:
        return len(self.triangles)

    def intersector(self):
        """An Embree intersector over these triangles (imports embreex)."""
        from .embree import EmbreeIntersector
        return EmbreeIntersector(self.triangles, self.triangle_geometry)

    def ray_intersectors(self, intersect=None) -> RayIntersectors:
        """The scene as each kind of ray sees it (``core.paths.intersect.RayIntersectors``):
        ``intersect`` (default: :meth:`intersector`) for the kinds that see every
        object, and for each other set of hidden objects an Embree scene of the rest of
        the triangles, which reports the whole scene's triangle indices (exact, and as
        fast as the full scene). Nothing hidden: every member is ``intersect`` itself."""
        from .embree import EmbreeIntersector
        full = self.intersector() if intersect is None else intersect

        def without(hidden):
            keep = ~np.isin(self.triangle_geometry, hidden)
            return EmbreeIntersector(self.triangles[keep], self.triangle_geometry[keep],
                                     primitive=np.flatnonzero(keep))

        return RayIntersectors.build(full, self.visibility, without)


# --------------------------------------------------------------------------- meshes

@dataclass
class _MeshArrays:
    """One evaluated mesh in object space, cached when it is instanced many times."""

    positions: np.ndarray      # (T,3,3) float32 object space
    slot: np.ndarray           # (T,) int32 material slot index
    uv: np.ndarray             # (T,3,2) float32
    normals: np.ndarray        # (T,3,3) float32 corner normals, object space


def _mesh_arrays(me) -> _MeshArrays:
    """Triangulated arrays of an evaluated mesh via foreach_get (no Python loops)."""
    n_vert = len(me.vertices)
    n_loop = len(me.loops)
    n_tri = len(me.loop_triangles)
    if n_tri == 0:
        return _MeshArrays(np.zeros((0, 3, 3), np.float32), np.zeros(0, np.int32),
                           np.zeros((0, 3, 2), np.float32), np.zeros((0, 3, 3), np.float32))
    co = np.empty(n_vert * 3, np.float32)
    me.attributes["position"].data.foreach_get("vector", co)
    loops = np.empty(n_tri * 3, np.int32)
    me.loop_triangles.foreach_get("loops", loops)
    corner_vert = np.empty(n_loop, np.int32)
    me.attributes[".corner_vert"].data.foreach_get("value", corner_vert)
    positions = co.reshape(-1, 3)[corner_vert[loops]].reshape(-1, 3, 3)

    slot = np.zeros(n_tri, np.int32)
    material_index = me.attributes.get("material_index")   # absent when all zero
    if material_index is not None and len(me.polygons):
        per_face = np.empty(len(me.polygons), np.int32)
        material_index.data.foreach_get("value", per_face)
        tri_poly = np.empty(n_tri, np.int32)
        me.loop_triangle_polygons.foreach_get("value", tri_poly)
        slot = per_face[tri_poly]

    uv = np.zeros((n_tri, 3, 2), np.float32)
    layer = next((lay for lay in me.uv_layers if lay.active_render), me.uv_layers.active)
    if layer is not None:
        corner_uv = np.empty(n_loop * 2, np.float32)
        me.attributes[layer.name].data.foreach_get("vector", corner_uv)
        uv = corner_uv.reshape(-1, 2)[loops].reshape(-1, 3, 2)

    corner_normals = np.empty(n_loop * 3, np.float32)
    me.corner_normals.foreach_get("vector", corner_normals)
    normals = corner_normals.reshape(-1, 3)[loops].reshape(-1, 3, 3)
    return _MeshArrays(positions, slot, uv, normals)


def _uv_layer(me, name: str):
    """The UV map ``name`` of a mesh ('' : the active render one, as the Normal Map
    node and the texture coordinates take it), or None."""
    if not name:
        return next((lay for lay in me.uv_layers if lay.active_render), me.uv_layers.active)
    return me.uv_layers.get(name)


def _mesh_tangents(me, uv_name: str, owner: str, warn) -> Optional[tuple]:
    """Per-corner MikkTSpace tangents (T,3,3) and bitangent signs (T,3) of an evaluated
    mesh for the UV map ``uv_name`` (Blender's own, ``calc_tangents``), or None (with a
    warning) when it has no such UV map or they cannot be computed."""
    n_tri = len(me.loop_triangles)
    if n_tri == 0:
        return np.zeros((0, 3, 3), np.float32), np.zeros((0, 3), np.float32)
    layer = _uv_layer(me, uv_name)
    if layer is None:
        warn(f"object '{owner}': no UV map '{uv_name or '(active render)'}' for its normal "
             "map: the normal map is not applied there")
        return None
    try:
        me.calc_tangents(uvmap=layer.name)
    except RuntimeError as error:
        warn(f"object '{owner}': tangents for its normal map cannot be computed ({error}): "
             "the normal map is not applied there")
        return None
    try:
        n_loop = len(me.loops)
        tangent = np.empty(n_loop * 3, np.float32)
        me.loops.foreach_get("tangent", tangent)
        sign = np.empty(n_loop, np.float32)
        me.loops.foreach_get("bitangent_sign", sign)
    finally:
        me.free_tangents()
    loops = np.empty(n_tri * 3, np.int32)
    me.loop_triangles.foreach_get("loops", loops)
    return (tangent.reshape(-1, 3)[loops].reshape(-1, 3, 3),
            sign[loops].reshape(-1, 3))


def _tangents_to_world(tangents: tuple, matrix) -> tuple:
    """World-space unit corner tangents and signs for one instance matrix: tangents are
    surface directions (they transform with the matrix); a mirroring matrix flips the
    bitangent, so the sign flips with it."""
    m = np.array(matrix, dtype=np.float64)
    linear = m[:3, :3]
    t = tangents[0].reshape(-1, 3).astype(np.float64) @ linear.T
    length = np.linalg.norm(t, axis=1, keepdims=True)
    t = np.where(length > 0, t / np.where(length > 0, length, 1), 0)
    flip = -1.0 if np.linalg.det(linear) < 0 else 1.0
    return (t.reshape(-1, 3, 3).astype(np.float32),
            (tangents[1] * flip).astype(np.float32))


def _to_world(arrays: _MeshArrays, matrix) -> tuple:
    """World-space corners and unit corner normals for one instance matrix."""
    m = np.array(matrix, dtype=np.float64)
    linear, offset = m[:3, :3], m[:3, 3]
    corners = (arrays.positions.reshape(-1, 3) @ linear.T + offset).reshape(-1, 3, 3)
    # Normals transform with the inverse transpose (non-uniform scale, mirroring).
    det = np.linalg.det(linear)
    normal_matrix = np.linalg.inv(linear).T if abs(det) > 1e-30 else linear
    normals = arrays.normals.reshape(-1, 3) @ normal_matrix.T
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.where(length > 0, normals / np.where(length > 0, length, 1), 0)
    return corners.astype(np.float32), normals.reshape(-1, 3, 3).astype(np.float32)


# ------------------------------------------------------------------------ visibility

def _hidden(inst, depsgraph, for_render: bool) -> bool:
    """Whether an instance the depsgraph lists should still be left out.

    A VIEWPORT depsgraph may list objects the user hid with the eye icon; the test
    is on the *original* object (``visible_get`` of evaluated objects is always
    False) and, for an instance, on the instancer that made it.
    """
    owner = inst.parent if inst.is_instance and inst.parent is not None else inst.object
    original = owner.original
    if for_render and (original.hide_render or inst.object.original.hide_render):
        return True
    if depsgraph.mode != "VIEWPORT":
        return False
    view_layer = depsgraph.view_layer
    if view_layer.objects.get(original.name) is None:
        return False          # not a base of this view layer: the depsgraph decided
    return original.hide_get(view_layer=view_layer)


def _ray_flags(ob, parent=None, view_layer=None, warn=None) -> tuple:
    """(camera, diffuse, glossy, transmission, shadow) of Object > Visibility > Ray
    Visibility, and'ed with the instancer's as Cycles does; a view layer's Indirect Only
    collection hides it from the camera (Cycles). Shadow Catcher is named in a warning
    (not rendered as such); Holdout is :func:`_is_holdout`'s."""
    attrs = ("visible_camera", "visible_diffuse", "visible_glossy", "visible_transmission",
             "visible_shadow")
    flags = [bool(getattr(ob, a, True)) for a in attrs]
    if parent is not None and parent.original != ob.original:
        flags = [f and bool(getattr(parent, a, True)) for f, a in zip(flags, attrs)]
    owner = (parent if parent is not None else ob).original
    if view_layer is not None and flags[0]:
        try:
            if owner.indirect_only_get(view_layer=view_layer):
                flags[0] = False
        except (RuntimeError, TypeError, ValueError):
            pass               # not in this view layer: nothing to ask
    if warn is not None:
        if getattr(ob, "is_shadow_catcher", False):
            warn(f"object '{ob.name}': Shadow Catcher is not supported yet, rendered as a "
                 "normal object")
    return tuple(flags)


def _is_holdout(ob, parent=None, view_layer=None) -> bool:
    """Whether the instance is a holdout: Object > Visibility > Holdout (its own, or the
    instancer's), or a collection set to Holdout in the view layer (Cycles)."""
    if getattr(ob, "is_holdout", False) or (parent is not None
                                            and getattr(parent, "is_holdout", False)):
        return True
    owner = (parent if parent is not None else ob).original
    if view_layer is not None:
        try:
            return bool(owner.holdout_get(view_layer=view_layer))
        except (RuntimeError, TypeError, ValueError):
            return False              # not in this view layer: nothing to ask
    return False


# ------------------------------------------------------------------ materials/images

def _follow(socket):
    """The node feeding ``socket`` (through reroutes), or None when unlinked."""
    if not socket.is_linked:
        return None
    node = socket.links[0].from_node
    while node.type == "REROUTE":
        if not node.inputs[0].is_linked:
            return None
        node = node.inputs[0].links[0].from_node
    return node


def _follow_socket(socket):
    """The output socket feeding ``socket`` (through reroutes), or None when unlinked."""
    if not socket.is_linked:
        return None
    link = socket.links[0]
    while link.from_node.type == "REROUTE":
        if not link.from_node.inputs[0].is_linked:
            return None
        link = link.from_node.inputs[0].links[0]
    return link.from_socket


def _srgb_to_linear(c: np.ndarray) -> np.ndarray:
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def image_pixels(image) -> Optional[np.ndarray]:
    """(h, w, 4) float32 scene-linear pixels of an Image, row 0 = bottom.

    Float images are stored linear. Byte images hand out their stored (display)
    values as floats; those in the sRGB colour space are converted to linear, data
    images ("Non-Color") are left as they are. None when the image has no pixels
    (e.g. a missing file).
    """
    w, h = image.size
    channels = image.channels
    if w == 0 or h == 0 or channels == 0:
        return None
    flat = np.empty(w * h * channels, np.float32)
    image.pixels.foreach_get(flat)
    px = flat.reshape(h, w, channels)
    if channels == 1:
        px = np.repeat(px, 3, axis=2)
    if px.shape[2] == 3:
        px = np.concatenate([px, np.ones((h, w, 1), np.float32)], axis=2)
    px = np.ascontiguousarray(px[:, :, :4])
    if not image.is_float and image.colorspace_settings.name == "sRGB":
        px[:, :, :3] = _srgb_to_linear(px[:, :, :3])
    return px


class _Converter:
    """Converts Blender materials and images once each, collecting warnings."""

    def __init__(self, warnings: List[str]):
        self.warnings = warnings
        self.materials: List[Material] = []
        self._index: Dict[object, int] = {}
        self._images: Dict[str, Optional[np.ndarray]] = {}
        #: global material index -> the UV map its tangent-space normal map names
        #: ('' : the active render one)
        self.tangent_uv: Dict[int, str] = {}
        self._pending_uv: Dict[object, str] = {}    # material pointer -> that UV map

    def warn(self, text: str) -> None:
        if text not in self.warnings:
            self.warnings.append(text)

    def image(self, image) -> Optional[np.ndarray]:
        key = image.name_full
        if key not in self._images:
            pixels = image_pixels(image)
            if pixels is None:
                self.warn(f"image '{image.name}' has no pixels (missing file?)")
            self._images[key] = pixels
        return self._images[key]

    def index(self, material) -> int:
        """Global index of a Blender material (None -> the grey default)."""
        key = None if material is None else material.original.as_pointer()
        if key not in self._index:
            self._index[key] = len(self.materials)
            self.materials.append(Material(name=DEFAULT_MATERIAL_NAME, base_color=DEFAULT_GREY)
                                  if material is None else self._convert(material))
            uv = self._pending_uv.pop(key, None)
            if uv is not None:
                self.tangent_uv[self._index[key]] = uv
        return self._index[key]

    def mesh_tangent_uv(self, material_slots, owner: str) -> Optional[str]:
        """The UV map the tangents of a mesh with these slots are computed for (None:
        no slot material has a tangent-space normal map: nothing is computed)."""
        slots = [slot.material for slot in material_slots] or [None]
        names = [self.tangent_uv[i] for i in dict.fromkeys(self.index(m) for m in slots)
                 if i in self.tangent_uv]
        if not names:
            return None
        if len(set(names)) > 1:
            self.warn(f"object '{owner}': its materials' normal maps name different UV maps "
                      f"({', '.join(repr(n or '(active render)') for n in dict.fromkeys(names))}); "
                      f"tangents of '{names[0] or '(active render)'}' are used for all")
        return names[0]

    def _convert(self, material) -> Material:
        name = material.original.name
        fallback = Material(name=name, base_color=tuple(material.diffuse_color)[:3])
        tree = material.node_tree
        if tree is None:
            return fallback
        output = next((n for n in tree.nodes if n.type == "OUTPUT_MATERIAL"
                       and n.is_active_output), None)
        if output is not None:
            self._unrendered_outputs(f"material '{name}'", output, ("Volume", "Displacement"))
        surface = _follow(output.inputs["Surface"]) if output is not None else None
        if surface is None:
            return fallback
        if surface.type == "BSDF_PRINCIPLED":
            emission = (np.array(surface.inputs["Emission Color"].default_value[:3])
                        * surface.inputs["Emission Strength"].default_value)
            ignored = _unread_principled_inputs(surface)
            if ignored:
                self.warn(f"material '{name}': {', '.join(ignored)} not supported yet "
                          "(a linked input is read as its neutral value; the rest is "
                          "shaded as base colour + emission + metallic/transmission)")
            return replace(self._colour(name, surface.inputs["Base Color"], emission),
                           **_principled_values(surface),
                           **self._alpha(name, surface.inputs.get("Alpha")),
                           **self._normal_map(material, name, surface.inputs.get("Normal")))
        if surface.type == "BSDF_DIFFUSE":
            return self._colour(name, surface.inputs["Color"], np.zeros(3))
        if surface.type == "EMISSION":
            emission = (np.array(surface.inputs["Color"].default_value[:3])
                        * surface.inputs["Strength"].default_value)
            return Material(name=name, base_color=(0, 0, 0), emission=emission)
        self.warn(f"material '{name}': {surface.bl_label} is shaded as a diffuse surface "
                  "in its viewport display colour")
        return fallback

    def _unrendered_outputs(self, owner: str, output, sockets) -> None:
        """An output node's linked sockets that are never evaluated (a material's
        Volume and Displacement, a world's Volume): one warning line each, so a
        render that looks different from Cycles' says why."""
        for key in sockets:
            socket = output.inputs.get(key)
            if socket is not None and socket.is_linked:
                self.warn(f"{owner}: its {key} output is not rendered by the Symplectic "
                          "engine")

    def _alpha(self, name, socket) -> dict:
        """Material fields of a Principled Alpha: its value, or an Image Texture's Alpha
        output (a cut-out); anything else feeding it is named and read as 1."""
        if socket is None:
            return {}
        source = _follow_socket(socket)
        if source is None:
            value = float(socket.default_value)
            return {"alpha": min(max(value, 0.0), 1.0) if np.isfinite(value) else 1.0}
        node = source.node
        if node.type == "TEX_IMAGE" and source.name == "Alpha" and node.image is not None:
            self._texture_vector(name, node)
            if node.image.alpha_mode == "NONE":       # Blender: its Alpha output is 1
                return {}
            pixels = self.image(node.image)
            if pixels is not None:
                return {"alpha_texture": pixels,
                        "alpha_interpolation": _interpolation(node),
                        "alpha_extension": _extension(node)}
            return {}
        self.warn(f"material '{name}': '{node.bl_label}' ({source.name}) feeding Alpha is "
                  "not evaluated; the surface is opaque")
        return {}

    def _normal_map(self, material, name, socket) -> dict:
        """Material fields of a Normal Map node feeding a Principled Normal (any space);
        records the UV map its tangents need. Anything else (a Bump node) is named in a
        warning and the normal is left as it is."""
        if socket is None:
            return {}
        node = _follow(socket)
        if node is None:
            return {}
        if node.type == "BUMP":
            return self._bump(name, node)
        if node.type != "NORMAL_MAP":
            self.warn(f"material '{name}': '{node.bl_label}' feeding Normal is not "
                      "evaluated; the surface's own normal is used")
            return {}
        strength = node.inputs["Strength"]
        if strength.is_linked:
            self.warn(f"material '{name}': a linked Normal Map Strength is not evaluated; "
                      "its value is used")
        value = float(strength.default_value)
        fields = {"normal_map_strength": min(max(value, 0.0), 10.0) if np.isfinite(value)
                  else 1.0, "normal_map_space": node.space}
        colour = node.inputs["Color"]
        source = _follow(colour)
        pixels = None
        if source is not None and source.type == "TEX_IMAGE" and source.image is not None:
            self._texture_vector(name, source)
            pixels = self.image(source.image)
            fields["normal_map_interpolation"] = _interpolation(source)
            fields["normal_map_extension"] = _extension(source)
        elif source is not None:
            self.warn(f"material '{name}': '{source.bl_label}' feeding the Normal Map's "
                      "Color is not evaluated; its default colour is used")
        if pixels is None:
            pixels = np.array([[list(colour.default_value[:3]) + [1.0]]], np.float32)
        fields["normal_map"] = pixels
        if node.space == "TANGENT":
            self._pending_uv[material.original.as_pointer()] = node.uv_map
        return fields

    def _bump(self, name, node) -> dict:
        """Material fields of a Bump node feeding a Principled Normal: its Height from an
        Image Texture's Color (luminance) or Alpha, Strength, Distance and Invert
        (core.render.shading._bumped). What it cannot read is named: another node feeding the
        Height (the surface is then left flat), a linked Strength or Distance (their
        values are used), a Normal fed into the Bump (the surface's normal is bumped)."""
        for key in ("Strength", "Distance"):
            if node.inputs[key].is_linked:
                self.warn(f"material '{name}': a linked Bump {key} is not evaluated; its "
                          "value is used")
        if node.inputs["Normal"].is_linked:
            self.warn(f"material '{name}': a Normal feeding the Bump node is not "
                      "evaluated; the surface's own normal is bumped")
        width = node.inputs.get("Filter Width")
        if width is not None and (width.is_linked or abs(width.default_value - 0.1) > 1e-6):
            self.warn(f"material '{name}': the Bump's Filter Width is not used (the "
                      "height's exact derivative is: Filter Width -> 0)")
        socket = node.inputs["Height"]
        source = _follow(socket)
        if source is None:
            return {}                        # a constant height: no bump at all
        if source.type != "TEX_IMAGE" or source.image is None:
            self.warn(f"material '{name}': '{source.bl_label}' feeding the Bump's Height "
                      "is not evaluated; the surface is left flat")
            return {}
        pixels = self.image(source.image)
        if pixels is None:
            return {}
        self._texture_vector(name, source)
        link = socket.links[0]
        while link.from_node.type == "REROUTE":
            link = link.from_node.inputs[0].links[0]
        strength = float(node.inputs["Strength"].default_value)
        distance = float(node.inputs["Distance"].default_value)
        return {"bump_map": pixels,
                "bump_channel": "ALPHA" if link.from_socket.name == "Alpha" else "LUMINANCE",
                "bump_strength": min(max(strength, 0.0), 1.0) if np.isfinite(strength)
                else 1.0,
                "bump_distance": distance if np.isfinite(distance) else 0.0,
                "bump_invert": bool(node.invert),
                "bump_interpolation": _interpolation(source),
                "bump_extension": _extension(source)}

    def _texture_vector(self, name, node) -> None:
        """Image Textures are read at the active render UV map: a node feeding their
        Vector is named."""
        vector = node.inputs.get("Vector")
        source = _follow(vector) if vector is not None else None
        if source is not None:
            self.warn(f"material '{name}': '{source.bl_label}' feeding the Vector of image "
                      f"'{node.image.name}' is not evaluated; the active render UV map is "
                      "used")

    def _colour(self, name, socket, emission) -> Material:
        """Material whose albedo comes from ``socket`` (a colour or an Image Texture)."""
        base = socket.default_value[:3]
        source = _follow(socket)
        if source is None:
            return Material(name=name, base_color=base, emission=emission)
        if source.type == "TEX_IMAGE" and source.image is not None:
            pixels = self.image(source.image)
            if pixels is not None:
                return Material(name=name, base_color=base, texture=pixels,
                                emission=emission,
                                texture_interpolation=_interpolation(source),
                                texture_extension=_extension(source))
        self.warn(f"material '{name}': '{source.bl_label}' feeding the colour is not "
                  "evaluated; its default colour is used")
        return Material(name=name, base_color=base, emission=emission)


# -------------------------------------------------------------------- lights, world

def _interpolation(node) -> str:
    """An Image Texture node's interpolation as core.render.shading reads it: Closest,
    Cubic (Smart too: Cycles' CPU kernel looks Smart up as Cubic), else Linear."""
    return {"Closest": "Closest", "Cubic": "Cubic", "Smart": "Cubic"}.get(
        node.interpolation, "Linear")


def _extension(node) -> str:
    """An Image Texture node's Extension (REPEAT, EXTEND, CLIP, MIRROR; Blender's
    names, core.render.shading.EXTENSIONS); an unknown one reads as REPEAT."""
    value = getattr(node, "extension", "REPEAT")
    return value if value in EXTENSIONS else "REPEAT"


#: Principled BSDF inputs the shading does not read, with the value at which they change
#: nothing (a warning names every one that is set otherwise, or linked); Alpha and
#: Normal are read (Converter._alpha, _normal_map), which name what they cannot read
_PRINCIPLED_NEUTRAL = {"Coat Weight": 0.0, "Sheen Weight": 0.0,
                       "Subsurface Weight": 0.0,
                       # shape the specular layers (core.render.principled, core.render.secondary)
                       "Anisotropic": 0.0, "Thin Film Thickness": 0.0}
#: Principled BSDF inputs read from their default values -> the core.render.shading.Material
#: field and the value a *linked* one is read as (a warning names it: a texture or node
#: feeding it is not evaluated)
_PRINCIPLED_READ = {"Metallic": ("metallic", 0.0), "Roughness": ("roughness", 0.5),
                    "Transmission Weight": ("transmission", 0.0), "IOR": ("ior", 1.5),
                    "Specular IOR Level": ("specular_ior_level", 0.5)}
#: colour inputs read likewise (a linked one is read as this colour)
_PRINCIPLED_READ_COLOUR = {"Specular Tint": ("specular_tint", (1.0, 1.0, 1.0))}


def _principled_values(node) -> dict:
    """Material fields from a Principled BSDF's unlinked Metallic, Roughness,
    Transmission Weight, IOR, Specular IOR Level and Specular Tint (clamped to the
    ranges Material accepts)."""
    out = {}
    for key, (attr, neutral) in _PRINCIPLED_READ.items():
        socket = node.inputs.get(key)
        value = neutral if socket is None or socket.is_linked else float(socket.default_value)
        if attr == "ior":
            out[attr] = min(max(value, 1e-3), 1e3) if np.isfinite(value) else neutral
        elif attr == "specular_ior_level":
            out[attr] = min(max(value, 0.0), 1e3) if np.isfinite(value) else neutral
        else:
            out[attr] = min(max(value, 0.0), 1.0) if np.isfinite(value) else neutral
    out["specular_multiscatter"] = getattr(node, "distribution", "MULTI_GGX") == "MULTI_GGX"
    for key, (attr, neutral) in _PRINCIPLED_READ_COLOUR.items():
        socket = node.inputs.get(key)
        value = (np.array(neutral) if socket is None or socket.is_linked
                 else np.array(socket.default_value[:3], np.float64))
        out[attr] = np.clip(value, 0.0, None) if np.all(np.isfinite(value)) \
            else np.array(neutral)
    return out


def _unread_principled_inputs(node) -> list:
    out = []
    for key, neutral in _PRINCIPLED_NEUTRAL.items():
        socket = node.inputs.get(key)
        if socket is None:
            continue
        if socket.is_linked or abs(float(socket.default_value) - neutral) > 1e-6:
            out.append(key)
    for key in (*_PRINCIPLED_READ, *_PRINCIPLED_READ_COLOUR):
        socket = node.inputs.get(key)
        if socket is not None and socket.is_linked:
            out.append(f"{key} (linked)")
    return out


def _light(ob, matrix) -> Optional[Light]:
    """A core Light from an evaluated light object and its instance matrix."""
    data = ob.data
    if data.type not in LIGHT_KINDS:
        return None
    m = np.array(matrix, dtype=np.float64)
    direction = -m[:3, 2]                       # lights point along their local -Z
    norm = np.linalg.norm(direction)
    direction = direction / norm if norm > 0 else np.array([0.0, 0.0, -1.0])
    power = data.energy * 2.0 ** getattr(data, "exposure", 0.0)
    if data.type == "AREA" and not getattr(data, "normalize", True):
        size_y = data.size_y if data.shape in ("RECTANGLE", "ELLIPSE") else data.size
        area = data.size * size_y * (np.pi / 4 if data.shape in ("DISK", "ELLIPSE") else 1)
        power *= area
    sizes = {}
    if data.type == "SUN":
        sizes["angle"] = float(getattr(data, "angle", 0.0))
    elif data.type == "AREA":
        # world-space extents: Cycles scales an area light with its object
        shape = data.shape
        size_y = data.size_y if shape in ("RECTANGLE", "ELLIPSE") else data.size
        sizes.update(shape=shape, size=data.size * np.linalg.norm(m[:3, 0]),
                     size_y=size_y * np.linalg.norm(m[:3, 1]),
                     axis=m[:3, 0] if np.linalg.norm(m[:3, 0]) > 0 else (1.0, 0.0, 0.0))
    if data.type == "AREA":
        sizes["spread"] = float(getattr(data, "spread", np.pi))
    color = np.array(data.color, dtype=np.float64)
    if getattr(data, "use_temperature", False):
        # what Cycles does (blender/light.cpp): Blender's own blackbody colour of the
        # temperature (scene linear, normalised as Blender normalises it)
        color = color * np.array(data.temperature_color, dtype=np.float64)
    return Light(kind=data.type, position=m[:3, 3], direction=direction,
                 color=color, power=power, cast_shadow=bool(getattr(data, "use_shadow", True)),
                 radius=getattr(data, "shadow_soft_size", 0.0),
                 spot_size=getattr(data, "spot_size", np.pi / 4),
                 spot_blend=getattr(data, "spot_blend", 0.15), **sizes)


def _mapping_matrix(node) -> np.ndarray:
    """3x3 matrix a Mapping node applies to a direction (location is irrelevant)."""
    from mathutils import Euler
    rotation = np.array(Euler(node.inputs["Rotation"].default_value, "XYZ").to_matrix())
    scale = np.diag(node.inputs["Scale"].default_value)
    if node.vector_type == "TEXTURE":
        return np.linalg.inv(scale) @ rotation.T
    if node.vector_type == "NORMAL":
        return rotation @ np.linalg.inv(scale)
    return rotation @ scale


def _world(world, converter: _Converter, flattened: Optional[List[str]] = None) -> World:
    """The scene's World as a core World (None -> black, like Cycles).

    Only a Background node's Color (or an equirectangular Environment Texture, through
    an optional Mapping node) and unlinked Strength are read exactly; every other set-up
    is flattened here and named in a warning that is also appended to ``flattened``
    (the render path then has Cycles bake the world instead: ``bridge.world_bake``)."""
    if world is None:
        return World(color=(0, 0, 0), strength=0.0)

    def flatten(text):
        converter.warn(text)
        if flattened is not None and text not in flattened:
            flattened.append(text)

    fallback = World(color=tuple(world.color), strength=1.0)
    tree = world.node_tree
    if tree is None:
        return fallback
    output = next((n for n in tree.nodes if n.type == "OUTPUT_WORLD" and n.is_active_output),
                  None)
    if output is not None:
        converter._unrendered_outputs(f"world '{world.name}'", output, ("Volume",))
    background = _follow(output.inputs["Surface"]) if output is not None else None
    if background is None:
        return World(color=(0, 0, 0), strength=0.0)
    if background.type != "BACKGROUND":
        flatten(f"world '{world.name}': {background.bl_label} is not read; "
                "the world colour is used")
        return fallback
    color = background.inputs["Color"]
    strength = background.inputs["Strength"]
    if strength.is_linked:
        flatten(f"world '{world.name}': a linked Strength is not evaluated")
    source = _follow(color)
    texture = rotation = None
    if source is not None and source.type == "TEX_ENVIRONMENT" and source.image is not None:
        if source.projection != "EQUIRECTANGULAR":
            flatten(f"world '{world.name}': {source.projection} projection is "
                    "read as equirectangular")
        texture = converter.image(source.image)
        mapping = _follow(source.inputs["Vector"])
        if mapping is not None and mapping.type == "MAPPING":
            rotation = _mapping_matrix(mapping)
            if (mapping.vector_type in ("POINT", "TEXTURE") and any(
                    abs(x) > 0 for x in mapping.inputs["Location"].default_value)) or any(
                    mapping.inputs[k].is_linked for k in ("Location", "Rotation", "Scale")
                    if k in mapping.inputs):
                # a translated point is no longer a direction: not a pure matrix
                flatten(f"world '{world.name}': the Mapping node's location or linked "
                        "inputs are not evaluated")
        elif mapping is not None:
            flatten(f"world '{world.name}': '{mapping.bl_label}' feeding the "
                    "environment's Vector is not evaluated")
    elif source is not None:
        flatten(f"world '{world.name}': '{source.bl_label}' feeding the "
                "background colour is not evaluated; its default is used")
    return World(color=color.default_value[:3], strength=strength.default_value,
                 texture=texture, texture_rotation_matrix=rotation)


# --------------------------------------------------------------------------- export

def _instance_name(inst) -> str:
    if inst.is_instance and inst.parent is not None and inst.parent.name != inst.object.name:
        return f"{inst.parent.name}/{inst.object.name}"
    return inst.object.name


def _converted_mesh(ob) -> Optional[_MeshArrays]:
    """Arrays of a curve/text/surface/metaball through ``to_mesh`` (freed at once)."""
    return _converted_mesh_and_tangents(ob)[0]


def _converted_mesh_and_tangents(ob, tangent_uv: Optional[str] = None, warn=None) -> tuple:
    """:func:`_converted_mesh`, and its tangents when ``tangent_uv`` is not None (see
    :func:`_mesh_tangents`)."""
    me = ob.to_mesh()
    try:
        if me is None:
            return None, None
        tangents = (None if tangent_uv is None
                    else _mesh_tangents(me, tangent_uv, ob.name, warn))
        return _mesh_arrays(me), tangents
    finally:
        ob.to_mesh_clear()


class _Collector:
    """Accumulates per-instance arrays and lights; ``finish`` joins them."""

    def __init__(self):
        self.warnings: List[str] = []
        self.converter = _Converter(self.warnings)
        self.parts = {"tris": [], "normals": [], "uvs": [], "mats": [], "geoms": [],
                      "mat_pass": [], "tangents": [], "signs": []}
        self.names: List[str] = []
        self.pass_index: List[int] = []
        self.normal_matrices: List[np.ndarray] = []   # per instance, for object space
        self.lights: List[Light] = []
        self.keys: List[tuple] = []
        self.matrices: List[np.ndarray] = []
        self.world_flattened: List[str] = []
        self.ray_flags: List[tuple] = []              # per instance, RAY_TYPES order
        self.holdout: List[bool] = []                 # per instance: a Holdout object

    def mesh(self, arrays: Optional[_MeshArrays], matrix, material_slots, name: str,
             pass_index: int = 0, tangents: Optional[tuple] = None,
             key: Optional[tuple] = None,
             ray_flags: tuple = (True,) * len(RAY_TYPES), holdout: bool = False) -> None:
        """Add one mesh instance: world-space corners, slot -> global material index
        (``tangents``: its object-space (tangents, signs) for normal maps, or None;
        ``key``: what finds the instance again at another time, for its motion)."""
        if arrays is None or len(arrays.positions) == 0:
            return
        corners, corner_normals = _to_world(arrays, matrix)
        if not np.all(np.isfinite(corners)):
            self.converter.warn(f"object '{name}' has vertices at NaN or infinity: left out")
            return
        slots = [slot.material for slot in material_slots] or [None]
        table = np.array([self.converter.index(m) for m in slots], np.int32)
        self.parts["tris"].append(corners)
        self.parts["normals"].append(corner_normals)
        self.parts["uvs"].append(arrays.uv)
        self.parts["mats"].append(table[np.clip(arrays.slot, 0, len(table) - 1)])
        self.parts["geoms"].append(np.full(len(corners), len(self.names), np.int32))
        passes = np.array([getattr(m, "pass_index", 0) if m is not None else 0 for m in slots],
                          np.int32)
        self.parts["mat_pass"].append(passes[np.clip(arrays.slot, 0, len(passes) - 1)])
        world_tangents = (None if tangents is None
                          else _tangents_to_world(tangents, matrix))
        self.parts["tangents"].append(None if world_tangents is None else world_tangents[0])
        self.parts["signs"].append(None if world_tangents is None else world_tangents[1])
        linear = np.array(matrix, dtype=np.float64)[:3, :3]
        self.normal_matrices.append(np.linalg.inv(linear).T if abs(np.linalg.det(linear))
                                    > 1e-30 else linear)
        self.names.append(name)
        self.pass_index.append(int(pass_index))
        self.keys.append(key if key is not None else ("object", name))
        self.matrices.append(np.array(matrix, dtype=np.float64))
        self.ray_flags.append(tuple(bool(f) for f in ray_flags))
        self.holdout.append(bool(holdout))

    def light(self, ob, matrix) -> None:
        diffuse = getattr(ob, "visible_diffuse", True)
        if diffuse != getattr(ob, "visible_glossy", True):
            # the lamp lights diffuse and glossy lobes alike here (one light)
            self.converter.warn(f"light '{ob.name}': its Ray Visibility Diffuse and Glossy "
                                "differ; both are read as Diffuse (the light lights, and "
                                f"shows in mirrors, {'everywhere' if diffuse else 'nowhere'})")
        if not diffuse:
            # Ray Visibility > Diffuse off: the light lights no diffuse surface (Cycles'
            # meaning), and here no glossy one either (the warning above says so)
            return
        light = _light(ob, matrix)
        if light is not None and light.power > 0:
            self.lights.append(light)

    def finish(self, world) -> SceneExport:
        def join(key, shape, dtype):
            parts = self.parts[key]
            return np.concatenate(parts).astype(dtype) if parts else np.zeros(shape, dtype)

        triangle_material = join("mats", (0,), np.int32)
        triangle_uv = join("uvs", (0, 3, 2), np.float32)
        materials = self.converter.materials or [
            Material(name=DEFAULT_MATERIAL_NAME, base_color=DEFAULT_GREY)]
        tangents = signs = None
        if any(t is not None for t in self.parts["tangents"]):
            # meshes without normal-mapped materials get zero tangents (left unmapped)
            tangents = np.concatenate([
                np.zeros((len(c), 3, 3), np.float32) if t is None else t
                for t, c in zip(self.parts["tangents"], self.parts["tris"])])
            signs = np.concatenate([
                np.zeros((len(c), 3), np.float32) if t is None else t
                for t, c in zip(self.parts["signs"], self.parts["tris"])])
        shading = ShadingScene(materials=materials, triangle_material=triangle_material,
                               triangle_uv=triangle_uv, lights=self.lights,
                               world=_world(world, self.converter, self.world_flattened),
                               triangle_normals=join("normals", (0, 3, 3), np.float32),
                               triangle_tangents=tangents, triangle_tangent_sign=signs,
                               object_normal_matrices=(
                                   np.array(self.normal_matrices).reshape(-1, 3, 3)
                                   if any(m.normal_map is not None
                                          and m.normal_map_space.endswith("OBJECT")
                                          for m in materials) else None))
        geoms = join("geoms", (0,), np.int32)
        if any(m.bump_map is not None for m in materials):
            shading.triangle_corners = join("tris", (0, 3, 3), np.float32)
        if any(self.holdout):
            shading.triangle_holdout = np.array(self.holdout, bool)[geoms]
        return SceneExport(triangles=join("tris", (0, 3, 3), np.float32),
                           triangle_geometry=geoms,
                           triangle_material=triangle_material, triangle_uv=triangle_uv,
                           object_names=self.names, shading=shading,
                           warnings=self.warnings,
                           object_pass_index=np.array(self.pass_index, np.int32),
                           triangle_material_pass=join("mat_pass", (0,), np.int32),
                           instance_keys=list(self.keys),
                           instance_matrices=(np.array(self.matrices) if self.matrices
                                              else np.zeros((0, 4, 4))),
                           world_flattened=self.world_flattened,
                           visibility=self._visibility())

    def _visibility(self) -> Optional[RayVisibility]:
        """The instances' ray visibility; None when every ray sees every instance."""
        if all(all(f) for f in self.ray_flags):
            return None
        flags = np.array(self.ray_flags, bool).reshape(-1, len(RAY_TYPES))
        return RayVisibility(*flags.T)


def export_scene(depsgraph, for_render: Optional[bool] = None) -> SceneExport:
    """Read the evaluated scene of ``depsgraph`` into numpy arrays.

    ``for_render`` (default: whether the depsgraph is a RENDER one) leaves out
    ``hide_render`` objects even from a VIEWPORT depsgraph.
    """
    if for_render is None:
        for_render = depsgraph.mode == "RENDER"
    out = _Collector()
    cache: Dict[tuple, _MeshArrays] = {}
    tangent_cache: Dict[tuple, Optional[tuple]] = {}
    # Blender >= 3.0 evaluates curves, text, surfaces and metaballs into a MESH
    # instance of the object itself; only where none comes is to_mesh() needed
    # (else the surface would be there twice).
    convertible = {}          # original pointer -> (evaluated object, matrix)
    meshed = set()            # original pointers of objects that produced a mesh instance
    view_layer = getattr(depsgraph, "view_layer", None)
    for inst in depsgraph.object_instances:
        if not inst.show_self or _hidden(inst, depsgraph, for_render):
            continue
        ob = inst.object
        if ob.type == "LIGHT":
            out.light(ob, inst.matrix_world)
        elif ob.type == "MESH":
            if inst.is_instance and inst.parent is not None:
                meshed.add(inst.parent.original.as_pointer())
            me = ob.data   # the sizes guard against a freed mesh's address being reused
            key = (me.as_pointer(), len(me.vertices), len(me.loops), len(me.loop_triangles))
            if key not in cache:
                cache[key] = _mesh_arrays(me)
            uv = out.converter.mesh_tangent_uv(ob.material_slots, ob.name)
            tangents = None
            if uv is not None:          # MikkTSpace costs: only for normal-mapped meshes
                if (key, uv) not in tangent_cache:
                    tangent_cache[(key, uv)] = _mesh_tangents(me, uv, ob.name,
                                                              out.converter.warn)
                tangents = tangent_cache[(key, uv)]
            parent = inst.parent if inst.is_instance else None
            out.mesh(cache[key], inst.matrix_world, ob.material_slots, _instance_name(inst),
                     ob.pass_index, tangents, key=_instance_key(inst),
                     ray_flags=_ray_flags(ob, parent, view_layer, out.converter.warn),
                     holdout=_is_holdout(ob, parent, view_layer))
        elif ob.type in CONVERTIBLE_TYPES and not inst.is_instance:
            convertible[ob.original.as_pointer()] = (ob, np.array(inst.matrix_world))
        elif ob.type in UNSUPPORTED_TYPES:
            out.converter.warn(f"object '{ob.name}' ({ob.type}) cannot be ray traced "
                               "and is left out")
    for key, (ob, matrix) in convertible.items():
        if key not in meshed:
            uv = out.converter.mesh_tangent_uv(ob.material_slots, ob.name)
            arrays, tangents = _converted_mesh_and_tangents(ob, uv, out.converter.warn)
            out.mesh(arrays, matrix, ob.material_slots, ob.name, ob.pass_index, tangents,
                     key=("object", ob.original.name),
                     ray_flags=_ray_flags(ob, None, view_layer, out.converter.warn),
                     holdout=_is_holdout(ob, None, view_layer))
    for text in unrendered_passes(view_layer):
        out.converter.warn(text)
    return out.finish(depsgraph.scene.world)


#: view-layer passes the engine does not write (Blender's property, the pass's name)
UNRENDERED_PASSES = (("use_pass_mist", "Mist"),
                     ("use_pass_ambient_occlusion", "Ambient Occlusion"),
                     ("use_pass_diffuse_color", "Diffuse Color"))


def unrendered_passes(view_layer) -> List[str]:
    """One warning line per enabled view-layer pass that stays empty (Mist, AO,
    Diffuse Color): the engine registers no such pass, so the render has none where
    Cycles' would, and that is named."""
    if view_layer is None:
        return []
    return [f"view layer '{view_layer.name}': the {label} pass is not rendered by the "
            "Symplectic engine (the render has no such pass)"
            for prop, label in UNRENDERED_PASSES if getattr(view_layer, prop, False)]


# ------------------------------------------------------------------------ motion

def _instance_key(inst) -> tuple:
    """What finds a mesh instance again in the depsgraph at another time: an object by
    its name, an instance by its instancer and persistent id."""
    if inst.is_instance and inst.parent is not None:
        return ("instance", inst.parent.original.name, inst.object.name,
                tuple(inst.persistent_id))
    return ("object", inst.object.original.name)


def instance_matrices(depsgraph, for_render: Optional[bool] = None) -> Dict[tuple, np.ndarray]:
    """{key: (4, 4) world matrix} of the mesh instances :func:`export_scene` exports (keys
    as its ``instance_keys``), plus ("camera", name) and ("light", name) entries: one pass
    over the instances, no mesh is read."""
    if for_render is None:
        for_render = depsgraph.mode == "RENDER"
    out = {}
    for inst in depsgraph.object_instances:
        if not inst.show_self or _hidden(inst, depsgraph, for_render):
            continue
        ob = inst.object
        if ob.type == "MESH":
            out[_instance_key(inst)] = np.array(inst.matrix_world, dtype=np.float64)
        elif ob.type in CONVERTIBLE_TYPES and not inst.is_instance:
            out.setdefault(("object", ob.original.name),
                           np.array(inst.matrix_world, dtype=np.float64))
        elif ob.type in ("CAMERA", "LIGHT") and not inst.is_instance:
            out[(ob.type.lower(), ob.original.name)] = np.array(inst.matrix_world,
                                                               dtype=np.float64)
    return out


#: modifiers that may move vertices over time (their motion is not read, only the
#: object's transform: named in the warnings with Emitter Velocity: Object Motion)
DEFORMING_MODIFIERS = {"ARMATURE", "LATTICE", "CAST", "WAVE", "SIMPLE_DEFORM",
                       "MESH_DEFORM", "SURFACE_DEFORM", "HOOK", "DISPLACE", "NODES",
                       "CLOTH", "SOFT_BODY", "OCEAN", "DYNAMIC_PAINT", "EXPLODE"}


def deforming_objects(scene, exported: SceneExport) -> list:
    """Names of exported objects whose vertices may move by themselves (a deforming
    modifier, animated shape keys): their velocity is read as the rigid motion of their
    transform only."""
    out, seen = [], set()
    for key in exported.instance_keys:
        name = key[2] if key[0] == "instance" else key[1]   # the instanced object
        ob = scene.objects.get(name)
        if ob is None or name in seen:
            continue
        seen.add(name)
        keys = getattr(getattr(ob, "data", None), "shape_keys", None)
        if (any(m.type in DEFORMING_MODIFIERS for m in ob.modifiers)
                or (keys is not None and keys.animation_data is not None)):
            out.append(name)
    return out


#: the half-width, in frames, of the central difference that gives velocities
MOTION_HALF_FRAMES = 0.5


def read_motion(scene, depsgraph, exported: SceneExport, set_time=None,
                for_render: Optional[bool] = None):
    """Rigid velocity fields of the exported mesh instances, v(x) = V x + w (scene units
    per second), from their world matrices half a frame before and after the current
    time (a central difference: exact for motion linear in time over that frame, as
    LINEAR keyframes; second order otherwise). ``set_time(frame, subframe)`` re-evaluates
    ``depsgraph`` there (default ``scene.frame_set``; the render engine passes its own
    ``frame_set``); the scene's frame and subframe are restored before returning.

    Returns ``(linear (G,3,3), offset (G,3), moved)``: ``moved`` the names of the camera
    and lights whose matrices change (their motion is not applied; they are named in the
    render's warnings). Instances not found at both times are taken as at rest."""
    if set_time is None:
        def set_time(frame, subframe):
            scene.frame_set(frame, subframe=subframe)
    render = scene.render
    fps = render.fps / (render.fps_base or 1.0)
    frame, sub = scene.frame_current, float(scene.frame_subframe)
    t = frame + sub
    seen = []
    try:
        for tt in (t - MOTION_HALF_FRAMES, t + MOTION_HALF_FRAMES):
            f = int(np.floor(tt))
            set_time(f, float(tt - f))
            seen.append(instance_matrices(depsgraph, for_render))
    finally:
        set_time(frame, sub)
    dt = 2.0 * MOTION_HALF_FRAMES / fps
    n = len(exported.instance_keys)
    linear, offset = np.zeros((n, 3, 3)), np.zeros((n, 3))
    for g, (key, m0) in enumerate(zip(exported.instance_keys, exported.instance_matrices)):
        before, after = seen[0].get(key), seen[1].get(key)
        if before is None or after is None or abs(np.linalg.det(m0[:3, :3])) < 1e-30:
            continue
        a = (after - before) / dt @ np.linalg.inv(m0)
        linear[g], offset[g] = a[:3, :3], a[:3, 3]
    moved = sorted(name for kind, name in (k[:2] for k in seen[0] if k[0] in
                                            ("camera", "light"))
                   if (kind, name) in seen[1]
                   and not np.array_equal(seen[0][(kind, name)], seen[1][(kind, name)]))
    return linear, offset, moved


def camera_model(scene, camera=None):
    """The scene camera (or ``camera``, e.g. the depsgraph-evaluated one, which carries
    the animated transform) as a ``core.render.camera.CameraModel`` (Blender-exact pixel rays)."""
    if scene.camera is None:
        raise ValueError(f"scene '{scene.name}' has no camera: add one and set it as the "
                         "scene camera (Scene properties > Camera)")
    return CameraModel.from_blender(scene.camera if camera is None else camera, scene)
