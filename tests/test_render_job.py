"""operators/job.py: slicing, averaging and statistics of a render, without bpy."""
import numpy as np
import pytest

from symplectic_raytracing import core
from symplectic_raytracing.core.camera import CameraModel
from symplectic_raytracing.core.intersect import PlaneIntersector
from symplectic_raytracing.core.shading import Material, ShadingScene, World
from symplectic_raytracing.operators.job import RenderJob, summary


def camera(width=8, height=6):
    # At z = 1 looking straight down -Z at the plane z = 0 (identity rotation).
    m = np.eye(4)
    m[2, 3] = 1.0
    return CameraModel(matrix_world=m, resolution_x=width, resolution_y=height)


def plane_scene():
    return ShadingScene(materials=[Material(name="Floor", base_color=(0.5, 0.5, 0.5))],
                        triangle_material=[0], world=World(color=(0.1, 0.2, 0.3)))


def job(field=None, samples=1, slice_rays=None, width=8, height=6, **options):
    cam = camera(width, height)
    origins, directions = cam.rays(samples, seed=0)
    return RenderJob(field or core.fields.flat(), origins, directions, width, height, samples,
                     {"method": "strang", **options}, PlaneIntersector((0, 0, 1), 0.0),
                     plane_scene(), slice_rays=slice_rays)


def test_slices_are_whole_pixels_in_order():
    j = job(slice_rays=10, samples=3)          # 3 pixels (9 rays) a slice
    assert j.total == 16 and j.bounds[0] == (0, 3) and j.bounds[-1] == (45, 48)
    steps = 0
    while j.step():
        steps += 1
    assert steps == j.total - 1 and j.finished and not j.step()


def test_partial_job_leaves_untraced_pixels_transparent():
    j = job(slice_rays=16)                     # two rows a slice
    j.step()
    img = j.image()
    assert img.shape == (6, 8, 4)
    assert np.all(img[:2, :, 3] == 1.0) and np.all(img[2:] == 0.0)
    stats = j.stats()
    assert stats["rays"] == 16 and not stats["complete"]
    assert summary(stats).endswith("; 0 rays did not finish (0 max steps, 0 failed) "
                                   "(cancelled after 1/3 slices)")


def test_sliced_render_equals_one_slice_render():
    whole = job()
    whole.run()
    sliced = job(slice_rays=5)
    sliced.run()
    np.testing.assert_array_equal(whole.image(), sliced.image())


def test_samples_are_averaged_per_pixel():
    j = job(samples=4)
    j.run()
    assert j.stats()["rays"] == 8 * 6 * 4 and j.stats()["hit_rays"] == 8 * 6 * 4
    img = j.image()
    np.testing.assert_allclose(img, np.broadcast_to(img[0, 0], img.shape), rtol=1e-6)


def test_statistics_count_statuses_and_steps():
    field = core.fields.medium(core.profiles.expression("1 + 0.01*z"))   # no top: all bent
    j = job(field=field, step=0.05, max_steps=10)
    j.run()
    stats = j.stats()
    assert stats["rays"] == 48 and stats["max_steps_rays"] == 48 and stats["hit_rays"] == 0
    assert stats["mean_steps"] == pytest.approx(10)
    text = summary(stats)
    assert text.startswith("Rendered 8x6, 48 rays in ")
    assert text.endswith("mean 10.0 steps/ray; 48 rays did not finish (48 max steps, 0 failed)")


def test_wrong_number_of_rays_is_refused():
    cam = camera()
    origins, directions = cam.rays(1)
    with pytest.raises(ValueError, match="expected 96 rays"):
        RenderJob(core.fields.flat(), origins, directions, 8, 6, 2, {}, None, plane_scene())
