"""The rays of a 3D View, for the Rendered viewport: from the view's own matrices.

Blender's viewport is not a camera object: it is a view matrix (world -> view space,
looking down -Z) and a window (projection) matrix, perspective or orthographic, over a
region of so many pixels. :class:`ViewCamera` turns them into the rays of a
``width x height`` raster over the region, with the interface the render pipeline asks
of a camera (``pixel_rays``, ``width``, ``height``, ``type``, ``location``,
``clip_start``, ``clip_end``, ``pixel_angle``), so a viewport frame is traced exactly as
an F12 frame. Looking through the scene camera, the window matrix is the camera's own
and the rays are the camera's (tested against :class:`core.render.camera.CameraModel`).
"""
from __future__ import annotations

import numpy as np

from .sampling import mix, uniform


class ViewCamera:
    """Rays through pixel ``(i, j)`` (row 0 at the bottom) of a ``width x height``
    raster covering the view: perspective rays start at the eye (the scene is clipped
    at ``clip_start`` along them, as the viewport does), orthographic ones on the near
    plane, all along the view. ``samples > 1`` jitters each sample inside its pixel
    (per-pixel hashed streams of ``seed``: any pixel range is generated alone)."""

    has_dof = False
    #: samples per pixel this view traces (None: the scene's Samples); the viewport's
    #: coarse passes trace one
    samples = None

    def __init__(self, view_matrix, window_matrix, width: int, height: int):
        view = np.asarray(view_matrix, float).reshape(4, 4)
        window = np.asarray(window_matrix, float).reshape(4, 4)
        if not (np.all(np.isfinite(view)) and np.all(np.isfinite(window))):
            raise ValueError("view and window matrices must be finite 4x4 matrices")
        width, height = int(width), int(height)
        if width < 1 or height < 1:
            raise ValueError(f"the view must be at least 1x1 pixels, got {width}x{height}")
        self.width, self.height = width, height
        self.view_matrix, self.window_matrix = view, window
        self.to_world = np.linalg.inv(view)             # view space -> world
        self.inverse_window = np.linalg.inv(window)
        self.type = "ORTHO" if abs(window[3, 3] - 1.0) < 1e-12 and window[3, 2] == 0 \
            else "PERSP"
        a, b = window[2, 2], window[2, 3]
        if self.type == "PERSP":                         # z_clip = (a z + b) / -z
            self.clip_start, self.clip_end = b / (a - 1.0), b / (a + 1.0)
        else:                                            # z_clip = a z + b
            self.clip_start, self.clip_end = (b + 1.0) / a, (b - 1.0) / a
        self.clip_start, self.clip_end = float(self.clip_start), float(self.clip_end)
        self.location = self.to_world[:3, 3].copy()
        self.rotation = self.to_world[:3, :3]

    @classmethod
    def from_region(cls, region_data, width: int, height: int) -> "ViewCamera":
        """The view of a ``bpy.types.RegionView3D`` at ``width x height`` pixels."""
        return cls(np.array(region_data.view_matrix), np.array(region_data.window_matrix),
                   width, height)

    def key(self) -> tuple:
        """What the rays depend on: a new key means a new frame of the viewport."""
        return (self.width, self.height, self.view_matrix.round(9).tobytes(),
                self.window_matrix.round(9).tobytes())

    def pixel_angle(self) -> float:
        """Angular size of one pixel at the centre (rad); orthographic: the pixel over
        the view's larger side (as ``CameraModel.pixel_angle``)."""
        if self.type == "ORTHO":
            return 1.0 / max(self.width, self.height)
        return float(2.0 / abs(self.window_matrix[0, 0]) / self.width)

    def rays_at(self, px, py):
        """World origins and unit directions through raster positions ``px`` in
        [0, width], ``py`` in [0, height] (from the bottom-left corner)."""
        px, py = np.ravel(px).astype(float), np.ravel(py).astype(float)
        n = len(px)
        ndc = np.stack([2.0 * px / self.width - 1.0, 2.0 * py / self.height - 1.0,
                        np.full(n, -1.0), np.ones(n)], axis=1)
        near = ndc @ self.inverse_window.T
        near = near[:, :3] / near[:, 3:4]                # view space, on the near plane
        if self.type == "ORTHO":
            origins = near @ self.rotation.T + self.location
            forward = self.rotation @ np.array([0.0, 0.0, -1.0])
            directions = np.broadcast_to(forward / np.linalg.norm(forward), (n, 3)).copy()
        else:
            directions = near @ self.rotation.T
            directions /= np.linalg.norm(directions, axis=1, keepdims=True)
            origins = np.broadcast_to(self.location, (n, 3)).copy()
        return origins, directions

    def pixel_rays(self, p0: int, p1: int, samples: int = 1, seed: int = 0):
        """The rays of pixels ``[p0, p1)`` (``samples`` each, ordered ``pixel*S + s``):
        pixel centres for one sample, else uniform jitter inside the pixel."""
        j, i = np.divmod(np.arange(p0, p1), self.width)
        s = int(samples)
        if s == 1:
            return self.rays_at(i + 0.5, j + 0.5)
        index = (np.arange(p0, p1)[:, None] * s + np.arange(s)[None, :]).ravel()
        keys = mix(np.uint64(int(seed) % 2 ** 64) ^ index.astype(np.uint64))
        return self.rays_at(np.repeat(i, s) + uniform(keys, 0),
                            np.repeat(j, s) + uniform(keys, 1))
