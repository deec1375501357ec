"""Intel Open Image Denoise, the denoiser Blender ships, called through ctypes.

Blender links OIDN 2 into itself (and the ``bpy`` module carries it in ``bpy/lib``), so
the extension needs no wheel of its own: this module finds that library, calls its C
API on float32 images and returns the denoised colour. The settings are Cycles': the
input passes (colour alone, with albedo, with albedo and normal), the prefilter of the
guiding passes and the quality. Everything runs on the CPU device, in this process.

``available()`` says whether a usable library was found (and why not); ``denoise``
raises :class:`DenoiseError` with one line for the user when OIDN refuses.
"""
from __future__ import annotations

import ctypes
import glob
import os
import sys
from dataclasses import dataclass

import numpy as np

#: OIDN's enums (oidn.h, version 2)
_DEVICE_CPU = 1
_FORMAT_FLOAT3 = 3
_QUALITY = {"FAST": 4, "BALANCED": 5, "HIGH": 6}
#: Cycles' names for the denoiser's inputs and its prefilter of the guiding passes
INPUT_PASSES = ("RGB", "RGB_ALBEDO", "RGB_ALBEDO_NORMAL")
PREFILTERS = ("NONE", "FAST", "ACCURATE")
QUALITIES = tuple(_QUALITY)


class DenoiseError(RuntimeError):
    """OIDN is missing or refused the images (one line for the user)."""


@dataclass(frozen=True)
class DenoiseOptions:
    """Cycles' Denoise settings: ``input_passes`` (``RGB``, ``RGB_ALBEDO``,
    ``RGB_ALBEDO_NORMAL``), ``prefilter`` of the albedo and normal (``NONE``: taken as
    noise-free; ``FAST``: denoised with the colour; ``ACCURATE``: denoised first) and
    ``quality`` (``HIGH``, ``BALANCED``, ``FAST``); ``threads``: 0 = every core."""

    input_passes: str = "RGB_ALBEDO_NORMAL"
    prefilter: str = "ACCURATE"
    quality: str = "HIGH"
    threads: int = 0

    def __post_init__(self):
        for label, value, allowed in (("Input Passes", self.input_passes, INPUT_PASSES),
                                      ("Prefilter", self.prefilter, PREFILTERS),
                                      ("Quality", self.quality, QUALITIES)):
            if value not in allowed:
                raise ValueError(f"Denoising {label} must be one of {', '.join(allowed)}, "
                                 f"got {value!r}")
        if isinstance(self.threads, bool) or int(self.threads) != self.threads \
                or self.threads < 0:
            raise ValueError(f"Denoising threads must be an integer >= 0, got "
                             f"{self.threads!r}")


def _library_names():
    if sys.platform.startswith("win"):
        return ["OpenImageDenoise.dll"]
    if sys.platform == "darwin":
        return ["libOpenImageDenoise.2.dylib", "libOpenImageDenoise.dylib"]
    return ["libOpenImageDenoise.so.2", "libOpenImageDenoise.so"]


def _candidate_folders():
    """Where Blender keeps its libraries: beside the ``bpy`` module (``bpy/lib``) and
    beside the Blender executable (``lib/`` on Linux, the folder itself on Windows,
    ``../Resources/lib`` in a macOS bundle)."""
    folders = []
    try:
        import bpy
        folders.append(os.path.join(os.path.dirname(os.path.abspath(bpy.__file__)), "lib"))
        binary = getattr(bpy.app, "binary_path", "") or ""
        if binary:
            base = os.path.dirname(os.path.abspath(binary))
            folders += [os.path.join(base, "lib"), base,
                        os.path.join(base, os.pardir, "Resources", "lib")]
    except ImportError:
        pass
    return folders


_LIBRARY = None
_LOAD_ERROR = None


def _load():
    """The OIDN library (loaded once), or raise DenoiseError saying where it looked."""
    global _LIBRARY, _LOAD_ERROR
    if _LIBRARY is not None:
        return _LIBRARY
    if _LOAD_ERROR is not None:
        raise DenoiseError(_LOAD_ERROR)
    override = os.environ.get("SYMPLECTIC_OIDN_LIBRARY")
    paths = [override] if override else []
    for folder in _candidate_folders():
        for name in _library_names():
            paths += sorted(glob.glob(os.path.join(folder, name)))
    paths += _library_names()               # already loaded into Blender / on the path
    for path in paths:
        try:
            lib = ctypes.CDLL(path)
            _declare(lib)
        except (OSError, AttributeError):
            continue
        _LIBRARY = lib
        return lib
    _LOAD_ERROR = ("Denoise: Open Image Denoise was not found in this Blender (looked "
                   "beside bpy and the Blender executable); render without Denoise")
    raise DenoiseError(_LOAD_ERROR)


def _declare(lib):
    vp, cp, sz = ctypes.c_void_p, ctypes.c_char_p, ctypes.c_size_t
    signatures = {
        "oidnNewDevice": ([ctypes.c_int], vp),
        "oidnSetDeviceInt": ([vp, cp, ctypes.c_int], None),
        "oidnCommitDevice": ([vp], None),
        "oidnGetDeviceError": ([vp, ctypes.POINTER(cp)], ctypes.c_int),
        "oidnReleaseDevice": ([vp], None),
        "oidnNewFilter": ([vp, cp], vp),
        "oidnSetSharedFilterImage": ([vp, cp, vp, ctypes.c_int, sz, sz, sz, sz, sz], None),
        "oidnSetFilterBool": ([vp, cp, ctypes.c_bool], None),
        "oidnSetFilterInt": ([vp, cp, ctypes.c_int], None),
        "oidnCommitFilter": ([vp], None),
        "oidnExecuteFilter": ([vp], None),
        "oidnReleaseFilter": ([vp], None),
    }
    for name, (args, result) in signatures.items():
        fn = getattr(lib, name)
        fn.argtypes, fn.restype = args, result


def available() -> tuple:
    """(True, "") when OIDN can be used here, else (False, the reason)."""
    try:
        _load()
    except DenoiseError as exc:
        return False, str(exc)
    return True, ""


def _check(lib, device):
    message = ctypes.c_char_p()
    if lib.oidnGetDeviceError(device, ctypes.byref(message)):
        text = (message.value or b"unknown error").decode("utf-8", "replace")
        raise DenoiseError("Denoise: Open Image Denoise failed: " + text.splitlines()[0])


def _image(array, shape) -> np.ndarray:
    out = np.ascontiguousarray(np.asarray(array, np.float32).reshape(shape))
    return np.where(np.isfinite(out), out, 0.0).astype(np.float32)


def _run_filter(lib, device, images: dict, hdr: bool, clean_aux: bool, quality: int):
    """One OIDN "RT" filter over ``images`` (name -> (H,W,3) float32 array, "output"
    among them, written in place)."""
    filt = lib.oidnNewFilter(device, b"RT")
    _check(lib, device)
    try:
        for name, array in images.items():
            h, w = array.shape[:2]
            lib.oidnSetSharedFilterImage(filt, name.encode(), array.ctypes.data,
                                         _FORMAT_FLOAT3, w, h, 0, 0, 0)
        lib.oidnSetFilterBool(filt, b"hdr", hdr)
        lib.oidnSetFilterBool(filt, b"cleanAux", clean_aux)
        lib.oidnSetFilterInt(filt, b"quality", quality)
        lib.oidnCommitFilter(filt)
        _check(lib, device)
        lib.oidnExecuteFilter(filt)
        _check(lib, device)
    finally:
        lib.oidnReleaseFilter(filt)


def denoise(color, albedo=None, normal=None, options: DenoiseOptions = DenoiseOptions()):
    """The denoised (H,W,3) float32 colour of linear HDR ``color`` (H,W,3), guided by
    the first hits' ``albedo`` and ``normal`` (H,W,3) as ``options.input_passes`` asks.
    Non-finite inputs count as 0."""
    lib = _load()
    color = np.asarray(color)
    if color.ndim != 3 or color.shape[2] != 3:
        raise ValueError(f"color must be an (H, W, 3) image, got shape {color.shape}")
    shape = color.shape
    if shape[0] == 0 or shape[1] == 0:
        return np.zeros(shape, np.float32)
    use_albedo = options.input_passes in ("RGB_ALBEDO", "RGB_ALBEDO_NORMAL")
    use_normal = options.input_passes == "RGB_ALBEDO_NORMAL"
    if (use_albedo and albedo is None) or (use_normal and normal is None):
        raise ValueError("denoising with {} needs the albedo{} image".format(
            options.input_passes, " and normal" if use_normal else ""))
    quality = _QUALITY[options.quality]
    device = lib.oidnNewDevice(_DEVICE_CPU)
    if not device:
        raise DenoiseError("Denoise: Open Image Denoise has no CPU device here")
    try:
        if options.threads:
            lib.oidnSetDeviceInt(device, b"numThreads", int(options.threads))
        lib.oidnCommitDevice(device)
        _check(lib, device)
        images = {"color": _image(color, shape)}
        aux = []
        if use_albedo:
            images["albedo"] = np.clip(_image(albedo, shape), 0.0, 1.0)
            aux.append("albedo")
        if use_normal:
            images["normal"] = np.clip(_image(normal, shape), -1.0, 1.0)
            aux.append("normal")
        if options.prefilter == "ACCURATE":    # the guiding passes denoised on their own
            for name in aux:
                clean = np.empty(shape, np.float32)
                _run_filter(lib, device, {name: images[name], "output": clean},
                            hdr=False, clean_aux=False, quality=quality)
                images[name] = clean
        out = np.empty(shape, np.float32)
        images["output"] = out
        _run_filter(lib, device, images, hdr=True,
                    clean_aux=bool(aux) and options.prefilter != "FAST", quality=quality)
        return out
    finally:
        lib.oidnReleaseDevice(device)
