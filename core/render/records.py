"""What a render needs, as plain records built once where Blender data becomes core data.

A render is a :class:`~core.paths.tracer.Tracing` (how rays move: field, tracer, its
options), a :class:`Scene` (what they meet), a :class:`Frame` (which rays, which
pixels, which outputs) and a :class:`Transport` (how far light is followed). The
pipeline (``pipeline.build``) fills them from Blender; tests and scripts fill them by
hand. A new feature adds a field to one of them, not a parameter to every function on
its way. :class:`PathState` is the record passed between the stages of one generation
of rays inside :mod:`core.render` (where the rays stand on their paths).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from .indirect import check_bounces

#: generations of secondary rays after the camera ray (a glass sphere needs 2)
DEFAULT_MAX_DEPTH = 4
#: the most generations a render accepts
MAX_DEPTH_LIMIT = 16
#: Cycles' Transparent bounces: alpha surfaces a ray goes on through
TRANSPARENT_MAX_BOUNCES = 8
#: the most alpha surfaces one ray may be continued through (``transparent_depth``)
TRANSPARENT_DEPTH_LIMIT = 1024
#: branches whose throughput (largest channel) falls below this are not traced
MIN_WEIGHT = 1.0 / 256


def _integer(name, value, low, high=None):
    if isinstance(value, (bool, np.bool_)) or not float(value).is_integer() \
            or value < low or (high is not None and value > high):
        allowed = f"[{low}, {high}]" if high is not None else f">= {low}"
        raise ValueError(f"{name} must be an integer {'in ' if high is not None else ''}"
                         f"{allowed}, got {value!r}")
    return int(value)


def _flag(name, value):
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


@dataclass(frozen=True)
class Transport:
    """How far light is followed after the camera ray (Cycles' Light Paths, ours).

    ``max_depth``: generations of reflected / refracted rays (0: none; Cycles' Glossy
    and Transmission bounces); ``transparent_depth``: alpha surfaces one ray goes on
    through (Cycles' Transparent bounces), counted apart; ``min_weight``: branches whose
    throughput falls below it are not traced; ``diffuse_bounces``: None (the unoccluded
    ambient world) or the count of diffuse bounces (Indirect Light,
    :mod:`core.render.indirect`); ``coat_reflections``: trace the reflection of
    Principled's dielectric specular layer (Specular Reflections; off: the world's
    mean); ``frequency_shift``: colours shifted by gravity and by moving emitters
    (:mod:`core.render.relativity`; a black hole with it off shifts nothing)."""

    max_depth: int = DEFAULT_MAX_DEPTH
    transparent_depth: int = TRANSPARENT_MAX_BOUNCES
    min_weight: float = MIN_WEIGHT
    diffuse_bounces: Optional[int] = None
    coat_reflections: bool = False
    frequency_shift: bool = False

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "max_depth", _integer("max_depth", self.max_depth, 0, MAX_DEPTH_LIMIT))
        set_(self, "transparent_depth", _integer("transparent_depth", self.transparent_depth,
                                                 0, TRANSPARENT_DEPTH_LIMIT))
        weight = float(self.min_weight)
        if not 0.0 <= weight < 1.0:
            raise ValueError(f"min_weight must be in [0, 1), got {self.min_weight!r}")
        set_(self, "min_weight", weight)
        set_(self, "diffuse_bounces", check_bounces(self.diffuse_bounces))
        set_(self, "coat_reflections", _flag("coat_reflections", self.coat_reflections))
        set_(self, "frequency_shift", _flag("frequency_shift", self.frequency_shift))


@dataclass
class Scene:
    """What rays meet: the intersectors each kind of ray sees and what is shaded there.

    ``shading``: a :class:`core.render.shading.ShadingScene` (materials, lights, world,
    per-triangle data); ``intersect``: the camera rays' scene (Clip Start and the disk
    included); ``views``: a :class:`core.paths.intersect.RayIntersectors` when objects
    hide from some kinds of ray, else None (every kind sees ``shadow``'s scene);
    ``shadow``: the shadow rays' scene (None: ``views.shadow``, else ``intersect``);
    ``bounds``: the (2,3) box of the scene's triangles (where straight segments end),
    None for an empty scene; ``disk``, ``disk_geometry``: a
    :class:`core.render.disk.AccretionDisk` and its geometry id in the hits;
    ``motion``: a :class:`core.render.relativity.RigidMotion` of the geometries
    (moving emitters); ``object_pass_index`` (G,), ``triangle_material_pass`` (T,):
    the IndexOB / IndexMA passes' values."""

    shading: object
    intersect: Optional[Callable] = None
    views: Optional[object] = None
    shadow: Optional[Callable] = None
    bounds: Optional[np.ndarray] = None
    disk: Optional[object] = None
    disk_geometry: Optional[int] = None
    motion: Optional[object] = None
    object_pass_index: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int32))
    triangle_material_pass: np.ndarray = field(
        default_factory=lambda: np.zeros(0, np.int32))

    def __post_init__(self):
        if self.shadow is None:
            self.shadow = self.views.shadow if self.views is not None else self.intersect
        if self.bounds is not None:
            self.bounds = np.asarray(self.bounds, float).reshape(2, 3)
        if self.disk is not None and self.disk_geometry is None:
            raise ValueError("disk_geometry must be the disk's geometry id when a disk is "
                             "given")
        self.disk_geometry = None if self.disk is None else int(self.disk_geometry)
        self.object_pass_index = np.asarray(self.object_pass_index, np.int32).reshape(-1)
        self.triangle_material_pass = np.asarray(self.triangle_material_pass,
                                                 np.int32).reshape(-1)

    @property
    def secondary_view(self):
        """The scene reflected, refracted and bounce rays see: each kind its own
        (``views``), else the whole scene without the camera's Clip Start (``shadow``)."""
        return self.views if self.views is not None else self.shadow


@dataclass
class Frame:
    """Which rays are traced for which pixels, and what is written.

    ``rays``: a ray source ``(p0, p1) -> (origins, directions)`` of job pixels
    [p0, p1) (made where a slice is traced, so memory is bounded by the slice), or a
    pair of (N,3) arrays ordered ``(j*W + i)*S + s`` (sample ``s`` of pixel column
    ``i``, row ``j`` from the bottom); ``width``, ``height``, ``samples`` per pixel;
    ``seed``: the random streams (rough surfaces, bounces, lights); ``pixel_angle``
    (rad): the camera's pixel footprint, None for straight shadow rays (else shadow and
    bounce segments bend where the field bends them more than it); ``denoising_data``:
    also keep the first hits' albedo and normal per pixel (the denoiser's guides,
    Cycles' Denoising Albedo and Normal); ``denoise``: the denoiser's options when the
    finished image is to be denoised (the pipeline's ``bridge.denoise.DenoiseOptions``;
    it needs ``denoising_data``), None: not denoised; ``clip_start``, ``eye``: the
    camera's Clip Start and position (surfaces nearer the eye are not seen by camera
    rays); ``clip_end``: the camera's Clip End (surfaces farther along the path show the world); ``passes``:
    also keep per-pixel Depth, Normal, Pass Indices and the diagnostics;
    ``diagnostics``: per-ray records for the error maps; ``transparent``: Film
    Transparent (premultiplied alpha 0 where the world is seen); ``row_aligned``:
    slices are whole image rows (the engine's tiles); ``slice_rays``: rays per slice
    (None: the pipeline's default)."""

    rays: object
    width: int
    height: int
    samples: int = 1
    seed: int = 0
    pixel_angle: Optional[float] = None
    clip_end: Optional[float] = None
    clip_start: float = 0.0
    eye: Optional[np.ndarray] = None
    passes: bool = False
    diagnostics: bool = False
    transparent: bool = False
    row_aligned: bool = False
    slice_rays: Optional[int] = None
    denoising_data: bool = False
    denoise: Optional[object] = None

    def __post_init__(self):
        self.width, self.height = int(self.width), int(self.height)
        self.samples = _integer("samples", self.samples, 1)
        if isinstance(self.seed, (bool, np.bool_)) or not float(self.seed).is_integer():
            raise ValueError(f"seed must be an integer, got {self.seed!r}")
        self.seed = int(self.seed)
        self.clip_end = None if self.clip_end is None else float(self.clip_end)
        self.clip_start = float(self.clip_start)
        if self.clip_start > 0 and self.eye is None:
            raise ValueError("clip_start needs the eye (the camera's position)")
        self.eye = None if self.eye is None else np.asarray(self.eye, float).reshape(3)
        for name in ("passes", "diagnostics", "transparent", "row_aligned",
                     "denoising_data"):
            setattr(self, name, bool(getattr(self, name)))
        if self.denoise is not None and not self.denoising_data:
            raise ValueError("denoise needs denoising_data (the albedo and normal guides)")

    @property
    def pixels(self) -> int:
        return self.width * self.height


@dataclass
class PathState:
    """Where the rays of one call of :func:`core.render.shading.radiance` stand on
    their paths: ``keys`` (N,) their random streams (None: the ray's index);
    ``depth`` the reflections and refractions before them, ``layer`` the alpha
    surfaces they already passed (the camera's own rays: both 0); ``throughput`` (N,)
    the weight the path left them; ``origins``, ``directions`` (N,3) their starts
    (needed to shift colours, ``core.render.relativity``) and ``observer_geometry``
    (N,) the geometry each left, whose motion boosts that observer;
    ``diffuse_depth`` (N,) the diffuse bounces before them and ``distance`` (N,) the
    path length from the camera to their origins (:mod:`core.render.indirect`)."""

    keys: Optional[np.ndarray] = None
    depth: int = 0
    layer: int = 0
    throughput: Optional[np.ndarray] = None
    origins: Optional[np.ndarray] = None
    directions: Optional[np.ndarray] = None
    observer_geometry: Optional[np.ndarray] = None
    diffuse_depth: Optional[np.ndarray] = None
    distance: Optional[np.ndarray] = None

    @property
    def camera(self) -> bool:
        """Whether these are the camera's own rays (no reflection, no alpha surface)."""
        return self.depth == 0 and self.layer == 0
