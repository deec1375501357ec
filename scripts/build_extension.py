"""Build the extension zip: fetch the embreex wheels, list them in the manifest, pack, validate.

Usage (from anywhere; paths are relative to the repository root)::

    .venv/bin/python scripts/build_extension.py                 # one zip per platform (default)
    .venv/bin/python scripts/build_extension.py --single-zip    # one zip with every wheel
    .venv/bin/python scripts/build_extension.py --offline       # use wheels/ as it is

Only what git tracks is packed (``git ls-files``, staged into a temporary folder with the
wheels and the manifest), so stray files in a working tree (keys, caches, renders) never
reach a zip; the manifest's exclude patterns then leave out tests and references. A tree
without git (a source tarball) is walked instead: dot-folders, caches, environments and
build outputs are skipped and the manifest's exclude patterns applied.

The wheels are downloaded with ``pip download`` into ``wheels/`` (git-ignored, reused on the
next run). numpy ships with Blender and is never bundled. The packer is Blender's own
``blender_ext.py`` (stdlib only), taken from the ``bpy`` wheel or from ``$BLENDER_EXT``.
The last lines printed are the paths of the zips, one a line.
"""
from __future__ import annotations

import argparse
import glob
import importlib.util
import json
import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MANIFEST = os.path.join(ROOT, "blender_manifest.toml")
WHEEL_DIR = os.path.join(ROOT, "wheels")

# What is bundled: one package, for these CPython versions (Blender 4.2-5.0 use 3.11,
# 5.1+ uses 3.13; Blender skips wheels for another Python) ...
PACKAGES = ("embreex==4.4.0.post1",)
PYTHONS = ("3.11", "3.13")
# ... and these platforms: Blender's platform name -> the wheel platform tag to request.
# embreex has no wheels for linux-arm64 or windows-arm64, so those are not offered.
PLATFORMS = {
    "linux-x64": "manylinux_2_28_x86_64",
    "windows-x64": "win_amd64",
    "macos-arm64": "macosx_13_0_arm64",
    "macos-x64": "macosx_13_0_x86_64",
}


def blender_ext_path() -> str:
    """Blender's extension packer: ``$BLENDER_EXT`` or the copy inside the bpy wheel."""
    env = os.environ.get("BLENDER_EXT")
    if env:
        return env
    spec = importlib.util.find_spec("bpy")  # locates the wheel without importing Blender
    if spec is None or not spec.submodule_search_locations:
        sys.exit("bpy is not installed in this Python; set BLENDER_EXT to blender_ext.py")
    base = spec.submodule_search_locations[0]
    found = sorted(glob.glob(os.path.join(base, "*", "scripts", "addons_core", "bl_pkg", "cli",
                                          "blender_ext.py")))
    if not found:
        sys.exit("blender_ext.py not found under " + base)
    return found[-1]


def _wheel_glob(requirement: str, python: str, platform_tag: str) -> str:
    name, version = requirement.split("==")
    cp = "cp" + python.replace(".", "")
    # pip may save a wheel under a compound tag such as manylinux_2_27_x86_64.manylinux_2_28_x86_64.
    return os.path.join(WHEEL_DIR, "{}-{}-{}-{}-*{}*.whl".format(name, version, cp, cp, platform_tag))


def fetch_wheels(platforms: list[str], offline: bool) -> list[str]:
    """Download (unless cached) every package for every Python and platform; return their paths."""
    os.makedirs(WHEEL_DIR, exist_ok=True)
    wheels = []
    for requirement in PACKAGES:
        for python in PYTHONS:
            for platform in platforms:
                tag = PLATFORMS[platform]
                pattern = _wheel_glob(requirement, python, tag)
                if not glob.glob(pattern):
                    if offline:
                        sys.exit("missing wheel (offline): " + pattern)
                    cp = "cp" + python.replace(".", "")
                    cmd = [sys.executable, "-m", "pip", "download", requirement,
                           "--only-binary=:all:", "--no-deps", "--quiet",
                           "--python-version", python, "--implementation", "cp", "--abi", cp,
                           "--platform", tag, "--dest", WHEEL_DIR]
                    print("downloading", requirement, cp, tag, file=sys.stderr, flush=True)
                    subprocess.run(cmd, check=True)
                found = sorted(glob.glob(pattern))
                if not found:
                    sys.exit("pip saved no wheel matching " + pattern)
                wheels.append(found[-1])
    return wheels


def _toml_list(key: str, values: list[str]) -> str:
    lines = "".join('  "{}",\n'.format(v) for v in values)
    return "{} = [\n{}]".format(key, lines)


def rewrite_manifest(wheels: list[str], platforms: list[str]) -> None:
    """Replace the ``wheels = [...]`` and ``platforms = [...]`` lists (written only if changed)."""
    with open(MANIFEST, encoding="utf-8") as fh:
        text = fh.read()
    rel = sorted("./wheels/" + os.path.basename(w) for w in wheels)
    new = text
    for key, values in (("wheels", rel), ("platforms", [p for p in PLATFORMS if p in platforms])):
        block = _toml_list(key, values)
        pattern = re.compile(r"^{} = \[.*?\]".format(key), re.S | re.M)
        if pattern.search(new):
            new = pattern.sub(lambda _m: block, new, count=1)
        else:
            # Top-level keys must come before the first [table].
            head, sep, tail = new.partition("\n[")
            new = head.rstrip("\n") + "\n\n" + block + "\n" + sep + tail
    if new != text:
        with open(MANIFEST, "w", encoding="utf-8") as fh:
            fh.write(new)
        print("updated", os.path.relpath(MANIFEST, ROOT), file=sys.stderr)


#: folders never packed from a tree without git (besides every dot-folder): caches,
#: environments, build outputs
WALK_SKIPPED = {"__pycache__", ".venv", "venv", "dist", "wheels", "renders", "tmp", "build",
                "node_modules"}


def tracked_files(root: str = ROOT) -> list[str]:
    """The repository's tracked files (relative paths), from git."""
    proc = subprocess.run(["git", "-C", root, "ls-files", "-z"], capture_output=True)
    if proc.returncode != 0:
        sys.exit("git ls-files failed in {}: {}".format(
            root, proc.stderr.decode(errors="replace").strip()))
    return [p for p in proc.stdout.decode().split("\0") if p]


def exclude_patterns(root: str = ROOT) -> list[str]:
    """The manifest's ``[build] paths_exclude_pattern`` (what the packer leaves out)."""
    import tomllib
    with open(os.path.join(root, "blender_manifest.toml"), "rb") as fh:
        return list(tomllib.load(fh).get("build", {}).get("paths_exclude_pattern", []))


def excluded(rel: str, patterns: list[str]) -> bool:
    """Whether ``rel`` (a file's path, '/'-separated) matches one of the gitignore-style
    ``patterns`` the manifest uses: a leading '/' anchors at the root, a trailing '/'
    names a folder, anything else matches a name at any depth."""
    import fnmatch
    parts = rel.split("/")
    for pattern in patterns:
        folder = pattern.endswith("/")
        body = pattern.strip("/")
        if pattern.startswith("/"):
            candidates = ["/".join(parts[:k]) for k in range(1, len(parts) + (not folder))]
        else:
            candidates = parts[:-1] if folder else parts
        if any(fnmatch.fnmatchcase(c, body) for c in candidates):
            return True
    return False


def walked_files(root: str = ROOT) -> list[str]:
    """The files of a tree without git (a source tarball): everything but dot-folders and
    dot-files (``.env`` keys, ``.git``), :data:`WALK_SKIPPED` and what the manifest's
    exclude patterns name."""
    patterns = exclude_patterns(root)
    out = []
    for base, dirs, names in os.walk(root):
        dirs[:] = sorted(d for d in dirs if not d.startswith(".") and d not in WALK_SKIPPED)
        for name in sorted(n for n in names if not n.startswith(".")):   # .env, .git
            rel = os.path.relpath(os.path.join(base, name), root).replace(os.sep, "/")
            if not excluded(rel, patterns):
                out.append(rel)
    return out


def source_files(root: str = ROOT) -> list[str]:
    """What may be packed: the tracked files where ``root`` is a git checkout (stray,
    untracked files never reach a zip), else the walked tree (:func:`walked_files`)."""
    import shutil
    if os.path.exists(os.path.join(root, ".git")) and shutil.which("git"):
        return tracked_files(root)
    print("no git checkout at {}: packing the files found there (the manifest's "
          "exclude patterns applied)".format(root), file=sys.stderr)
    return walked_files(root)


def stage(folder: str, wheels: list[str]) -> None:
    """Copy the source files, the wheels and the (rewritten) manifest into ``folder``."""
    import shutil
    for rel in source_files():
        src = os.path.join(ROOT, rel)
        if not os.path.isfile(src):       # deleted in the working tree
            continue
        dst = os.path.join(folder, rel)
        os.makedirs(os.path.dirname(dst), exist_ok=True)
        shutil.copy2(src, dst)
    os.makedirs(os.path.join(folder, "wheels"), exist_ok=True)
    for wheel in wheels:
        shutil.copy2(wheel, os.path.join(folder, "wheels", os.path.basename(wheel)))
    shutil.copy2(MANIFEST, os.path.join(folder, "blender_manifest.toml"))


def build(output_dir: str, split_platforms: bool, wheels: list[str]) -> list[str]:
    import tempfile
    ext = blender_ext_path()
    os.makedirs(output_dir, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="symplectic-build-") as folder:
        stage(folder, wheels)
        return _build(ext, folder, output_dir, split_platforms)


def _build(ext: str, source: str, output_dir: str, split_platforms: bool) -> list[str]:
    cmd = [sys.executable, ext, "build", "--source-dir", source, "--output-dir", output_dir,
           "--output-type", "JSON"]
    if split_platforms:
        cmd.append("--split-platforms")
    proc = subprocess.run(cmd, capture_output=True, text=True)
    zips = []
    for line in proc.stdout.splitlines():   # JSON messages: ["STATUS", "building: <zip>"]
        try:
            kind, message = json.loads(line)
        except ValueError:
            continue
        if kind == "STATUS" and message.startswith("building: "):
            zips.append(os.path.join(output_dir, message[len("building: "):]))
    if proc.returncode != 0 or not zips or not all(os.path.isfile(z) for z in zips):
        sys.stderr.write(proc.stdout + proc.stderr)
        sys.exit("blender_ext build failed")
    for path in zips:
        check = subprocess.run([sys.executable, ext, "validate", path], capture_output=True, text=True)
        if check.returncode != 0:
            sys.stderr.write(check.stdout + check.stderr)
            sys.exit("blender_ext validate failed for " + path)
    return [os.path.abspath(p) for p in zips]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--output-dir", default=os.path.join(ROOT, "dist"),
                        help="where the zip(s) go (default: dist/)")
    parser.add_argument("--split-platforms", action="store_true",
                        help="one zip per platform, each with only its own wheels (the "
                             "default; kept for old command lines)")
    parser.add_argument("--single-zip", action="store_true",
                        help="one zip for every platform, with all the wheels")
    parser.add_argument("--offline", action="store_true",
                        help="do not download; fail if a wheel is missing from wheels/")
    args = parser.parse_args(argv)

    platforms = list(PLATFORMS)
    wheels = fetch_wheels(platforms, args.offline)
    rewrite_manifest(wheels, platforms)
    for path in build(os.path.abspath(args.output_dir), not args.single_zip, wheels):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
