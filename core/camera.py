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
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = ["CameraModel", "CAMERA_TYPES", "SENSOR_FITS", "MAX_RESOLUTION"]

CAMERA_TYPES = ("PERSP", "ORTHO")
SENSOR_FITS = ("AUTO", "HORIZONTAL", "VERTICAL")
MAX_RESOLUTION = 65536
MAX_PERCENTAGE = 32767        # Blender's limit for resolution_percentage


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

    def rays_at(self, px, py) -> tuple[np.ndarray, np.ndarray]:
        """World-space ray origins and unit directions through raster positions."""
        x, y = self.camera_points(np.ravel(px), np.ravel(py))
        n = x.shape[0]
        rotation = self.rotation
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

    def raster_positions(self, samples: int = 1, seed: int = 0
                         ) -> tuple[np.ndarray, np.ndarray]:
        """Raster positions ``(px, py)`` of every sample, ordered ``(j*W + i)*S + s``.

        ``samples == 1``: pixel centres. ``samples > 1``: stratified jitter inside
        each pixel (a random Latin-hypercube pattern of ``samples`` points per pixel,
        one per row and one per column of an S x S grid), from
        ``np.random.default_rng(seed)``.
        """
        s = _integer_argument("samples", samples, 1, 1 << 16)
        w, h = self.width, self.height
        j, i = np.divmod(np.arange(w * h), w)
        if s == 1:
            return i + 0.5, j + 0.5
        if w * h * s > 1 << 31:
            raise ValueError(f"samples = {samples} gives {w * h * s} rays for a {w}x{h} "
                             f"image; allowed: at most {1 << 31} rays")
        rng = np.random.default_rng(seed)
        n = w * h
        strata = np.arange(s, dtype=float)
        ox = (strata + rng.random((n, s))) / s
        perm = np.argsort(rng.random((n, s)), axis=1)
        oy = (perm + rng.random((n, s))) / s
        px = (i[:, None] + ox).ravel()
        py = (j[:, None] + oy).ravel()
        return px, py

    def rays(self, samples: int = 1, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """All primary rays: ``origins (H*W*S, 3)``, unit ``directions (H*W*S, 3)``.

        Ray ``(j*W + i)*S + s`` is sample ``s`` of pixel column ``i``, row ``j``
        (row 0 = bottom).
        """
        px, py = self.raster_positions(samples, seed)
        return self.rays_at(px, py)

    # ----------------------------------------------------------------- Blender

    @classmethod
    def from_blender(cls, cam_object, scene) -> "CameraModel":
        """Read a Blender camera object and its scene's render settings.

        Only reads attributes of the passed objects (no ``import bpy``).
        """
        if getattr(cam_object, "type", None) != "CAMERA":
            raise ValueError(f"cam_object must be a camera object, got type "
                             f"{getattr(cam_object, 'type', None)!r}")
        data = cam_object.data
        render = scene.render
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
        )


def _integer_argument(name: str, value, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}; allowed: {low}..{high}")
    if not low <= int(value) <= high:
        raise ValueError(f"{name} = {value!r} is out of range; allowed: {low}..{high}")
    return int(value)
