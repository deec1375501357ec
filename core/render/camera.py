"""Primary camera rays that match Blender's camera exactly (pure numpy).

The view plane follows Blender's rules (``BKE_camera_params_compute_viewplane``):

- sensor fit AUTO is horizontal when ``pixel_aspect_x * W >= pixel_aspect_y * H``,
  else vertical, and always uses ``sensor_width``; HORIZONTAL uses ``sensor_width``,
  VERTICAL uses ``sensor_height``;
- ``ycor = pixel_aspect_y / pixel_aspect_x``; ``viewfac = W`` (horizontal) or
  ``ycor * H`` (vertical);
- ``pix = sensor / lens / viewfac`` (perspective, view plane at distance 1) or
  ``ortho_scale / viewfac`` (orthographic);
- shifts are ``shift_x * viewfac`` and ``shift_y * viewfac`` pixels; the plane spans
  ``x in [(-W/2 + dx) pix, (W/2 + dx) pix]``, ``y in [(-ycor H/2 + dy) pix,
  (ycor H/2 + dy) pix]``.

Camera space looks down ``-Z`` with ``+Y`` up; it goes to world space through
``matrix_world`` with the object scale dropped (each of the first three columns
normalised, like ``Matrix.normalized()``). Pixel ``(i, j)`` has ``j`` counted from the
bottom row (Blender's image row 0), and its centre is at ``(i + 0.5, j + 0.5)``.

Perspective rays start at the camera location. Orthographic rays start on the near
clipping plane (camera-space ``z = -clip_start``), as in Cycles.

``W`` and ``H`` are the rendered image size, ``resolution * percentage // 100`` (as
Cycles and EEVEE use it). ``Camera.view_frame(scene=...)`` and
``world_to_camera_view`` compute the frame's aspect from the full resolution instead,
so for a percentage that does not divide the resolution exactly they differ from the
render (and from these rays) by a fraction of a pixel.

Depth of field follows Cycles (``intern/cycles/blender/camera.cpp``
``blender_camera_from_object`` / ``blender_camera_focal_distance``,
``intern/cycles/scene/camera.cpp`` ``Camera::update`` and
``intern/cycles/kernel/camera/camera.h`` ``camera_sample_aperture`` /
``camera_sample_perspective`` / ``camera_sample_orthographic``):

- aperture radius (scene units) ``A = (lens * 1e-3) / (2 * max(fstop, 1e-5))`` for
  perspective cameras and ``A = 1 / (2 * max(fstop, 1e-5))`` for orthographic ones.
  Cycles applies no unit scale (``scene.unit_settings.scale_length``) here: the lens in
  millimetres times 1e-3 is used directly as scene units, and so is it here;
- the focus distance is ``focus_distance``, or with a ``focus_object`` the distance from
  the camera to that object's world location projected on the view axis,
  ``|dot(normalize(camera z axis), camera location - object location)|`` (with a
  ``focus_subtarget`` bone, the bone's head in world space); at least 1e-5;
- a lens sample ``(u, v)`` in ``[0, 1)^2`` becomes a point of the unit disk by the
  concentric mapping (``sample_uniform_disk``) or, with ``aperture_blades >= 3``, of the
  regular polygon with its corners on the unit circle at angles
  ``aperture_rotation + (2k + 1) pi / blades`` (``regular_polygon_sample``); its x is
  divided by ``aperture_ratio`` (anamorphic bokeh) and the point is scaled by ``A``;
- perspective: the ray starts at the lens point ``(lx, ly, 0)`` in camera space and goes
  through the pixel's point on the focal plane, ``f * (x, y, -1)`` (the plane at depth
  ``f`` perpendicular to the view axis);
- orthographic: the ray leaves the lens point ``(x + lx, y + ly, 0)`` toward
  ``(x, y, -f)`` and starts where it crosses the near clipping plane ``z = -clip_start``
  (with DOF off it starts at ``(x, y, -clip_start)``, as above).

The blur this gives: a point at depth ``d`` is spread over a disk (or polygon) of radius
``A * |1/d - 1/f|`` on the view plane at distance 1 (tangent units), i.e.
``A * |1/d - 1/f| / pixel_angle()`` pixels for a perspective camera, and ``A * |d - f|
/ f`` scene units for an orthographic one (``circle_of_confusion``). This is the thin
lens with the image distance taken equal to the focal length: a real thin lens has an
extra factor ``f / (f - lens)``, below 3 % for ``f > 35 lens``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["CameraModel", "CAMERA_TYPES", "SENSOR_FITS", "MAX_RESOLUTION", "LENS_STREAM"]

CAMERA_TYPES = ("PERSP", "ORTHO")
SENSOR_FITS = ("AUTO", "HORIZONTAL", "VERTICAL")
MAX_RESOLUTION = 65536
MAX_PERCENTAGE = 32767        # Blender's limit for resolution_percentage
MAX_BLADES = 16               # Blender's limit for aperture_blades
# Cycles' clamps (intern/cycles/blender/camera.cpp, intern/cycles/scene/camera.cpp)
MIN_FSTOP = 1e-5
MIN_FOCAL_DISTANCE = 1e-5
# The lens samples come from their own random stream, independent of the pixel jitter:
# np.random.SeedSequence(seed, spawn_key=(LENS_STREAM, block)).
LENS_STREAM = 0x1E45
#: the pixel-jitter stream, and the pixels that share one generator (any pixel range
#: of an image can be generated alone: render slices, worker processes)
JITTER_STREAM = 0x717
RNG_BLOCK = 4096
_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0


def _identity():
    return np.eye(4)


def _positive(name: str, value, upper: float | None = None) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"CameraModel.{name} must be a number, got {value!r}") from None
    allowed = f"(0, {upper:g}]" if upper is not None else "(0, inf)"
    if not math.isfinite(number) or number <= 0.0 or (upper is not None and number > upper):
        raise ValueError(f"CameraModel.{name} = {value!r} is out of range; allowed: "
                         f"{allowed}")
    return number


def _finite(name: str, value) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"CameraModel.{name} must be a number, got {value!r}") from None
    if not math.isfinite(number):
        raise ValueError(f"CameraModel.{name} = {value!r} must be finite; allowed: "
                         "any finite number")
    return number


def _integer(name: str, value, low: int, high: int) -> int:
    if isinstance(value, bool):
        raise ValueError(f"CameraModel.{name} must be an integer, got {value!r}")
    try:
        number = int(value)
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"CameraModel.{name} must be an integer, got {value!r}") from None
    if number != value:
        raise ValueError(f"CameraModel.{name} must be an integer, got {value!r}")
    if not low <= number <= high:
        raise ValueError(f"CameraModel.{name} = {value!r} is out of range; allowed: "
                         f"{low}..{high}")
    return number


def _non_negative(name: str, value, allow_inf: bool = False) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"CameraModel.{name} must be a number, got {value!r}") from None
    if math.isnan(number) or number < 0.0 or (math.isinf(number) and not allow_inf):
        raise ValueError(f"CameraModel.{name} = {value!r} is out of range; allowed: "
                         f"[0, inf{']' if allow_inf else ')'}")
    return number


def _boolean(name: str, value) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"CameraModel.{name} must be True or False, got {value!r}")
    return bool(value)


def _choice(name: str, value, allowed: tuple) -> str:
    if value not in allowed:
        raise ValueError(f"CameraModel.{name} = {value!r} is not supported; allowed: "
                         + ", ".join(repr(a) for a in allowed))
    return str(value)


@dataclass
class CameraModel:
    """Blender camera and render settings needed to generate primary rays."""

    matrix_world: np.ndarray = field(default_factory=_identity)
    type: str = "PERSP"
    lens: float = 50.0
    sensor_width: float = 36.0
    sensor_height: float = 24.0
    sensor_fit: str = "AUTO"
    shift_x: float = 0.0
    shift_y: float = 0.0
    ortho_scale: float = 6.0
    resolution_x: int = 1920
    resolution_y: int = 1080
    resolution_percentage: int = 100
    pixel_aspect_x: float = 1.0
    pixel_aspect_y: float = 1.0
    clip_start: float = 0.1
    # depth of field (Blender's camera.data.dof; Cycles' meaning, see the module notes)
    use_dof: bool = False
    aperture_fstop: float = 2.8
    aperture_blades: int = 0
    aperture_rotation: float = 0.0      # radians
    aperture_ratio: float = 1.0
    focus_distance: float = 10.0        # scene units along the view axis (focus object
                                        # already resolved by from_blender)

    def __post_init__(self):
        matrix = np.array(self.matrix_world, dtype=float)
        if matrix.shape != (4, 4):
            raise ValueError(f"CameraModel.matrix_world must be a 4x4 matrix, got shape "
                             f"{matrix.shape}")
        if not np.all(np.isfinite(matrix)):
            raise ValueError("CameraModel.matrix_world must be finite (no nan/inf entries)")
        if not np.allclose(matrix[3], (0.0, 0.0, 0.0, 1.0), atol=1e-6):
            raise ValueError("CameraModel.matrix_world must be affine: last row must be "
                             f"(0, 0, 0, 1), got {tuple(matrix[3])}")
        norms = np.linalg.norm(matrix[:3, :3], axis=0)
        if np.any(norms < 1e-12):
            raise ValueError("CameraModel.matrix_world has a zero-length axis (object "
                             "scale 0); allowed: non-zero scale on every axis")
        rotation = matrix[:3, :3] / norms
        if abs(np.linalg.det(rotation)) < 1e-9:
            raise ValueError("CameraModel.matrix_world is singular (its axes are "
                             "parallel); allowed: an invertible rotation and scale")
        self.matrix_world = matrix
        self.type = _choice("type", self.type, CAMERA_TYPES)
        self.sensor_fit = _choice("sensor_fit", self.sensor_fit, SENSOR_FITS)
        self.lens = _positive("lens", self.lens)
        self.sensor_width = _positive("sensor_width", self.sensor_width)
        self.sensor_height = _positive("sensor_height", self.sensor_height)
        self.ortho_scale = _positive("ortho_scale", self.ortho_scale)
        self.shift_x = _finite("shift_x", self.shift_x)
        self.shift_y = _finite("shift_y", self.shift_y)
        self.pixel_aspect_x = _positive("pixel_aspect_x", self.pixel_aspect_x)
        self.pixel_aspect_y = _positive("pixel_aspect_y", self.pixel_aspect_y)
        self.clip_start = _positive("clip_start", self.clip_start)
        self.use_dof = _boolean("use_dof", self.use_dof)
        self.aperture_fstop = _non_negative("aperture_fstop", self.aperture_fstop,
                                            allow_inf=True)
        self.aperture_blades = _integer("aperture_blades", self.aperture_blades, 0,
                                        MAX_BLADES)
        self.aperture_rotation = _finite("aperture_rotation", self.aperture_rotation)
        self.aperture_ratio = _positive("aperture_ratio", self.aperture_ratio)
        self.focus_distance = _non_negative("focus_distance", self.focus_distance)
        self.resolution_x = _integer("resolution_x", self.resolution_x, 1, MAX_RESOLUTION)
        self.resolution_y = _integer("resolution_y", self.resolution_y, 1, MAX_RESOLUTION)
        self.resolution_percentage = _integer(
            "resolution_percentage", self.resolution_percentage, 1, MAX_PERCENTAGE)
        for name, size in (("width", self.width), ("height", self.height)):
            source = "resolution_x" if name == "width" else "resolution_y"
            if not 1 <= size <= MAX_RESOLUTION:
                raise ValueError(
                    f"CameraModel.{source} * resolution_percentage / 100 gives an image "
                    f"{name} of {size} pixels; allowed: 1..{MAX_RESOLUTION}")

    # ----------------------------------------------------------------- geometry

    @property
    def width(self) -> int:
        """Image width in pixels after the resolution percentage (as Blender)."""
        return self.resolution_x * self.resolution_percentage // 100

    @property
    def height(self) -> int:
        """Image height in pixels after the resolution percentage (as Blender)."""
        return self.resolution_y * self.resolution_percentage // 100

    @property
    def horizontal_fit(self) -> bool:
        """True when the sensor size maps to the image width."""
        if self.sensor_fit == "AUTO":
            return self.pixel_aspect_x * self.width >= self.pixel_aspect_y * self.height
        return self.sensor_fit == "HORIZONTAL"

    @property
    def rotation(self) -> np.ndarray:
        """Camera-to-world 3x3 matrix with the object scale dropped."""
        m = self.matrix_world[:3, :3]
        return m / np.linalg.norm(m, axis=0)

    @property
    def location(self) -> np.ndarray:
        return self.matrix_world[:3, 3].copy()

    def _plane(self):
        """(pix, ycor, dx, dy): view-plane pixel size and shift in pixels."""
        w, h = self.width, self.height
        ycor = self.pixel_aspect_y / self.pixel_aspect_x
        if self.horizontal_fit:
            viewfac = float(w)
        else:
            viewfac = ycor * h
        if self.type == "ORTHO":
            pix = self.ortho_scale / viewfac
        else:
            sensor = self.sensor_height if self.sensor_fit == "VERTICAL" else self.sensor_width
            pix = sensor / self.lens / viewfac
        return pix, ycor, self.shift_x * viewfac, self.shift_y * viewfac

    def pixel_angle(self) -> float:
        """Angular size of one pixel at the image centre (rad); for orthographic cameras
        the pixel size over the orthographic scale (a footprint for chord tolerances)."""
        pix = self._plane()[0]
        return float(pix if self.type != "ORTHO" else pix / self.ortho_scale)

    # ----------------------------------------------------------------- depth of field

    @property
    def aperture_size(self) -> float:
        """Aperture radius in scene units (Cycles' ``aperturesize``); 0 without DOF.

        ``lens * 1e-3 / (2 * max(fstop, 1e-5))`` (perspective) or
        ``1 / (2 * max(fstop, 1e-5))`` (orthographic); an infinite f-stop gives 0.
        """
        if not self.use_dof:
            return 0.0
        fstop = max(self.aperture_fstop, MIN_FSTOP)
        if self.type == "ORTHO":
            return 1.0 / (2.0 * fstop)
        return (self.lens * 1e-3) / (2.0 * fstop)

    @property
    def focal_distance(self) -> float:
        """Distance of the plane in focus along the view axis (at least 1e-5)."""
        return max(self.focus_distance, MIN_FOCAL_DISTANCE)

    @property
    def has_dof(self) -> bool:
        """True when the rays sample a lens (Cycles: ``aperturesize > 0``)."""
        return self.aperture_size > 0.0

    @property
    def aperture_polygon(self) -> bool:
        """True for polygonal bokeh (Cycles samples a disk below 3 blades)."""
        return self.aperture_blades >= 3

    def circle_of_confusion(self, depth) -> np.ndarray:
        """Blur radius, in pixel widths, of a point at ``depth`` along the view axis.

        The radius of the aperture's image along the camera's y axis (its x extent is
        this divided by ``aperture_ratio``; for polygonal bokeh it is the circumradius):
        ``A * |1/d - 1/f| / pix`` (perspective, ``pix`` = the pixel size on the view
        plane at distance 1) or ``A * |d - f| / f / pix`` (orthographic, ``pix`` in
        scene units; ``d`` from the camera plane).
        """
        d = np.asarray(depth, dtype=float)
        pix = self._plane()[0]
        a, f = self.aperture_size, self.focal_distance
        if self.type == "ORTHO":
            return a * np.abs(d - f) / f / pix
        return a * np.abs(1.0 / d - 1.0 / f) / pix

    def aperture_points(self, lens_uv) -> np.ndarray:
        """Camera-space lens offsets ``(N, 2)`` in scene units of lens samples.

        ``lens_uv`` is ``(N, 2)`` in ``[0, 1)^2``; the mapping is Cycles'
        ``camera_sample_aperture``: concentric disk or regular polygon, x divided by
        ``aperture_ratio``, times ``aperture_size``.
        """
        uv = np.asarray(lens_uv, dtype=float).reshape(-1, 2)
        if self.aperture_polygon:
            bokeh = _polygon_sample(self.aperture_blades, self.aperture_rotation,
                                    uv[:, 0], uv[:, 1])
        else:
            bokeh = _concentric_disk(uv[:, 0], uv[:, 1])
        bokeh[:, 0] /= self.aperture_ratio
        return bokeh * self.aperture_size

    def lens_samples(self, samples: int = 1, seed: int = 0, p0: int = 0,
                     p1: int | None = None) -> np.ndarray:
        """Lens samples ``(H*W*S, 2)`` in ``[0, 1)^2`` (of pixels ``[p0, p1)``), ordered
        like ``raster_positions``.

        Per pixel, the ``S`` points are a rank-1 lattice ``((s + 1/2) / S, s * g)``
        (``g`` the golden ratio's fractional part: stratified in u, evenly spread in 2-D)
        shifted toroidally by a random offset and handed to the pixel's samples in a
        random order, so a sample's lens point is independent of its position in the
        pixel. The random numbers come from per-block generators of ``seed`` on the lens
        stream (:meth:`_blocks` with ``LENS_STREAM``), independent of the pixel jitter
        (``raster_positions`` is the same with and without DOF).
        """
        s, p0, p1 = self._pixel_range(samples, p0, p1)
        k = np.arange(s, dtype=float)
        base_u = (k + 0.5) / s
        base_v = np.mod(k * _GOLDEN, 1.0)

        def draw(rng, n):
            return rng.random((n, 2)), np.argsort(rng.random((n, s)), axis=1)
        got = self._blocks(seed, LENS_STREAM, p0, p1, draw)
        if got is None:
            return np.zeros((0, 2))
        shift, order = got
        u = np.mod(base_u[order] + shift[:, :1], 1.0)
        v = np.mod(base_v[order] + shift[:, 1:], 1.0)
        return np.stack([u.ravel(), v.ravel()], axis=1)

    # ----------------------------------------------------------------- view plane

    def view_plane(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` of the view plane in camera space.

        Perspective: on the plane at distance 1 in front of the camera (``z = -1``);
        orthographic: in scene units.
        """
        pix, ycor, dx, dy = self._plane()
        w, h = self.width, self.height
        return ((-w / 2 + dx) * pix, (w / 2 + dx) * pix,
                (-ycor * h / 2 + dy) * pix, (ycor * h / 2 + dy) * pix)

    def camera_points(self, px, py) -> tuple[np.ndarray, np.ndarray]:
        """Camera-space view-plane coordinates of raster positions.

        ``px`` in ``[0, W]`` from the left edge, ``py`` in ``[0, H]`` from the bottom
        edge (pixel centres are ``i + 0.5``, ``j + 0.5``).
        """
        pix, ycor, dx, dy = self._plane()
        px = np.asarray(px, dtype=float)
        py = np.asarray(py, dtype=float)
        x = (px - self.width / 2 + dx) * pix
        y = (ycor * (py - self.height / 2) + dy) * pix
        return x, y

    def rays_at(self, px, py, lens_uv=None) -> tuple[np.ndarray, np.ndarray]:
        """World-space ray origins and unit directions through raster positions.

        ``lens_uv`` (``(N, 2)`` in ``[0, 1)^2``, see ``lens_samples``) samples the lens
        when the camera has depth of field (``has_dof``); without it, or without DOF,
        the rays are the pinhole ones.
        """
        x, y = self.camera_points(np.ravel(px), np.ravel(py))
        n = x.shape[0]
        rotation = self.rotation
        if lens_uv is not None and self.has_dof:
            lens = self.aperture_points(lens_uv)
            if lens.shape[0] != n:
                raise ValueError(f"lens_uv has {lens.shape[0]} samples for {n} raster "
                                 "positions; allowed: one per position")
            return self._lens_rays(x, y, lens, rotation)
        if self.type == "ORTHO":
            local = np.stack([x, y, np.full(n, -self.clip_start)], axis=1)
            origins = local @ rotation.T + self.matrix_world[:3, 3]
            forward = rotation @ np.array([0.0, 0.0, -1.0])
            forward /= np.linalg.norm(forward)
            directions = np.broadcast_to(forward, (n, 3)).copy()
        else:
            local = np.stack([x, y, np.full(n, -1.0)], axis=1)
            directions = local @ rotation.T
            directions /= np.linalg.norm(directions, axis=1, keepdims=True)
            origins = np.broadcast_to(self.matrix_world[:3, 3], (n, 3)).copy()
        return origins, directions

    def _lens_rays(self, x, y, lens, rotation):
        """Thin-lens rays (Cycles' camera_sample_perspective / _orthographic)."""
        n = x.shape[0]
        f = self.focal_distance
        if self.type == "ORTHO":
            start = np.stack([x + lens[:, 0], y + lens[:, 1], np.zeros(n)], axis=1)
            local = np.stack([-lens[:, 0], -lens[:, 1], np.full(n, -f)], axis=1)
            local /= np.linalg.norm(local, axis=1, keepdims=True)
            # to the near clipping plane along the ray (z = -clip_start)
            start += local * (self.clip_start / -local[:, 2:3])
        else:
            start = np.stack([lens[:, 0], lens[:, 1], np.zeros(n)], axis=1)
            local = np.stack([x * f - lens[:, 0], y * f - lens[:, 1], np.full(n, -f)],
                             axis=1)
        directions = local @ rotation.T
        directions /= np.linalg.norm(directions, axis=1, keepdims=True)
        origins = start @ rotation.T + self.matrix_world[:3, 3]
        return origins, directions

    def _pixel_range(self, samples, p0, p1):
        s = _integer_argument("samples", samples, 1, 1 << 16)
        n = self.width * self.height
        p1 = n if p1 is None else int(p1)
        p0 = int(p0)
        if not 0 <= p0 <= p1 <= n:
            raise ValueError(f"pixel range [{p0}, {p1}) is outside the image's {n} pixels")
        if n * s > 1 << 31:
            raise ValueError(f"samples = {samples} gives {n * s} rays for a "
                             f"{self.width}x{self.height} image; allowed: at most "
                             f"{1 << 31} rays")
        return s, p0, p1

    @staticmethod
    def _blocks(seed, stream, p0, p1, draw):
        """``draw(rng, pixels)`` over the RNG blocks covering pixels [p0, p1), cut to
        the range: block ``b`` (``RNG_BLOCK`` pixels) has its own generator
        ``SeedSequence(seed, spawn_key=(stream, b))``, so any pixel range is generated
        on its own (a render slice, a worker) and equals the same range of the whole."""
        out = []
        for b in range(p0 // RNG_BLOCK, (p1 - 1) // RNG_BLOCK + 1 if p1 > p0 else p0 // RNG_BLOCK):
            try:
                sequence = np.random.SeedSequence(seed, spawn_key=(stream, b))
            except (TypeError, ValueError):
                raise ValueError(f"seed must be a non-negative integer, got {seed!r}") from None
            values = draw(np.random.default_rng(sequence), RNG_BLOCK)
            lo, hi = max(p0, b * RNG_BLOCK) - b * RNG_BLOCK, min(p1, (b + 1) * RNG_BLOCK) - b * RNG_BLOCK
            out.append(tuple(v[lo:hi] for v in values))
        if not out:
            return None
        return tuple(np.concatenate(parts) for parts in zip(*out))

    def raster_positions(self, samples: int = 1, seed: int = 0, p0: int = 0,
                         p1: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Raster positions ``(px, py)`` of every sample of pixels ``[p0, p1)`` (default
        all), ordered ``(j*W + i)*S + s``.

        ``samples == 1``: pixel centres. ``samples > 1``: stratified jitter inside
        each pixel (a random Latin-hypercube pattern of ``samples`` points per pixel,
        one per row and one per column of an S x S grid), from per-block generators of
        ``seed`` (:meth:`_blocks`): the same for a pixel whether generated alone or with
        the whole image.
        """
        s, p0, p1 = self._pixel_range(samples, p0, p1)
        w = self.width
        j, i = np.divmod(np.arange(p0, p1), w)
        if s == 1:
            return i + 0.5, j + 0.5
        strata = np.arange(s, dtype=float)

        def draw(rng, n):
            ox = (strata + rng.random((n, s))) / s
            perm = np.argsort(rng.random((n, s)), axis=1)
            oy = (perm + rng.random((n, s))) / s
            return ox, oy
        got = self._blocks(seed, JITTER_STREAM, p0, p1, draw)
        if got is None:
            return np.zeros(0), np.zeros(0)
        ox, oy = got
        return (i[:, None] + ox).ravel(), (j[:, None] + oy).ravel()

    def pixel_rays(self, p0: int, p1: int, samples: int = 1, seed: int = 0
                   ) -> tuple[np.ndarray, np.ndarray]:
        """The rays of pixels ``[p0, p1)`` only (every sample): what a render slice
        traces, generated where it is traced, so memory is bounded by the slice. Equal
        to the same rows of :meth:`rays`."""
        px, py = self.raster_positions(samples, seed, p0, p1)
        if not self.has_dof:
            return self.rays_at(px, py)
        return self.rays_at(px, py, self.lens_samples(samples, seed, p0, p1))

    def rays(self, samples: int = 1, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """All primary rays: ``origins (H*W*S, 3)``, unit ``directions (H*W*S, 3)``.

        Ray ``(j*W + i)*S + s`` is sample ``s`` of pixel column ``i``, row ``j``
        (row 0 = bottom). With depth of field (``has_dof``) each sample also gets a
        lens point (``lens_samples(samples, seed)``); otherwise the rays are pinhole rays.
        """
        px, py = self.raster_positions(samples, seed)
        if not self.has_dof:
            return self.rays_at(px, py)
        return self.rays_at(px, py, self.lens_samples(samples, seed))

    # ----------------------------------------------------------------- Blender

    @classmethod
    def from_blender(cls, cam_object, scene) -> "CameraModel":
        """Read a Blender camera object and its scene's render settings.

        Only reads attributes of the passed objects (no ``import bpy``). Depth of field
        comes from ``cam_object.data.dof`` (none when the data has no ``dof``); a focus
        object is resolved to its distance along the view axis here, from the
        ``matrix_world`` of the objects passed (the original objects after
        ``view_layer.update()``, or the depsgraph-evaluated camera, whose ``dof``
        points at the evaluated focus object).
        """
        if getattr(cam_object, "type", None) != "CAMERA":
            raise ValueError(f"cam_object must be a camera object, got type "
                             f"{getattr(cam_object, 'type', None)!r}")
        data = cam_object.data
        render = scene.render
        dof = getattr(data, "dof", None)
        lens_settings = {}
        if dof is not None:
            lens_settings = dict(
                use_dof=bool(dof.use_dof),
                aperture_fstop=dof.aperture_fstop,
                aperture_blades=dof.aperture_blades,
                aperture_rotation=dof.aperture_rotation,
                aperture_ratio=dof.aperture_ratio,
                focus_distance=_focus_distance(cam_object, dof),
            )
        return cls(
            matrix_world=np.array(cam_object.matrix_world, dtype=float),
            type=data.type,
            lens=data.lens,
            sensor_width=data.sensor_width,
            sensor_height=data.sensor_height,
            sensor_fit=data.sensor_fit,
            shift_x=data.shift_x,
            shift_y=data.shift_y,
            ortho_scale=data.ortho_scale,
            resolution_x=render.resolution_x,
            resolution_y=render.resolution_y,
            resolution_percentage=render.resolution_percentage,
            pixel_aspect_x=render.pixel_aspect_x,
            pixel_aspect_y=render.pixel_aspect_y,
            clip_start=data.clip_start,
            **lens_settings,
        )


def _focus_distance(cam_object, dof) -> float:
    """Cycles' ``blender_camera_focal_distance``: ``focus_distance``, or the focus
    object's (or its ``focus_subtarget`` bone's) world location projected on the
    camera's view axis, ``|dot(normalize(z axis), camera - target)|``."""
    target = getattr(dof, "focus_object", None)
    if target is None:
        return float(dof.focus_distance)
    matrix = np.array(target.matrix_world, dtype=float)
    bone_name = getattr(dof, "focus_subtarget", "") or ""
    pose = getattr(target, "pose", None)
    if pose is not None and bone_name:
        bone = pose.bones.get(bone_name)
        if bone is not None:
            matrix = matrix @ np.array(bone.matrix, dtype=float)
    camera = np.array(cam_object.matrix_world, dtype=float)
    axis = camera[:3, 2]
    norm = np.linalg.norm(axis)
    if not norm > 0.0:
        raise ValueError("the camera's matrix_world has a zero-length z axis (object "
                         "scale 0); allowed: non-zero scale on every axis")
    return float(abs((axis / norm) @ (camera[:3, 3] - matrix[:3, 3])))


def _concentric_disk(u, v) -> np.ndarray:
    """Cycles' ``sample_uniform_disk``: the concentric map of [0,1)^2 onto the unit disk."""
    a = 2.0 * np.asarray(u, dtype=float) - 1.0
    b = 2.0 * np.asarray(v, dtype=float) - 1.0
    first = a * a > b * b
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(first, a, b)
        phi = np.where(first, (np.pi / 4) * (b / a), np.pi / 2 - (np.pi / 4) * (a / b))
    centre = (a == 0.0) & (b == 0.0)
    r = np.where(centre, 0.0, r)
    phi = np.where(centre, 0.0, phi)
    return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=1)


def _polygon_sample(corners: int, rotation: float, u, v) -> np.ndarray:
    """Cycles' ``regular_polygon_sample``: a point of the regular polygon whose corners
    lie on the unit circle at ``rotation + (2k + 1) pi / corners``."""
    u = np.asarray(u, dtype=float) * corners
    v = np.asarray(v, dtype=float)
    corner = np.minimum(np.floor(u), corners - 1)
    u = np.sqrt(u - corner)
    v = v * u
    u = 1.0 - u
    angle = np.pi / corners
    px = (u + v) * np.cos(angle)
    py = (u - v) * np.sin(angle)
    turn = rotation + corner * 2.0 * angle
    cr, sr = np.cos(turn), np.sin(turn)
    return np.stack([cr * px - sr * py, sr * px + cr * py], axis=1)


def _integer_argument(name: str, value, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}; allowed: {low}..{high}")
    if not low <= int(value) <= high:
        raise ValueError(f"{name} = {value!r} is out of range; allowed: {low}..{high}")
    return int(value)
