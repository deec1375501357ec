"""Renders one bpy scene with Cycles and with the Symplectic engine (straight rays) and
compares them: the proof that the same materials mean the same look (issue 13, item 4).

How a case is written (tests/test_cycles.py)::

    scene = compare.new_scene()                       # camera, black world, 64 x 48
    compare.add_plane(scene, size=6, material=compare.diffuse("Floor", (0.8, 0.8, 0.8)),
                      pass_index=1)
    compare.add_light(scene, "POINT", (1, -1, 3), power=800)
    report = compare.compare(scene, ext, cycles_samples=128, samples=4,
                             bounces=compare.DIRECT)
    report.check(systematic=0.01)

``compare`` renders Cycles and ours twice each (seeds 0 and 1), plus Cycles'
object-index render; ``report``
holds the masks and per-region statistics, ``check`` asserts:

* **Masks**: Cycles' object index (a material override emitting each object's Pass
  Index, one sample at the pixel centre) equals our IndexOB pass except on edge
  pixels (pixels whose 3 x 3 neighbourhood holds two labels in either image); a
  stated number of further mismatches may be allowed (``mask_slack``).
* **Brightness**: the image is cut into ``tile`` x ``tile`` blocks; each block's
  pixels of one object label, edge pixels left out, is a region (at least
  ``min_pixels``). Per region and channel the means must agree within
  ``k * SE + systematic * |mean| + floor``, SE the standard error of the difference
  of the means estimated from the seed pairs (var(A - B) / 4 per pixel for a
  two-seed mean), ``k`` = 4.5 (about one false alarm in 10^4 regions) and
  ``systematic`` the case's stated modelling allowance.

Both renderers use a box pixel filter one pixel wide (ours jitters uniformly in the
pixel), so a pixel is the same footprint in both and edges compare too. Cycles runs on
the CPU, denoising, adaptive sampling, clamping, light threshold and Filter Glossy off,
so its estimate is unbiased; its bounce limits are set per case (``bounces``).
"""
from __future__ import annotations

import os
import shutil
import tempfile
from dataclasses import dataclass, field
from typing import Dict, List, Optional

import numpy as np

import bpy

#: Cycles light paths: direct light only (camera ray, then lights: max bounces 0)
DIRECT = dict(max_bounces=0, diffuse_bounces=0, glossy_bounces=0, transmission_bounces=0,
              transparent_max_bounces=0, volume_bounces=0)
#: a mirror: one glossy bounce after the camera ray (and direct light)
MIRROR = dict(DIRECT, max_bounces=4, glossy_bounces=4)
#: glass: refraction in, out and internal reflections (ours: 4 generations)
GLASS = dict(DIRECT, max_bounces=4, glossy_bounces=4, transmission_bounces=4)
#: one diffuse bounce (for the diffuse-bounce case)
ONE_DIFFUSE = dict(DIRECT, max_bounces=1, diffuse_bounces=1)

K_SIGMA = 4.5


# ---------------------------------------------------------------------- scene building

def new_scene(width: int = 64, height: int = 48, camera=(0.0, -6.0, 3.0),
              target=(0.0, 0.0, 0.5), lens: float = 40.0):
    """The current scene emptied to a camera at ``camera`` looking at ``target`` and a
    black world (so no world light reaches the diffuse surfaces)."""
    from mathutils import Vector
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    data = bpy.data.cameras.new("Compare Camera")
    data.lens = lens
    cam = bpy.data.objects.new("Compare Camera", data)
    scene.collection.objects.link(cam)
    cam.location = camera
    cam.rotation_euler = (Vector(target) - Vector(camera)).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    world = bpy.data.worlds.new("Compare World")
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0, 0, 0, 1)
    scene.world = world
    scene.view_layers[0].use_pass_object_index = True
    return scene


def principled(name: str, color=(0.8, 0.8, 0.8), **inputs):
    """A Principled BSDF material; ``inputs`` by socket name with spaces as '_'
    (``Specular_IOR_Level=0``). Its Specular IOR Level is 0 unless given, so a case
    tests the diffuse base alone; the dielectric specular layer over it
    (core.render.principled) has cases of its own, with Blender's default 0.5."""
    mat = bpy.data.materials.new(name)
    node = mat.node_tree.nodes["Principled BSDF"]
    node.inputs["Base Color"].default_value = (*color, 1.0)
    inputs.setdefault("Specular_IOR_Level", 0.0)
    for key, value in inputs.items():
        node.inputs[key.replace("_", " ")].default_value = value
    return mat


def diffuse(name: str, color=(0.8, 0.8, 0.8)):
    return principled(name, color)


def non_color_texture(name: str, image_name: str, rgb):
    """A diffuse material (see :func:`diffuse`) with an Image Texture node of a new
    Non-Color float image of ``rgb`` (h, w, 3), not yet linked: (material, its node
    tree, the texture node), for the normal-map and bump cases."""
    rgb = np.asarray(rgb, np.float32)
    h, w = rgb.shape[:2]
    px = np.ones((h, w, 4), np.float32)
    px[:, :, :3] = rgb
    image = bpy.data.images.new(image_name, w, h, float_buffer=True)
    image.colorspace_settings.name = "Non-Color"
    image.pixels.foreach_set(px.ravel())
    mat = diffuse(name)
    tex = mat.node_tree.nodes.new("ShaderNodeTexImage")
    tex.image = image
    return mat, mat.node_tree, tex


def emission(name: str, color=(1.0, 1.0, 1.0), strength: float = 1.0):
    mat = bpy.data.materials.new(name)
    tree = mat.node_tree
    tree.nodes.remove(tree.nodes["Principled BSDF"])
    node = tree.nodes.new("ShaderNodeEmission")
    node.inputs["Color"].default_value = (*color, 1.0)
    node.inputs["Strength"].default_value = strength
    tree.links.new(node.outputs[0], tree.nodes["Material Output"].inputs["Surface"])
    return mat


def _finish(scene, material, pass_index, smooth=False):
    ob = bpy.context.active_object
    if material is not None:
        ob.data.materials.append(material)
    ob.pass_index = pass_index
    if smooth:
        bpy.ops.object.shade_smooth()
    return ob


def add_plane(scene, size=6.0, location=(0.0, 0.0, 0.0), rotation=(0.0, 0.0, 0.0),
              material=None, pass_index=1):
    bpy.ops.mesh.primitive_plane_add(size=size, location=location, rotation=rotation)
    return _finish(scene, material, pass_index)


def add_sphere(scene, radius=1.0, location=(0.0, 0.0, 1.0), material=None, pass_index=2,
               segments=64, rings=32):
    bpy.ops.mesh.primitive_uv_sphere_add(radius=radius, location=location,
                                         segments=segments, ring_count=rings)
    return _finish(scene, material, pass_index, smooth=True)


def add_light(scene, kind: str, location, power: float, rotation=(0.0, 0.0, 0.0),
              color=(1.0, 1.0, 1.0), **settings):
    """A light object; ``settings`` are attributes of its data (``shadow_soft_size``,
    ``spot_size``, ``size``, ``angle`` ...). Point and spot lights get radius 0 and a
    sun angle 0 unless given (hard lights). Not visible to Cycles' camera rays."""
    data = bpy.data.lights.new(f"Compare {kind}", kind)
    data.energy = power
    data.color = color
    if kind in ("POINT", "SPOT"):
        settings.setdefault("shadow_soft_size", 0.0)
    if kind == "SUN":
        settings.setdefault("angle", 0.0)
    for key, value in settings.items():
        setattr(data, key, value)
    ob = bpy.data.objects.new(f"Compare {kind}", data)
    ob.location = location
    ob.rotation_euler = rotation
    # ours draws no light source itself (camera rays pass through lamps): Cycles' lamp
    # seen by the camera would be a difference no case is about
    ob.visible_camera = False
    scene.collection.objects.link(ob)
    return ob


# ---------------------------------------------------------------------------- renders

def _read_exr(path) -> np.ndarray:
    image = bpy.data.images.load(path, check_existing=False)
    try:
        w, h = image.size
        flat = np.empty(w * h * image.channels, np.float32)
        image.pixels.foreach_get(flat)
        return flat.reshape(h, w, image.channels).astype(np.float64)
    finally:
        bpy.data.images.remove(image)


def cycles_render(scene, samples: int, seed: int, bounces: dict,
                  filter_width: float = 1.0) -> np.ndarray:
    """(h, w, 4) float64 linear Cycles render of ``scene`` (row 0 = bottom)."""
    scene.render.engine = "CYCLES"
    c = scene.cycles
    c.device = "CPU"
    c.samples = samples
    c.seed = seed
    c.use_animated_seed = False
    c.use_adaptive_sampling = False
    c.use_denoising = False
    c.pixel_filter_type = "BOX"
    c.filter_width = filter_width
    c.sample_clamp_direct = c.sample_clamp_indirect = 0.0
    c.light_sampling_threshold = 0.0
    c.blur_glossy = 0.0
    c.caustics_reflective = c.caustics_refractive = True
    for key, value in bounces.items():
        setattr(c, key, value)
    scene.render.film_transparent = False
    scene.render.use_compositing = False
    folder = tempfile.mkdtemp(prefix="symplectic-cycles-")
    try:
        path = os.path.join(folder, "cycles.exr")
        scene.render.filepath = path
        scene.render.use_file_extension = False
        scene.render.image_settings.file_format = "OPEN_EXR"
        scene.render.image_settings.color_depth = "32"
        assert bpy.ops.render.render(write_still=True, scene=scene.name) == {"FINISHED"}
        return _read_exr(path)
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def cycles_index(scene) -> np.ndarray:
    """(h, w) Pass Index of the object Cycles' camera ray meets at each pixel centre (a
    material override emitting the Object Info's Object Index, 0 for the world)."""
    override = bpy.data.materials.new("Compare Index")
    tree = override.node_tree
    tree.nodes.remove(tree.nodes["Principled BSDF"])
    info = tree.nodes.new("ShaderNodeObjectInfo")
    emit = tree.nodes.new("ShaderNodeEmission")
    tree.links.new(info.outputs["Object Index"], emit.inputs["Strength"])
    tree.links.new(emit.outputs[0], tree.nodes["Material Output"].inputs["Surface"])
    layer = scene.view_layers[0]
    world = scene.world
    try:
        layer.material_override = override
        scene.world = None
        rgba = cycles_render(scene, 1, 0, DIRECT, filter_width=0.01)
    finally:
        layer.material_override = None
        scene.world = world
        bpy.data.materials.remove(override)
    return np.rint(rgba[:, :, 0]).astype(int)


def ours_render(scene, ext, samples: int, seed: int):
    """Our engine (F12 path, straight rays): (h, w, 4) float64, (h, w) IndexOB, warnings."""
    scene.render.engine = "SYMPLECTIC"
    scene.render.film_transparent = False
    scene.symplectic.phenomenon = "NONE"
    scene.symplectic.use_denoising = False      # the estimate itself, not denoised
    scene.symplectic.samples = samples
    scene.symplectic.seed = seed
    engine = ext.operators.engine
    engine.KEEP_BUFFERS = True
    assert bpy.ops.render.render(scene=scene.name) == {"FINISHED"}
    last = engine.LAST_RENDER
    assert last.get("ok"), last.get("error")
    rgba = np.asarray(last["rgba"], np.float64)
    index = np.rint(last["passes"]["IndexOB"][:, :, 0]).astype(int)
    return rgba, index, list(last.get("warnings", []))


# ------------------------------------------------------------------------- comparison

def edge_pixels(*labels) -> np.ndarray:
    """Pixels whose 3 x 3 neighbourhood holds more than one label in any of ``labels``."""
    out = np.zeros(labels[0].shape, bool)
    for lab in labels:
        padded = np.pad(lab, 1, mode="edge")
        h, w = lab.shape
        for dj in (0, 1, 2):
            for di in (0, 1, 2):
                out |= padded[dj:dj + h, di:di + w] != lab
    return out


@dataclass
class Region:
    label: int
    rows: slice
    cols: slice
    pixels: int
    ours: np.ndarray          # (3,) mean
    cycles: np.ndarray        # (3,) mean
    se: np.ndarray            # (3,) standard error of the difference

    def z(self) -> np.ndarray:
        return (self.ours - self.cycles) / np.maximum(self.se, 1e-12)


@dataclass
class Report:
    ours: np.ndarray                 # (h, w, 3) mean of our seeds
    cycles: np.ndarray               # (h, w, 3) mean of Cycles' seeds
    ours_index: np.ndarray
    cycles_index: np.ndarray
    edges: np.ndarray
    regions: List[Region]
    warnings: List[str] = field(default_factory=list)

    @property
    def mask_mismatches(self) -> int:
        """Pixels whose labels differ away from the edges."""
        return int(np.sum((self.ours_index != self.cycles_index) & ~self.edges))

    def labels(self) -> Dict[int, int]:
        values, counts = np.unique(self.cycles_index, return_counts=True)
        return dict(zip(values.tolist(), counts.tolist()))

    def failures(self, systematic: float = 0.0, floor: float = 1e-4, k: float = K_SIGMA,
                 labels: Optional[set] = None) -> List[str]:
        out = []
        for r in self.regions:
            if labels is not None and r.label not in labels:
                continue
            allowed = k * r.se + systematic * np.abs(r.cycles) + floor
            bad = np.abs(r.ours - r.cycles) > allowed
            if np.any(bad):
                out.append(f"label {r.label} rows {r.rows.start}:{r.rows.stop} cols "
                           f"{r.cols.start}:{r.cols.stop} ({r.pixels} px): ours "
                           f"{np.round(r.ours, 5)} cycles {np.round(r.cycles, 5)} "
                           f"se {np.round(r.se, 5)}")
        return out

    def worst(self, labels: Optional[set] = None) -> dict:
        """Largest |z| and relative difference over the regions (for the report)."""
        rs = [r for r in self.regions if labels is None or r.label in labels]
        rel = [np.max(np.abs(r.ours - r.cycles) / np.maximum(np.abs(r.cycles), 1e-6))
               for r in rs]
        return {"regions": len(rs), "max_z": float(max(np.max(np.abs(r.z())) for r in rs)),
                "max_rel": float(max(rel))}

    def check(self, systematic: float = 0.0, floor: float = 1e-4, mask_slack: int = 0,
              labels: Optional[set] = None, k: float = K_SIGMA) -> None:
        assert self.mask_mismatches <= mask_slack, (
            f"{self.mask_mismatches} non-edge pixels see another object than in Cycles")
        assert self.regions, "no region to compare"
        bad = self.failures(systematic, floor, k, labels)
        assert not bad, "brightness differs from Cycles beyond tolerance:\n" + "\n".join(bad)


def compare(scene, ext, cycles_samples: int, samples: int, bounces: dict,
            tile: int = 8, min_pixels: int = 12, indirect_light: bool = True) -> Report:
    """Render ``scene`` with both engines, two seeds each (see the module docstring),
    and build the per-region statistics. Ours has noise of its own too: the pixel
    jitter over the pixel's footprint, sampled lights, rough lobes. ``indirect_light``
    False renders ours with Indirect Light off (the occluded ambient world)."""
    # ours at Cycles' bounce count: Indirect Light on, Diffuse Bounces = Cycles' diffuse
    # bounces within its Max Bounces (0 at DIRECT: the occluded world, no bounce)
    scene.symplectic.indirect_light = indirect_light
    if indirect_light:
        scene.symplectic.diffuse_bounces = min(bounces.get("diffuse_bounces", 4),
                                               bounces.get("max_bounces", 12))
    # the specular layer's reflection is a glossy bounce: traced when Cycles traces one
    # (at 0 bounces Cycles' layer sees only the lights and the world by light sampling,
    # and no case lights the layer with the world)
    scene.symplectic.coat_reflections = min(bounces.get("glossy_bounces", 4),
                                            bounces.get("max_bounces", 12)) > 0
    c0 = cycles_render(scene, cycles_samples, 0, bounces)[:, :, :3]
    c1 = cycles_render(scene, cycles_samples, 1, bounces)[:, :, :3]
    c_index = cycles_index(scene)
    o0, o_index, warnings = ours_render(scene, ext, samples, 0)
    o0 = o0[:, :, :3]
    o1 = ours_render(scene, ext, samples, 1)[0][:, :, :3]
    cyc, ours = (c0 + c1) / 2, (o0 + o1) / 2
    edges = edge_pixels(o_index, c_index)
    h, w = c_index.shape
    regions = []
    for j0 in range(0, h, tile):
        for i0 in range(0, w, tile):
            rows, cols = slice(j0, min(j0 + tile, h)), slice(i0, min(i0 + tile, w))
            lab = c_index[rows, cols]
            keep = ~edges[rows, cols] & (lab == o_index[rows, cols])
            for label in np.unique(lab[keep]):
                sel = keep & (lab == label)
                n = int(sel.sum())
                if n < min_pixels:
                    continue
                dc = (c0 - c1)[rows, cols][sel]
                do = (o0 - o1)[rows, cols][sel]
                var = (dc.var(axis=0) + do.var(axis=0)) / 4.0
                regions.append(Region(int(label), rows, cols, n,
                                      ours[rows, cols][sel].mean(axis=0),
                                      cyc[rows, cols][sel].mean(axis=0),
                                      np.sqrt(var / n)))
    return Report(ours, cyc, o_index, c_index, edges, regions, warnings)
