"""The built extension zip: build, validate, install, enable, render, disable, uninstall.

Runs in a fresh Python process (its own Blender user folders) so the installed copy
never meets the source-tree registration of the other tests. Inside it, the embreex of
the test venv is hidden: the render must use the wheel bundled in the zip.
"""
import json
import os
import platform
import subprocess
import sys
import zipfile

import pytest

pytest.importorskip("bpy")

pytestmark = [pytest.mark.bpy, pytest.mark.slow]   # downloads wheels on the first run

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXTENSION_ID = "symplectic_raytracing"

# Executed in the child process; prints one JSON line with what it saw.
CHILD = r'''
import importlib.machinery, json, os, sys

class OnlyBundledEmbreex:
    """Find embreex only where Blender unpacks extension wheels (.local)."""
    def find_spec(self, name, path=None, target=None):
        if name != "embreex":
            return None
        paths = [p for p in sys.path if os.sep + ".local" + os.sep in p]
        spec = importlib.machinery.PathFinder.find_spec(name, paths)
        if spec is None:
            raise ModuleNotFoundError("embreex (bundled wheel) not found in " + repr(paths))
        return spec

sys.meta_path.insert(0, OnlyBundledEmbreex())
import bpy, addon_utils

zip_path, out_png = sys.argv[1], sys.argv[2]
module = "bl_ext.user_default.symplectic_raytracing"
report = {}
report["install"] = sorted(bpy.ops.extensions.package_install_files(
    filepath=zip_path, repo="user_default", enable_on_install=True))
mod = sys.modules.get(module)
report["module_file"] = getattr(mod, "__file__", None)
report["enabled"] = addon_utils.check(module)[1]
report["registered"] = {name: hasattr(bpy.types, name) for name in (
    "SYMPLECTIC_OT_render", "SYMPLECTIC_OT_add_demo_scene", "SYMPLECTIC_OT_add_preset",
    "SYMPLECTIC_PT_main", "SYMPLECTIC_PT_phenomenon", "SYMPLECTIC_PT_integrator",
    "SYMPLECTIC_PT_output", "SYMPLECTIC_MT_presets", "SYMPLECTIC_MT_demo_scenes")}
report["scene_property"] = hasattr(bpy.types.Scene, "symplectic")
report["presets"] = sorted(os.listdir(os.path.join(os.path.dirname(mod.__file__), "presets",
                                                   "symplectic_raytracing")))

bpy.ops.wm.read_homefile(use_empty=True)
bpy.ops.symplectic.add_demo_scene(demo="schwarzschild")
scene = bpy.context.window.scene
scene.render.resolution_x, scene.render.resolution_y = 32, 24
report["render"] = sorted(bpy.ops.symplectic.render())
image = bpy.data.images[scene.symplectic.image_name]
report["stats"] = {k: image[k] for k in image.keys() if k.startswith("symplectic_")}
import embreex
report["embreex"] = embreex.__file__

bpy.ops.preferences.addon_disable(module=module)
report["after_disable"] = {
    "scene_property": hasattr(bpy.types.Scene, "symplectic"),
    "panel": hasattr(bpy.types, "SYMPLECTIC_PT_main"),
    "operator": "render" in dir(bpy.ops.symplectic),
}
repos = [r.module for r in bpy.context.preferences.extensions.repos]
report["uninstall"] = sorted(bpy.ops.extensions.package_uninstall(
    repo_index=repos.index("user_default"), pkg_id="symplectic_raytracing"))
report["left_behind"] = os.path.exists(os.path.dirname(mod.__file__))
print("REPORT " + json.dumps(report))
'''


def inside(path, folder) -> bool:
    """Whether ``path`` lies in ``folder`` (whole path components: /a/b-1 is not in /a/b,
    which a string prefix would say)."""
    from pathlib import Path
    return Path(os.path.realpath(path)).is_relative_to(os.path.realpath(folder))


def installed_copy(installed, tmp_path, root) -> bool:
    """The installed module is in the test's own folder, not the source checkout (a temp
    folder inside the checkout is still the test's)."""
    return inside(installed, tmp_path) and (not inside(installed, root)
                                            or inside(tmp_path, root))


@pytest.fixture(scope="module")
def built_zip(tmp_path_factory):
    """Build with scripts/build_extension.py; return the zip for this platform."""
    if sys.platform != "linux" or platform.machine() not in ("x86_64", "AMD64"):
        pytest.skip("the install test picks the linux-x64 package")
    out = tmp_path_factory.mktemp("dist")
    # stray, untracked files in the working tree must never reach a zip
    strays = [os.path.join(ROOT, "stray_secret.env"), os.path.join(ROOT, "core", "stray.cache")]
    for path in strays:
        with open(path, "w") as fh:
            fh.write("not for shipping")
    try:
        proc = subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "build_extension.py"),
                               "--output-dir", str(out)],          # per-platform zips: the default
                              capture_output=True, text=True, timeout=600)
    finally:
        for path in strays:
            os.remove(path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    zips = [line for line in proc.stdout.split() if line.endswith(".zip")]
    assert {os.path.basename(z) for z in zips} == {
        "{}-0.1.0-{}.zip".format(EXTENSION_ID, p)
        for p in ("linux_x64", "windows_x64", "macos_arm64", "macos_x64")}
    return next(z for z in zips if z.endswith("linux_x64.zip"))


def test_zip_holds_the_extension_and_only_its_own_wheels(built_zip):
    names = zipfile.ZipFile(built_zip).namelist()
    for required in ("blender_manifest.toml", "__init__.py", "properties.py",
                     "operators/render.py", "pipeline/settings.py", "pipeline/build.py",
                     "operators/demo.py", "core/paths/tracer.py", "core/render/shading.py",
                     "ui/panel.py", "core/__init__.py", "bridge/embree.py",
                     "presets/symplectic_raytracing/schwarzschild.py",
                     "presets/symplectic_raytracing/heat_shimmer.py",
                     "presets/symplectic_raytracing/paper_mirage.py"):
        assert required in names, required
    for name in names:
        assert not name.startswith(("tests/", "scripts/", "docs/", "bench/", ".git", ".venv/",
                                    "dist/", "renders/")), name
        assert "__pycache__" not in name and not name.endswith(".pyc"), name
        assert "stray" not in name and not name.startswith("reference/"), name
    wheels = sorted(n for n in names if n.endswith(".whl"))
    assert len(wheels) == 2 and all("manylinux" in w and "embreex" in w for w in wheels)
    assert not any("numpy" in n for n in names)


def test_install_enable_render_disable_uninstall(built_zip, tmp_path):
    script = tmp_path / "child.py"
    script.write_text(CHILD)
    env = dict(os.environ)
    env["BLENDER_USER_RESOURCES"] = str(tmp_path / "blender")
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    env.pop("PYTHONPATH", None)
    proc = subprocess.run([sys.executable, str(script), built_zip, str(tmp_path / "out.png")],
                          capture_output=True, text=True, timeout=600, cwd=str(tmp_path), env=env)
    lines = [l for l in proc.stdout.splitlines() if l.startswith("REPORT ")]
    assert proc.returncode == 0 and lines, proc.stdout[-4000:] + proc.stderr[-4000:]
    report = json.loads(lines[-1][len("REPORT "):])
    assert report["install"] == ["FINISHED"]
    installed = os.path.realpath(report["module_file"])
    assert installed_copy(installed, tmp_path, ROOT), (installed, str(tmp_path), ROOT)
    assert report["enabled"] and report["scene_property"]
    assert all(report["registered"].values()), report["registered"]
    assert report["presets"] == ["heat_shimmer.py", "kerr_disk.py", "paper_mirage.py", "schwarzschild.py"]
    assert report["render"] == ["FINISHED"]
    stats = report["stats"]
    assert stats["symplectic_rays"] == 32 * 24 and stats["symplectic_complete"]
    assert stats["symplectic_captured_rays"] > 0 and stats["symplectic_failed_rays"] == 0
    assert os.sep + ".local" + os.sep in report["embreex"]     # the bundled wheel
    assert report["after_disable"] == {"scene_property": False, "panel": False,
                                       "operator": False}
    assert report["uninstall"] == ["FINISHED"]
    assert not report["left_behind"]
