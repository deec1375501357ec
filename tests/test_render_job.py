"""pipeline/job.py: slicing, averaging and statistics of a render, without bpy."""
import numpy as np
import pytest

from symplectic_raytracing import core
from symplectic_raytracing.core.render.camera import CameraModel
from symplectic_raytracing.core.paths.intersect import PlaneIntersector
from symplectic_raytracing.core.render.shading import Material, ShadingScene, World
from symplectic_raytracing.pipeline.job import RenderJob
from symplectic_raytracing.pipeline.report import summary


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
    return RenderJob(Tracing(field or core.fields.flat(), None, {"method": "strang", **options}),
                     Scene(plane_scene(), PlaneIntersector((0, 0, 1), 0.0)),
                     Frame((origins, directions), width, height, samples=samples,
                           slice_rays=slice_rays))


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
    field = core.fields.medium(core.paths.profiles.expression("1 + 0.01*z"))   # no top: all bent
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
        RenderJob(Tracing(core.fields.flat(), None, {}), Scene(plane_scene(), None), Frame((origins, directions), 8, 6, samples=2))


# ------------------------------------------------------------ every core (issue 9)
from symplectic_raytracing.pipeline.parallel import ParallelRun  # noqa: E402


from symplectic_raytracing.core.paths.tracer import Tracing
from symplectic_raytracing.core.render.records import Frame, Scene
def bent_job(slice_rays=12, width=8, height=6, samples=2):
    """A medium that bends the rays, so every slice does real integration steps."""
    field = core.fields.medium(core.paths.profiles.expression("1 + 0.05*z*z"))
    return job(field, samples=samples, slice_rays=slice_rays, width=width, height=height,
               step=0.05, max_steps=400)


@pytest.mark.parametrize("mode", ["processes", "threads"])
def test_parallel_render_is_bit_identical_to_a_single_core_one(mode, monkeypatch):
    single = bent_job()
    single.run()
    if mode == "threads":      # what a platform without fork gets
        monkeypatch.setattr("multiprocessing.get_all_start_methods", lambda: ["spawn"])
    parallel = bent_job()
    run = ParallelRun(parallel, workers=2).start()
    assert run.mode == mode
    run.wait()
    assert parallel.finished and parallel.stats()["slices_done"] == parallel.total == 8
    np.testing.assert_array_equal(parallel.image(), single.image())
    assert parallel.stats()["rays"] == single.stats()["rays"]
    assert parallel.steps == single.steps and parallel.max_h_error == single.max_h_error


def test_one_worker_traces_inline_one_slice_per_poll():
    j = bent_job()
    run = ParallelRun(j, workers=1).start()
    assert run.mode == "inline"
    assert run.poll() and j.done == 1


class _Slow:
    """An intersector that takes ``delay`` seconds per call (a slow field or scene)."""

    def __init__(self, delay):
        self.delay = delay
        self.inner = PlaneIntersector((0, 0, 1), 0.0)

    def __call__(self, o, v, t):
        import time
        time.sleep(self.delay)
        return self.inner(o, v, t)


def test_cancel_answers_at_once_and_keeps_what_was_traced():
    import time
    j = job(slice_rays=16)
    j.intersect = _Slow(0.0)
    j.step()                                     # one slice traced before the workers
    j.intersect = _Slow(30.0)                    # every further slice would take 30 s
    run = ParallelRun(j, workers=2).start()
    time.sleep(0.3)
    assert run.poll()                            # polling never waits for a slice
    t0 = time.perf_counter()
    run.cancel()
    assert time.perf_counter() - t0 < 0.5
    assert j.done == 1 and not j.finished
    img = j.image()
    assert np.all(img[:2, :, 3] == 1.0) and np.all(img[2:] == 0.0)


def test_a_worker_error_reaches_the_caller():
    j = job(slice_rays=16)

    def broken(*_args, **_kwargs):
        raise RuntimeError("numerics bug")
    j.trace = broken
    run = ParallelRun(j, workers=2).start()
    with pytest.raises(RuntimeError, match="numerics bug"):
        run.wait()
    run.cancel()


# ------------------------------------------------ memory bounded by the slice (issue 11)
def test_a_streamed_job_equals_the_array_job_and_keeps_memory_to_the_slice():
    import tracemalloc
    cam = camera(96, 64)
    field = core.fields.medium(core.paths.profiles.expression("1 + 0.05*z*z"))
    opts = {"method": "strang", "step": 0.05, "max_steps": 60}

    def make(streamed):
        rays = ((lambda p0, p1: cam.pixel_rays(p0, p1, 4, 0)) if streamed
                else cam.rays(4, 0))
        return RenderJob(Tracing(field, None, opts),
                         Scene(plane_scene(), PlaneIntersector((0, 0, 1), 0.0)),
                         Frame(rays, 96, 64, samples=4, slice_rays=1024))
    tracemalloc.start()
    arrays = make(False)
    arrays.run()
    _cur, peak_arrays = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    tracemalloc.start()
    streamed = make(True)
    streamed.run()
    _cur, peak_streamed = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    np.testing.assert_array_equal(streamed.image(), arrays.image())
    rays_bytes = 96 * 64 * 4 * 48                 # origins + directions of every ray
    assert peak_arrays - peak_streamed > 0.7 * rays_bytes, (peak_arrays, peak_streamed)




# ------------------------------------- slices sized by rays, not by rows (issue 23.3)
def test_engine_slices_are_row_segments_when_a_row_holds_more_rays_than_a_slice():
    """A 1920-wide render at 4096 samples put 7.9 M rays in one engine slice (a whole
    row) and 1.8 GB in each worker: a slice is now at most ``slice_rays`` rays, cut at
    row ends, and the image is the same as sliced any other way."""
    cam = camera(12, 4)
    origins, directions = cam.rays(8, seed=0)

    def make(row_aligned, slice_rays):
        return RenderJob(Tracing(core.fields.flat(), None, {"method": "strang"}),
                         Scene(plane_scene(), PlaneIntersector((0, 0, 1), 0.0)),
                         Frame((origins, directions), 12, 4, samples=8, seed=0,
                               row_aligned=row_aligned, slice_rays=slice_rays))
    rows = make(True, 96)                      # a row (12 px x 8 samples) fits: rows
    assert rows.bounds == [(0, 12), (12, 24), (24, 36), (36, 48)]
    segments = make(True, 40)                  # 5 px a slice, cut at each row's end
    assert segments.bounds[:3] == [(0, 5), (5, 10), (10, 12)] and segments.total == 12
    for p0, p1 in segments.bounds:
        assert p0 // 12 == (p1 - 1) // 12 and (p1 - p0) * 8 <= 40
    plain = make(False, 1000)
    for j in (rows, segments, plain):
        j.run()
    np.testing.assert_array_equal(segments.image(), plain.image())
    np.testing.assert_array_equal(rows.image(), plain.image())
