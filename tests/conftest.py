"""Test session set-up shared by every test module.

Blender writes preferences, caches and extensions into the user's home unless told
otherwise: point it at throw-away folders *before* anything imports bpy.
"""
import atexit
import os
import shutil
import tempfile

_TMP = tempfile.mkdtemp(prefix="symplectic-tests-")
atexit.register(shutil.rmtree, _TMP, ignore_errors=True)     # leave no folder behind
os.environ.setdefault("BLENDER_USER_RESOURCES", os.path.join(_TMP, "blender"))
os.environ.setdefault("XDG_CACHE_HOME", os.path.join(_TMP, "cache"))
os.environ.setdefault("MPLCONFIGDIR", os.path.join(_TMP, "matplotlib"))
os.makedirs(os.environ["BLENDER_USER_RESOURCES"], exist_ok=True)
os.makedirs(os.environ["XDG_CACHE_HOME"], exist_ok=True)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXTENSION_ID = "symplectic_raytracing"

# The repository root is the extension package. Tests import it under its extension id
# (``from symplectic_raytracing import core``), so every relative import inside it is
# the one Blender runs; scripts/setup.sh links the root into the venv under that name.
try:
    import symplectic_raytracing as _package
except ImportError:
    raise SystemExit("package 'symplectic_raytracing' not importable: run "
                     "`bash scripts/setup.sh` and the tests with .venv/bin/python") from None
if os.path.realpath(os.path.dirname(_package.__file__)) != os.path.realpath(ROOT):
    raise SystemExit(f"'symplectic_raytracing' is {os.path.dirname(_package.__file__)}, not "
                     f"this checkout ({ROOT}): run `bash scripts/setup.sh` here")


# --------------------------------------------------------------------------- fixtures
import pytest  # noqa: E402

EXTENSION_MODULE = "bl_ext.user_default." + EXTENSION_ID


@pytest.fixture(scope="session")
def symplectic_extension():
    """The extension enabled straight from this source tree, once per session.

    The repository is symlinked into the user extension repository (under the
    throw-away BLENDER_USER_RESOURCES above) and enabled as Blender would; yields the
    module name (``bl_ext.user_default.symplectic_raytracing``).
    """
    bpy = pytest.importorskip("bpy")
    import addon_utils
    repo = bpy.utils.user_resource('EXTENSIONS', path="user_default", create=True)
    link = os.path.join(repo, EXTENSION_ID)
    if not os.path.lexists(link):
        os.symlink(ROOT, link, target_is_directory=True)
    addon_utils.extensions_refresh(ensure_wheels=True)
    addon_utils.enable(EXTENSION_MODULE, default_set=True, handle_error=None)
    assert hasattr(bpy.types.Scene, "symplectic"), "extension did not register"
    yield EXTENSION_MODULE
    addon_utils.disable(EXTENSION_MODULE, default_set=True, handle_error=None)
    os.unlink(link)


class EnabledPackage:
    """The enabled extension package as Blender imported it (``bl_ext.user_default.
    symplectic_raytracing``): its modules are attributes, ``ext.pipeline.settings``.
    Looked up in ``sys.modules`` on every access, so a disable/enable cycle that
    re-imports the package is followed."""

    def __init__(self, name):
        self.module = name

    def __getattr__(self, attr):
        import sys
        return getattr(sys.modules[self.module], attr)


@pytest.fixture(scope="module")
def engine_ext(symplectic_extension):
    """The enabled package with the render engine keeping its last pixels and passes
    (``operators.engine.LAST_RENDER``), for the test modules that read F12's result."""
    e = EnabledPackage(symplectic_extension)
    e.operators.engine.KEEP_BUFFERS = True
    yield e
    e.operators.engine.KEEP_BUFFERS = False


@pytest.fixture
def empty_engine_file(engine_ext):
    """An empty Blender file for each test of a module that renders with the engine
    (``pytestmark = pytest.mark.usefixtures("empty_engine_file")``); the enabled
    package is ``engine_ext``."""
    import bpy
    bpy.ops.wm.read_homefile(use_empty=True)
    yield engine_ext


def f12(ext) -> dict:
    """F12 with the engine (``bpy.ops.render.render``), asserted finished and ok; the
    engine's ``LAST_RENDER`` record of it."""
    import bpy
    assert bpy.ops.render.render() == {'FINISHED'}
    last = ext.operators.engine.LAST_RENDER
    assert last.get("ok"), last.get("error")
    return last


def bump_term(smooth, mapped, to_light) -> float:
    """Cycles' bump shadowing term for a diffuse closure, one direction at a time,
    written out from ``bump_shadowing_term`` (kernel/closure/bsdf.h, Blender 5.0, Bump
    Map Correction on): the reference the vectorised core.render.shading.bump_shadowing is
    tested against."""
    import math
    ns, n, wi = (tuple(float(c) for c in v) for v in (smooth, mapped, to_light))
    norm = math.sqrt(sum(c * c for c in wi))
    wi = tuple(c / norm for c in wi)
    if ns == n:
        return 1.0
    dot = lambda a, b: sum(x * y for x, y in zip(a, b))  # noqa: E731
    cos_si, cos_sn, cos_ni = dot(ns, wi), dot(ns, n), dot(n, wi)
    if cos_si * cos_sn * cos_ni < 0.0:
        return 0.0
    cos_i, cos_d = abs(cos_si), abs(cos_sn)
    if cos_d >= 1.0 or cos_i >= 1.0:
        return 1.0
    if cos_i < 1e-6:
        return 0.0
    alpha2 = min(max(0.125 * (1.0 / cos_d ** 2 - 1.0), 0.0), 1.0)
    lam = (math.sqrt(1.0 + alpha2 * (1.0 / cos_i ** 2 - 1.0)) - 1.0) / 2.0
    return 1.0 / (1.0 + lam)
