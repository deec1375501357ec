"""core.render.view_camera: the Rendered viewport's rays from a 3D View's matrices are
the camera's own when the view looks through the camera (issue 21: a viewport)."""
import math

import numpy as np
import pytest

from symplectic_raytracing.core.render.camera import CameraModel
from symplectic_raytracing.core.render.view_camera import ViewCamera


def _pose():
    """A camera 3 m out, turned 30 degrees about Z and tilted 70 degrees up."""
    def rot(axis, a):
        c, s = math.cos(a), math.sin(a)
        m = np.eye(4)
        i, j = [(1, 2), (0, 2), (0, 1)][axis]
        m[i, i], m[i, j], m[j, i], m[j, j] = c, -s, s, c
        return m
    m = rot(2, math.radians(30)) @ rot(0, math.radians(70))
    m[:3, 3] = (1.0, -3.0, 1.5)
    return m


def _window(cam: CameraModel, near, far):
    """OpenGL's projection of the camera's view plane (what Blender's window matrix is
    when the viewport looks through that camera and fills the region with its frame)."""
    x0, x1, y0, y1 = cam.view_plane()
    if cam.type == "ORTHO":
        return np.array([[2 / (x1 - x0), 0, 0, -(x1 + x0) / (x1 - x0)],
                         [0, 2 / (y1 - y0), 0, -(y1 + y0) / (y1 - y0)],
                         [0, 0, -2 / (far - near), -(far + near) / (far - near)],
                         [0, 0, 0, 1.0]])
    l, r, b, t = x0 * near, x1 * near, y0 * near, y1 * near
    return np.array([[2 * near / (r - l), 0, (r + l) / (r - l), 0],
                     [0, 2 * near / (t - b), (t + b) / (t - b), 0],
                     [0, 0, -(far + near) / (far - near), -2 * far * near / (far - near)],
                     [0, 0, -1.0, 0]])


@pytest.mark.parametrize("kind", ["PERSP", "ORTHO"])
def test_looking_through_the_camera_gives_the_cameras_rays(kind):
    cam = CameraModel(matrix_world=_pose(), type=kind, lens=35.0, shift_x=0.1,
                      resolution_x=64, resolution_y=48, clip_start=0.25)
    view = ViewCamera(np.linalg.inv(cam.matrix_world), _window(cam, 0.25, 80.0), 64, 48)
    assert view.type == kind
    assert view.clip_start == pytest.approx(0.25) and view.clip_end == pytest.approx(80.0)
    o, d = view.pixel_rays(0, 64 * 48)
    oc, dc = cam.rays(1)
    np.testing.assert_allclose(d, dc, atol=1e-12)
    np.testing.assert_allclose(o, oc, atol=1e-12)
    np.testing.assert_allclose(view.location, cam.matrix_world[:3, 3], atol=1e-12)
    if kind == "PERSP":
        assert view.pixel_angle() == pytest.approx(cam.pixel_angle(), rel=1e-12)


def test_jittered_samples_stay_in_their_pixel_and_any_range_is_the_same():
    cam = CameraModel(matrix_world=_pose(), resolution_x=16, resolution_y=8)
    view = ViewCamera(np.linalg.inv(cam.matrix_world), _window(cam, 0.1, 100.0), 16, 8)
    o, d = view.pixel_rays(0, 128, samples=4, seed=3)
    o2, d2 = view.pixel_rays(40, 50, samples=4, seed=3)
    np.testing.assert_array_equal(d[160:200], d2)
    assert not np.array_equal(d, view.pixel_rays(0, 128, samples=4, seed=4)[1])
    centre = view.pixel_rays(0, 128)[1]
    spread = np.arccos(np.clip(np.einsum("ij,ij->i", d.reshape(128, 4, 3)[:, 0],
                                         centre), -1, 1))
    assert spread.max() < 0.75 * math.sqrt(2) * view.pixel_angle()   # inside the pixel
    assert spread.min() > 0


def test_bad_views_are_refused():
    with pytest.raises(ValueError, match="at least 1x1"):
        ViewCamera(np.eye(4), np.eye(4), 0, 5)
    with pytest.raises(ValueError, match="finite"):
        ViewCamera(np.full((4, 4), np.nan), np.eye(4), 4, 4)
