"""Write a rendered RGBA array into a Blender Image, show it, save it.

A render goes into a float Image datablock (linear, like Blender's Render Result).
The one rule that matters: never destroy a user's image. An existing image is reused
only when this extension made it (tagged with the custom property ``TAG``); an image
of the same name that the user made is an error that names it. ``check_image_name``
runs the same test up front, so an operator can refuse before tracing anything.
A saved file appears complete or not at all (:func:`save_file`): a full disk or a folder
that cannot be written is one :class:`ImageWriteError` line, never an empty image.
"""
from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import uuid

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


#: the longest datablock name Blender keeps (bytes of UTF-8; a longer one is cut, and the
#: render could no longer be found by the name it was given)
MAX_IMAGE_NAME_BYTES = 255
#: the longest file name (bytes) a packed render gets: file systems allow 255
MAX_PACK_NAME_BYTES = 200


def check_image_name(name: str, overwrite_policy: str = REUSE_OWN) -> None:
    """Raise ValueError if :func:`write_image` would refuse ``name``; changes nothing."""
    import bpy
    _check_policy(overwrite_policy)
    if not name or not name.strip():
        raise ValueError("the output image name is empty")
    size = len(name.encode("utf-8"))
    if size > MAX_IMAGE_NAME_BYTES:
        raise ValueError(f"the output image name is {size} bytes long; Blender keeps at "
                         f"most {MAX_IMAGE_NAME_BYTES}: shorten it")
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
    safe = pack_file_name(image.name)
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


def pack_file_name(name: str) -> str:
    """The file name (without .exr) a render of image ``name`` is packed as: ASCII
    letters, digits and ``-_.``, at most :data:`MAX_PACK_NAME_BYTES` bytes (a long name
    is cut and ends in a hash of the whole, so two long names stay two files)."""
    import hashlib
    safe = "".join(c if (c.isascii() and c.isalnum()) or c in "-_." else "_"
                   for c in name) or "render"
    if len(safe) > MAX_PACK_NAME_BYTES:
        digest = hashlib.sha1(name.encode("utf-8")).hexdigest()[:10]
        safe = safe[:MAX_PACK_NAME_BYTES - 11] + "-" + digest
    return safe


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


class ImageWriteError(OSError):
    """An image file that could not be written; the message is one line naming the
    file and the reason (the path keeps what it had before; no temporary file is left)."""


#: What a complete file starts or ends with, by extension: a disk that fills up in the
#: middle of a write can leave a file with a start and no end.
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PNG_END = b"\x00\x00\x00\x00IEND\xaeB`\x82"    # the IEND chunk, always last
EXR_MAGIC = b"v/1\x01"


def incomplete_file_reason(path: str) -> str | None:
    """Why the file at ``path`` is not a complete image, or None: empty, or (.png / .exr)
    without the bytes every complete file of that kind has."""
    size = os.path.getsize(path)
    if size == 0:
        return "nothing was written (0 bytes)"
    extension = os.path.splitext(path)[1].lower()
    with open(path, "rb") as fh:
        head = fh.read(8)
        fh.seek(max(0, size - len(PNG_END)))
        tail = fh.read()
    if extension == ".png" and not (head == PNG_SIGNATURE and tail == PNG_END):
        return f"the PNG is incomplete ({size} bytes written)"
    if extension == ".exr" and head[:4] != EXR_MAGIC:
        return f"the EXR is incomplete ({size} bytes written)"
    return None


@contextlib.contextmanager
def stderr_captured_into(capture):
    """Point file descriptor 2 at the file ``capture`` meanwhile: Blender's image writers
    print their reason (``path: No space left on device``) on the C stderr, which would
    make a failure more than one line; the caller reads the reason from ``capture``."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):   # no stderr: nothing to keep clean
        yield
        return
    os.dup2(capture.fileno(), 2)
    try:
        yield
    finally:
        sys.stderr.flush()
        os.dup2(saved, 2)
        os.close(saved)


def free_space_is_gone(folder: str) -> bool:
    """Whether ``folder``'s file system is full (one without blocks, /proc, is not)."""
    try:
        stats = os.statvfs(folder)
    except (OSError, AttributeError):      # AttributeError: no statvfs (Windows)
        return False
    return stats.f_blocks > 0 and stats.f_bavail == 0


def open_error(temp: str) -> str | None:
    """Why ``temp`` cannot be created, found by trying (and removing it again)."""
    try:
        with open(temp, "xb"):
            pass
    except FileExistsError:
        return None
    except OSError as exc:
        return exc.strerror or str(exc)
    os.remove(temp)
    return None


def write_failure_reason(error: str, printed: str, temp: str) -> str:
    """The most telling reason for a failed write: what the writer printed about the file
    (``temp: reason``), a full disk, why the file cannot be created, else the first line
    of the exception (Blender's can be 'internal error, see console')."""
    for line in reversed(printed.splitlines()):
        if line.startswith(temp + ": "):
            return line[len(temp) + 2:].strip().rstrip(".")
    if free_space_is_gone(os.path.dirname(temp)):
        return "No space left on device"
    cannot_create = open_error(temp)
    if cannot_create:
        return cannot_create
    first = error.strip().splitlines()[0] if error.strip() else "the write failed"
    return first[len("Error: "):] if first.startswith("Error: ") else first


def save_file(path: str, write) -> None:
    """Call ``write(temporary_path)`` and move the result onto ``path`` only when it is a
    complete file, so a failed write (a full disk, a folder that cannot be written) never
    leaves an empty or partial image under the final name, nor a temporary file. The
    temporary file is in the same folder (same file system: the rename is atomic) and has
    a short name of its own (a long final name fails at the rename, not halfway).
    Raises :class:`ImageWriteError` with one line naming ``path`` and the reason."""
    path = os.path.abspath(path)
    folder = os.path.dirname(path)
    extension = os.path.splitext(path)[1]
    temp = os.path.join(folder, ".symplectic-tmp-{}{}".format(uuid.uuid4().hex[:12], extension))

    def fail(reason: str):
        return ImageWriteError(f"cannot write '{path}': {reason}")

    if os.path.isdir(path):
        raise fail("it is a folder")
    try:
        os.makedirs(folder, exist_ok=True)       # as Blender's writers do
    except OSError as exc:
        raise fail(exc.strerror or str(exc)) from None
    try:
        with tempfile.TemporaryFile() as capture:
            error = ""
            with stderr_captured_into(capture):
                try:
                    write(temp)
                except (RuntimeError, OSError) as exc:
                    error = str(exc) or type(exc).__name__
            capture.seek(0)
            printed = capture.read().decode("utf-8", "replace")
        if error or not os.path.isfile(temp):
            raise fail(write_failure_reason(error, printed, temp))
        if printed:                        # a successful write's messages stay visible
            sys.stderr.write(printed)
            sys.stderr.flush()
        incomplete = incomplete_file_reason(temp)
        if incomplete:
            if free_space_is_gone(folder):
                incomplete = "No space left on device: " + incomplete
            raise fail(incomplete)
        descriptor = os.open(temp, os.O_RDONLY)
        try:
            os.fsync(descriptor)       # a delayed write error (e.g. no space) shows here
        finally:
            os.close(descriptor)
        os.replace(temp, path)
    except ImageWriteError:
        raise
    except OSError as exc:
        raise fail(exc.strerror or str(exc)) from None
    finally:
        if os.path.lexists(temp):
            os.remove(temp)


def _save(image, path: str, file_format: str, color_depth: str) -> None:
    """Save (through :func:`save_file`: complete or not at all) via a throw-away scene,
    so the user's render settings stay untouched.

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
        save_file(bpy.path.abspath(path),
                  lambda temp: image.save_render(temp, scene=scene))
    finally:
        bpy.data.scenes.remove(scene)


def save_png(image, path: str) -> None:
    """16-bit PNG, linear values encoded as sRGB with no view transform (Standard).
    Raises :class:`ImageWriteError` (one line) when the file cannot be written."""
    _save(image, path, "PNG", "16")


def save_exr(image, path: str) -> None:
    """32-bit OpenEXR with the linear values as they are. Raises
    :class:`ImageWriteError` (one line) when the file cannot be written."""
    _save(image, path, "OPEN_EXR", "32")
