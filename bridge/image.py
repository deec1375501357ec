"""Write a rendered RGBA array into a Blender Image, show it, save it.

A render goes into a float Image datablock (linear, like Blender's Render Result).
The one rule that matters: never destroy a user's image. An existing image is reused
only when this extension made it (tagged with the custom property ``TAG``); an image
of the same name that the user made is an error that names it. ``check_image_name``
runs the same test up front, so an operator can refuse before tracing anything.
"""
from __future__ import annotations

import numpy as np

#: Custom property that marks an Image as one this extension created.
TAG = "symplectic_render"

#: ``overwrite_policy`` values of :func:`write_image`.
REUSE_OWN = "REUSE_OWN"   # overwrite our own image of that name; refuse a user image
NEW = "NEW"               # always a new datablock (Blender appends .001 on a clash)
POLICIES = (REUSE_OWN, NEW)


def is_own_image(image) -> bool:
    """Whether ``image`` was created by this extension (and may be overwritten)."""
    return bool(image.get(TAG, False))


def _check_policy(overwrite_policy: str) -> None:
    if overwrite_policy not in POLICIES:
        raise ValueError(f"overwrite_policy must be one of {POLICIES}, "
                         f"got {overwrite_policy!r}")


def check_image_name(name: str, overwrite_policy: str = REUSE_OWN) -> None:
    """Raise ValueError if :func:`write_image` would refuse ``name``; changes nothing."""
    import bpy
    _check_policy(overwrite_policy)
    if not name or not name.strip():
        raise ValueError("the output image name is empty")
    existing = bpy.data.images.get(name)
    if overwrite_policy == REUSE_OWN and existing is not None and not is_own_image(existing):
        raise ValueError(f"an image named '{name}' already exists and was not made by "
                         "Symplectic Ray Tracing; choose another output image name "
                         f"(e.g. '{name} Symplectic') so it is not overwritten")


def _check_pixels(rgba) -> np.ndarray:
    arr = np.asarray(rgba, dtype=np.float32)
    if arr.ndim != 3 or arr.shape[2] != 4 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise ValueError(f"rgba must be an (H, W, 4) array, got shape {arr.shape}")
    return np.ascontiguousarray(arr)


def write_image(name: str, rgba, overwrite_policy: str = REUSE_OWN):
    """Write (H, W, 4) linear RGBA (row 0 = bottom) into a float Image; return it.

    ``REUSE_OWN`` (default) overwrites this extension's earlier image of that name
    (resizing it when needed) and raises ValueError for a user's image; ``NEW``
    always makes a new datablock.
    """
    import bpy
    check_image_name(name, overwrite_policy)
    pixels = _check_pixels(rgba)
    height, width = pixels.shape[:2]
    image = bpy.data.images.get(name) if overwrite_policy == REUSE_OWN else None
    if image is None:
        image = bpy.data.images.new(name, width, height, alpha=True, float_buffer=True)
        image[TAG] = True
    else:
        if not image.is_float:
            image.use_generated_float = True
        if tuple(image.size) != (width, height):
            image.scale(width, height)
    image.pixels.foreach_set(pixels.ravel())
    image.update()
    return image


def persist(image) -> None:
    """Pack ``image`` into the .blend as a 32-bit linear OpenEXR, so the render survives
    save and reopen (a generated image's pixels are not saved). The image becomes a
    packed FILE image named ``//<name>.exr`` (what *Image > Unpack* would write);
    writing it again later repacks. It keeps a fake user, so an image no editor shows
    is still saved. Exact for the alpha 0 / 1 the tracer writes (EXR stores
    premultiplied colours)."""
    import os
    import tempfile
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in image.name) or "render"
    with tempfile.TemporaryDirectory(prefix="symplectic-pack-") as folder:
        path = os.path.join(folder, safe + ".exr")
        save_exr(image, path)
        if image.packed_file is not None:
            image.unpack(method='REMOVE')
        image.source = 'FILE'
        image.filepath_raw = path
        image.file_format = 'OPEN_EXR'
        image.colorspace_settings.name = "Linear Rec.709"
        image.reload()
        image.pack()
        image.filepath_raw = "//" + safe + ".exr"
    image.use_fake_user = True
    image.use_view_as_render = True       # the Image Editor applies the scene's view


def show_in_image_editor(image, context) -> int:
    """Show ``image`` in every open Image Editor; returns how many were set."""
    count = 0
    window_manager = context.window_manager
    for window in window_manager.windows:
        for area in window.screen.areas:
            if area.type != "IMAGE_EDITOR":
                continue
            area.spaces.active.image = image
            area.tag_redraw()
            count += 1
    return count


def _save(image, path: str, file_format: str, color_depth: str) -> None:
    """Save through a throw-away scene, so the user's render settings stay untouched.

    ``save_render`` writes a copy (the image stays GENERATED, unlike
    ``filepath_raw`` + ``save()``), with the given format and the 'Standard' view
    transform, so a PNG shows the colours the tracer computed and an EXR holds
    the linear values exactly. (``Image.save`` of a float image to EXR does not.)
    """
    import bpy
    scene = bpy.data.scenes.new("Symplectic save settings (temporary)")
    try:
        settings = scene.render.image_settings
        settings.file_format = file_format
        settings.color_mode = "RGBA"
        settings.color_depth = color_depth
        view = scene.view_settings
        view.view_transform = "Standard"
        view.look = "None"
        view.exposure = 0.0
        view.gamma = 1.0
        view.use_curve_mapping = False
        image.save_render(bpy.path.abspath(path), scene=scene)
    finally:
        bpy.data.scenes.remove(scene)


def save_png(image, path: str) -> None:
    """16-bit PNG, linear values encoded as sRGB with no view transform (Standard)."""
    _save(image, path, "PNG", "16")


def save_exr(image, path: str) -> None:
    """32-bit OpenEXR with the linear values as they are."""
    _save(image, path, "OPEN_EXR", "32")
