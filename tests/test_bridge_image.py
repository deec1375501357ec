"""bridge.image: render images never overwrite a user's image; save round-trips."""
import os

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from symplectic_raytracing.bridge import image as bridge_image  # noqa: E402

pytestmark = pytest.mark.bpy


@pytest.fixture(autouse=True)
def empty_file():
    bpy.ops.wm.read_homefile(use_empty=True)
    yield


def _rgba(h, w, seed=0):
    rng = np.random.default_rng(seed)
    rgba = rng.uniform(0, 1, (h, w, 4)).astype(np.float32)
    rgba[..., 3] = 1
    return rgba


def _pixels(image):
    w, h = image.size
    buf = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(buf)
    return buf.reshape(h, w, 4)


def test_creates_a_tagged_float_image_and_reuses_it():
    first = bridge_image.write_image("Render", _rgba(3, 5))
    assert first.is_float and tuple(first.size) == (5, 3)
    assert bridge_image.is_own_image(first) and first.source == "GENERATED"
    np.testing.assert_array_equal(_pixels(first), _rgba(3, 5))
    again = bridge_image.write_image("Render", _rgba(4, 6, seed=1))   # resized
    assert again == first and len(bpy.data.images) == 1
    assert tuple(again.size) == (6, 4)
    np.testing.assert_array_equal(_pixels(again), _rgba(4, 6, seed=1))


def test_a_users_image_is_never_overwritten():
    user = bpy.data.images.new("Photo", 2, 2)
    user.pixels.foreach_set(np.full(16, 0.25, np.float32))
    before = _pixels(user)
    with pytest.raises(ValueError, match="'Photo'.*another"):
        bridge_image.check_image_name("Photo")
    with pytest.raises(ValueError, match="'Photo'"):
        bridge_image.write_image("Photo", _rgba(2, 2))
    np.testing.assert_array_equal(_pixels(user), before)
    new = bridge_image.write_image("Photo", _rgba(2, 2), bridge_image.NEW)
    assert new.name != "Photo" and bridge_image.is_own_image(new)
    np.testing.assert_array_equal(_pixels(user), before)


def test_bad_arguments():
    with pytest.raises(ValueError, match="overwrite_policy"):
        bridge_image.write_image("X", _rgba(2, 2), "CLOBBER")
    with pytest.raises(ValueError, match="rgba"):
        bridge_image.write_image("X", np.zeros((2, 2, 3), np.float32))
    with pytest.raises(ValueError, match="empty"):
        bridge_image.write_image("  ", _rgba(2, 2))
    assert len(bpy.data.images) == 0


def test_save_png_and_exr_round_trip(tmp_path):
    rgba = _rgba(3, 4)
    rgba[0, 0, :3] = (2.0, 0.5, 0.0)           # over 1: kept by EXR, clipped in PNG
    image = bridge_image.write_image("Render", rgba)
    scenes_before = len(bpy.data.scenes)
    exr, png = str(tmp_path / "r.exr"), str(tmp_path / "r.png")
    bridge_image.save_exr(image, exr)
    bridge_image.save_png(image, png)
    assert len(bpy.data.scenes) == scenes_before and image.source == "GENERATED"
    np.testing.assert_allclose(_pixels(bpy.data.images.load(exr)), rgba, rtol=1e-6)
    loaded = _pixels(bpy.data.images.load(png))        # 16-bit sRGB, read back linear
    np.testing.assert_allclose(loaded, np.clip(rgba, 0, 1), atol=2e-3)
    assert os.path.getsize(png) > 0


def test_show_in_image_editor_without_a_window():
    image = bridge_image.write_image("Render", _rgba(2, 2))
    assert bridge_image.show_in_image_editor(image, bpy.context) == 0


def test_long_and_foreign_image_names_are_refused_or_packed_safely():
    """Issue 23.4: a 252+ character output name lost the render when it was packed (the
    pack file's name was too long); a name Blender would cut is refused up front."""
    with pytest.raises(ValueError, match="300 bytes long; Blender keeps at most 255"):
        bridge_image.check_image_name("x" * 300)
    bridge_image.check_image_name("y" * 255)                 # what Blender keeps: fine
    name = "R" * 254
    image = bridge_image.write_image(name, _rgba(3, 2))
    bridge_image.persist(image)
    assert image.name == name and image.packed_file is not None
    assert len(bridge_image.pack_file_name(name)) <= bridge_image.MAX_PACK_NAME_BYTES
    np.testing.assert_allclose(_pixels(image).reshape(3, 2, 4), _rgba(3, 2), atol=1e-6)
    assert bridge_image.pack_file_name("Bild für Mondlicht") == "Bild_f_r_Mondlicht"
    assert bridge_image.pack_file_name("a" * 300) != bridge_image.pack_file_name("a" * 299)
