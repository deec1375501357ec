"""Per-pixel diagnostics images (core.render.diagnostics)."""
from types import SimpleNamespace

import numpy as np
import pytest

from symplectic_raytracing import core
from symplectic_raytracing.core import Status
from symplectic_raytracing.core.render import diagnostics
from symplectic_raytracing.core.render.diagnostics import STATUS_COLORS, diagnostic_images, pixel_statistics, strip_height


def fake_result(status, steps=None, error=None):
    status = np.asarray(status, np.uint8).ravel()
    n = len(status)
    return SimpleNamespace(
        status=status,
        steps=np.zeros(n, np.int32) if steps is None else np.asarray(steps).ravel(),
        hamiltonian_error=np.zeros(n) if error is None else np.asarray(error, float).ravel())


def luminance(rgba):
    return rgba[..., 0] * 0.2126 + rgba[..., 1] * 0.7152 + rgba[..., 2] * 0.0722


def data_rows(img, height):
    """The image part above the legend strip (row 0 = bottom of the data)."""
    return img[img.shape[0] - height:]


def test_shapes_dtype_and_names():
    w, h, s = 9, 4, 3
    res = fake_result(np.full(w * h * s, Status.ESCAPED), steps=np.arange(w * h * s),
                      error=np.linspace(1e-12, 1e-6, w * h * s))
    imgs = diagnostic_images(res, w, h, s)
    assert set(imgs) == {"steps", "hamiltonian_error", "status"}
    for name, img in imgs.items():
        assert img.dtype == np.float32 and img.ndim == 3 and img.shape[1:] == (w, 4), name
        assert np.all(np.isfinite(img)), name
    assert imgs["steps"].shape[0] == h + strip_height(w)
    assert imgs["hamiltonian_error"].shape[0] == h + strip_height(w)
    assert imgs["status"].shape[0] >= h + strip_height(w)     # swatches may wrap
    for img in diagnostic_images(res, w, h, s, legend=False).values():
        assert img.shape == (h, w, 4)
    assert strip_height(1920) > strip_height(320)          # the font grows with the image


def test_status_colours_land_on_the_right_pixels_row_zero_at_the_bottom():
    w, h = 5, 3
    status = np.full(w * h, Status.ESCAPED, np.uint8)
    # pixel k = j * W + i, j counted from the bottom
    status[0 * w + 0] = Status.HIT          # bottom-left
    status[0 * w + 4] = Status.FAILED       # bottom-right
    status[2 * w + 0] = Status.CAPTURED     # top-left
    status[1 * w + 2] = Status.MAX_STEPS    # centre
    img = data_rows(diagnostic_images(fake_result(status), w, h)["status"], h)
    for j in range(h):
        for i in range(w):
            np.testing.assert_allclose(img[j, i], STATUS_COLORS[status[j * w + i]], atol=1e-7)
    # the five reasons have five distinct colours
    colours = {STATUS_COLORS[s] for s in (Status.HIT, Status.ESCAPED, Status.CAPTURED,
                                          Status.MAX_STEPS, Status.FAILED)}
    assert len(colours) == 5


def test_samples_failures_win_then_max_steps_then_the_majority():
    s = 3
    per_pixel = [
        (Status.HIT, Status.HIT, Status.ESCAPED),          # majority: HIT
        (Status.HIT, Status.FAILED, Status.ESCAPED),       # any failure: FAILED
        (Status.MAX_STEPS, Status.HIT, Status.HIT),        # any unfinished: MAX_STEPS
        (Status.FAILED, Status.MAX_STEPS, Status.HIT),     # FAILED before MAX_STEPS
        (Status.ESCAPED, Status.CAPTURED, Status.HIT),     # tie: smallest value (HIT)
        (Status.RUNNING, Status.CAPTURED, Status.RUNNING),  # partly traced: CAPTURED
        (Status.RUNNING,) * 3,                              # never traced
    ]
    expect = [Status.HIT, Status.FAILED, Status.MAX_STEPS, Status.FAILED, Status.HIT,
              Status.CAPTURED, Status.RUNNING]
    res = fake_result(np.array(per_pixel).ravel(), steps=np.arange(21),
                      error=np.arange(21) * 1e-9)
    px = pixel_statistics(res, 7, 1, s)
    assert px["status"].tolist() == [expect]
    np.testing.assert_allclose(px["steps"][0], np.arange(21).reshape(7, 3).mean(axis=1))
    np.testing.assert_allclose(px["hamiltonian_error"][0], np.arange(21).reshape(7, 3).max(axis=1) * 1e-9)
    assert px["traced"].tolist() == [[True] * 6 + [False]]
    imgs = diagnostic_images(res, 7, 1, s)
    for name, img in imgs.items():
        row = data_rows(img, 1)[0]
        assert np.all(row[6] == 0.0), name                  # untraced: transparent black
        assert np.all(row[:6, 3] == 1.0), name
    row = data_rows(imgs["status"], 1)[0]
    for i, st in enumerate(expect[:6]):
        np.testing.assert_allclose(row[i], STATUS_COLORS[st], atol=1e-7)


def test_steps_scale_is_logarithmic_and_monotone():
    steps = np.array([0, 1, 2, 5, 10, 30, 100, 300, 1000, 3000, 10000])
    w = len(steps)
    img = data_rows(diagnostic_images(fake_result(np.full(w, Status.ESCAPED), steps=steps),
                                      w, 1)["steps"], 1)[0]
    lum = luminance(img)
    assert np.all(np.diff(lum[1:]) > 0), lum             # strictly brighter with more steps
    np.testing.assert_allclose(img[0], img[1])            # 0 steps shows like 1 step
    # log scale: equal ratios, equal steps along the colour map (1 -> 10 -> 100 ...)
    cmap = diagnostics.colormap(np.array([0.0, 0.25, 0.5, 0.75, 1.0]), "viridis")
    np.testing.assert_allclose(img[[1, 4, 6, 8, 10]], cmap, atol=1e-6)   # range 1..1e4
    custom = diagnostic_images(fake_result(np.full(w, Status.ESCAPED), steps=steps), w, 1,
                               steps_range=(10, 1000))["steps"]
    row = data_rows(custom, 1)[0]
    np.testing.assert_allclose(row[:5], np.repeat(row[4:5], 5, axis=0))    # clipped below
    np.testing.assert_allclose(row[8:], np.repeat(row[8:9], 3, axis=0))    # clipped above


def test_hamiltonian_error_scale_is_log10_clipped_and_monotone():
    err = np.array([0.0, 1e-16, 1e-14, 1e-12, 1e-10, 1e-8, 1e-6, 1e-4, 1e-2, 1.0])
    w = len(err)
    res = fake_result(np.full(w, Status.ESCAPED), error=err)
    row = data_rows(diagnostic_images(res, w, 1, error_range=(-14, -4))["hamiltonian_error"], 1)[0]
    lum = luminance(row)
    assert np.all(np.diff(lum[2:8]) > 0), lum             # inside the range: increasing
    np.testing.assert_allclose(row[0], row[2])             # zero and below the range: lo
    np.testing.assert_allclose(row[1], row[2])
    np.testing.assert_allclose(row[7], row[9])             # above the range: hi
    cmap = diagnostics.colormap(np.array([0.0, 0.2, 0.4, 0.6, 0.8, 1.0]), "inferno")
    np.testing.assert_allclose(row[2:8], cmap, atol=1e-6)
    # default range: the decades the image's errors span, at most 14 (1e-14 ... 1)
    auto = diagnostic_images(res, w, 1)["hamiltonian_error"]
    row = data_rows(auto, 1)[0]
    assert np.all(np.diff(luminance(row[2:])) > 0)
    np.testing.assert_allclose(row[1], row[2])
    with pytest.raises(ValueError, match="error_range"):
        diagnostic_images(res, w, 1, error_range=(-4, -14))


def test_legend_strip_is_drawn_at_the_bottom():
    w, h = 120, 20
    n = w * h
    status = np.where(np.arange(n) % 7 == 0, Status.FAILED, Status.ESCAPED)
    res = fake_result(status, steps=np.arange(n) % 500, error=np.geomspace(1e-13, 1e-5, n))
    for name, img in diagnostic_images(res, w, h).items():
        strip = img[:img.shape[0] - h]
        assert len(strip) >= strip_height(w)
        white = np.all(strip[..., :3] == 1.0, axis=-1)
        assert white.sum() > 50, name                      # text and ticks
        dark = np.all(strip[..., :3] < 0.01, axis=-1)
        assert dark.mean() > 0.4, name                     # on a dark background
        np.testing.assert_array_equal(img[img.shape[0] - h:],
                                      diagnostic_images(res, w, h, legend=False)[name])
        if name != "status":   # a colour bar: a row that runs through the colour map
            bar_rows = [r for r in range(len(strip))
                        if np.ptp(luminance(strip[r, 4:-4])) > 0.3
                        and np.all(np.diff(luminance(strip[r, 4:-4])) >= -1e-6)]
            assert bar_rows, name
    # the status legend shows each reason's swatch
    strip = diagnostic_images(res, w, h)["status"][:-h]
    for st in (Status.HIT, Status.ESCAPED, Status.MAX_STEPS, Status.FAILED):
        assert np.any(np.all(np.abs(strip - np.float32(STATUS_COLORS[st])) < 1e-6, axis=-1)), st


def test_font_has_the_characters_the_legends_use():
    for ch in "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ-.e_|()":
        mask = diagnostics.render_text(ch)
        assert mask.shape == (5, 3) and mask.any(), ch
    assert diagnostics.render_text("1e-12", 2).shape == (10, 2 * (4 * 5 - 1))
    # distinct glyphs for the characters a tick label can hold
    glyphs = {diagnostics.render_text(c).tobytes() for c in "0123456789-.e"}
    assert len(glyphs) == 13


def test_narrow_images_still_get_a_legend():
    w, h = 3, 2
    res = fake_result(np.full(6, Status.HIT), steps=[1, 5, 50, 500, 5000, 2],
                      error=[1e-9] * 6)
    for img in diagnostic_images(res, w, h).values():
        assert img.shape[1] == w and img.shape[0] > h and np.all(np.isfinite(img))


def test_wrong_sizes_are_refused():
    res = fake_result(np.full(10, Status.HIT))
    with pytest.raises(ValueError, match="width \\* height \\* samples"):
        diagnostic_images(res, 3, 3)
    with pytest.raises(ValueError, match=">= 1"):
        diagnostic_images(res, 10, 0)


def test_a_real_trace_marks_failed_and_captured_pixels():
    # Kerr-Schild with a step far too large: Newton fails for rays near the hole
    field = core.fields.schwarzschild(1.0, form="kerr_schild")
    w, h = 8, 6
    i, j = np.meshgrid(np.arange(w), np.arange(h))
    d = np.stack([(i.ravel() + 0.5) / w - 0.5, np.ones(w * h), ((j.ravel() + 0.5) / h - 0.5) * 0.75],
                 axis=1)
    res = core.trace(field, [[0.0, -12.0, 0.0]], d, step=0.6, max_steps=500)
    imgs = diagnostic_images(res, w, h)
    img = data_rows(imgs["status"], h)
    for k, st in enumerate(res.status):
        np.testing.assert_allclose(img[k // w, k % w], STATUS_COLORS[st], atol=1e-7)
    assert (res.status == Status.FAILED).any()
    assert all(np.all(np.isfinite(im)) for im in imgs.values())


def test_the_legend_says_what_the_tracer_recorded():
    w, h = 240, 2
    status = np.full(w * h, Status.HIT)
    steps = np.arange(w * h) + 1
    error = np.geomspace(1e-12, 1e-4, w * h)
    rec = fake_result(status, steps, error)
    a = diagnostic_images(rec, w, h, titles="general")
    b = diagnostic_images(rec, w, h, titles="orbital_plane")
    for kind in ("steps", "hamiltonian_error"):
        assert a[kind].shape == b[kind].shape
        np.testing.assert_array_equal(data_rows(a[kind], h), data_rows(b[kind], h))
        assert not np.array_equal(a[kind], b[kind])          # a different title is drawn
