"""Headless renders with the Symplectic Ray Tracing extension.

Inside Blender (arguments after ``--``)::

    blender --background [scene.blend] --python scripts/render.py -- \\
        --preset schwarzschild --resolution 512 512 --output out.png

or with the ``bpy`` module (Blender as a Python module)::

    .venv/bin/python scripts/render.py --preset heat_shimmer --resolution 480 270 --output hs.exr
    .venv/bin/python scripts/render.py --all-demos --output-dir renders --resolution 480 270
    .venv/bin/python scripts/render.py --preset heat_shimmer --frames 1 12 --output hs.png
        # -> hs_0001.png ... hs_0012.png (scene.frame_current follows, so does the
        #    medium's time: frame / fps seconds)

Without a .blend file (Blender's default startup file) the demo scene matching
``--preset`` is built; with one (``blender file.blend`` or ``--blend file.blend``) its
scene is rendered, with ``--preset`` (a shipped preset name or a preset .py file) applied
first. The extension is enabled straight from this source tree: the repository is
symlinked into the user extension repository (and removed again afterwards if this script
put it there). With the bpy module, Blender's user folders go to a temporary directory
unless ``BLENDER_USER_RESOURCES`` is set. Outputs are PNG (16-bit, view transform
Standard) or OpenEXR (32-bit linear), chosen by the file extension.
Exit status: 0 when every render finished with every ray, 1 otherwise (--allow-unfinished
accepts rays that ran out of steps or failed), 2 for an option the script refuses before
rendering (a value out of its range, a --blend or --output path that cannot be used).
Every refusal and failure is one line on stderr. An image file appears complete or not at
all: it is written under a temporary name in its folder and renamed when it is whole.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXTENSION_ID = "symplectic_raytracing"
REPO = "user_default"
DEMOS = ("schwarzschild", "heat_shimmer", "paper_mirage", "kerr_disk")


def parse_args(argv: list[str], methods=()) -> argparse.Namespace:
    """``methods``: the integrator registry's names (core.paths.integrators.METHODS)."""
    parser = argparse.ArgumentParser(
        prog="render.py", description="Render with curved rays (Symplectic Ray Tracing).")
    parser.add_argument("--preset", help="shipped preset name (%s) or a preset .py file"
                        % ", ".join(DEMOS))
    parser.add_argument("--blend", help="open this .blend first (bpy module; Blender takes "
                        "the file on its own command line)")
    parser.add_argument("--resolution", type=int, nargs=2, metavar=("W", "H"),
                        help="image size in pixels (resolution %% is set to 100)")
    parser.add_argument("--samples", type=int, help="rays per pixel")
    parser.add_argument("--indirect-light", choices=("on", "off"),
                        help="diffuse bounce light (Render Properties > Indirect Light)")
    parser.add_argument("--diffuse-bounces", type=int, metavar="N",
                        help="diffuse bounces with Indirect Light (Cycles' count)")
    parser.add_argument("--specular-reflections", choices=("on", "off"),
                        help="trace what Principled's specular layer reflects (Render "
                             "Properties > Specular Reflections)")
    parser.add_argument("--denoise", choices=("on", "off"),
                        help="denoise the finished image with Open Image Denoise (Render "
                             "Properties > Sampling > Denoise; on by default, as Cycles)")
    parser.add_argument("--method", choices=list(methods) or None, help="integrator")
    parser.add_argument("--step", type=float, help="integration step (0 = automatic)")
    parser.add_argument("--max-steps", type=int, help="steps before a ray is given up")
    parser.add_argument("--output", help="output image, .png or .exr")
    parser.add_argument("--all-demos", action="store_true",
                        help="build and render every demo into --output-dir/<name>.png")
    parser.add_argument("--output-dir", default="renders", help="folder for --all-demos")
    parser.add_argument("--straight", action="store_true",
                        help="trace straight rays (phenomenon None): the classical render "
                             "of the same scene, for comparison")
    parser.add_argument("--allow-unfinished", action="store_true",
                        help="exit 0 even when some rays did not finish (MAX_STEPS, FAILED)")
    parser.add_argument("--diagnostics", action="store_true",
                        help="also write per-pixel diagnostics next to the output: "
                             "<name>_steps, <name>_hamiltonian_error, <name>_status")
    parser.add_argument("--frames", type=int, nargs=2, metavar=("A", "B"),
                        help="render frames A to B (inclusive) of the scene into a numbered "
                             "sequence <output stem>_0001<ext> ...; each sets "
                             "scene.frame_current, so time-dependent media move")
    parser.add_argument("--frame-step", type=int, default=1, metavar="N",
                        help="with --frames: every N-th frame (default 1)")
    args = parser.parse_args(argv)
    if args.frames:
        if not args.output:
            parser.error("--frames needs --output (the stem of the numbered files)")
        if args.frames[1] < args.frames[0]:
            parser.error("--frames A B needs A <= B")
        if args.frame_step < 1:
            parser.error("--frame-step must be >= 1")
    if args.output and os.path.splitext(args.output)[1].lower() not in (".png", ".exr"):
        parser.error("--output must end in .png or .exr")
    if args.all_demos and args.output:
        parser.error("--all-demos writes into --output-dir; leave out --output")
    return args


#: Options that set an integer property, with the property they set (``scene.render.<name>``
#: or ``scene.symplectic.<name>``) and whether a value outside the property's range is
#: refused here (else only one the property cannot even store is, and the settings
#: check reports the rest by name, as for a scene's own values).
INTEGER_OPTIONS = (
    ("--resolution", "resolution", ("render", "resolution_x"), True),
    ("--samples", "samples", ("symplectic", "samples"), True),
    ("--frames", "frames", ("scene", "frame_current"), True),
    ("--max-steps", "max_steps", ("symplectic", "max_steps"), False),
    ("--diffuse-bounces", "diffuse_bounces", ("symplectic", "diffuse_bounces"), False),
)
#: What an integer custom property (``s["max_steps"] = ...``) can hold.
STORABLE = (-2 ** 31, 2 ** 31 - 1)


def option_ranges(max_resolution: int) -> dict:
    """``dest -> (option, low, high, strict)`` from the properties the options set (their
    hard limits, beyond which Blender clamps without a word); the image side is also
    capped at the operator's ``max_resolution``."""
    import bpy
    structs = {"render": bpy.types.RenderSettings.bl_rna, "scene": bpy.types.Scene.bl_rna,
               "symplectic": bpy.types.Scene.bl_rna.properties["symplectic"].fixed_type}
    ranges = {}
    for option, dest, (struct, name), strict in INTEGER_OPTIONS:
        prop = structs[struct].properties[name]
        high = min(prop.hard_max, max_resolution) if dest == "resolution" else prop.hard_max
        ranges[dest] = (option, prop.hard_min, high, strict)
    return ranges


def range_problem(args: argparse.Namespace, ranges: dict) -> str | None:
    """The first integer option out of its range, in words (option, range, value)."""
    for dest, (option, low, high, strict) in ranges.items():
        given = getattr(args, dest, None)
        if given is None:
            continue
        values = given if isinstance(given, (list, tuple)) else (given,)   # W H, A B
        accepted = (low, high) if strict else STORABLE
        if not all(accepted[0] <= value <= accepted[1] for value in values):
            return "{} must be {} to {}, got {}".format(
                option, low, high, " ".join(str(value) for value in values))
    return None


def output_problem(path: str) -> str | None:
    """Why an image cannot be written at ``path``, found before rendering and without
    creating anything: a folder in its place, a file where a folder must be, a folder
    that cannot be written (or made), a file name longer than the file system allows."""
    path = os.path.abspath(path)
    if os.path.isdir(path):
        return "cannot write '{}': it is a folder".format(path)
    existing = os.path.dirname(path)
    while not os.path.exists(existing) and os.path.dirname(existing) != existing:
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        return "cannot write '{}': '{}' is a file, not a folder".format(path, existing)
    try:
        name_max = os.pathconf(existing, "PC_NAME_MAX")
    except (OSError, ValueError, AttributeError):     # not known here (or no pathconf)
        name_max = 255
    for part in os.path.relpath(path, existing).split(os.sep):
        if len(os.fsencode(part)) > name_max:
            return "cannot write '{}': the name '{}...' is longer than the {} bytes the " \
                   "file system allows".format(path, part[:24], name_max)
    if not os.access(existing, os.W_OK | os.X_OK):
        return "cannot write '{}': the folder '{}' is not writable".format(path, existing)
    return None


def argument_problem(args: argparse.Namespace, ranges: dict) -> str | None:
    """The first option the script refuses before rendering anything, in one line."""
    problem = range_problem(args, ranges)
    if problem:
        return problem
    if args.blend:
        if not args.blend.lower().endswith(".blend"):
            return "--blend must be a .blend file, got '{}'".format(args.blend)
        if not os.path.isfile(args.blend):
            return "--blend: no such file '{}'".format(os.path.abspath(args.blend))
    if args.all_demos:
        outputs = [os.path.join(args.output_dir, name + ".png") for name in DEMOS]
    elif args.frames:
        outputs = [frame_path(args.output, args.frames[0])]
    else:
        outputs = [args.output] if args.output else []
    for output in outputs:
        problem = output_problem(output)
        if problem:
            return "--{}: {}".format("output-dir" if args.all_demos else "output", problem)
    return None


def refuse(message: str) -> int:
    """One line in argparse's form; exit status 2, as argparse's own errors."""
    print("render.py: error: " + message, file=sys.stderr)
    return 2


def script_arguments() -> list[str]:
    """Arguments meant for this script: after ``--``; inside the Blender binary nothing
    else is ours (the rest is Blender's command line); with the bpy module, all of them."""
    import bpy
    if "--" in sys.argv:
        return sys.argv[sys.argv.index("--") + 1:]
    return [] if bpy.app.binary_path else sys.argv[1:]


def isolate_user_folders() -> None:
    """bpy module only: keep Blender's preferences/caches out of the user's home."""
    if "bpy" in sys.modules:
        return   # running inside Blender: too late, and the user's own setup is wanted
    if "BLENDER_USER_RESOURCES" not in os.environ:
        tmp = tempfile.mkdtemp(prefix="symplectic-render-")
        import atexit
        import shutil
        atexit.register(shutil.rmtree, tmp, ignore_errors=True)   # leave no folder behind
        os.environ["BLENDER_USER_RESOURCES"] = os.path.join(tmp, "blender")
        os.environ.setdefault("XDG_CACHE_HOME", os.path.join(tmp, "cache"))


class Extension:
    """The extension enabled from this source tree (symlinked into the user repo)."""

    def __init__(self):
        import addon_utils
        import bpy
        self.created_link = None
        for mod in addon_utils.modules(refresh=False):
            name = mod.__name__
            if name.endswith("." + EXTENSION_ID) and name.startswith("bl_ext."):
                if addon_utils.check(name)[1]:
                    self.module = name       # already installed and enabled: use it
                    return
        repo_dir = bpy.utils.user_resource('EXTENSIONS', path=REPO, create=True)
        link = os.path.join(repo_dir, EXTENSION_ID)
        if not os.path.lexists(link):
            os.symlink(ROOT, link, target_is_directory=True)
            self.created_link = link
        addon_utils.extensions_refresh(ensure_wheels=True)
        self.module = "bl_ext.{}.{}".format(REPO, EXTENSION_ID)
        addon_utils.enable(self.module, default_set=True, handle_error=None)

    @property
    def package(self):
        """The enabled extension package; its modules are attributes
        (``package.bridge.image``), imported when Blender registered it."""
        return sys.modules[self.module]

    def close(self) -> None:
        if self.created_link is None:
            return
        import addon_utils
        addon_utils.disable(self.module, default_set=True, handle_error=None)
        os.unlink(self.created_link)
        addon_utils.extensions_refresh()


def apply_options(scene, args, ext: Extension) -> None:
    s = scene.symplectic
    if args.resolution:
        scene.render.resolution_x, scene.render.resolution_y = args.resolution
        scene.render.resolution_percentage = 100
    if args.samples is not None:
        s.samples = args.samples
    if args.indirect_light:
        s.indirect_light = args.indirect_light == "on"
    if args.specular_reflections:
        s.coat_reflections = args.specular_reflections == "on"
    if args.denoise:
        s.use_denoising = args.denoise == "on"
    if args.diffuse_bounces is not None:
        s["diffuse_bounces"] = args.diffuse_bounces   # unclamped: a bad count is reported
    if args.method:
        s.integrator = args.method.upper()
    if args.step is not None:
        s["step"] = args.step        # unclamped: a negative step is reported, not hidden
    if args.max_steps is not None:
        s["max_steps"] = args.max_steps
    if args.straight:
        s.phenomenon = 'NONE'
    if args.diagnostics:
        s.diagnostics = True


def preset_file(preset: str, settings) -> str:
    if preset.endswith(".py") or os.sep in preset:
        return os.path.abspath(preset)
    return settings.preset_path(preset)


def render_one(ext: Extension, scene, output: str | None, label: str,
               allow_unfinished: bool = False) -> bool:
    """Render ``scene`` through the operator, save, print a summary; True on success."""
    import bpy
    bridge_image = ext.package.bridge.image
    start = time.perf_counter()
    if bpy.context.window is not None:
        bpy.context.window.scene = scene
    try:
        result = bpy.ops.symplectic.render()
    except RuntimeError as exc:   # the operator's ERROR report
        if "did not finish" not in str(exc):     # refused or failed: nothing rendered
            print("{}: FAILED: {}".format(label, str(exc).strip()), file=sys.stderr)
            return False
        result = {'FINISHED'}     # most rays did not finish: the image is there, saved below
    image = bpy.data.images.get(scene.symplectic.image_name)
    if 'FINISHED' not in result or image is None:
        print("{}: render did not finish".format(label), file=sys.stderr)
        return False
    stats = {k[len("symplectic_"):]: image[k] for k in image.keys() if k.startswith("symplectic_")}
    line = ("{}: {}x{}, {} rays, {:.1f} s, mean {:.0f} steps/ray, {} captured, "
            "{} max steps, {} failed".format(
                label, stats["width"], stats["height"], stats["rays"],
                time.perf_counter() - start, stats["mean_steps"], stats["captured_rays"],
                stats["max_steps_rays"], stats["failed_rays"]))
    if output:        # an ImageWriteError (one line) goes up to main: nothing more is written
        output = os.path.abspath(output)     # Blender does not resolve plain relative paths
        if output.lower().endswith(".exr"):
            bridge_image.save_exr(image, output)
        else:
            bridge_image.save_png(image, output)
        line += " -> " + output
        stem, ext_ = os.path.splitext(output)
        for key in sorted(image.keys()):
            if key.startswith("symplectic_diagnostics_"):
                kind = key[len("symplectic_diagnostics_"):]
                diag = bpy.data.images[image[key]]
                path = "{}_{}{}".format(stem, kind, ext_)
                (bridge_image.save_exr if ext_.lower() == ".exr" else bridge_image.save_png)(
                    diag, path)
                line += ", " + path
    print(line, flush=True)
    unfinished = stats["max_steps_rays"] + stats["failed_rays"]
    if unfinished and not allow_unfinished:
        print("{}: {} of {} rays did not finish (orange/magenta pixels); exit status 1 "
              "(--allow-unfinished accepts them)".format(label, unfinished, stats["rays"]),
              file=sys.stderr)
        return False
    return True


def frame_path(output: str, frame: int) -> str:
    """``renders/hs.png``, frame 7 -> ``renders/hs_0007.png``."""
    stem, ext = os.path.splitext(output)
    return "{}_{:04d}{}".format(stem, frame, ext)


def render_frames(ext: Extension, scene, args, label: str) -> bool:
    """Render frames A..B (every --frame-step) with scene.frame_current set."""
    ok = True
    first, last = args.frames
    for frame in range(first, last + 1, args.frame_step):
        scene.frame_set(frame)
        ok &= render_one(ext, scene, frame_path(args.output, frame),
                         "{} frame {}".format(label, frame),
                         allow_unfinished=args.allow_unfinished)
    return ok


def build_demo(name: str):
    import bpy
    bpy.ops.symplectic.add_demo_scene(demo=name)
    return bpy.context.window.scene if bpy.context.window else bpy.context.scene


def main(argv: list[str] | None = None) -> int:
    isolate_user_folders()
    import bpy
    ext = Extension()      # first: the --method choices come from its integrator registry
    try:
        args = parse_args(script_arguments() if argv is None else argv,
                          methods=ext.package.core.paths.integrators.METHODS)
        settings = ext.package.pipeline.settings
        problem = argument_problem(args, option_ranges(settings.MAX_RESOLUTION))
        if problem:
            return refuse(problem)
        if args.blend:
            try:
                bpy.ops.wm.open_mainfile(filepath=os.path.abspath(args.blend))
            except RuntimeError as exc:
                print("--blend: cannot open '{}': {}".format(
                    os.path.abspath(args.blend), first_line(exc)), file=sys.stderr)
                return 1
        try:
            return render_scenes(ext, args, settings)
        except ext.package.bridge.image.ImageWriteError as exc:
            print("render.py: error: {}".format(exc), file=sys.stderr)
            return 1
    finally:
        ext.close()


def first_line(exc: BaseException) -> str:
    """An exception's message without Blender's ``Error: `` prefix or further lines."""
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    return text[len("Error: "):] if text.startswith("Error: ") else text


def render_scenes(ext: Extension, args: argparse.Namespace, settings) -> int:
    """Build or open the scene(s), apply the options, render and save; the exit status."""
    import bpy
    ok = True
    if args.all_demos:
        for name in DEMOS:
            scene = build_demo(name)
            apply_options(scene, args, ext)
            output = os.path.join(args.output_dir, name + ".png")
            ok &= render_one(ext, scene, output, name,
                             allow_unfinished=args.allow_unfinished)
        return 0 if ok else 1
    if not bpy.data.filepath:           # startup file: build the preset's demo
        if args.preset not in DEMOS:
            print("Without a .blend file, --preset must name a demo: "
                  + ", ".join(DEMOS), file=sys.stderr)
            return 1
        scene = build_demo(args.preset)
    else:
        scene = bpy.context.scene
        if args.preset:
            try:
                values, warning = ext.package.operators.presets.load_preset(
                    preset_file(args.preset, settings))
            except ValueError as exc:
                print("{}: {}".format(args.preset, exc), file=sys.stderr)
                return 1
            if warning:
                print("Warning: " + warning, file=sys.stderr)
            try:
                settings.apply_values(scene.symplectic, values)
            except ValueError as exc:           # a value the property refuses, named
                print("{}: {}".format(args.preset, first_line(exc)), file=sys.stderr)
                return 1
    apply_options(scene, args, ext)
    label = args.preset or os.path.basename(bpy.data.filepath)
    if args.frames:
        ok = render_frames(ext, scene, args, label)
    else:
        ok = render_one(ext, scene, args.output, label,
                        allow_unfinished=args.allow_unfinished)
    return 0 if ok else 1


if __name__ == "__main__":
    code = main()
    if code:
        sys.exit(code)
