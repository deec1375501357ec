"""Materials, lights and world -> linear RGBA for the end points of traced rays.

The tracer decides *where* every ray ends (a surface, the sky, the black hole);
this module decides *what colour* that end point has. It is deliberately a simple
direct-lighting model, close to what Cycles gives for a diffuse scene so that a
render of a Blender scene looks familiar:

* HIT: albedo (Image Texture at the hit UV, else the base colour) times the direct
  light of every lamp (Lambert, with a straight shadow ray per lamp), plus a world
  ambient term (albedo times the world's mean radiance where one cosine-weighted
  occlusion ray sees the world: :func:`_world_visibility`), plus the material's
  emission. Rough metallic and glass lobes get the lamps' highlights too
  (:mod:`core.render.glossy`). Materials with a Specular IOR Level > 0 (Blender's default
  0.5) add Principled's dielectric specular layer over that diffuse base
  (:mod:`core.render.principled`: the GGX highlight of every light sample, the world's mean
  in it, and the base dimmed by the layer's albedo, as Cycles does).
* ESCAPED: the world along ``result.direction``, which for an escaped ray is the
  asymptotic direction at infinity (a black hole bends the whole sky).
* CAPTURED: black, opaque.
* MAX_STEPS, FAILED: rays that did not finish are never drawn as if they were right:
  :data:`UNFINISHED_COLOURS`, orange for MAX_STEPS (raise Max Steps), magenta for
  FAILED (a step did not converge or went non-finite: Blender's "missing" pink), opaque;
  the diagnostics Termination image and pass name them too. A stray RUNNING ray (never
  traced) shows the world along its start direction.

Radiometry (Cycles conventions, Blender's light units):

* POINT of power P [W]: radiant intensity I = P / (4 pi) [W/sr], irradiance
  E = I cos(theta) / d^2. A Lambert surface of albedo a reflects radiance
  a E / pi, so a white surface facing the lamp at distance d shows
  P / (4 pi^2 d^2). With ``radius`` r > 0 it is Cycles' sphere light: uniform
  radiance I / (pi r^2), which from outside gives the same I cos / d^2.
* SPOT: a point light of the same power (Blender specifies spot power as if the lamp
  shone in every direction) masked by the cone, with Cycles' smooth edge:
  ``smoothstep((cos a - cos(size/2)) / ((1 - cos(size/2)) * blend))``.
* SUN of strength S [W/m^2]: irradiance E = S cos(theta); a white surface facing the
  sun shows S / pi (so strength pi gives exactly 1).
* AREA of power P: Cycles (4.x/5.0, kernel/light/area.h: eval_fac = invarea / pi)
  gives it radiance P / (pi A) from its front side, so it emits P in all (measured
  against a Cycles render, tests/test_visibility_bpy.py); seen from
  afar that is a point emitter with intensity I = (P / pi) cos(theta_light) on the
  side it points to; with a size (``shape``, ``size``, ``size_y``) it is sampled over
  its area with the cosine at the emitter.

Soft shadows (issue 13): a light with a size (:attr:`Light.sampled`: point/spot
radius, sun ``angle``, area size) is sampled once per shading point and camera sample
(:func:`light_sample`), from the camera ray's random stream, with one straight shadow
ray to the sampled point; the pixel samples average the penumbra. A light of size 0
takes the hard path of before, bit for bit.

Light settings (issue 13): an area light's ``spread`` below 180 deg narrows its
emission by Cycles' soft-box factor at the same power (:func:`spread_attenuation`);
``cast_shadow`` False skips its shadow rays (never occluded).

Normal maps and alpha (issue 13): a material's ``normal_map`` (Blender's Normal Map
node: tangent space with the mesh's MikkTSpace tangents, or world space) replaces the
shading normal the lights' cosines and the specular layers use (the geometric normal
still places the shadow rays); ``alpha`` < 1 (Principled Alpha, or an Image Texture's
alpha) mixes the surface with a Transparent BSDF as Cycles does: the ray goes on
straight through it (:meth:`core.render.secondary.SecondaryRays.see_through`) and shadow rays
see a transmittance 1 - alpha (:func:`shadow_transmittance`).

Shadow rays are straight segments from the hit point to the lamp here; where the
field bends a segment by more than the pixel footprint, :mod:`core.render.indirect` (through
``surface(occluded=)``) traces it instead, and its diffuse bounces replace the
ambient term with the world each bounce ray sees (``ambient=False``).

Everything is vectorised over rays; the only Python loops run over lamps and
materials.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable, List, Optional

import numpy as np

from ..paths.result import Status
from . import sampling
from .records import TRANSPARENT_MAX_BOUNCES, PathState
from .microfacet import basis

HIT, ESCAPED, CAPTURED, MAX_STEPS, FAILED = (Status.HIT, Status.ESCAPED, Status.CAPTURED,
                                             Status.MAX_STEPS, Status.FAILED)

#: linear RGB of rays that did not finish (documented in the README)
UNFINISHED_COLOURS = {MAX_STEPS: (1.0, 0.35, 0.0), FAILED: (1.0, 0.0, 1.0)}

LIGHT_KINDS = ("POINT", "SUN", "SPOT", "AREA")
#: Normal Map node spaces read (Blender's names)
NORMAL_MAP_SPACES = ("TANGENT", "OBJECT", "WORLD", "BLENDER_OBJECT", "BLENDER_WORLD")
#: what a Bump node's Height is read from: the Image Texture's Color as Blender turns a
#: colour into a float (Rec. 709 luminance of scene-linear RGB), or its Alpha
BUMP_CHANNELS = ("LUMINANCE", "ALPHA")
_LUMINANCE = np.array([0.2126, 0.7152, 0.0722])
INTERPOLATIONS = ("Linear", "Closest", "Cubic")
#: Image Texture Extension (Blender's names): what a lookup outside [0, 1] reads
EXTENSIONS = ("REPEAT", "EXTEND", "CLIP", "MIRROR")
AREA_SHAPES = ("SQUARE", "RECTANGLE", "DISK", "ELLIPSE")

# Shadow-ray start offset, relative to the scale of the hit point, so that the ray
# does not hit its own triangle in float32 (Embree) arithmetic.
SHADOW_EPSILON = 1e-4


def _vec3(value, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64).reshape(-1)
    if arr.shape != (3,):
        raise ValueError(f"{name} must have 3 components, got shape {np.shape(value)}")
    return arr


def _texture(value, name: str) -> Optional[np.ndarray]:
    if value is None:
        return None
    arr = np.asarray(value, dtype=np.float32)
    if arr.ndim != 3 or arr.shape[2] not in (3, 4) or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValueError(f"{name} must be an (h, w, 4) array, got shape {arr.shape}")
    return arr


def _fraction(value, name: str, low: float = 0.0, high: float = 1.0) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number in [{low:g}, {high:g}], got {value!r}") \
            from None
    if not (low <= x <= high):
        raise ValueError(f"{name} must be in [{low:g}, {high:g}], got {x!r}")
    return x


@dataclass
class Material:
    """Principled-like material: base colour or texture, emission (colour * strength),
    and the specular layers :mod:`core.render.secondary` traces: ``metallic`` (a mirror tinted
    by the base colour), ``transmission`` (glass of index ``ior``, tinted by the base
    colour), both blurred by ``roughness`` (GGX, alpha = roughness^2). With metallic 0
    and transmission 0 (the defaults) a material is the diffuse one of before: base
    colour, Lambert lights, ambient world, emission."""

    name: str = "Material"
    base_color: np.ndarray = field(default_factory=lambda: np.full(3, 0.8))
    texture: Optional[np.ndarray] = None          # (h, w, 4) float32 linear, row 0 = bottom
    emission: np.ndarray = field(default_factory=lambda: np.zeros(3))
    texture_interpolation: str = "Linear"          # one of INTERPOLATIONS
    #: each texture's Image Texture Extension (one of EXTENSIONS), Blender's default
    texture_extension: str = "REPEAT"
    alpha_extension: str = "REPEAT"
    normal_map_extension: str = "REPEAT"
    bump_extension: str = "REPEAT"
    metallic: float = 0.0                          # [0, 1]
    roughness: float = 0.5                         # [0, 1], Blender's default
    transmission: float = 0.0                      # [0, 1] ("Transmission Weight")
    ior: float = 1.5                               # > 0, Blender's default
    alpha: float = 1.0                             # [0, 1], Principled Alpha
    alpha_texture: Optional[np.ndarray] = None     # (h, w, 4): alpha *= its channel 3
    alpha_interpolation: str = "Linear"
    normal_map: Optional[np.ndarray] = None        # (h, w, 4) Normal Map Color, as stored
    normal_map_strength: float = 1.0               # [0, 10], the node's Strength
    normal_map_space: str = "TANGENT"              # one of NORMAL_MAP_SPACES
    normal_map_interpolation: str = "Linear"
    #: Blender's Bump node on the Principled Normal, its Height from an Image Texture
    #: (:func:`_bumped`): the texture, which of its channels is the height (LUMINANCE
    #: of the colour, Rec. 709 as Blender's colour-to-float, or ALPHA), Strength [0, 1],
    #: Distance, Invert
    bump_map: Optional[np.ndarray] = None          # (h, w, 4)
    bump_channel: str = "LUMINANCE"                # one of BUMP_CHANNELS
    bump_strength: float = 1.0
    bump_distance: float = 1.0
    bump_invert: bool = False
    bump_interpolation: str = "Linear"
    #: Principled's dielectric specular layer (core.render.principled): 0 (the default here,
    #: and what every material was before) is no layer; Blender's default is 0.5,
    #: which bridge.scene_export passes on
    specular_ior_level: float = 0.0                # [0, 1000]
    specular_tint: np.ndarray = field(default_factory=lambda: np.ones(3))  # >= 0
    #: Blender's Multiscatter GGX (the Principled default): the layer's energy
    #: compensation; False: single-scattering GGX
    specular_multiscatter: bool = True

    def __post_init__(self):
        self.base_color = _vec3(self.base_color, "Material.base_color")
        self.emission = _vec3(self.emission, "Material.emission")
        self.texture = _texture(self.texture, "Material.texture")
        if self.texture_interpolation not in INTERPOLATIONS:
            raise ValueError(f"Material.texture_interpolation must be one of "
                             f"{INTERPOLATIONS}, got {self.texture_interpolation!r}")
        self.metallic = _fraction(self.metallic, "Material.metallic")
        self.roughness = _fraction(self.roughness, "Material.roughness")
        self.transmission = _fraction(self.transmission, "Material.transmission")
        self.ior = _fraction(self.ior, "Material.ior", 1e-3, 1e3)
        self.alpha = _fraction(self.alpha, "Material.alpha")
        self.alpha_texture = _texture(self.alpha_texture, "Material.alpha_texture")
        self.normal_map = _texture(self.normal_map, "Material.normal_map")
        self.normal_map_strength = _fraction(self.normal_map_strength,
                                             "Material.normal_map_strength", 0.0, 10.0)
        if self.normal_map_space not in NORMAL_MAP_SPACES:
            raise ValueError(f"Material.normal_map_space must be one of {NORMAL_MAP_SPACES}, "
                             f"got {self.normal_map_space!r}")
        self.specular_ior_level = _fraction(self.specular_ior_level,
                                            "Material.specular_ior_level", 0.0, 1e3)
        self.specular_tint = _vec3(self.specular_tint, "Material.specular_tint")
        if not isinstance(self.specular_multiscatter, (bool, np.bool_)):
            raise ValueError("Material.specular_multiscatter must be True or False, got "
                             f"{self.specular_multiscatter!r}")
        self.specular_multiscatter = bool(self.specular_multiscatter)
        if not np.all(np.isfinite(self.specular_tint)) or np.any(self.specular_tint < 0):
            raise ValueError("Material.specular_tint must be finite and >= 0, got "
                             f"{self.specular_tint.tolist()}")
        self.bump_map = _texture(self.bump_map, "Material.bump_map")
        if self.bump_channel not in BUMP_CHANNELS:
            raise ValueError(f"Material.bump_channel must be one of {BUMP_CHANNELS}, "
                             f"got {self.bump_channel!r}")
        self.bump_strength = _fraction(self.bump_strength, "Material.bump_strength")
        self.bump_distance = _fraction(self.bump_distance, "Material.bump_distance",
                                       -1e6, 1e6)
        if not isinstance(self.bump_invert, (bool, np.bool_)):
            raise ValueError(f"Material.bump_invert must be True or False, got "
                             f"{self.bump_invert!r}")
        self.bump_invert = bool(self.bump_invert)
        for attr in ("alpha_interpolation", "normal_map_interpolation",
                     "bump_interpolation"):
            if getattr(self, attr) not in INTERPOLATIONS:
                raise ValueError(f"Material.{attr} must be one of {INTERPOLATIONS}, "
                                 f"got {getattr(self, attr)!r}")
        for attr in ("texture_extension", "alpha_extension", "normal_map_extension",
                     "bump_extension"):
            if getattr(self, attr) not in EXTENSIONS:
                raise ValueError(f"Material.{attr} must be one of {EXTENSIONS}, "
                                 f"got {getattr(self, attr)!r}")

    @property
    def specular(self) -> bool:
        """Whether the material needs secondary rays (metallic or transmission > 0; the
        specular layer's reflection is traced only when asked, :attr:`ShadingScene.coated`)."""
        return self.metallic > 0 or self.transmission > 0

    @property
    def coat(self) -> bool:
        """Whether it has Principled's dielectric specular layer over the diffuse base
        (core.render.principled: the layer's index is not 1; metallic or transmission 1 leave
        no base for it)."""
        if self.metallic >= 1 or self.transmission >= 1 or self.specular_ior_level <= 0:
            return False
        from .principled import layer_ior
        return bool(layer_ior(self.ior, self.specular_ior_level)[0] != 1.0)

    @property
    def see_through(self) -> bool:
        """Whether rays may pass through it (alpha < 1, or an alpha texture)."""
        return self.alpha < 1 or self.alpha_texture is not None


@dataclass
class Light:
    """A Blender lamp in world space; ``direction`` is where SUN/SPOT/AREA point."""

    kind: str = "POINT"
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    direction: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, -1.0]))
    color: np.ndarray = field(default_factory=lambda: np.ones(3))
    power: float = 1000.0          # W (POINT/SPOT/AREA) or W/m^2 (SUN strength)
    radius: float = 0.0            # POINT/SPOT: sphere radius (Blender's Radius), m
    spot_size: float = np.pi / 4   # full cone angle, radians
    spot_blend: float = 0.15
    angle: float = 0.0             # SUN: angular diameter (Blender's Angle), radians
    shape: str = "SQUARE"          # AREA: SQUARE | RECTANGLE | DISK | ELLIPSE
    size: float = 0.0              # AREA: extent along ``axis`` (world), m; 0: a point
    size_y: float = 0.0            # AREA: extent across it (RECTANGLE, ELLIPSE), m
    axis: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))  # AREA local X
    spread: float = np.pi          # AREA: Cycles' Spread, radians in [0, pi]; pi: no effect
    cast_shadow: bool = True       # Cast Shadow (``use_shadow``); False: never occluded

    def __post_init__(self):
        if self.kind not in LIGHT_KINDS:
            raise ValueError(f"Light.kind must be one of {LIGHT_KINDS}, got {self.kind!r}")
        self.position = _vec3(self.position, "Light.position")
        self.direction = _vec3(self.direction, "Light.direction")
        norm = np.linalg.norm(self.direction)
        if self.kind != "POINT" and not norm > 0:
            raise ValueError("Light.direction must be a non-zero vector")
        self.direction = self.direction / norm if norm > 0 else self.direction
        self.color = _vec3(self.color, "Light.color")
        self.power = float(self.power)
        self.radius = _fraction(self.radius, "Light.radius", 0.0, 1e30)
        self.spot_size = float(self.spot_size)
        self.spot_blend = float(self.spot_blend)
        self.angle = _fraction(self.angle, "Light.angle", 0.0, np.pi)
        if self.shape not in AREA_SHAPES:
            raise ValueError(f"Light.shape must be one of {AREA_SHAPES}, got {self.shape!r}")
        self.size = _fraction(self.size, "Light.size", 0.0, 1e30)
        self.size_y = _fraction(self.size_y, "Light.size_y", 0.0, 1e30)
        axis = _vec3(self.axis, "Light.axis")
        if self.kind == "AREA":      # the light's local X, made perpendicular to its normal
            axis = axis - (axis @ self.direction) * self.direction
            if not np.linalg.norm(axis) > 1e-12:
                raise ValueError("Light.axis must be a vector not parallel to Light.direction")
            axis = axis / np.linalg.norm(axis)
        self.axis = axis
        # Blender's 180 deg is float32(pi), a hair above np.pi: both mean "no spread"
        self.spread = min(_fraction(self.spread, "Light.spread", 0.0, np.pi + 1e-6), np.pi)
        if not isinstance(self.cast_shadow, (bool, np.bool_)):
            raise ValueError(f"Light.cast_shadow must be True or False, got {self.cast_shadow!r}")
        self.cast_shadow = bool(self.cast_shadow)

    @property
    def has_spread(self) -> bool:
        """Whether an area light's Spread narrows its emission (below 180 degrees)."""
        return self.kind == "AREA" and self.spread < np.pi

    @property
    def extent_y(self) -> float:
        """An area light's extent across ``axis`` (SQUARE and DISK: ``size``)."""
        return self.size_y if self.shape in ("RECTANGLE", "ELLIPSE") else self.size

    @property
    def sampled(self) -> bool:
        """Whether the light has a size (soft shadows, one sample per shading point);
        False: the point / parallel light of before, exactly."""
        if self.kind in ("POINT", "SPOT"):
            return self.radius > 0
        if self.kind == "SUN":
            return self.angle > 0
        return self.size > 0 and self.extent_y > 0

    @property
    def area(self) -> float:
        """An area light's emitting area (m^2)."""
        ellipse = self.shape in ("DISK", "ELLIPSE")
        return self.size * self.extent_y * (np.pi / 4 if ellipse else 1.0)


@dataclass
class World:
    """Background: uniform colour * strength, or an equirectangular texture * strength."""

    color: np.ndarray = field(default_factory=lambda: np.full(3, 0.05))
    strength: float = 1.0
    texture: Optional[np.ndarray] = None           # (h, w, 4) float32 linear, row 0 = bottom
    texture_rotation_matrix: Optional[np.ndarray] = None   # applied to directions first

    def __post_init__(self):
        self.color = _vec3(self.color, "World.color")
        self.strength = float(self.strength)
        self.texture = _texture(self.texture, "World.texture")
        if self.texture_rotation_matrix is not None:
            mat = np.asarray(self.texture_rotation_matrix, dtype=np.float64)
            if mat.shape != (3, 3):
                raise ValueError("World.texture_rotation_matrix must be 3x3, "
                                 f"got shape {mat.shape}")
            self.texture_rotation_matrix = mat

    def radiance(self, directions: np.ndarray) -> np.ndarray:
        """(N,3) radiance seen along ``directions`` (zero or non-finite -> mean colour)."""
        d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        out = np.empty((len(d), 3))
        norm = np.linalg.norm(d, axis=1)
        finite = np.isfinite(norm) & (norm > 0)
        out[~finite] = self.mean_radiance()
        d = d / np.where(finite, norm, 1.0)[:, None]
        if self.texture is None:
            out[finite] = self.color * self.strength
            return out
        df = d[finite]
        if self.texture_rotation_matrix is not None:
            df = df @ self.texture_rotation_matrix.T
        u, v = equirectangular_uv(df)
        out[finite] = sample_texture(self.texture, u, v, "Linear", wrap_v=False)[:, :3] \
            * self.strength
        return out

    def mean_radiance(self) -> np.ndarray:
        """Solid-angle mean of the sky: the ambient light a surface receives."""
        if self.texture is None:
            return self.color * self.strength
        return self._texture_mean * self.strength

    @cached_property
    def _texture_mean(self) -> np.ndarray:
        # Cached: shade() runs once per chunk of rays and a sky can be 8k wide.
        # (Replace the World rather than editing its texture in place.)
        h = self.texture.shape[0]
        latitude = ((np.arange(h) + 0.5) / h - 0.5) * np.pi
        weight = np.cos(latitude)
        rows = self.texture[:, :, :3].mean(axis=1, dtype=np.float64)
        return (weight @ rows) / weight.sum()


@dataclass
class ShadingScene:
    """Everything shading needs, indexed by the scene-wide triangle index."""

    materials: List[Material]
    triangle_material: np.ndarray                  # (T,) int32 into materials
    triangle_uv: Optional[np.ndarray] = None       # (T,3,2) float32 corner UVs
    lights: List[Light] = field(default_factory=list)
    world: World = field(default_factory=World)
    triangle_normals: Optional[np.ndarray] = None  # (T,3) face or (T,3,3) corner normals
    triangle_tangents: Optional[np.ndarray] = None  # (T,3,3) corner MikkTSpace tangents
    triangle_tangent_sign: Optional[np.ndarray] = None  # (T,3) their bitangent signs
    #: (G,3,3) per mesh instance (``Hits.geometry``): object -> world for normals (the
    #: inverse transpose), for Object-space normal maps
    object_normal_matrices: Optional[np.ndarray] = None
    #: a core.render.relativity.Relativity (emitter geometries, frequency shifts of secondary
    #: rays, moving surfaces), or None: every surface at rest, nothing shifted here
    relativity: Optional[object] = None
    #: (T,) bool: triangles of Holdout objects (Cycles' Object > Visibility > Holdout, or
    #: a view layer's Holdout collection), or None: a camera ray that ends on one makes
    #: a hole in the image, colour 0 and alpha 0, with or without Film Transparent
    triangle_holdout: Optional[np.ndarray] = None
    #: (T,3,3) world-space triangle corners, for Bump nodes (the surface's own
    #: derivatives along u and v); None when no material has a bump map
    triangle_corners: Optional[np.ndarray] = None

    @property
    def holdout(self) -> bool:
        """Whether any triangle is a holdout's."""
        return self.triangle_holdout is not None and bool(np.any(self.triangle_holdout))

    @property
    def specular(self) -> bool:
        """Whether any material needs secondary rays (:mod:`core.render.secondary`)."""
        return any(m.specular for m in self.materials)

    @property
    def coated(self) -> bool:
        """Whether any material has Principled's dielectric specular layer."""
        return any(m.coat for m in self.materials)

    @property
    def see_through(self) -> bool:
        """Whether any material lets rays through (alpha): camera rays then go on past
        it and shadow rays are attenuated, else neither costs anything."""
        return any(m.see_through for m in self.materials)

    def __post_init__(self):
        if not self.materials:
            self.materials = [Material(name="Default")]
        self.triangle_material = np.asarray(self.triangle_material, np.int32).reshape(-1)
        if self.triangle_uv is not None:
            self.triangle_uv = np.asarray(self.triangle_uv, np.float32).reshape(-1, 3, 2)
        if self.triangle_normals is not None:
            tn = np.asarray(self.triangle_normals, np.float32)   # float32: (T,3,3) can be big
            if tn.ndim != 3:
                tn = tn.reshape(-1, 3)
            self.triangle_normals = tn
        if (self.triangle_tangents is None) != (self.triangle_tangent_sign is None):
            raise ValueError("ShadingScene.triangle_tangents and triangle_tangent_sign "
                             "must be given together")
        if self.triangle_tangents is not None:
            self.triangle_tangents = np.asarray(self.triangle_tangents,
                                                np.float32).reshape(-1, 3, 3)
            self.triangle_tangent_sign = np.asarray(self.triangle_tangent_sign,
                                                    np.float32).reshape(-1, 3)
            if len(self.triangle_tangent_sign) != len(self.triangle_tangents):
                raise ValueError("ShadingScene.triangle_tangent_sign must have one row per "
                                 "triangle of triangle_tangents")
        if self.object_normal_matrices is not None:
            mats = np.asarray(self.object_normal_matrices, np.float64)
            if mats.ndim != 3 or mats.shape[1:] != (3, 3):
                raise ValueError("ShadingScene.object_normal_matrices must be (G,3,3), got "
                                 f"shape {mats.shape}")
            self.object_normal_matrices = mats


def equirectangular_uv(directions: np.ndarray):
    """Cycles' equirectangular mapping of unit directions to texture (u, v).

    ``u = 0.5 - atan2(y, x) / 2pi`` (so +X is the image centre, +Y a quarter to the
    left) and ``v = 0.5 + asin(z) / pi`` (v = 1 straight up; row 0 is the bottom).
    """
    d = np.asarray(directions, dtype=np.float64)
    u = 0.5 - np.arctan2(d[:, 1], d[:, 0]) / (2 * np.pi)
    v = 0.5 + np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1])) / np.pi
    return u, v


def texel_index(i, size: int, extension: str):
    """Texel indices (any ints) mapped into [0, size) by an Extension as Cycles' image
    kernel maps them (kernel/device/cpu/image.h): REPEAT wraps, EXTEND clamps, MIRROR
    reflects (wrap_mirror: ... 1 0 | 0 1 ... w-1 | w-1 ...), CLIP keeps them and
    reads 0 outside. Returns (index, inside): ``inside`` None unless CLIP."""
    i = np.asarray(i, np.int64)
    if extension == "REPEAT":
        return np.mod(i, size), None
    if extension == "EXTEND":
        return np.clip(i, 0, size - 1), None
    if extension == "MIRROR":
        m = np.mod(np.abs(i + (i < 0)), 2 * size)
        return np.where(m >= size, 2 * size - m - 1, m), None
    inside = (i >= 0) & (i < size)
    return np.clip(i, 0, size - 1), inside


def cubic_bspline_weights(t):
    """The four weights (each (N,)) of Cycles' bicubic lookup (SET_CUBIC_SPLINE_WEIGHTS:
    the uniform cubic B-spline, smoother than the texels, not interpolating them) for
    the taps at -1, 0, 1, 2 from the texel below the point, ``t`` its fraction."""
    t = np.asarray(t, np.float64)
    return ((((-1.0 / 6.0) * t + 0.5) * t - 0.5) * t + 1.0 / 6.0,
            ((0.5 * t - 1.0) * t) * t + 2.0 / 3.0,
            ((-0.5 * t + 0.5) * t + 0.5) * t + 1.0 / 6.0,
            (1.0 / 6.0) * t * t * t)


def _taps(x, size, interpolation, extension):
    """[(index, weight)] along one axis for texel coordinate ``x`` (u * size)."""
    if interpolation == "Closest":
        offsets, base = (0,), np.floor(x)
        weights = (np.ones_like(x),)
    else:
        xc = x - 0.5
        base = np.floor(xc)
        t = xc - base
        if interpolation == "Cubic":
            offsets, weights = (-1, 0, 1, 2), cubic_bspline_weights(t)
        else:
            offsets, weights = (0, 1), (1 - t, t)
    base = base.astype(np.int64)
    out = []
    for off, w in zip(offsets, weights):
        idx, inside = texel_index(base + off, size, extension)
        out.append((idx, w if inside is None else np.where(inside, w, 0.0)))
    return out


def sample_texture(texture: np.ndarray, u, v, interpolation: str = "Linear",
                   wrap_v: bool = True, extension: str = "REPEAT") -> np.ndarray:
    """Look up (N,4) texels at (u, v) as Cycles' CPU image kernel does.

    Texel (row j, column i) covers u in [i/w, (i+1)/w], v in [j/h, (j+1)/h], row 0 at
    the bottom as in Blender's image buffers. ``"Linear"`` is bilinear between texel
    centres, ``"Closest"`` takes the texel the point falls in, ``"Cubic"`` is Cycles'
    bicubic B-spline over 4 x 4 texels (:func:`cubic_bspline_weights`). ``extension``
    (:data:`EXTENSIONS`) maps the taps outside the image (:func:`texel_index`): CLIP
    reads transparent black there (so it fades to 0 over the border texel's half, as
    Cycles). ``wrap_v`` False (the world's map) clamps rows whatever the extension.
    """
    tex = np.asarray(texture, dtype=np.float32)
    if tex.shape[2] == 3:
        tex = np.concatenate([tex, np.ones(tex.shape[:2] + (1,), np.float32)], axis=2)
    h, w = tex.shape[:2]
    u = np.nan_to_num(np.asarray(u, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    v = np.nan_to_num(np.asarray(v, dtype=np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    cols = _taps(u * w, w, interpolation, extension)
    rows = _taps(v * h, h, interpolation, extension if wrap_v else "EXTEND")
    out = 0.0
    for j, wy in rows:
        line = 0.0
        for i, wx in cols:
            line = line + tex[j, i].astype(np.float64) * wx[:, None]
        out = out + line * wy[:, None]
    return out


def _normalise(vectors: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(vectors, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(norm > 0, vectors / norm, 0.0)


def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def base_albedo(scene: ShadingScene, hit) -> np.ndarray:
    """(N,3) base colour (textured) of the surfaces at ``hit``: the denoiser's albedo
    guide (what a surface's own pattern is, apart from its light)."""
    primitive = np.asarray(hit.primitive, np.int64)
    albedo, emission = _albedo(scene, primitive, np.asarray(hit.u, float),
                               np.asarray(hit.v, float))
    return np.maximum(albedo, np.clip(emission, 0.0, 1.0))


def _albedo(scene: ShadingScene, primitive, u, v) -> tuple:
    """Per-hit albedo (N,3) and emission (N,3), one pass per material."""
    n = len(primitive)
    albedo = np.zeros((n, 3))
    emission = np.zeros((n, 3))
    mat_index = np.clip(scene.triangle_material[primitive], 0, len(scene.materials) - 1)
    for k, mat in enumerate(scene.materials):
        sel = np.nonzero(mat_index == k)[0]
        if len(sel) == 0:
            continue
        emission[sel] = mat.emission
        if mat.texture is None:
            albedo[sel] = mat.base_color
            continue
        if scene.triangle_uv is None:
            tu = np.zeros(len(sel))
            tv = np.zeros(len(sel))
        else:
            corners = scene.triangle_uv[primitive[sel]].astype(np.float64)   # (n,3,2)
            bu, bv = u[sel, None], v[sel, None]
            uv = (1 - bu - bv) * corners[:, 0] + bu * corners[:, 1] + bv * corners[:, 2]
            tu, tv = uv[:, 0], uv[:, 1]
        albedo[sel] = sample_texture(mat.texture, tu, tv, mat.texture_interpolation,
                                     extension=mat.texture_extension)[:, :3]
    return albedo, emission


def surface_normals(scene: ShadingScene, hit, primitive, directions) -> tuple:
    """Unit (geometric, shading) normals on the side the ray arrives from.

    Surfaces are two-sided. The geometric normal places shadow-ray origins (a smooth
    normal can point into the surface near a silhouette); the shading normal, from
    interpolated corner normals when the scene has them, gives the cosine.
    """
    geometric = np.asarray(hit.normal, dtype=np.float64)
    if scene.triangle_normals is not None and scene.triangle_normals.ndim == 2:
        geometric = scene.triangle_normals[primitive].astype(np.float64)
    geometric = _normalise(geometric)
    missing = ~np.any(geometric != 0, axis=1)
    geometric[missing] = -directions[missing]
    side = np.where(np.einsum("ij,ij->i", geometric, directions) > 0, -1.0, 1.0)
    geometric *= side[:, None]
    if scene.triangle_normals is None or scene.triangle_normals.ndim != 3:
        return geometric, geometric
    # Smooth shading: interpolate corner normals, put them on the geometric side.
    corners = scene.triangle_normals[primitive].astype(np.float64)
    bu, bv = hit.u[:, None], hit.v[:, None]
    smooth = _normalise((1 - bu - bv) * corners[:, 0] + bu * corners[:, 1] + bv * corners[:, 2])
    flip = np.einsum("ij,ij->i", smooth, geometric) < 0
    smooth[flip] *= -1
    bad = ~np.any(smooth != 0, axis=1)
    smooth[bad] = geometric[bad]
    return geometric, smooth


def outward_normals(scene, hit) -> np.ndarray:
    """The surfaces' outward normals (N,3, any length) at hits, before any flipping
    towards the ray: interpolated corner normals, else face normals, else the
    intersector's geometric normal. Decides whether a ray enters or leaves glass."""
    tn = scene.triangle_normals
    primitive = np.asarray(hit.primitive, np.int64)
    if tn is not None and tn.ndim == 3:
        corners = tn[primitive].astype(np.float64)
        bu, bv = np.asarray(hit.u, float)[:, None], np.asarray(hit.v, float)[:, None]
        out = (1 - bu - bv) * corners[:, 0] + bu * corners[:, 1] + bv * corners[:, 2]
    elif tn is not None:
        out = tn[primitive].astype(np.float64)
    else:
        out = np.asarray(hit.normal, np.float64)
    bad = ~np.any(out != 0, axis=1)
    if np.any(bad):
        out = out.copy()
        out[bad] = np.asarray(hit.normal, np.float64)[bad]
    return out


def spot_mask(light: Light, w) -> np.ndarray:
    """A spot's cone with Cycles' smooth edge, for unit directions ``w`` (N,3) from the
    shading points to the lamp."""
    cos_half = np.cos(light.spot_size / 2)
    cos_a = -(w @ light.direction)
    smooth = (1.0 - cos_half) * light.spot_blend
    if smooth > 0:
        return _smoothstep((cos_a - cos_half) / smooth)
    return (cos_a > cos_half).astype(np.float64)


def _light_irradiance(light: Light, points, normals):
    """Unoccluded irradiance (N,3) from one lamp, plus the shadow segment to test.

    Returns ``(irradiance, vectors, tmax)`` where the shadow segment is
    ``origin + t * vectors``, ``0 <= t <= tmax``.
    """
    n = len(points)
    if light.kind == "SUN":
        to_light = np.broadcast_to(-light.direction, (n, 3))
        cos = np.einsum("ij,ij->i", normals, to_light)
        scale = np.maximum(cos, 0.0) * light.power
        return scale[:, None] * light.color, np.array(to_light), np.full(n, np.inf)
    vectors = light.position - points
    dist2 = np.einsum("ij,ij->i", vectors, vectors)
    dist2 = np.maximum(dist2, max(light.radius, 1e-6) ** 2)
    w = vectors / np.sqrt(dist2)[:, None]
    cos = np.maximum(np.einsum("ij,ij->i", normals, w), 0.0)
    if light.kind == "AREA":
        facing = np.maximum(-(w @ light.direction), 0.0)
        intensity = light.power / np.pi * facing
        if light.has_spread:
            intensity = intensity * spread_attenuation(facing, light.spread)
    else:
        intensity = np.full(n, light.power / (4 * np.pi))
        if light.kind == "SPOT":
            intensity = intensity * spot_mask(light, w)
    scale = intensity * cos / dist2
    return scale[:, None] * light.color, vectors, np.full(n, 1.0 - 1e-4)


def _point_keys(points) -> np.ndarray:
    """(N,) uint64 random streams from the points' float64 bits: the streams of shading
    points whose caller passes no ``keys`` (the same point always gets the same one,
    however the rays are sliced)."""
    bits = np.ascontiguousarray(points, np.float64).reshape(-1, 3).view(np.uint64)
    return sampling.mix(sampling.mix(sampling.mix(bits[:, 0]) ^ bits[:, 1]) ^ bits[:, 2])


def _cone_directions(axis, one_minus_cos, u1, u2):
    """Unit directions (N,3) uniform in solid angle within cones about unit ``axis``
    (N,3) of half-angle with 1 - cos = ``one_minus_cos`` (N,); also their cosines."""
    cos_t = 1.0 - u1 * one_minus_cos
    sin_t = np.sqrt(np.maximum(1.0 - cos_t * cos_t, 0.0))
    phi = 2.0 * np.pi * u2
    tx, ty = basis(axis)
    d = ((sin_t * np.cos(phi))[:, None] * tx + (sin_t * np.sin(phi))[:, None] * ty
         + cos_t[:, None] * axis)
    return d, cos_t


def light_sample(light: Light, points, origins, normals, u1, u2):
    """One sample of a light with a size (``light.sampled``) per shading point, from the
    uniform numbers ``u1``, ``u2`` (N,). Returns ``(irradiance, vectors, tmax)``: the
    unbiased one-sample estimate (N,3) of the unoccluded irradiance and the straight
    shadow segment ``origins + t * vectors``, ``0 <= t <= tmax``, to the sampled point.

    * POINT/SPOT of radius r: a sphere of uniform radiance L = I / (pi r^2) times
      d^2 / (d^2 + r^2) (Cycles' normalisation), I = P / (4 pi) (times the spot's cone
      mask, taken along each sampled direction, as Cycles), sampled uniformly in the cone it
      subtends (solid angle Omega); estimate L cos(theta) Omega. Seen from outside it
      gives I cos / (d^2 + r^2), as Cycles.
    * SUN of angular diameter 2 alpha: radiance L = S / (pi sin^2 alpha) in the cone,
      sampled uniformly; a surface facing the sun receives exactly S.
    * AREA: uniform in area over the square / rectangle / disk / ellipse, radiance
      L = P / (pi A) from its front side; estimate L cos cos' A / d^2. With a Spread
      below 180 deg: :func:`_area_spread_sample`.
    """
    n = len(points)
    if light.kind == "SUN":
        half = light.angle / 2
        omc = np.full(n, 2.0 * np.sin(half / 2) ** 2)           # 1 - cos(alpha), exact
        w, _ = _cone_directions(np.broadcast_to(-light.direction, (n, 3)), omc, u1, u2)
        radiance = light.power / (np.pi * np.sin(half) ** 2)
        cos = np.maximum(np.einsum("ij,ij->i", normals, w), 0.0)
        scale = radiance * cos * 2.0 * np.pi * omc
        return scale[:, None] * light.color, w, np.full(n, np.inf)
    if light.kind == "AREA" and light.has_spread:
        return _area_spread_sample(light, points, origins, normals, u1, u2)
    if light.kind == "AREA":
        x_axis = light.axis
        y_axis = np.cross(-light.direction, x_axis)            # local Y = Z x X, Z = -dir
        if light.shape in ("DISK", "ELLIPSE"):
            r = np.sqrt(u1)
            a = r * np.cos(2 * np.pi * u2) * light.size / 2
            b = r * np.sin(2 * np.pi * u2) * light.extent_y / 2
        else:
            a = (u1 - 0.5) * light.size
            b = (u2 - 0.5) * light.extent_y
        target, dist2, cos, facing = _area_point(light, a, b, x_axis, y_axis, points,
                                                 normals)
        scale = light.power / np.pi * cos * facing / dist2     # L A cos cos' / d^2
        return scale[:, None] * light.color, target - origins, np.full(n, 1.0 - 1e-4)
    r = light.radius
    to_centre = light.position - points
    d = np.sqrt(np.einsum("ij,ij->i", to_centre, to_centre))
    axis = to_centre / np.where(d > 0, d, 1.0)[:, None]
    axis[~(d > 0)] = (0.0, 0.0, 1.0)
    outside = d > r
    sin2 = np.where(outside, (r / np.where(outside, d, 1.0)) ** 2, 1.0)
    omc = sin2 / (1.0 + np.sqrt(np.maximum(1.0 - sin2, 0.0)))  # 1 - cos(alpha), exact
    w, cos_t = _cone_directions(axis, omc, u1, u2)
    # distance to the sphere along w: the near crossing from outside, the far from inside
    root = np.sqrt(np.maximum(r * r - d * d * (1.0 - cos_t * cos_t), 0.0))
    t = d * cos_t + np.where(outside, -root, root)
    intensity = np.full(n, light.power / (4 * np.pi))
    if light.kind == "SPOT":
        intensity = intensity * spot_mask(light, w)
    cos = np.maximum(np.einsum("ij,ij->i", normals, w), 0.0)
    # Cycles (4.x, 5.0) keeps a sphere light as bright as the disk of radius r facing
    # the shading point that it replaced: d^2 / (d^2 + r^2) of the uniform sphere
    # (measured: tests/test_cycles.py, within 0.3 % for r/d from 0.25 to 0.75)
    scale = (intensity / (np.pi * r * r) * cos * 2.0 * np.pi * omc
             * (d * d / (d * d + r * r)))
    return (scale[:, None] * light.color, points + t[:, None] * w - origins,
            np.full(n, 1.0 - 1e-4))


def lamps_seen(lights, origins, directions, tmax) -> np.ndarray:
    """(M,3) radiance of the lamps with a size that straight rays from ``origins`` along
    unit ``directions`` meet before ``tmax`` (M,: the distance to what they hit, inf
    when they escape): what a perfect mirror or smooth glass shows of them, which no
    light sample can give a delta lobe. The radiance is the one the light's own sampling
    (:func:`light_sample`) integrates, so both see the same lamp:
    an area light P / (pi A) from its front (times its Spread factor), a sphere light
    I / (pi r^2) d^2 / (d^2 + r^2) (d: the ray's origin to its centre; times a spot's
    cone along the ray), a sun of angle 2a S / (pi sin^2 a) within a of its direction
    (escaped rays only). Lamps of size 0 are deltas: nothing. Only the nearest lamp
    along a ray counts."""
    o = np.asarray(origins, float).reshape(-1, 3)
    d = np.asarray(directions, float).reshape(-1, 3)
    d = d / np.linalg.norm(d, axis=1, keepdims=True)
    near = np.asarray(tmax, float).reshape(-1).copy()
    out = np.zeros((len(o), 3))
    for light in lights:
        if not light.sampled:
            continue
        if light.kind == "SUN":
            continue                      # at infinity: after every finite lamp
        if light.kind == "AREA":
            t, value = _area_light_hit(light, o, d)
        else:
            t, value = _sphere_light_hit(light, o, d)
        hit = (t > 0) & (t < near) & (value > 0)
        near[hit] = t[hit]
        out[hit] = value[hit, None] * light.color
    for light in lights:
        if light.kind != "SUN" or not light.sampled:
            continue
        half = light.angle / 2
        inside = (~np.isfinite(near)) & (d @ -light.direction >= np.cos(half))
        out[inside] += light.power / (np.pi * np.sin(half) ** 2) * light.color
    return out


def _area_light_hit(light, o, d):
    """(t, radiance) of rays meeting an area light's front, 0 elsewhere."""
    facing = -(d @ light.direction)           # > 0: the ray meets the emitting side
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((light.position - o) @ light.direction) / (d @ light.direction)
    p = o + np.where(np.isfinite(t), t, 0.0)[:, None] * d - light.position
    x_axis = light.axis
    y_axis = np.cross(-light.direction, x_axis)
    a, b = p @ x_axis / (light.size / 2), p @ y_axis / (light.extent_y / 2)
    inside = (a * a + b * b <= 1.0 if light.shape in ("DISK", "ELLIPSE")
              else (np.abs(a) <= 1.0) & (np.abs(b) <= 1.0))
    value = light.power / (np.pi * light.area) * np.ones(len(o))
    if light.has_spread:
        value = value * spread_attenuation(facing, light.spread)
    ok = inside & (facing > 0) & np.isfinite(t)
    return np.where(ok, t, -1.0), np.where(ok, value, 0.0)


def _sphere_light_hit(light, o, d):
    """(t, radiance) of rays from outside meeting a sphere light, 0 elsewhere."""
    r = light.radius
    c = light.position - o
    dist2 = np.einsum("ij,ij->i", c, c)
    along = np.einsum("ij,ij->i", c, d)
    disc = along * along - (dist2 - r * r)
    outside = dist2 > r * r
    ok = outside & (disc >= 0) & (along > 0)
    t = along - np.sqrt(np.maximum(disc, 0.0))
    value = (light.power / (4 * np.pi)) / (np.pi * r * r) * dist2 / (dist2 + r * r)
    if light.kind == "SPOT":
        value = value * spot_mask(light, d)
    return np.where(ok, t, -1.0), np.where(ok, value, 0.0)


# ------------------------------------------------------------- area light Spread

#: Cycles' cos(0.05 deg): a Spread of 0 emits only this close to the light's normal
SPREAD_ZERO_COS = 0.9999997


def spread_normalisation(spread: float) -> float:
    """Cycles' ``normalize_spread`` (scene/light.cpp) for a Spread (radians, < pi):
    1 / (tan h - h), h = spread / 2 (3 / h^3, its Taylor form, for h <= 0.05), which makes
    the cosine-weighted integral of :func:`spread_attenuation` over the hemisphere pi:
    the light's power does not change with its Spread."""
    half = 0.5 * max(float(spread), 0.0)
    if half <= 0.0:
        return np.inf
    return 1.0 / (np.tan(half) - half) if half > 0.05 else 3.0 / half ** 3


def spread_attenuation(cos_a, spread: float) -> np.ndarray:
    """(N,) Cycles' area-light Spread factor (kernel/light/area.h, a soft-box grid) for
    the cosines ``cos_a`` between the light's normal and the directions it emits in:
    max((tan(spread/2) - tan a) * :func:`spread_normalisation`, 0); a Spread of 0 gives
    pi within 0.05 deg of the normal and 0 elsewhere; pi (180 deg) gives 1."""
    cos_a = np.asarray(cos_a, np.float64)
    if spread >= np.pi:
        return np.ones_like(cos_a)
    half = 0.5 * max(float(spread), 0.0)
    if half <= 0.0:
        return np.where(cos_a > SPREAD_ZERO_COS, np.pi, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        tan_a = np.sqrt(np.maximum(1.0 - cos_a * cos_a, 0.0)) / cos_a
    att = (np.tan(half) - tan_a) * spread_normalisation(spread)
    return np.where((cos_a > 0) & (att > 0), att, 0.0)


def _area_point(light: Light, a, b, x_axis, y_axis, points, normals):
    """The sampled point ``(a, b)`` in an area light's plane (its local X, Y) seen from
    the shading points: ``(target, d^2, cos at the surface, cos at the light)``."""
    target = light.position + a[:, None] * x_axis + b[:, None] * y_axis
    vectors = target - points
    dist2 = np.maximum(np.einsum("ij,ij->i", vectors, vectors), 1e-300)
    w = vectors / np.sqrt(dist2)[:, None]
    cos = np.maximum(np.einsum("ij,ij->i", normals, w), 0.0)
    facing = np.maximum(-(w @ light.direction), 0.0)
    return target, dist2, cos, facing


def _area_spread_sample(light: Light, points, origins, normals, u1, u2):
    """:func:`light_sample` of an area light with a Spread below 180 deg. Only the part
    of the light within ``d tan(spread/2)`` of the point's foot on the light's plane
    (``d`` its distance from the plane) reaches the point, so, as Cycles does, the
    sample is drawn uniformly in the rectangle that covers that disk clipped to the
    light (an ellipse's points outside it weigh 0): estimate L att cos cos' |R| / d^2.
    A Spread of 0 is Cycles' collimated limit: irradiance L pi cos below the light,
    from its point straight above, 0 elsewhere."""
    n = len(points)
    x_axis = light.axis
    y_axis = np.cross(-light.direction, x_axis)
    rel = points - light.position
    height = rel @ light.direction                     # > 0 in front of the light
    foot_u = rel @ x_axis
    foot_v = rel @ y_axis
    half_u, half_v = light.size / 2, light.extent_y / 2
    ellipse = light.shape in ("DISK", "ELLIPSE")
    radiance = light.power / (np.pi * light.area)
    tmax = np.full(n, 1.0 - 1e-4)
    if light.spread <= 0.0:
        inside = ((foot_u / half_u) ** 2 + (foot_v / half_v) ** 2 <= 1.0 if ellipse
                  else (np.abs(foot_u) <= half_u) & (np.abs(foot_v) <= half_v))
        target = light.position + foot_u[:, None] * x_axis + foot_v[:, None] * y_axis
        cos = np.maximum(normals @ -light.direction, 0.0)
        scale = np.where(inside & (height > 0), radiance * np.pi * cos, 0.0)
        return scale[:, None] * light.color, target - origins, tmax
    reach = np.maximum(height, 0.0) * np.tan(light.spread / 2)
    lo_u = np.maximum(foot_u - reach, -half_u)
    hi_u = np.minimum(foot_u + reach, half_u)
    lo_v = np.maximum(foot_v - reach, -half_v)
    hi_v = np.minimum(foot_v + reach, half_v)
    rect = np.maximum(hi_u - lo_u, 0.0) * np.maximum(hi_v - lo_v, 0.0)
    a = lo_u + u1 * (hi_u - lo_u)
    b = lo_v + u2 * (hi_v - lo_v)
    target, dist2, cos, facing = _area_point(light, a, b, x_axis, y_axis, points, normals)
    scale = (radiance * rect * cos * facing * spread_attenuation(facing, light.spread)
             / dist2)
    if ellipse:
        scale = np.where((a / half_u) ** 2 + (b / half_v) ** 2 <= 1.0, scale, 0.0)
    scale = np.where((height > 0) & (rect > 0), scale, 0.0)
    return scale[:, None] * light.color, target - origins, tmax


# ------------------------------------------------------------- normal maps and alpha

def _hit_uv(scene: ShadingScene, primitive, u, v):
    """(N,) texture u, v at hits: the corner UVs interpolated (zeros without UVs)."""
    if scene.triangle_uv is None:
        return np.zeros(len(primitive)), np.zeros(len(primitive))
    corners = scene.triangle_uv[primitive].astype(np.float64)        # (n,3,2)
    bu, bv = np.asarray(u, float)[:, None], np.asarray(v, float)[:, None]
    uv = (1 - bu - bv) * corners[:, 0] + bu * corners[:, 1] + bv * corners[:, 2]
    return uv[:, 0], uv[:, 1]


def hit_alpha(scene: ShadingScene, hit) -> np.ndarray:
    """(N,) alpha of the surfaces at hits: the material's ``alpha`` times its alpha
    texture's channel 3 at the hit UV, in [0, 1] (1 for every opaque material)."""
    primitive = np.asarray(hit.primitive, np.int64)
    alpha = np.ones(len(primitive))
    if not len(primitive):
        return alpha
    mat_index = material_index(scene, primitive)
    for k, mat in enumerate(scene.materials):
        if not mat.see_through:
            continue
        sel = np.nonzero(mat_index == k)[0]
        if not len(sel):
            continue
        alpha[sel] = mat.alpha
        if mat.alpha_texture is not None:
            tu, tv = _hit_uv(scene, primitive[sel], np.asarray(hit.u)[sel],
                             np.asarray(hit.v)[sel])
            alpha[sel] *= sample_texture(mat.alpha_texture, tu, tv,
                                         mat.alpha_interpolation,
                                         extension=mat.alpha_extension)[:, 3]
    return np.clip(np.nan_to_num(alpha, nan=1.0), 0.0, 1.0)


def _normal_mapped(scene: ShadingScene, hit, primitive, directions, normals) -> np.ndarray:
    """The shading normals (N,3) with the materials' normal maps applied (Blender's
    Normal Map node, as Cycles evaluates it); ``normals`` itself when no material has
    one.

    Tangent space: the map's colour c gives (x, y, z) = 2c - 1; Strength s scales
    x, y by s and moves z to 1 - clamp(s, 0, 1) (1 - z), and the normal is
    normalize(x T + y B + z N) with the interpolated (unnormalised) corner tangent T,
    outward normal N (the face's on flat meshes) and B = sign N x T, turned to the side
    the ray arrives from. Object / world space: 2c - 1 (the BLENDER_ spaces negate y
    and z), through the instance's normal matrix for object space, normalised, turned
    likewise, and blended as normalize(n + s (n' - n)). A zero or non-finite result
    (or no tangent / matrix there) keeps the unmapped normal."""
    if not any(m.normal_map is not None for m in scene.materials) or not len(primitive):
        return normals
    out = normals.copy()
    mat_index = material_index(scene, primitive)
    u = np.asarray(hit.u, np.float64)
    v = np.asarray(hit.v, np.float64)
    raw = np.asarray(hit.normal, np.float64)
    tn = scene.triangle_normals
    if tn is not None and tn.ndim == 2:
        raw = tn[primitive].astype(np.float64)
    side = np.where(np.einsum("ij,ij->i", raw, directions) > 0, -1.0, 1.0)
    for k, mat in enumerate(scene.materials):
        if mat.normal_map is None:
            continue
        sel = np.nonzero(mat_index == k)[0]
        if not len(sel):
            continue
        prim = primitive[sel]
        bu, bv = u[sel, None], v[sel, None]
        tu, tv = _hit_uv(scene, prim, u[sel], v[sel])
        c = 2.0 * (sample_texture(mat.normal_map, tu, tv, mat.normal_map_interpolation,
                                  extension=mat.normal_map_extension)[:, :3] - 0.5)
        s = mat.normal_map_strength
        if mat.normal_map_space == "TANGENT":
            if scene.triangle_tangents is None:
                continue                     # Cycles: no tangents, the normal unmapped
            tc = scene.triangle_tangents[prim].astype(np.float64)
            t = (1 - bu - bv) * tc[:, 0] + bu * tc[:, 1] + bv * tc[:, 2]
            sc = scene.triangle_tangent_sign[prim].astype(np.float64)
            sign = (1 - bu - bv)[:, 0] * sc[:, 0] + bu[:, 0] * sc[:, 1] + bv[:, 0] * sc[:, 2]
            if tn is not None and tn.ndim == 3:
                nc = tn[prim].astype(np.float64)
                n = (1 - bu - bv) * nc[:, 0] + bu * nc[:, 1] + bv * nc[:, 2]
            else:
                n = _normalise(raw[sel])
            x = c[:, 0] * s
            y = c[:, 1] * s
            z = 1.0 + (c[:, 2] - 1.0) * min(max(s, 0.0), 1.0)
            b = sign[:, None] * np.cross(n, t)
            mapped = _normalise(x[:, None] * t + y[:, None] * b + z[:, None] * n)
            mapped *= side[sel, None]
            mapped[~np.any(t != 0, axis=1)] = 0.0      # no tangent there: left unmapped
        else:
            if mat.normal_map_space.startswith("BLENDER_"):
                c[:, 1:] *= -1.0
            if mat.normal_map_space.endswith("OBJECT"):
                geometry = np.asarray(hit.geometry, np.int64)[sel]
                mats = scene.object_normal_matrices
                known = ((geometry >= 0) & (geometry < len(mats)) if mats is not None
                         else np.zeros(len(sel), bool))
                if mats is not None and np.any(known):
                    c[known] = np.einsum("nij,nj->ni", mats[geometry[known]], c[known])
            else:
                known = np.ones(len(sel), bool)
            mapped = _normalise(c) * side[sel, None]
            if s != 1.0:
                mapped = _normalise(normals[sel] + (mapped - normals[sel]) * s)
            mapped[~known] = 0.0                 # no matrix there: left unmapped
        good = np.all(np.isfinite(mapped), axis=1) & np.any(mapped != 0, axis=1)
        out[sel[good]] = mapped[good]
    return out


def shadow_transmittance(scene: ShadingScene, intersect: Callable, origins, vectors,
                         tmax, max_bounces: int = TRANSPARENT_MAX_BOUNCES) -> np.ndarray:
    """(N,) fraction of light that crosses the straight segments ``origins + t *
    vectors`` (0 <= t <= ``tmax``): Cycles' transparent shadows. Each surface on the
    way multiplies it by 1 - alpha (0 for an opaque one); the segment is intersected
    again past every see-through surface, up to ``max_bounces`` of them (beyond that
    it counts as blocked, as in Cycles)."""
    origins = np.asarray(origins, np.float64).reshape(-1, 3)
    vectors = np.asarray(vectors, np.float64).reshape(-1, 3)
    tmax = np.asarray(tmax, np.float64).reshape(-1)
    ends = origins + np.where(np.isfinite(tmax), 1.0, 0.0)[:, None] * vectors
    transmit = np.ones(len(origins))
    rows = np.arange(len(origins))
    o, vec, tm = origins, vectors, tmax
    for crossing in range(max_bounces + 1):
        hits = intersect(o, vec, tm)
        hit = np.asarray(hits.geometry) >= 0
        if not np.any(hit):
            break
        idx = np.nonzero(hit)[0]
        h = hits.take(idx)
        prim = np.asarray(h.primitive, np.int64)
        known = (prim >= 0) & (prim < len(scene.triangle_material))
        alpha = np.ones(len(idx))
        if np.any(known):
            alpha[known] = hit_alpha(scene, h.take(known))
        if crossing == max_bounces:
            alpha[:] = 1.0
        transmit[rows[idx]] *= 1.0 - alpha
        go = (alpha < 1) & (transmit[rows[idx]] > 0)
        if not np.any(go):
            break
        idx, h = idx[go], h.take(go)
        # restart just past the surface, on the far side, towards the same end point
        p = o[idx] + np.asarray(h.t, np.float64)[:, None] * vec[idx]
        n = _normalise(np.asarray(h.normal, np.float64))
        n *= np.where(np.einsum("ij,ij->i", n, vec[idx]) > 0, 1.0, -1.0)[:, None]
        eps = SHADOW_EPSILON * (1.0 + np.max(np.abs(p), axis=1))
        o = p + eps[:, None] * n
        finite = np.isfinite(tm[idx])
        vec = np.where(finite[:, None], ends[rows[idx]] - o, vec[idx])
        tm = tm[idx]
        rows = rows[idx]
    return transmit


@dataclass
class Surface:
    """What shading found at N hit points (all (N,3) unless noted): ``diffuse`` is the
    reflected direct + ambient light of the dielectric part of the material (the
    diffuse base and, where the material has one, the specular layer over it, see
    :mod:`core.render.principled`; no emission), ``geometric``
    and ``normal`` the unit geometric and shading normals on the side the ray arrives
    from, ``material`` (N,) the index into ``ShadingScene.materials``, ``base`` (N,) the
    weight the specular layer leaves the diffuse base (None: no layer, 1), which the
    diffuse bounce light under the layer takes too, ``smooth`` the shading normals before
    a normal map turned them (None: no map changed any), for :func:`bump_shadowing`,
    ``coat`` the specular layer itself (:class:`core.render.principled.Layer`), whose
    reflection :mod:`core.render.secondary` traces when asked to."""

    diffuse: np.ndarray
    emission: np.ndarray
    albedo: np.ndarray
    geometric: np.ndarray
    normal: np.ndarray
    material: np.ndarray
    base: Optional[np.ndarray] = None
    smooth: Optional[np.ndarray] = None
    coat: object = None           # the specular layer (core.render.principled.Layer), or None
    #: (N,3) the lamps' highlights on the rough metallic and glass reflection lobes,
    #: already weighted by m and (1 - m) t (core.render.glossy), or None: none
    glossy: Optional[np.ndarray] = None


def material_index(scene: ShadingScene, primitive) -> np.ndarray:
    """(N,) index into ``scene.materials`` of each hit triangle."""
    return np.clip(scene.triangle_material[np.asarray(primitive, np.int64)], 0,
                   len(scene.materials) - 1)


def bump_shadowing(smooth, mapped, towards, diffuse: bool = True) -> np.ndarray:
    """(N,) Cycles' bump shadowing term (``bump_shadowing_term`` of
    ``kernel/closure/bsdf.h``, Blender 4.x-5.0) for light arriving from unit-or-not
    ``towards`` at points whose shading normal a normal map turned from ``smooth`` to
    ``mapped``: 0 where the light and the mapped normal lie on opposite sides of the
    smooth surface (no light through the back of opaque geometry), and for the diffuse
    base the GGX shadowing G1(alpha^2, cos_i) of a microsurface as rough as the tilt,
    alpha^2 = clamp(tan^2(d) / 8, 0, 1) (Conty Estevez et al., Ray Tracing Gems ch. 12:
    Cycles' Bump Map Correction, on by default), so bumps past the terminator do not
    light up. 1 where the map left the normal as it was."""
    smooth = np.asarray(smooth, float)
    mapped = np.asarray(mapped, float)
    wi = _normalise(np.asarray(towards, float).reshape(-1, 3))
    cos_si = np.einsum("ij,ij->i", smooth, wi)
    cos_sn = np.einsum("ij,ij->i", smooth, mapped)
    cos_ni = np.einsum("ij,ij->i", mapped, wi)
    out = np.where(cos_si * cos_sn * cos_ni < 0.0, 0.0, 1.0)
    if diffuse:
        cos_i = np.abs(cos_si)
        cos_d = np.minimum(np.abs(cos_sn), 1.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            alpha2 = np.clip(0.125 * (1.0 / cos_d ** 2 - 1.0), 0.0, 1.0)
            tan2_i = 1.0 / cos_i ** 2 - 1.0
            g1 = 2.0 / (1.0 + np.sqrt(1.0 + alpha2 * tan2_i))
        g1 = np.where(cos_i < 1e-6, 0.0, g1)
        g1 = np.where((cos_d >= 1.0) | (cos_i >= 1.0), 1.0, g1)
        out = out * g1
    same = np.all(smooth == mapped, axis=1)
    return np.where(same, 1.0, out)


def _gradient_taps(x, size, cubic: bool, extension: str):
    """[(index, weight, d weight / dx)] along one axis for texel coordinate ``x``."""
    xc = x - 0.5
    base = np.floor(xc)
    t = xc - base
    if cubic:
        offsets = (-1, 0, 1, 2)
        weights = cubic_bspline_weights(t)
        slopes = (-0.5 * t * t + t - 0.5, 1.5 * t * t - 2.0 * t,
                  -1.5 * t * t + t + 0.5, 0.5 * t * t)
    else:
        offsets, weights, slopes = (0, 1), (1 - t, t), (-np.ones_like(t), np.ones_like(t))
    base = base.astype(np.int64)
    out = []
    for off, w, dw in zip(offsets, weights, slopes):
        idx, inside = texel_index(base + off, size, extension)
        if inside is not None:
            w, dw = np.where(inside, w, 0.0), np.where(inside, dw, 0.0)
        out.append((idx, w, dw))
    return out


def texture_gradient(texture, u, v, channel: str = "LUMINANCE",
                     interpolation: str = "Linear", extension: str = "REPEAT"):
    """(dh/du, dh/dv) (N,) each of the height the texture's lookup gives at (u, v)
    (:func:`sample_texture`: the bilinear or, for "Cubic", the B-spline interpolant's own
    derivative; "Closest" is read as "Linear", its steps having no derivative), with
    the Image Texture's ``extension``, the height being ``channel`` of the texels
    (:data:`BUMP_CHANNELS`)."""
    tex = np.asarray(texture, np.float32)
    if tex.shape[2] == 3:
        tex = np.concatenate([tex, np.ones(tex.shape[:2] + (1,), np.float32)], axis=2)
    height = (tex[:, :, :3].astype(np.float64) @ _LUMINANCE if channel == "LUMINANCE"
              else tex[:, :, 3].astype(np.float64))
    h, w = height.shape
    u = np.nan_to_num(np.asarray(u, np.float64))
    v = np.nan_to_num(np.asarray(v, np.float64))
    cubic = interpolation == "Cubic"
    cols = _gradient_taps(u * w, w, cubic, extension)
    rows = _gradient_taps(v * h, h, cubic, extension)
    dx = dy = 0.0
    for j, wy, dwy in rows:
        for i, wx, dwx in cols:
            texel = height[j, i]
            dx = dx + texel * dwx * wy
            dy = dy + texel * wx * dwy
    return dx * w, dy * h


def _bumped(scene: ShadingScene, hit, primitive, normals) -> np.ndarray:
    """The shading normals (N,3) with the materials' Bump nodes applied, as Cycles'
    ``svm_node_set_bump``: with the surface's derivatives dP/du, dP/dv (from the
    triangle's corners and UVs) and the height's dh/du, dh/dv (:func:`texture_gradient`),
    R_u = dP/dv x N, R_v = N x dP/du, det = dP/du . R_u,
    n' = normalize(|det| N - Distance sign(det) (dh/du R_u + dh/dv R_v)) (Invert negates
    Distance), then normalize(Strength n' + (1 - Strength) N). Cycles takes the
    height's differences over the pixel footprint (Filter Width); this is their limit,
    the same wherever the texture is smooth over a pixel. ``normals`` itself when no
    material has a bump map."""
    if not any(m.bump_map is not None for m in scene.materials) or not len(primitive) \
            or scene.triangle_uv is None or scene.triangle_corners is None:
        return normals
    out = normals
    mat_index = material_index(scene, primitive)
    for k, mat in enumerate(scene.materials):
        if mat.bump_map is None:
            continue
        sel = np.flatnonzero(mat_index == k)
        if not len(sel):
            continue
        if out is normals:
            out = normals.copy()
        prim = primitive[sel]
        tu, tv = _hit_uv(scene, prim, np.asarray(hit.u)[sel], np.asarray(hit.v)[sel])
        dh_du, dh_dv = texture_gradient(mat.bump_map, tu, tv, mat.bump_channel,
                                        mat.bump_interpolation, mat.bump_extension)
        p = scene.triangle_corners[prim].astype(np.float64)
        t = scene.triangle_uv[prim].astype(np.float64)
        e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
        d1, d2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])
            dpdu = (d2[:, 1:2] * e1 - d1[:, 1:2] * e2) * inv[:, None]
            dpdv = (d1[:, 0:1] * e2 - d2[:, 0:1] * e1) * inv[:, None]
        n = normals[sel]
        ru = np.cross(dpdv, n)
        rv = np.cross(n, dpdu)
        det = np.einsum("ij,ij->i", dpdu, ru)
        dist = -mat.bump_distance if mat.bump_invert else mat.bump_distance
        grad = dh_du[:, None] * ru + dh_dv[:, None] * rv
        bent = _normalise(np.abs(det)[:, None] * n - dist * np.sign(det)[:, None] * grad)
        s = mat.bump_strength
        bent = _normalise(s * bent + (1.0 - s) * n)
        good = np.all(np.isfinite(bent), axis=1) & np.any(bent != 0, axis=1)
        out[sel[good]] = bent[good]
    return out


def _shadow_test(scene: ShadingScene, light: Light, e, vectors, tmax, origins, rows,
                 intersect: Callable, occluded: Optional[Callable]) -> None:
    """Zero (or, past alpha surfaces, attenuate) in place the irradiance ``e`` (M,3) of
    one light's samples whose straight shadow segments from ``origins`` (``vectors``,
    ``tmax``, as :func:`light_sample` gives them) are blocked; ``rows`` (M,) the points'
    rows for ``occluded`` (the bent shadows of :func:`surface`; None: 0 .. M-1)."""
    lit = np.any(e > 0, axis=1)
    if not np.any(lit):
        return
    idx = np.nonzero(lit)[0]
    vec = (light.position - origins[idx]
           if light.kind != "SUN" and not light.sampled else vectors[idx])
    if scene.see_through:            # alpha surfaces let 1 - alpha of the light by
        # (along the straight segment: a scene with alpha surfaces keeps straight
        # shadow rays, docs/indirect.md)
        e[idx] *= shadow_transmittance(scene, intersect, origins[idx], vec,
                                       tmax[idx])[:, None]
        return
    if occluded is not None:
        blocked = np.asarray(occluded(idx if rows is None else rows[idx], origins[idx], vec,
                                      tmax[idx]), bool)
    else:
        blocked = np.asarray(intersect(origins[idx], vec, tmax[idx]).geometry) >= 0
    e[idx[blocked]] = 0.0


#: random-stream dimensions of the ambient world's occlusion ray (Indirect Light off)
AO_DIMENSIONS = (1010, 1011)


def _world_visibility(scene: ShadingScene, stream, normals, geometric, origins, rows,
                      intersect: Callable) -> np.ndarray:
    """(M,) one-sample estimate, at the points ``rows``, of the fraction of the
    cosine-weighted hemisphere about the shading normal from which the world is seen
    (ambient occlusion, issue 21): one ray per point, drawn cosine-weighted from
    ``stream`` (:data:`AO_DIMENSIONS`; the points' own, from their coordinates, so it
    is the same whichever path reached the point), 1 where the straight ray leaves the
    scene (alpha surfaces let 1 - alpha through), 0 where it is blocked or goes below
    the geometric surface (as a bounce ray would). Times the world's mean radiance this
    is Cycles' world light at 0 bounces for a uniform world in flat space. The ray is
    straight in a bent field too: this is the fast path (Indirect Light off), and
    tracing it costs what a bounce does (2.5x the paper mirage); the bent, directional
    world light is Indirect Light's (docs/indirect.md)."""
    from .indirect import cosine_directions
    seen = np.zeros(len(rows))
    d = cosine_directions(normals[rows], sampling.uniform(stream[rows], AO_DIMENSIONS[0]),
                          sampling.uniform(stream[rows], AO_DIMENSIONS[1]))
    up = np.flatnonzero(np.einsum("ij,ij->i", d, geometric[rows]) > 0)
    if not len(up):
        return seen
    o, d, tmax = origins[rows[up]], d[up], np.full(len(up), np.inf)
    if scene.see_through:
        seen[up] = shadow_transmittance(scene, intersect, o, d, tmax)
    else:
        seen[up] = np.asarray(intersect(o, d, tmax).geometry) < 0
    return seen


def surface(points, directions, hit, scene: ShadingScene,
            intersect: Optional[Callable] = None, shadows: bool = True,
            keys=None, ambient: bool = True, occluded: Optional[Callable] = None,
            coat_world: bool = True) -> Surface:
    """The diffuse layer at hit points: direct light + ambient, plus emission, albedo and
    normals (what :mod:`core.render.secondary` mixes with the specular layers).

    Lights with a size (:attr:`Light.sampled`) are sampled once per point from the
    point's random stream ``keys`` (N,) uint64 (the camera ray's, so the pixel samples
    average the penumbra; default: from the points' coordinates), dimensions
    ``2 + 2 k`` and ``3 + 2 k`` for the k-th light (0 and 1 are the rough surfaces').
    ``ambient`` False leaves out the unoccluded world term (diffuse bounces see the
    world instead, ``core.render.indirect``); ``occluded(rows, origins, vectors, tmax)`` ->
    blocked replaces the straight shadow test (``core.render.indirect.BentShadows``).
    ``coat_world`` False (or False at the rows of an (N,) mask) leaves out the world's
    mean radiance in the specular layer (its reflection is traced instead:
    ``SecondaryRays(coat_reflections=True)``)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    directions = _normalise(np.asarray(directions, dtype=np.float64).reshape(-1, 3))
    primitive = np.asarray(hit.primitive, dtype=np.int64)
    u = np.asarray(hit.u, dtype=np.float64)
    v = np.asarray(hit.v, dtype=np.float64)
    albedo, emission = _albedo(scene, primitive, u, v)
    geometric, smooth = surface_normals(scene, hit, primitive, directions)
    normals = _bumped(scene, hit, primitive,
                      _normal_mapped(scene, hit, primitive, directions, smooth))
    bumped = None if normals is smooth else np.flatnonzero(np.any(normals != smooth, axis=1))
    if bumped is not None and not len(bumped):
        bumped = None
    eps = SHADOW_EPSILON * (1.0 + np.max(np.abs(points), axis=1))
    origins = points + eps[:, None] * geometric
    irradiance = np.zeros((len(points), 3))
    coat = gloss = None
    if len(primitive):
        from .glossy import lobes
        from .principled import layer
        mat_index = material_index(scene, primitive)
        coat = layer(scene, mat_index, directions, normals)
        gloss = lobes(scene, mat_index, directions, normals, geometric, albedo,
                      lambda rows: outward_normals(scene, hit.take(rows)))
    stream = None
    for k, light in enumerate(scene.lights):
        if light.sampled:
            if stream is None:
                stream = (_point_keys(points) if keys is None
                          else np.asarray(keys, np.uint64).reshape(-1))
            e, vectors, tmax = light_sample(light, points, origins, normals,
                                            sampling.uniform(stream, 2 + 2 * k),
                                            sampling.uniform(stream, 3 + 2 * k))
        else:
            e, vectors, tmax = _light_irradiance(light, points, normals)
        if shadows and light.cast_shadow and intersect is not None:
            _shadow_test(scene, light, e, vectors, tmax, origins, None, intersect, occluded)
        if gloss is not None and gloss.through is not None:     # glass: from the far side
            r = gloss.through
            far = points[r] - eps[r, None] * geometric[r]
            if light.sampled:
                e2, vec2, tmax2 = light_sample(light, points[r], far, -normals[r],
                                               sampling.uniform(stream[r], 2 + 2 * k),
                                               sampling.uniform(stream[r], 3 + 2 * k))
            else:
                e2, vec2, tmax2 = _light_irradiance(light, points[r], -normals[r])
            if shadows and light.cast_shadow and intersect is not None:
                _shadow_test(scene, light, e2, vec2, tmax2, far, r, intersect, occluded)
            gloss.add_transmission(vec2, e2)
        if bumped is not None:       # Cycles' bump shadowing (the base) and validity (layer)
            e_coat = e.copy()
            towards = vectors[bumped]
            e[bumped] *= bump_shadowing(smooth[bumped], normals[bumped], towards)[:, None]
            e_coat[bumped] *= bump_shadowing(smooth[bumped], normals[bumped], towards,
                                             diffuse=False)[:, None]
        else:
            e_coat = e
        irradiance += e
        if coat is not None:
            coat.add(vectors, e_coat)                 # vectors: towards the light
        if gloss is not None:
            gloss.add(vectors, e_coat)                # metal and glass: core.render.glossy
    direct = albedo / np.pi * irradiance
    world_mean = scene.world.mean_radiance()
    if ambient:
        seen = np.ones(len(points))
        if shadows and intersect is not None and np.any(world_mean != 0) and len(points):
            # the world is seen only where nothing blocks it: one occlusion ray per point
            # of a diffuse base (metal and glass have none to light)
            mats = scene.materials
            dw = np.array([(1 - m.metallic) * (1 - m.transmission) for m in mats])
            want = np.flatnonzero((dw[material_index(scene, primitive)] > 0)
                                  & np.any(albedo != 0, axis=1))
            if len(want):      # the point's own stream: what else the ray did is moot
                seen[want] = _world_visibility(scene, _point_keys(points), normals,
                                               geometric, origins, want, intersect)
        direct = direct + albedo * world_mean * seen[:, None]
    base = None
    if coat is not None:       # the specular layer over the diffuse base (core.render.principled)
        if isinstance(coat_world, (bool, np.bool_)):
            coat_mean = world_mean if coat_world else 0.0
        else:
            coat_mean = np.asarray(coat_world, bool)[:, None] * world_mean
        direct = coat.over(direct, coat_mean)
        base = coat.base
    return Surface(direct, emission, albedo, geometric, normals,
                   material_index(scene, primitive) if len(primitive) else
                   np.zeros(0, np.int64), base, None if bumped is None else smooth, coat,
                   None if gloss is None else gloss.full())


def shade_hits(points, directions, hit, scene: ShadingScene,
               intersect: Optional[Callable] = None, shadows: bool = True,
               keys=None) -> np.ndarray:
    """(N,3) outgoing radiance of hit points: direct light + ambient + emission
    (``keys``: see :func:`surface`)."""
    s = surface(points, directions, hit, scene, intersect, shadows, keys)
    return s.diffuse + s.emission


#: the wavelengths (nm) the R, G, B channels stand for when light is frequency-shifted
CHANNEL_NM = (610.0, 550.0, 465.0)


def shift_colour(rgb, g) -> np.ndarray:
    """Linear RGB radiance seen through a frequency shift ``g`` = nu_obs / nu_emit per row.

    The three channels are read as samples of the specific intensity I_nu at the
    frequencies of :data:`CHANNEL_NM`, interpolated linearly in log(nu) between them and
    held flat beyond; I_nu / nu^3 is invariant along a ray, so the observer sees
    I_obs(nu) = g^3 I_emit(nu / g) (Doppler/gravitational: blueshift moves red light into
    green and blue, and brightens; g = 1 is the identity). g = 0 (light that never
    reaches the camera: a ray into a hole) gives black."""
    rgb = np.asarray(rgb, float)
    g = np.asarray(g, float).reshape(-1)
    log_nu = -np.log(np.asarray(CHANNEL_NM))          # increasing: R, G, B
    with np.errstate(divide="ignore"):                # log 0 = -inf: clipped, then g^3 = 0
        x = log_nu[None, :] - np.log(g)[:, None]      # emitted frequency of each channel
    out = np.empty_like(rgb)
    for c in range(3):
        xc = np.clip(x[:, c], log_nu[0], log_nu[2])
        lower = np.where(xc <= log_nu[1], 0, 1)
        x0, x1 = log_nu[lower], log_nu[lower + 1]
        w = (xc - x0) / (x1 - x0)
        rows = np.arange(len(rgb))
        out[:, c] = (1 - w) * rgb[rows, lower] + w * rgb[rows, lower + 1]
    return out * (g ** 3)[:, None]


def shade(result, scene: ShadingScene, intersect: Optional[Callable] = None,
          shadows: bool = True, secondary=None, keys=None,
          film_transparent: bool = False, origins=None, directions=None) -> np.ndarray:
    """Linear RGBA (N,4) float32 for a TraceResult; alpha is 1 unless
    ``film_transparent`` (Blender's Film > Transparent): then the world a ray sees,
    directly or straight through alpha surfaces, is left out and alpha is 1 minus that
    fraction (premultiplied colours, as Blender's Combined pass).

    ``intersect`` (the scene's intersector, see core.paths.intersect) is used for the
    shadow rays; pass None or ``shadows=False`` to skip them. ``secondary``: a
    :class:`core.render.secondary.SecondaryRays` that traces the reflected and refracted rays
    of metallic and transmissive materials (None: every surface is diffuse, as when no
    material is metallic or transmissive); ``keys`` (N,) uint64 seed its random numbers
    per ray (default: the ray's index; see ``SecondaryRays.keys``). ``origins``,
    ``directions``: the camera rays' starts, needed when ``scene.relativity`` has
    emitter geometries to shift (the camera generation's shift of the sky and surfaces
    is the caller's, ``Relativity.camera_shift``).
    """
    film = (np.zeros(len(np.asarray(result.status).reshape(-1)))
            if film_transparent or scene.holdout else None)
    rgb = radiance(result, scene, intersect, shadows, secondary,
                   PathState(keys=keys, origins=origins, directions=directions), film=film,
                   world_transparent=bool(film_transparent))
    out = np.ones((len(rgb), 4), dtype=np.float32)
    out[:, :3] = rgb
    if film is not None:
        out[:, 3] = 1.0 - film
    return out


def radiance(result, scene: ShadingScene, intersect: Optional[Callable] = None,
             shadows: bool = True, secondary=None, path: Optional[PathState] = None,
             film=None, world_transparent: bool = True) -> np.ndarray:
    """(N,3) float64 radiance arriving along each traced ray (what :func:`shade` shows).
    ``path``: a :class:`core.render.records.PathState`, where these rays stand on their
    paths (default: camera rays); its ``depth`` counts the reflections and refractions
    before this ray, ``throughput`` (N,) the weight they left it, see
    :mod:`core.render.secondary`. Alpha surfaces are seen
    through with ``secondary`` (:meth:`core.render.secondary.SecondaryRays.see_through`;
    without it every surface is opaque); ``layer`` counts the ones this ray already
    passed. ``film`` (N,) float64, when given, receives the fraction of each ray that is
    transparent in the image: what reaches a holdout surface (``scene.triangle_holdout``)
    or, with ``world_transparent`` (Film Transparent), the world, straight through alpha
    surfaces only; that light is left out. (Holdouts seen by reflections and bounces
    shade as their material, as in Cycles: only camera rays and their continuations
    through alpha surfaces carry a film.)

    With ``scene.relativity`` (a :class:`core.render.relativity.Relativity`) every generation
    draws the rays that end on an emitter geometry (the accretion disk) as that
    emitter's light, seen by the ray's observer, and every ray but the camera's own
    (``depth`` or ``layer`` > 0) has its sky and surfaces shifted by g relative to the
    observer at rest at the ray's start (``origins``, ``directions`` (N,3);
    ``observer_geometry`` (N,) the geometry each ray left, whose motion boosts that
    observer; a ray going on through an alpha surface starts from that surface, and the
    g's of observers at rest chain). Without it: as before, bit for bit.

    ``diffuse_depth`` (N,) the diffuse bounces before this ray and ``distance`` (N,) the
    path length from the camera to its origin (:mod:`core.render.indirect`)."""
    path = PathState() if path is None else path
    keys, depth, throughput = path.keys, path.depth, path.throughput
    status = np.asarray(result.status).reshape(-1)
    n = len(status)
    rgb = np.zeros((n, 3))
    direction = np.asarray(result.direction, dtype=np.float64).reshape(-1, 3)
    rel = getattr(scene, "relativity", None)
    on_emitter = rel.emitter_mask(result) if rel is not None else None

    hit_rows = np.nonzero(status == HIT)[0]
    if on_emitter is not None and on_emitter.any():
        hit_rows = np.nonzero((status == HIT) & ~on_emitter)[0]
    if film is not None and scene.holdout and len(hit_rows):
        held = scene.triangle_holdout[np.asarray(result.hit.primitive, np.int64)[hit_rows]]
        if held.any():                   # a hole in the image: colour 0, alpha 0
            film[hit_rows[held]] = 1.0
            hit_rows = hit_rows[~held]
    see = None
    if len(hit_rows) and secondary is not None and scene.see_through:
        see = (hit_rows, hit_alpha(scene, result.hit.take(hit_rows)))
        hit_rows = hit_rows[see[1] > 0]       # fully transparent: nothing to shade there
    if len(hit_rows):
        hits = result.hit.take(hit_rows)
        position = np.asarray(result.position, dtype=np.float64).reshape(-1, 3)[hit_rows]
        if secondary is not None and (scene.specular or getattr(secondary, "active", False)
                                      or getattr(secondary, "traces_coat",
                                                 lambda _s: False)(scene)):
            ray_keys = secondary.keys(n) if keys is None else np.asarray(keys, np.uint64)
            extra = {}
            if getattr(secondary, "active", False):
                travelled = np.asarray(result.path_length, float).reshape(-1)[hit_rows]
                if path.distance is not None:
                    travelled = travelled + np.asarray(path.distance, float)[hit_rows]
                extra = {"distance": travelled, "diffuse_depth":
                         None if path.diffuse_depth is None else
                         np.asarray(path.diffuse_depth, np.int64)[hit_rows]}
            rgb[hit_rows] = secondary.surface(
                position, direction[hit_rows], hits, scene, intersect, shadows,
                ray_keys[hit_rows], depth,
                None if throughput is None else np.asarray(throughput, float)[hit_rows],
                **extra)
        else:
            rgb[hit_rows] = shade_hits(position, direction[hit_rows], hits, scene,
                                       intersect, shadows,
                                       None if keys is None
                                       else np.asarray(keys, np.uint64)[hit_rows])
    if see is not None:
        secondary.see_through(rgb, see[0], see[1], result, scene, intersect, shadows,
                              path, film, world_transparent)

    sky_rows = np.nonzero((status != HIT) & (status != CAPTURED)
                          & (status != MAX_STEPS) & (status != FAILED))[0]
    if len(sky_rows):
        rgb[sky_rows] = scene.world.radiance(direction[sky_rows])
        if film is not None and world_transparent:   # Film Transparent: the world's alpha
            rgb[sky_rows] = 0.0
            film[sky_rows] = 1.0
    if rel is not None:
        camera = path.camera
        origins, directions = path.origins, path.directions
        if not camera and rel.shift:
            if origins is None:
                raise ValueError("radiance needs the rays' origins and directions to shift "
                                 "secondary rays (scene.relativity is set)")
            g = rel.shift_from(origins, directions, result, path.observer_geometry)
            rgb = shift_colour(rgb, g)
        emit_rows = np.nonzero(on_emitter)[0]
        if len(emit_rows):
            rgb[emit_rows] = rel.emitter_light(result, emit_rows, origins, directions,
                                               path.observer_geometry, camera=camera)
    for code, colour in UNFINISHED_COLOURS.items():
        rgb[status == code] = colour
    return rgb
