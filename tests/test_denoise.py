"""Denoise (issue 21): Open Image Denoise, the one Blender ships, on the finished image,
guided by the first hits' albedo and normal, with Cycles' settings."""
import numpy as np
import pytest

from symplectic_raytracing import core
from symplectic_raytracing.bridge import denoise as dn
from symplectic_raytracing.core.paths.intersect import PlaneIntersector, SphereIntersector, union
from symplectic_raytracing.core.paths.tracer import Tracing
from symplectic_raytracing.core.render.camera import CameraModel
from symplectic_raytracing.core.render.records import Frame, Scene, Transport
from symplectic_raytracing.core.render.shading import Material, ShadingScene, World
from symplectic_raytracing.pipeline import settings as settings_mod
from symplectic_raytracing.pipeline.job import RenderJob

pytestmark = pytest.mark.skipif(not dn.available()[0], reason=dn.available()[1])

W, H = 64, 48


def _stripes(h=128, w=192):
    y, x = np.mgrid[0:h, 0:w]
    return np.stack([(x // 16 % 2) * 0.6 + 0.2, np.full((h, w), 0.4), y / h], -1) \
        .astype(np.float32)


def test_oidn_removes_most_of_the_noise_and_keeps_edges():
    clean = _stripes()
    rng = np.random.default_rng(0)
    noisy = clean * rng.exponential(1.0, clean.shape[:2] + (1,)).astype(np.float32)
    normal = np.zeros_like(clean)
    normal[..., 2] = 1.0
    for options in (dn.DenoiseOptions(), dn.DenoiseOptions("RGB", "NONE", "FAST"),
                    dn.DenoiseOptions("RGB_ALBEDO", "FAST", "BALANCED")):
        out = dn.denoise(noisy, clean, normal, options)
        assert out.shape == clean.shape and out.dtype == np.float32
        assert np.all(np.isfinite(out))
        rmse = np.sqrt(np.mean((out - clean) ** 2))
        assert rmse < 0.15 * np.sqrt(np.mean((noisy - clean) ** 2)), (options, rmse)
    # a flat image stays flat inside; within ~8 px of the edges OIDN itself shifts a
    # noise-free flat image by up to ~15 % (Cycles' own OIDN denoise of a uniform world
    # shows the same corners: measured 0.238 0.440 0.580 for 0.2 0.4 0.6, ours 0.241
    # 0.441 0.579); NaN and inf in the input count as 0, never spread
    flat = np.full((48, 48, 3), 0.5, np.float32)
    out = dn.denoise(flat, flat, normal[:48, :48])
    np.testing.assert_allclose(out[8:-8, 8:-8], flat[8:-8, 8:-8], atol=0.01)
    np.testing.assert_allclose(out, flat, atol=0.1)
    bad = flat.copy()
    bad[3, 4] = np.nan
    bad[20, 20] = np.inf
    assert np.all(np.isfinite(dn.denoise(bad, flat, normal[:48, :48])))


def test_bad_denoise_settings_name_the_setting():
    for kwargs, text in (({"input_passes": "RGBA"}, "Denoising Input Passes"),
                         ({"prefilter": "SLOW"}, "Denoising Prefilter"),
                         ({"quality": "BEST"}, "Denoising Quality"),
                         ({"threads": -1}, "threads")):
        with pytest.raises(ValueError, match=text):
            dn.DenoiseOptions(**kwargs)
    with pytest.raises(ValueError, match="albedo"):
        dn.denoise(np.zeros((4, 4, 3)), None, None)
    with pytest.raises(ValueError, match="H, W, 3"):
        dn.denoise(np.zeros((4, 4)))
    with pytest.raises(settings_mod.SettingsError, match="Denoising Quality"):
        settings_mod.denoise_options({"use_denoising": True, "denoising_quality": "BEST"})
    assert settings_mod.denoise_options({"use_denoising": False}) is None
    assert settings_mod.denoise_options({}) is None       # scripts made before Denoise
    assert settings_mod.denoise_options({"use_denoising": True}) == dn.DenoiseOptions()
    with pytest.raises(ValueError, match="denoising_data"):
        Frame((np.zeros((1, 3)), np.zeros((1, 3))), 1, 1, denoise=dn.DenoiseOptions())


class _Ball(SphereIntersector):
    """The ball as primitive 1 (its own material; the floor plane is primitive 0)."""

    def __call__(self, origins, vectors, tmax):
        hits = super().__call__(origins, vectors, tmax)
        hits.primitive[np.asarray(hits.geometry) >= 0] = 1
        return hits


def _ball_on_floor_job(samples, denoise=None, seed=0, slice_rays=None):
    """A grey ball on a chequered floor under a white world, one diffuse bounce: the
    contact shadow is pure Monte Carlo noise at a few samples."""
    m = np.eye(4)
    m[2, 3] = 1.0
    cam = CameraModel(matrix_world=m, resolution_x=W, resolution_y=H)
    origins, directions = cam.rays(samples, seed=seed)
    checker = np.indices((8, 8)).sum(axis=0) % 2 * 0.6 + 0.2
    texture = np.repeat(checker[..., None], 4, axis=2).astype(np.float32)
    texture[..., 3] = 1.0
    shading = ShadingScene([Material(name="Floor", texture=texture, texture_interpolation="Closest"),
                            Material(name="Ball", base_color=(0.7, 0.3, 0.2))],
                           triangle_material=[0, 1], world=World(color=(1.0, 1.0, 1.0)),
                           triangle_uv=np.array([[[0, 0], [40, 0], [0, 40]],
                                                 [[0, 0], [1, 0], [0, 1]]], np.float32))
    scene = Scene(shading, union(PlaneIntersector((0, 0, 1), 0.0, geometry=0),
                                 _Ball((0.05, 0.0, 0.12), 0.12, geometry=1)))
    return RenderJob(Tracing(core.fields.flat()), scene,
                     Frame((origins, directions), W, H, samples=samples, seed=seed,
                           denoising_data=True, denoise=denoise, slice_rays=slice_rays),
                     Transport(diffuse_bounces=1))


@pytest.mark.slow
def test_a_denoised_render_is_nearer_the_reference_than_the_noisy_one():
    reference = _ball_on_floor_job(256, seed=99)
    reference.run()
    job = _ball_on_floor_job(4, denoise=dn.DenoiseOptions())
    job.run()
    assert job.finish() == [] and job.denoised and job.stats()["denoised"]
    ref = reference.image()[..., :3]
    noisy = job.noisy_rgba.reshape(H, W, 4)[..., :3]
    denoised = job.image()[..., :3]
    e_noisy = np.sqrt(np.mean((noisy - ref) ** 2))
    e_denoised = np.sqrt(np.mean((denoised - ref) ** 2))
    assert e_denoised < 0.5 * e_noisy, (e_noisy, e_denoised)
    np.testing.assert_array_equal(job.image()[..., 3], job.noisy_rgba.reshape(H, W, 4)[..., 3])
    assert job.finish() == []                       # once: finish() does not denoise twice


def test_the_guides_are_the_first_hits_base_colour_and_normal():
    job = _ball_on_floor_job(1)
    job.run()
    albedo = job.pass_buffers["Denoising Albedo"].reshape(H, W, 3)
    normal = job.pass_buffers["Denoising Normal"].reshape(H, W, 3)
    corner = albedo[0, 0]                             # floor, far from the ball
    assert corner[0] == pytest.approx(corner[1]) and corner[0] in (
        pytest.approx(0.2, abs=1e-6), pytest.approx(0.8, abs=1e-6))
    np.testing.assert_allclose(normal[0, 0], [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(albedo[H // 2, W // 2], [0.7, 0.3, 0.2], atol=1e-6)   # ball
    assert np.all(np.abs(np.linalg.norm(normal, axis=2) - 1) < 1e-5)
    assert not job.denoised and job.finish() == []    # no denoise asked: as traced


def test_an_incomplete_render_is_left_as_traced():
    job = _ball_on_floor_job(1, denoise=dn.DenoiseOptions(), slice_rays=W * 4)
    job.step()
    assert not job.finished and job.finish() == [] and not job.denoised
