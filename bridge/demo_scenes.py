"""The three demo scenes, built with bpy into a new scene (never the user's).

* ``"schwarzschild"``: the paper's Fig. 7, a closed 10 m cube room with a black hole
  (r_g = 1 m) at its centre; each wall is a differently coloured checkerboard (1 m
  squares) so the lensing is easy to read. The camera is inside, looking at the hole;
  a mirror ball and a glass ball on pedestals beside it show a lensed reflection and
  a lensed refraction.
* ``"heat_shimmer"``: a long straight road (textured asphalt, gravel shoulders, dry
  grass) under a blue sky with the sun in it, seen with a low telephoto camera: over
  hot asphalt the road shows the sky (the "wet road" inferior mirage) and distant
  posts and cars (metallic paint, mirror-dark windows, tyres) shimmer.
* ``"paper_mirage"``: the paper's Fig. 6, a paved park square with trees and benches
  seen from 1 m height, for the paper's exaggerated index profile (eq. 18).

Every datablock is new (Blender appends .001 to a clashing name), textures are
generated with numpy and packed into the .blend, and geometry stays small (a few
thousand triangles). ``build_demo_scene`` returns the created objects; the
extension's operator sets the render settings (``result["settings"]`` holds the
suggested ones, keyed like ``scene.symplectic``).
"""
from __future__ import annotations

import numpy as np

DEMO_NAMES = ("schwarzschild", "heat_shimmer", "paper_mirage", "kerr_disk")
TITLES = {"schwarzschild": "Schwarzschild", "heat_shimmer": "Heat Shimmer",
          "paper_mirage": "Paper Mirage", "kerr_disk": "Kerr Disk"}
PREFIX = "Symplectic Demo"
#: each demo's frame range: the heat shimmer's air drifts with the wind (2 s at 24 fps
#: show it move); the others are still, one frame (Ctrl F12 renders no copies)
FRAME_RANGES = {"heat_shimmer": (1, 48)}

ROOM_SIZE = 10.0          # m, the black-hole room (r_g = 0.1 room size)
BLACK_HOLE_RADIUS = 0.7   # r_g in metres (0.07 of the 10 m room)


# ------------------------------------------------------------------- small helpers

def _linear_to_srgb(c):
    c = np.clip(c, 0.0, 1.0)
    return np.where(c <= 0.0031308, c * 12.92, 1.055 * c ** (1 / 2.4) - 0.055)


def _image(name: str, linear_rgb: np.ndarray):
    """A packed 8-bit sRGB Image from (h, w, 3) linear colours (row 0 = bottom).

    8-bit sRGB is what a user's painted texture is, packs as PNG and survives a
    save/reload; the exporter converts it back to linear.
    """
    import bpy
    h, w = linear_rgb.shape[:2]
    rgba = np.ones((h, w, 4), np.float32)
    rgba[:, :, :3] = _linear_to_srgb(linear_rgb)
    image = bpy.data.images.new(name, w, h, alpha=False, float_buffer=False)
    image.colorspace_settings.name = "sRGB"
    image.pixels.foreach_set(rgba.ravel())
    image.pack()
    return image


def _material(name: str, color=(0.8, 0.8, 0.8), image=None, interpolation="Linear",
              roughness=0.8, metallic=0.0, transmission=0.0, ior=1.5):
    """Principled material with a Base Color, or an Image Texture linked into it (and
    Metallic, Transmission Weight and IOR for mirrors, paint and glass)."""
    import bpy
    mat = bpy.data.materials.new(name)
    mat.diffuse_color = (*color, 1.0)
    if mat.node_tree is None:      # Blender 4.2-4.5 make new materials without nodes
        mat.use_nodes = True
    tree = mat.node_tree
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    bsdf.inputs["Roughness"].default_value = roughness
    bsdf.inputs["Metallic"].default_value = metallic
    bsdf.inputs["Transmission Weight"].default_value = transmission
    bsdf.inputs["IOR"].default_value = ior
    if image is not None:
        tex = tree.nodes.new("ShaderNodeTexImage")
        tex.image = image
        tex.interpolation = interpolation
        tex.location = (bsdf.location.x - 300, bsdf.location.y)
        tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    return mat


def _mesh(name: str, verts, faces, uvs=None, material_index=None, materials=(),
          smooth=False):
    """A mesh from numpy arrays; ``uvs`` are per face corner, in face order."""
    import bpy
    me = bpy.data.meshes.new(name)
    me.from_pydata(np.asarray(verts, float).tolist(), [], [list(f) for f in faces])
    for mat in materials:
        me.materials.append(mat)
    if uvs is not None:
        layer = me.uv_layers.new(name="UVMap")
        layer.uv.foreach_set("vector", np.asarray(uvs, np.float32).ravel())
    if material_index is not None:
        me.polygons.foreach_set("material_index", np.asarray(material_index, np.int32))
    if smooth:
        me.shade_smooth()
    me.validate()
    me.update()
    return me


def _bmesh_mesh(name: str, build, smooth=False, materials=()):
    """A mesh made by a bmesh.ops primitive, ``build(bm)``."""
    import bmesh
    import bpy
    bm = bmesh.new()
    build(bm)
    me = bpy.data.meshes.new(name)
    bm.to_mesh(me)
    bm.free()
    for mat in materials:
        me.materials.append(mat)
    if smooth:
        me.shade_smooth()
    return me


def _box_mesh(name: str, size, materials=()):
    """Axis-aligned box with its base centred on the origin (sizes in metres)."""
    import bmesh

    def build(bm):
        bmesh.ops.create_cube(bm, size=1.0)
        bmesh.ops.scale(bm, vec=size, verts=bm.verts)
        bmesh.ops.translate(bm, vec=(0, 0, size[2] / 2), verts=bm.verts)
    return _bmesh_mesh(name, build, materials=materials)


def _sync_matrix(ob) -> None:
    """Write the transform into ``matrix_world`` now.

    Objects of a scene that is not the active one are not evaluated, so their
    ``matrix_world`` would stay the identity until the scene is shown; the camera
    model reads it (a demo must render correctly straight after it is built).
    """
    ob.matrix_world = ob.matrix_basis.copy()


def _object(scene, objects: list, name: str, data, location=(0, 0, 0)):
    import bpy
    ob = bpy.data.objects.new(name, data)
    ob.location = location
    _sync_matrix(ob)
    scene.collection.objects.link(ob)
    objects.append(ob)
    return ob


def _aim(ob, direction) -> None:
    """Point an object's local -Z (cameras, lights) along ``direction``, +Y up."""
    from mathutils import Vector
    ob.rotation_euler = Vector(direction).to_track_quat("-Z", "Y").to_euler()
    _sync_matrix(ob)


def _camera(scene, name: str, location, target, lens: float, clip_end: float):
    import bpy
    data = bpy.data.cameras.new(name)
    data.lens = lens
    data.sensor_width = 36.0
    data.clip_start = 0.05
    data.clip_end = clip_end
    cam = bpy.data.objects.new(name, data)
    cam.location = location
    _aim(cam, np.subtract(target, location))
    scene.collection.objects.link(cam)
    scene.camera = cam
    return cam


def _light(scene, lights: list, name: str, kind: str, location, direction=None,
           energy=1000.0, radius=0.1, angle=None):
    import bpy
    data = bpy.data.lights.new(name, kind)
    data.energy = energy
    if kind != "SUN":
        data.shadow_soft_size = radius
    elif angle is not None:
        data.angle = angle
    ob = bpy.data.objects.new(name, data)
    ob.location = location
    _sync_matrix(ob)
    if direction is not None:
        _aim(ob, direction)
    scene.collection.objects.link(ob)
    lights.append(ob)
    return ob


def _world(name: str, color=(0.05, 0.05, 0.05), strength=1.0, sky_image=None):
    """A World with a Background node, optionally fed by an Environment Texture."""
    import bpy
    world = bpy.data.worlds.new(name)
    world.color = color
    if world.node_tree is None:    # Blender 4.2-4.5 make new worlds without nodes
        world.use_nodes = True
    tree = world.node_tree
    background = next(n for n in tree.nodes if n.type == "BACKGROUND")
    background.inputs["Color"].default_value = (*color, 1.0)
    background.inputs["Strength"].default_value = strength
    if sky_image is not None:
        env = tree.nodes.new("ShaderNodeTexEnvironment")
        env.image = sky_image
        env.location = (background.location.x - 300, background.location.y)
        tree.links.new(env.outputs["Color"], background.inputs["Color"])
    return world


def _render_settings(scene, width: int, height: int) -> None:
    """Small default resolution: curved rays cost far more than straight ones."""
    scene.render.resolution_x = width
    scene.render.resolution_y = height
    scene.render.resolution_percentage = 100


# --------------------------------------------------------------------- textures

def checker_pixels(color, squares: int = 10, pixels_per_square: int = 16) -> np.ndarray:
    """(h, w, 3) linear checkerboard of ``color`` and a darker tone, with thin lines."""
    color = np.asarray(color, float)
    n = squares * pixels_per_square
    idx = np.arange(n) // pixels_per_square
    parity = (idx[:, None] + idx[None, :]) % 2
    img = np.where(parity[..., None] == 0, color, color * 0.3)
    line = (np.arange(n) % pixels_per_square) == 0
    img[line, :] = 0.9
    img[:, line] = 0.9
    return img


def sky_pixels(width: int = 512, height: int = 256) -> np.ndarray:
    """(h, w, 3) linear equirectangular sky: bright horizon, deep blue zenith, darker ground.

    Row j is elevation ``((j + 0.5)/h - 0.5) * pi`` (row 0 = straight down), the
    Cycles equirectangular convention; the sky does not depend on azimuth.
    """
    elevation = ((np.arange(height) + 0.5) / height - 0.5) * np.pi
    horizon = np.array([0.80, 0.88, 1.00])
    zenith = np.array([0.10, 0.25, 0.70])
    ground = np.array([0.22, 0.20, 0.17])
    t = np.sqrt(np.clip(elevation / (np.pi / 2), 0, 1))[:, None]
    above = horizon * (1 - t) + zenith * t
    haze = np.exp(-np.clip(-elevation, 0, None) / 0.03)[:, None]   # soft horizon below
    below = ground * (1 - haze) + horizon * haze
    rows = np.where(elevation[:, None] >= 0, above, below)
    return np.repeat(rows[:, None, :], width, axis=1)


def paving_pixels(tiles: int = 2, pixels_per_tile: int = 32, seed: int = 1) -> np.ndarray:
    """(h, w, 3) linear paving stones with grout, slightly varied per stone."""
    rng = np.random.default_rng(seed)
    n = tiles * pixels_per_tile
    tile = np.arange(n) // pixels_per_tile
    base = np.array([0.42, 0.38, 0.33])
    shade = rng.uniform(0.8, 1.2, (tiles, tiles))[tile[:, None], tile[None, :]]
    img = base * shade[..., None]
    grout = (np.arange(n) % pixels_per_tile) < 2
    img[grout, :] = 0.12
    img[:, grout] = 0.12
    return img


def _smooth_noise(rng, size: int, cells: int) -> np.ndarray:
    """(size, size) value noise in [0, 1] that tiles: random values on a ``cells`` grid,
    interpolated with a smoothstep (so a repeated texture shows no seam)."""
    grid = rng.uniform(0.0, 1.0, (cells, cells))
    x = np.arange(size) * cells / size
    i = np.floor(x).astype(int)
    f = x - i
    f = f * f * (3 - 2 * f)
    a, b = i % cells, (i + 1) % cells
    rows = grid[a] * (1 - f)[:, None] + grid[b] * f[:, None]          # along rows
    return rows[:, a] * (1 - f)[None, :] + rows[:, b] * f[None, :]


def asphalt_pixels(size: int = 256, seed: int = 5) -> np.ndarray:
    """(h, w, 3) linear asphalt (one tile is 8 m of road): dark grey with patches of
    older, lighter surface, fine aggregate and a few tar-sealed cracks."""
    rng = np.random.default_rng(seed)
    patches = _smooth_noise(rng, size, 4)
    grain = _smooth_noise(rng, size, 64)
    tone = 0.045 + 0.03 * patches + 0.02 * grain
    speck = rng.uniform(0, 1, (size, size)) > 0.985          # bright aggregate
    tone = np.where(speck, tone + 0.05, tone)
    crack = np.abs(_smooth_noise(rng, size, 6) - 0.5) < 0.006
    tone = np.where(crack, 0.02, tone)
    return np.repeat(tone[..., None], 3, axis=2) * np.array([1.0, 0.98, 0.95])


def dry_grass_pixels(size: int = 256, seed: int = 7) -> np.ndarray:
    """(h, w, 3) linear dry grass and earth (one tile is 16 m of verge)."""
    rng = np.random.default_rng(seed)
    clumps = _smooth_noise(rng, size, 8)
    fine = _smooth_noise(rng, size, 64)
    straw = np.array([0.42, 0.34, 0.17])
    earth = np.array([0.24, 0.19, 0.12])
    green = np.array([0.20, 0.24, 0.09])
    mix = np.clip(clumps * 1.4 - 0.2, 0, 1)[..., None]
    img = earth * (1 - mix) + straw * mix
    img = img * (0.85 + 0.3 * fine[..., None])
    patch = _smooth_noise(rng, size, 5)[..., None] > 0.7
    return np.where(patch, 0.5 * img + 0.5 * green, img)


def gravel_pixels(size: int = 128, seed: int = 11) -> np.ndarray:
    """(h, w, 3) linear gravel of the road's shoulders (one tile is 2 m)."""
    rng = np.random.default_rng(seed)
    stones = _smooth_noise(rng, size, 48)
    tone = 0.16 + 0.12 * stones + 0.04 * rng.uniform(-1, 1, (size, size))
    return np.repeat(tone[..., None], 3, axis=2) * np.array([1.0, 0.95, 0.86])


def sunny_sky_pixels(sun_direction, width: int = 2048, height: int = 1024) -> np.ndarray:
    """:func:`sky_pixels` with the sun in it: a disk of 0.53 deg and its aureole where
    the Sun lamp shines from (``sun_direction``: the direction its light travels).

    The disk's radiance is artistic (20, not the sun's 10^4+): the Sun lamp lights
    the scene, the sky only shows where the sun is (in reflections), so the world's
    mean radiance (its ambient light) stays that of the sky.
    """
    img = sky_pixels(width, height)
    to_sun = -np.asarray(sun_direction, float)
    to_sun /= np.linalg.norm(to_sun)
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    azimuth = (0.5 - u) * 2 * np.pi                    # core.render.shading.equirectangular_uv
    elevation = (v - 0.5) * np.pi
    d = np.stack([np.cos(elevation)[:, None] * np.cos(azimuth)[None, :],
                  np.cos(elevation)[:, None] * np.sin(azimuth)[None, :],
                  np.repeat(np.sin(elevation)[:, None], width, axis=1)], axis=-1)
    angle = np.arccos(np.clip(d @ to_sun, -1.0, 1.0))
    aureole = 0.8 * np.exp(-angle / np.radians(4.0)) + 0.25 * np.exp(-angle / np.radians(20))
    img = img + aureole[..., None] * np.array([1.0, 0.9, 0.7]) * (elevation[:, None, None] > 0)
    return np.where((angle < np.radians(0.53 / 2))[..., None], 20.0, img)


# ------------------------------------------------------------------- the scenes

_WALLS = (  # (axis, side, colour): each wall of the room a different colour
    (0, +1, (0.80, 0.10, 0.08)),   # +X red
    (0, -1, (0.10, 0.60, 0.12)),   # -X green
    (1, +1, (0.10, 0.25, 0.85)),   # +Y blue (ahead of the camera)
    (1, -1, (0.85, 0.75, 0.10)),   # -Y yellow (behind the camera)
    (2, +1, (0.75, 0.75, 0.75)),   # +Z ceiling grey
    (2, -1, (0.80, 0.35, 0.05)),   # -Z floor orange
)


def _room_mesh(name: str, size: float, materials):
    """Closed cube of side ``size`` centred on the origin, faces pointing inwards."""
    half = size / 2
    verts, faces, uvs = [], [], []
    for k, (axis, side, _colour) in enumerate(_WALLS):
        normal = np.zeros(3)
        normal[axis] = -side                      # inward
        u = np.zeros(3)
        u[(axis + 1) % 3] = 1
        v = np.cross(normal, u)                   # cross(u, v) = normal: CCW seen inside
        centre = np.zeros(3)
        centre[axis] = side * half
        corners = [centre + half * (a * u + b * v) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
        verts.extend(corners)
        faces.append(range(4 * k, 4 * k + 4))
        uvs.extend([(0, 0), (1, 0), (1, 1), (0, 1)])
    return _mesh(name, verts, faces, uvs=uvs, material_index=np.arange(6),
                 materials=materials)


#: (name, centre, radius, material keywords): a mirror ball and a glass ball beside the
#: hole, each on a pedestal standing on the floor; the reflection and the refraction
#: are traced through the hole's field (core.render.secondary), so both are lensed too
_ROOM_SPHERES = (
    ("Mirror Ball", (-2.4, 1.0, -1.4), 0.9,
     dict(color=(0.95, 0.95, 0.95), metallic=1.0, roughness=0.02)),
    ("Glass Ball", (1.7, 1.4, -0.9), 0.7,
     dict(color=(1.0, 1.0, 1.0), transmission=1.0, roughness=0.0, ior=1.45)),
)


def _spheres_on_pedestals(scene, objects):
    import bmesh
    stone = _material(f"{PREFIX} Pedestal", (0.6, 0.58, 0.55), roughness=0.6)
    floor = -ROOM_SIZE / 2
    for name, centre, radius, keywords in _ROOM_SPHERES:
        mat = _material(f"{PREFIX} {name}", **keywords)
        ball = _bmesh_mesh(name, lambda bm, r=radius: bmesh.ops.create_uvsphere(
            bm, u_segments=48, v_segments=24, radius=r), smooth=True, materials=[mat])
        _object(scene, objects, name, ball, centre)
        height = centre[2] - radius * 0.9 - floor
        column = _box_mesh(f"{name} Pedestal", (0.6, 0.6, height), materials=[stone])
        _object(scene, objects, f"{name} Pedestal", column, (centre[0], centre[1], floor))


def _build_schwarzschild(scene, objects, lights):
    import bpy
    materials = []
    for axis, side, colour in _WALLS:
        label = "+-"[side < 0] + "XYZ"[axis]
        image = _image(f"{PREFIX} Wall {label}", checker_pixels(colour))
        materials.append(_material(f"{PREFIX} Wall {label}", colour, image, "Closest"))
    _object(scene, objects, "Room", _room_mesh("Room", ROOM_SIZE, materials))
    hole = bpy.data.objects.new("Black Hole", None)
    hole.empty_display_type = "SPHERE"
    hole.empty_display_size = BLACK_HOLE_RADIUS
    scene.collection.objects.link(hole)
    objects.append(hole)
    _spheres_on_pedestals(scene, objects)
    _light(scene, lights, "Room Light", "POINT", (1.0, -2.0, 2.5), energy=800.0, radius=0.1)
    camera = _camera(scene, "Camera", (1.3, -4.3, 0.9), (-0.6, 0.0, 0.2), lens=16.0,
                     clip_end=100.0)
    scene.world = _world(f"{PREFIX} Room World", color=(0.05, 0.05, 0.05))
    _render_settings(scene, 480, 360)
    settings = {"phenomenon": "BLACK_HOLE", "bh_radius": BLACK_HOLE_RADIUS,
                "bh_form": "ISOTROPIC"}
    return camera, hole, settings


def _quad(x0, x1, y0, y1, z):
    return [(x0, y0, z), (x1, y0, z), (x1, y1, z), (x0, y1, z)]


def _strips(rects, z):
    """One mesh's vertices/faces for axis-aligned rectangles at height ``z``."""
    verts, faces = [], []
    for k, (x0, x1, y0, y1) in enumerate(rects):
        verts.extend(_quad(x0, x1, y0, y1, z))
        faces.append(range(4 * k, 4 * k + 4))
    return verts, faces


def _sky_world(name):
    return _world(name, color=(0.6, 0.7, 0.9), strength=1.0,
                  sky_image=_image(f"{name} Sky", sky_pixels()))


def star_pixels(width: int = 1024, height: int = 512, stars: int = 2500,
                seed: int = 3) -> np.ndarray:
    """(h, w, 3) linear equirectangular star field: black, with stars of a few pixels
    whose brightness follows a steep power law and whose colours range from red to blue
    (uniform over the sphere: rows drawn by the cosine of elevation)."""
    rng = np.random.default_rng(seed)
    img = np.zeros((height, width, 3))
    elevation = np.arcsin(rng.uniform(-1.0, 1.0, stars))
    rows = np.clip(((elevation / np.pi + 0.5) * height).astype(int), 0, height - 1)
    cols = rng.integers(0, width, stars)
    bright = 0.05 * rng.pareto(2.0, stars) + 0.02
    tint = rng.uniform(0.0, 1.0, stars)[:, None]
    colour = (1 - tint) * np.array([1.0, 0.75, 0.55]) + tint * np.array([0.7, 0.8, 1.0])
    np.add.at(img, (rows, cols), bright[:, None] * colour)
    return img


def _build_kerr_disk(scene, objects, lights):
    """A hole spinning at a/M = 0.95 with its accretion disk (the preset turns the disk
    on), seen from 25 r_g, 5 deg above the disk's plane, against a star field; a lit
    moon behind the hole shows its lensed images."""
    import bpy
    hole = bpy.data.objects.new("Black Hole", None)
    hole.empty_display_type = "SPHERE"
    hole.empty_display_size = 1.0
    scene.collection.objects.link(hole)
    objects.append(hole)
    rock = _material(f"{PREFIX} Moon", (0.55, 0.5, 0.45), roughness=0.9)
    import bmesh
    moon = _bmesh_mesh("Moon", lambda bm: bmesh.ops.create_uvsphere(
        bm, u_segments=24, v_segments=12, radius=1.2), smooth=True, materials=[rock])
    _object(scene, objects, "Moon", moon, (-9.0, 28.0, 3.0))
    _light(scene, lights, "Sun", "SUN", (0.0, 0.0, 50.0),
           direction=np.array([0.6, 0.5, -0.2]), energy=3.0, angle=np.radians(0.53))
    tilt = np.radians(5.0)
    camera = _camera(scene, "Camera", (0.0, -25.0 * np.cos(tilt), 25.0 * np.sin(tilt)),
                     (0.0, 0.0, 0.0), lens=32.0, clip_end=1000.0)
    scene.world = _world(f"{PREFIX} Star Field", color=(0.0, 0.0, 0.0), strength=1.0,
                         sky_image=_image(f"{PREFIX} Stars", star_pixels()))
    _render_settings(scene, 480, 270)
    settings = {"phenomenon": "BLACK_HOLE", "bh_radius": 1.0, "bh_spin": 0.95,
                "bh_disk": True}
    return camera, hole, settings


def _tiled_uv(x0, x1, y0, y1, tile: float):
    """Corner UVs of :func:`_quad` so that a texture repeats every ``tile`` metres."""
    return [(x0 / tile, y0 / tile), (x1 / tile, y0 / tile), (x1 / tile, y1 / tile),
            (x0 / tile, y1 / tile)]


def _cars(scene, objects, cars):
    """Cars of glossy paint with dark glazed windows and tyres, ``(x, y, colour)``:
    Principled's specular layer (core.render.principled) gives the paint and the glass the
    sun's highlight without a traced ray (a metallic paint's reflection through the hot
    layer would cost a ray as long as a camera ray per hit)."""
    import bmesh
    from mathutils import Matrix
    glass = _material(f"{PREFIX} Car Window", (0.02, 0.025, 0.03), roughness=0.08)
    rubber = _material(f"{PREFIX} Tyre", (0.03, 0.03, 0.03), roughness=0.9)
    cabin = _box_mesh("Car Cabin", (1.6, 2.4, 0.6), materials=[glass])
    turn = Matrix.Rotation(np.pi / 2, 4, "Y")
    wheel = _bmesh_mesh("Car Wheel", lambda bm: bmesh.ops.create_cone(
        bm, cap_ends=True, segments=16, radius1=0.33, radius2=0.33, depth=0.25,
        matrix=turn), smooth=False, materials=[rubber])
    for k, (x, y, colour) in enumerate(cars):
        paint_k = _material(f"{PREFIX} Car {k + 1}", colour, roughness=0.25)
        body = _box_mesh(f"Car {k + 1} Body", (1.8, 4.5, 0.7), materials=[paint_k])
        _object(scene, objects, f"Car {k + 1}", body, (x, y, 0.3))
        _object(scene, objects, f"Car {k + 1} Cabin", cabin, (x, y - 0.3, 1.0))
        for dx in (-0.8, 0.8):
            for dy in (-1.45, 1.45):
                _object(scene, objects, f"Car {k + 1} Wheel {dx:+.1f} {dy:+.2f}", wheel,
                        (x + dx, y + dy, 0.33))


def _build_heat_shimmer(scene, objects, lights):
    length, half_width = 2000.0, 3.5
    grass = _material(f"{PREFIX} Dry Grass", (0.40, 0.33, 0.18),
                      _image(f"{PREFIX} Dry Grass", dry_grass_pixels()))
    asphalt = _material(f"{PREFIX} Asphalt", (0.05, 0.05, 0.05),
                        _image(f"{PREFIX} Asphalt", asphalt_pixels()), roughness=0.9)
    gravel = _material(f"{PREFIX} Gravel", (0.2, 0.19, 0.17),
                       _image(f"{PREFIX} Gravel", gravel_pixels()))
    paint = _material(f"{PREFIX} Road Paint", (0.85, 0.85, 0.85))
    _object(scene, objects, "Ground",
            _mesh("Ground", _quad(-length, length, -length, length, 0.0), [range(4)],
                  uvs=_tiled_uv(-length, length, -length, length, 16.0), materials=[grass]))
    _object(scene, objects, "Road",
            _mesh("Road", _quad(-half_width, half_width, -20.0, length, 0.02), [range(4)],
                  uvs=_tiled_uv(-half_width, half_width, -20.0, length, 8.0),
                  materials=[asphalt]))
    shoulders = [(-half_width - 1.2, -half_width, -20.0, length),
                 (half_width, half_width + 1.2, -20.0, length)]
    verts, faces = _strips(shoulders, 0.01)
    uvs = [uv for x0, x1, y0, y1 in shoulders for uv in _tiled_uv(x0, x1, y0, y1, 2.0)]
    _object(scene, objects, "Shoulders",
            _mesh("Shoulders", verts, faces, uvs=uvs, materials=[gravel]))
    lines = [(-3.35, -3.2, -20.0, length), (3.2, 3.35, -20.0, length)]
    lines += [(-0.075, 0.075, y, y + 3.0) for y in np.arange(-20.0, length, 12.0)]
    verts, faces = _strips(lines, 0.03)
    _object(scene, objects, "Road Lines", _mesh("Road Lines", verts, faces, materials=[paint]))
    post = _box_mesh("Post", (0.12, 0.12, 1.0),
                     materials=[_material(f"{PREFIX} Post", (0.8, 0.8, 0.75))])
    for y in np.arange(50.0, 1501.0, 50.0):
        for x in (-4.5, 4.5):
            _object(scene, objects, f"Post {x:+.0f} {y:.0f}", post, (x, y, 0.0))
    # far enough to stand in the mirage (grazing angles under ~0.4 deg from the camera)
    cars = ((1.75, 300.0, (0.70, 0.05, 0.04)), (-1.75, 480.0, (0.05, 0.15, 0.6)),
            (1.75, 800.0, (0.85, 0.85, 0.85)))
    _cars(scene, objects, cars)
    sun_dir = np.array([0.35, 0.55, -np.sin(np.radians(35))])
    _light(scene, lights, "Sun", "SUN", (0.0, 0.0, 50.0), direction=sun_dir, energy=4.0,
           angle=np.radians(0.53))
    eye = (1.5, 0.0, 1.0)
    pitch = np.radians(-0.3)   # horizon above the middle of the frame, mirage band below
    target = (1.5, 1000.0 * np.cos(pitch), 1.0 + 1000.0 * np.sin(pitch))
    camera = _camera(scene, "Camera", eye, target, lens=600.0, clip_end=5000.0)
    scene.world = _world(f"{PREFIX} Heat Shimmer World", color=(0.6, 0.7, 0.9),
                         sky_image=_image(f"{PREFIX} Sunny Sky", sunny_sky_pixels(sun_dir)))
    _render_settings(scene, 480, 270)
    settings = {"phenomenon": "MEDIUM", "profile": "HEAT_SHIMMER", "ground_celsius": 55.0,
                "air_celsius": 25.0, "layer_height": 0.15, "ground_z": 0.0}
    return camera, None, settings


def _tree_meshes(trunk_mat, leaf_mat):
    import bmesh
    trunk = _bmesh_mesh("Tree Trunk", lambda bm: bmesh.ops.create_cone(
        bm, cap_ends=True, segments=10, radius1=0.2, radius2=0.15, depth=2.6,
        matrix=_translation((0, 0, 1.3))), smooth=True, materials=[trunk_mat])
    crown = _bmesh_mesh("Tree Crown", lambda bm: bmesh.ops.create_uvsphere(
        bm, u_segments=16, v_segments=10, radius=1.5,
        matrix=_translation((0, 0, 3.6))), smooth=True, materials=[leaf_mat])
    cone = _bmesh_mesh("Tree Cone", lambda bm: bmesh.ops.create_cone(
        bm, cap_ends=True, segments=14, radius1=1.4, radius2=0.0, depth=3.5,
        matrix=_translation((0, 0, 3.8))), smooth=True, materials=[leaf_mat])
    return trunk, crown, cone


def _translation(offset):
    from mathutils import Matrix
    return Matrix.Translation(offset)


def _build_paper_mirage(scene, objects, lights):
    size = 60.0
    paving_image = _image(f"{PREFIX} Paving", paving_pixels())
    paving = _material(f"{PREFIX} Paving", (0.4, 0.36, 0.3), paving_image, "Linear")
    repeat = size  # texture holds 2x2 one-metre stones: UV = metres / 2
    _object(scene, objects, "Square",
            _mesh("Square", _quad(-size, size, -size, size, 0.0), [range(4)],
                  uvs=[(-repeat / 2, -repeat / 2), (repeat / 2, -repeat / 2),
                       (repeat / 2, repeat / 2), (-repeat / 2, repeat / 2)],
                  materials=[paving]))
    trunk, crown, cone = _tree_meshes(_material(f"{PREFIX} Bark", (0.25, 0.14, 0.07)),
                                      _material(f"{PREFIX} Leaves", (0.12, 0.35, 0.08)))
    trees = ((-6, 12), (6, 14), (-9, 25), (8, 28), (-4, 40), (5, 45), (-14, 18), (13, 36))
    for k, (x, y) in enumerate(trees):
        _object(scene, objects, f"Tree {k + 1} Trunk", trunk, (x, y, 0.0))
        _object(scene, objects, f"Tree {k + 1} Crown", crown if k % 2 == 0 else cone,
                (x, y, 0.0))
    wood = _material(f"{PREFIX} Bench Wood", (0.45, 0.25, 0.1))
    seat = _box_mesh("Bench Seat", (1.8, 0.5, 0.08), materials=[wood])
    back = _box_mesh("Bench Back", (1.8, 0.08, 0.45), materials=[wood])
    leg = _box_mesh("Bench Leg", (0.08, 0.45, 0.42), materials=[wood])
    for k, (x, y) in enumerate(((-3.0, 8.0), (3.5, 10.0), (-2.5, 20.0), (2.5, 22.0))):
        _object(scene, objects, f"Bench {k + 1} Seat", seat, (x, y, 0.42))
        _object(scene, objects, f"Bench {k + 1} Back", back, (x, y + 0.25, 0.5))
        for dx in (-0.8, 0.8):
            _object(scene, objects, f"Bench {k + 1} Leg {dx:+.1f}", leg, (x + dx, y, 0.0))
    sun_dir = np.array([-0.4, 0.5, -np.sin(np.radians(45))])
    _light(scene, lights, "Sun", "SUN", (0.0, 0.0, 30.0), direction=sun_dir, energy=4.0,
           angle=np.radians(0.53))
    # a low camera (0.5 m) pitched down 12 deg: with eq. 18's huge gradient the paving
    # turns into "escaping water" (sky) beyond ~3 m, where rays graze under ~12 deg
    eye = (0.0, 0.0, 0.5)
    pitch = np.radians(-12.0)
    target = (0.0, 10.0 * np.cos(pitch), 0.5 + 10.0 * np.sin(pitch))
    camera = _camera(scene, "Camera", eye, target, lens=35.0, clip_end=500.0)
    scene.world = _sky_world(f"{PREFIX} Paper Mirage World")
    _render_settings(scene, 480, 270)
    settings = {"phenomenon": "MEDIUM", "profile": "PAPER_MIRAGE",
                "mirage_camera_height": 0.5, "ground_z": 0.0}
    return camera, None, settings


_BUILDERS = {"schwarzschild": _build_schwarzschild, "heat_shimmer": _build_heat_shimmer,
             "paper_mirage": _build_paper_mirage, "kerr_disk": _build_kerr_disk}


def build_demo_scene(name: str, scene=None) -> dict:
    """Build demo ``name`` (one of DEMO_NAMES) and return what was created.

    Into a new scene "Symplectic Demo – <Title>" unless ``scene`` is given (its
    existing content is left alone). Returns ``{"scene", "camera", "black_hole"
    (the centre Empty, or None), "objects", "lights", "settings"}``; the scene is
    not made active (the caller decides, e.g. ``context.window.scene = scene``).
    """
    import bpy
    if name not in _BUILDERS:
        raise ValueError(f"demo name must be one of {DEMO_NAMES}, got {name!r}")
    if scene is None:
        scene = bpy.data.scenes.new(f"{PREFIX} \u2013 {TITLES[name]}")
    objects, lights = [], []
    camera, black_hole, settings = _BUILDERS[name](scene, objects, lights)
    scene.frame_start, scene.frame_end = FRAME_RANGES.get(name, (1, 1))
    return {"scene": scene, "camera": camera, "black_hole": black_hole,
            "objects": objects, "lights": lights, "settings": settings}
