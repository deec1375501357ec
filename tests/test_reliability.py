"""Reliability suite (issue 11): hostile input never crashes, never runs code, never
ends in NaN, and every refusal names what is wrong.

- a grammar fuzzer for refractive-index expressions (hypothesis, bounded in time): an
  expression is refused with an ExpressionError at entry, or it evaluates for floats,
  arrays and duals without raising, and traces without NaN;
- the settings matrix at min / max / just outside / absurd values: a plan or a
  SettingsError naming the setting, never another exception;
- faults inside a render: an exception in the intersector reaches the caller, a render
  with every ray failing still gives finite, visibly marked pixels.
"""
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from symplectic_raytracing import core
from symplectic_raytracing.core.paths import dual
from symplectic_raytracing.core.paths.expression import ExpressionError, compile_expression
from symplectic_raytracing.pipeline import settings as settings_mod
from symplectic_raytracing.core.paths.tracer import Tracing
from symplectic_raytracing.core.render.records import Frame, Scene

# ------------------------------------------------------------------ expression fuzzer
_atoms = st.one_of(
    st.sampled_from(["x", "y", "z", "t", "pi", "e", "0", "1", "-1", "0.5", "1e300", "1e-300",
                     "2", "1e308"]),
    st.floats(allow_nan=False, allow_infinity=False, width=32).map(lambda v: repr(float(v))),
    st.sampled_from(["__import__", "os", "open", "q", "nan", "inf", "x.real", "'a'", "[1]"]),
)
_functions = ["sin", "cos", "tan", "tanh", "exp", "log", "sqrt", "abs", "atan2", "min", "max",
              "pow", "evil", "getattr"]


def _expressions():
    return st.recursive(
        _atoms,
        lambda inner: st.one_of(
            st.tuples(inner, st.sampled_from(["+", "-", "*", "/", "**", "^", "//", "%", "<"]),
                      inner).map(lambda t: f"({t[0]} {t[1]} {t[2]})"),
            st.tuples(st.sampled_from(_functions), st.lists(inner, min_size=1, max_size=3))
            .map(lambda t: f"{t[0]}({', '.join(t[1])})"),
            inner.map(lambda s: f"-{s}"),
        ),
        max_leaves=12)


def _evaluations(f):
    x = np.array([0.0, 0.3, -2.0, 1e3])
    yield f(0.0, 0.0, 0.0, 0.0)
    yield f(x, x[::-1], x * 0.5, 1.0)
    d = dual.variables(x, x[::-1], x * 0.5)
    yield f(d[0], d[1], d[2], 0.0)


@pytest.mark.slow
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_expressions())
def test_fuzzed_expressions_are_refused_or_evaluate_and_trace(text):
    try:
        f = compile_expression(text)
    except ExpressionError as exc:
        assert str(exc).startswith("expression") and len(str(exc)) < 600
        return
    for value in _evaluations(f):              # never an exception, IEEE values only
        v = np.asarray(dual.value(value), float)
        assert v.dtype == float
    field = core.fields.medium(f)
    try:
        res = core.trace(field, [[0.1, 0.2, 0.3]], [[1.0, 0.0, 0.0]], step=0.1, max_steps=8)
    except ValueError as exc:                  # e.g. n <= 0 at the camera: said in words
        assert "refractive index" in str(exc)
        return
    for a in (res.position, res.direction, res.momentum):
        assert not np.any(np.isnan(a))
    assert res.status[0] in (core.Status.MAX_STEPS, core.Status.FAILED, core.Status.ESCAPED,
                             core.Status.HIT)


def test_hostile_expressions_never_run_code():
    for text in ("__import__('os').system('true')", "open('x').read()", "().__class__",
                 "getattr(x, 'real')", "x.real", "[1][0]", "lambda: 1", "x if y else z"):
        with pytest.raises(ExpressionError):
            compile_expression(text)


# ------------------------------------------------------------------ settings matrix
def _base(**changes):
    s = {"phenomenon": "BLACK_HOLE", "bh_radius": 1.0, "bh_form": "ISOTROPIC",
         "bh_tracer": "GENERAL", "bh_influence": 0.0, "profile": "HEAT_SHIMMER",
         "ground_celsius": 55.0, "air_celsius": 25.0, "layer_height": 0.15,
         "pressure_hpa": 1013.25, "ground_z": 0.0, "turbulence_kelvin": 0.0,
         "turbulence_scale": 0.5, "wind": (1.0, 0.0), "mirage_camera_height": 0.0,
         "expression": "1 + 0.01*exp(-z)", "integrator": "AUTO", "step": 0.0,
         "max_steps": 0, "samples": 1, "seed": 0, "image_name": "Symplectic Render",
         "diagnostics": False, "center": (0.0, 0.0, 0.0), "time": 0.0}
    s.update(changes)
    return s


_VALUES = [-1e308, -1.0, -1e-12, 0.0, 1e-12, 0.5, 1.0, 3.0, 1e6, 1e308, math.nan, math.inf,
           -math.inf, "text", None, (1, 2)]
_KEYS = ["bh_radius", "bh_spin", "bh_influence", "step", "max_steps", "samples", "seed", "ground_celsius",
         "air_celsius", "layer_height", "pressure_hpa", "turbulence_kelvin",
         "turbulence_scale", "mirage_camera_height", "time"]


@pytest.mark.parametrize("phenomenon", ["BLACK_HOLE", "MEDIUM"])
@pytest.mark.parametrize("key", _KEYS)
def test_every_setting_at_every_extreme_gives_a_plan_or_a_named_refusal(key, phenomenon):
    for value in _VALUES:
        s = _base(phenomenon=phenomenon, **{key: value})
        try:
            settings_mod.plan_render(s, resolution=(64, 48), camera_location=(0.0, -8.0, 1.0),
                                     camera_height=1.0)
        except ValueError as exc:
            message = str(exc)
            assert message and "\n" not in message and len(message) < 400, (key, value, message)
        except (TypeError, OverflowError) as exc:            # not a number at all
            pytest.fail(f"{key}={value!r}: {type(exc).__name__}: {exc}")


@pytest.mark.parametrize("key, value", [("bh_form", "BOYER_LINDQUIST"), ("bh_tracer", "FAST"),
                                        ("integrator", "LEAPFROG"), ("phenomenon", "WORM"),
                                        ("profile", "SOUP")])
def test_unknown_choices_a_blend_can_carry_are_named(key, value):
    s = _base(phenomenon="MEDIUM" if key == "profile" else "BLACK_HOLE")
    s[key] = value
    message = settings_mod.check_settings(s)
    assert message and repr(value) in message and "choose one of" in message


# ------------------------------------------------------------------ faults mid-render
def test_an_exception_inside_the_intersector_reaches_the_caller():
    def broken(o, v, t):
        raise RuntimeError("intersector exploded")
    field = core.fields.medium(core.paths.profiles.expression("1 + 0.01*z"))
    with pytest.raises(RuntimeError, match="intersector exploded"):
        core.trace(field, [[0, 0, 1.0]], [[1, 0, 0]], step=0.1, max_steps=5, intersect=broken)


def test_a_render_where_every_ray_fails_is_finite_and_marked():
    from symplectic_raytracing.core.render.camera import CameraModel
    from symplectic_raytracing.core.render.shading import Material, ShadingScene, World
    from symplectic_raytracing.pipeline.job import RenderJob
    m = np.eye(4)
    m[2, 3] = 1.0
    cam = CameraModel(matrix_world=m, resolution_x=8, resolution_y=6)
    o, d = cam.rays(1, 0)
    field = core.fields.medium(core.paths.profiles.expression("sqrt(x - 100)"))   # NaN everywhere
    scene = ShadingScene([Material()], np.zeros(0, np.int32), None, [], World())
    job = RenderJob(Tracing(field, None, {"method": "strang", "step": 0.1, "max_steps": 5}), Scene(scene, core.paths.intersect.no_intersector), Frame((o, d), 8, 6, samples=1))
    with pytest.raises(ValueError, match="refractive index"):
        field.check_observer(o)                 # the operator refuses it up front...
    job.field = core.fields.medium(core.paths.profiles.expression("1 + 0*sqrt(z - 0.5)"))
    job.trace_options["max_steps"] = 20         # the rays reach z < 0.5 after 5 steps
    job.run()                                   # ... and NaN mid-path fails rays visibly
    img = job.image()
    assert np.all(np.isfinite(img))
    assert job.stats()["failed_rays"] == 48
    np.testing.assert_array_equal(img[..., :3].reshape(-1, 3), [[1.0, 0.0, 1.0]] * 48)


# ------------------------------------------------------------------ files, paths, options (issue 23)
import contextlib  # noqa: E402
import errno  # noqa: E402
import os  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402

from symplectic_raytracing.bridge import image as bridge_image  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "scripts", "render.py")


def _render_script():
    """scripts/render.py as a module (its helpers need no bpy)."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("render_script_reliability", SCRIPT)
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    return script


def _run_render_script(tmp_path, *args):
    env = dict(os.environ)
    env["BLENDER_USER_RESOURCES"] = str(tmp_path / "blender")   # its own user folders
    return subprocess.run([sys.executable, SCRIPT, *args], capture_output=True, text=True,
                          timeout=300, env=env, cwd=str(tmp_path))


def _assert_one_line(proc, codes, *words):
    """Exit status in ``codes``, stderr exactly one line holding ``words``, no traceback."""
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode in codes, (proc.returncode, proc.stdout, proc.stderr)
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


@contextlib.contextmanager
def _tmpfs(folder, options):
    """A tmpfs mounted on ``folder`` meanwhile, or pytest.skip saying why not."""
    if not sys.platform.startswith("linux"):
        pytest.skip("a tmpfs needs Linux")
    folder.mkdir(exist_ok=True)
    try:
        proc = subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(folder)],
                              capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError) as exc:
        pytest.skip(f"cannot run mount: {exc}")
    if proc.returncode:
        pytest.skip("mounting a tmpfs is not permitted here ({}); the platform-independent "
                    "tests cover the same logic".format(proc.stderr.strip() or proc.returncode))
    try:
        yield folder
    finally:
        subprocess.run(["umount", str(folder)], capture_output=True, timeout=30)


def _fill(folder):
    """Write into ``folder`` until its file system is full."""
    with open(folder / "filler", "wb", buffering=0) as fh:
        try:
            while True:
                fh.write(b"\0" * 4096)
        except OSError as exc:
            assert exc.errno == errno.ENOSPC, exc


@pytest.fixture
def read_only_folder(tmp_path):
    """A folder this process cannot write: chmod, or (as root, whom chmod does not stop)
    a read-only tmpfs."""
    folder = tmp_path / "read_only"
    folder.mkdir()
    folder.chmod(0o555)
    if not os.access(folder, os.W_OK):
        yield folder
        folder.chmod(0o755)
        return
    folder.chmod(0o755)
    with _tmpfs(folder, "ro,size=64k"):
        assert not os.access(folder, os.W_OK)
        yield folder


_PNG = bridge_image.PNG_SIGNATURE + b"\0" * 16 + bridge_image.PNG_END


def test_save_file_moves_only_a_complete_file_onto_the_name(tmp_path, capfd):
    """Platform-independent: a write that leaves 0 bytes, a partial file or raises is one
    ImageWriteError line naming the file and the reason; nothing is left in the folder
    (an earlier image of that name is kept as it was); a complete one is renamed into
    place, and a writer's own stderr lines about the file do not leak."""
    target = tmp_path / "out.png"

    def empty(temp):
        open(temp, "wb").close()

    def partial(temp):
        with open(temp, "wb") as fh:
            fh.write(bridge_image.PNG_SIGNATURE + b"\0" * 100)     # no IEND: cut short

    def no_space(temp):
        open(temp, "wb").close()
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def blender_says(temp):     # what save_render does: perror on fd 2, then RuntimeError
        os.write(2, f"{temp}: No space left on device\n".encode())
        raise RuntimeError("Error: Could not write image: Invalid argument\n"
                           "Error: Image 'x' could not be saved to '...'\n")

    for write, reason in ((empty, "0 bytes"), (partial, "incomplete"),
                          (no_space, "No space left on device"),
                          (blender_says, "No space left on device")):
        with pytest.raises(bridge_image.ImageWriteError) as caught:
            bridge_image.save_file(str(target), write)
        message = str(caught.value)
        assert "\n" not in message and str(target) in message and reason in message, message
        assert os.listdir(tmp_path) == [], (write.__name__, os.listdir(tmp_path))
    assert capfd.readouterr().err == ""
    target.write_bytes(b"earlier image")
    with pytest.raises(bridge_image.ImageWriteError):
        bridge_image.save_file(str(target), empty)
    assert target.read_bytes() == b"earlier image" and os.listdir(tmp_path) == ["out.png"]
    bridge_image.save_file(str(target), lambda temp: open(temp, "wb").write(_PNG))
    assert target.read_bytes() == _PNG and os.listdir(tmp_path) == ["out.png"]
    with pytest.raises(bridge_image.ImageWriteError, match="File name too long"):
        bridge_image.save_file(str(tmp_path / ("a" * 300 + ".png")),
                               lambda temp: open(temp, "wb").write(_PNG))
    assert os.listdir(tmp_path) == ["out.png"]


def test_save_png_and_exr_on_a_full_or_read_only_file_system(tmp_path, read_only_folder):
    bpy = pytest.importorskip("bpy")
    bpy.ops.wm.read_homefile(use_empty=True)
    image = bridge_image.write_image("Render", np.full((6, 8, 4), 0.5, np.float32))
    for save in (bridge_image.save_png, bridge_image.save_exr):
        with pytest.raises(bridge_image.ImageWriteError, match="Read-only|Permission"):
            save(image, str(read_only_folder / "x.png"))
    with _tmpfs(tmp_path / "full", "size=128k") as full:
        _fill(full)
        for save, name in ((bridge_image.save_png, "x.png"), (bridge_image.save_exr, "x.exr")):
            with pytest.raises(bridge_image.ImageWriteError, match="No space left on device"):
                save(image, str(full / name))
            assert os.listdir(full) == ["filler"]


@pytest.mark.slow
def test_render_script_on_a_full_file_system_fails_in_one_line(tmp_path):
    """The bug: exit 0 and a 0-byte PNG (and a traceback for EXR) on a full disk."""
    with _tmpfs(tmp_path / "full", "size=128k") as full:
        _fill(full)
        for name in ("hole.png", "hole.exr"):
            proc = _run_render_script(tmp_path, "--preset", "schwarzschild", "--resolution",
                                      "8", "6", "--output", str(full / name))
            _assert_one_line(proc, (1,), "cannot write", name, "No space left on device")
            assert os.listdir(full) == ["filler"]


def test_render_script_stops_at_an_image_it_cannot_write(symplectic_extension, tmp_path,
                                                         monkeypatch, capfd):
    """Platform-independent, in this process: a save that leaves 0 bytes or raises OSError
    is one line and exit status 1, and no file is left (not even a temporary one)."""
    bpy = pytest.importorskip("bpy")
    package_image = sys.modules[symplectic_extension].bridge.image   # what the script uses

    def empty(temp):
        open(temp, "wb").close()

    def refused(temp):
        raise OSError(errno.EIO, os.strerror(errno.EIO))

    script = _render_script()
    for write, reason in ((empty, "0 bytes"), (refused, os.strerror(errno.EIO))):
        monkeypatch.setattr(package_image, "save_png",
                            lambda image, path: package_image.save_file(path, write))
        bpy.ops.wm.read_homefile(use_empty=True)
        capfd.readouterr()
        code = script.main(["--preset", "schwarzschild", "--resolution", "8", "6",
                            "--output", str(tmp_path / "out" / "hole.png")])
        err = capfd.readouterr().err.strip().splitlines()
        assert code == 1 and len(err) == 1, err
        assert "cannot write" in err[0] and "hole.png" in err[0] and reason in err[0], err
        assert os.listdir(tmp_path / "out") == []


def test_render_script_checks_ranges_and_paths_before_rendering(tmp_path):
    """The script's own checks, without Blender: an integer option out of its property's
    range (strict ones at once, the others when the property cannot even store them),
    and an output path that cannot be made or written, all named in one line."""
    script = _render_script()
    ranges = {"resolution": ("--resolution", 4, 16384, True),
              "samples": ("--samples", 1, 4096, True),
              "max_steps": ("--max-steps", 0, 10_000_000, False)}
    problem = lambda *argv: script.range_problem(script.parse_args(list(argv)), ranges)  # noqa: E731
    assert problem("--resolution", "-5", "5") == "--resolution must be 4 to 16384, got -5 5"
    assert problem("--resolution", "0", "0") == "--resolution must be 4 to 16384, got 0 0"
    assert problem("--samples", "-1") == "--samples must be 1 to 4096, got -1"
    assert problem("--samples", "1000000000") == "--samples must be 1 to 4096, got 1000000000"
    assert problem("--max-steps", str(10 ** 20)) == \
        "--max-steps must be 0 to 10000000, got 100000000000000000000"
    assert problem("--max-steps", "20000000") is None      # the settings check names it
    assert problem("--resolution", "4", "16384", "--samples", "4096") is None
    (tmp_path / "a_file").write_text("")
    assert "is a file, not a folder" in script.output_problem(str(tmp_path / "a_file" / "x.png"))
    assert "longer than" in script.output_problem(str(tmp_path / ("a" * 300 + ".png")))
    assert "is a folder" in script.output_problem(str(tmp_path))
    assert script.output_problem(str(tmp_path / "new" / "deeper" / "x.png")) is None
    assert not (tmp_path / "new").exists()                 # checking creates nothing


@pytest.fixture
def blend_with_camera(tmp_path):
    bpy = pytest.importorskip("bpy")
    bpy.ops.wm.read_homefile(use_empty=True)
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    bpy.context.scene.collection.objects.link(camera)
    camera.location = (0.0, -8.0, 1.0)
    camera.rotation_euler = (math.pi / 2, 0.0, 0.0)
    bpy.context.scene.camera = camera
    path = tmp_path / "scene.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.read_homefile(use_empty=True)
    return path


_SCHWARZSCHILD = ("--preset", "schwarzschild", "--resolution", "8", "6")


@pytest.mark.slow
@pytest.mark.parametrize("args, code, words", [
    (("--resolution", "-5", "5"), 2, ("--resolution", "4 to 16384", "-5 5")),
    (("--resolution", "0", "0"), 2, ("--resolution", "4 to 16384", "0 0")),
    (("--samples", "-1"), 2, ("--samples", "1 to 4096", "-1")),
    (("--samples", "1000000000"), 2, ("--samples", "1 to 4096", "1000000000")),
    (("--max-steps", str(10 ** 20)), 2, ("--max-steps", "0 to 10000000")),
    (("--max-steps", str(2 ** 31)), 2, ("--max-steps", "0 to 10000000")),
    (("--diffuse-bounces", str(10 ** 20)), 2, ("--diffuse-bounces", "0 to 16")),
    (("--frames", "1", str(10 ** 12)), 2, ("--frames",)),
    (("--blend", "missing.blend"), 2, ("--blend", "no such file", "missing.blend")),
    (("--blend", "notes.txt"), 2, ("--blend", ".blend file", "notes.txt")),
    (("--blend", "corrupt.blend"), 1, ("--blend", "cannot open", "corrupt.blend")),
    (("--output", "a_file/sub/x.png"), 2, ("--output", "a_file", "not a folder")),
    (("--output", "a" * 300 + ".png"), 2, ("--output", "longer than")),
    (("--output", "taken.png"), 2, ("--output", "taken.png", "is a folder")),
])
def test_render_script_refuses_in_one_line(tmp_path, args, code, words):
    (tmp_path / "notes.txt").write_text("not a scene")
    (tmp_path / "corrupt.blend").write_text("not a scene either")
    (tmp_path / "a_file").write_text("")
    (tmp_path / "taken.png").mkdir()
    output = () if "--output" in args else ("--output", "x.png")
    proc = _run_render_script(tmp_path, *_SCHWARZSCHILD, *args, *output)
    _assert_one_line(proc, (code,), *words)
    assert sorted(os.listdir(tmp_path)) == ["a_file", "blender", "corrupt.blend", "notes.txt",
                                            "taken.png"]
    assert os.listdir(tmp_path / "taken.png") == []


@pytest.mark.slow
def test_render_script_refuses_a_read_only_output_folder(tmp_path, read_only_folder):
    for output in (read_only_folder / "x.png", read_only_folder / "missing" / "x.exr"):
        proc = _run_render_script(tmp_path, *_SCHWARZSCHILD, "--output", str(output))
        _assert_one_line(proc, (2,), "--output", str(read_only_folder), "not writable")
    assert os.listdir(read_only_folder) == []
    proc = _run_render_script(tmp_path, *_SCHWARZSCHILD, "--output", "new/deeper/x.png")
    assert proc.returncode == 0, proc.stderr                # a missing folder is still made
    assert (tmp_path / "new" / "deeper" / "x.png").stat().st_size > 0


@pytest.mark.slow
def test_render_script_names_a_preset_value_the_property_refuses(tmp_path, blend_with_camera):
    for text, words in (("symplectic.phenomenon = 'WORM'\n", ("phenomenon", "'WORM'")),
                        ("symplectic.max_steps = {}\n".format(10 ** 20), ("max_steps",)),
                        ("symplectic.samples = 'many'\n", ("samples", "'many'"))):
        preset = tmp_path / "refused.py"
        preset.write_text(text)
        proc = _run_render_script(tmp_path, "--blend", str(blend_with_camera), "--preset",
                                  str(preset), "--resolution", "8", "6", "--output", "x.png")
        _assert_one_line(proc, (1,), "refused.py", "is refused", *words)
        assert not (tmp_path / "x.png").exists()


def test_read_preset_names_the_lines_it_skips(tmp_path):
    path = tmp_path / "odd.py"
    marker = tmp_path / "ran"
    path.write_text("import bpy\nsymplectic = bpy.context.scene.symplectic\n"
                    "open({!r}, 'w')\nsymplectic.step = 0.5\nsymplectic.samples += 1\n"
                    "for i in range(3): pass\nimport os\n".format(str(marker)))
    values, skipped = settings_mod.read_preset_lines(str(path))
    assert values == {"step": 0.5} == settings_mod.read_preset(str(path))
    assert [line.split(":")[0] for line in skipped] == ["line 3", "line 5", "line 6", "line 7"]
    assert "symplectic.samples += 1" in skipped[1] and not marker.exists()
    warning = settings_mod.skipped_lines_warning("odd.py", skipped)
    assert "\n" not in warning and "odd.py" in warning and "4 line(s)" in warning
    assert "line 3: open(" in warning and "and 1 more" in warning
    shipped = settings_mod.read_preset_lines(settings_mod.preset_path("heat_shimmer"))
    assert shipped[1] == [] and settings_mod.skipped_lines_warning("x", []) is None


def test_the_preset_operator_and_the_script_warn_of_skipped_lines(symplectic_extension, tmp_path,
                                                                  capfd, blend_with_camera):
    bpy = pytest.importorskip("bpy")
    preset = tmp_path / "odd.py"
    preset.write_text("symplectic.step = 0.5\nprint('hello')\n")
    values, warning = sys.modules[symplectic_extension].operators.presets.load_preset(str(preset))
    assert values == {"step": 0.5} and "line 2: print('hello')" in warning
    capfd.readouterr()
    assert bpy.ops.symplectic.load_preset(filepath=str(preset)) == {'FINISHED'}
    assert "Warning: " + warning in capfd.readouterr().out     # the operator's WARNING report
    assert bpy.context.scene.symplectic.step == 0.5
    proc = _run_render_script(tmp_path, "--blend", str(blend_with_camera), "--preset",
                              str(preset), "--resolution", "8", "6", "--samples", "1",
                              "--output", "x.png")
    assert "Warning: " + warning in proc.stderr and "hello" not in proc.stdout


# ------------------------------------------------------ memory, workers, files (issue 23, items 3, 6)
from symplectic_raytracing.pipeline import build as build_mod  # noqa: E402
from symplectic_raytracing.pipeline import parallel as parallel_mod  # noqa: E402


def _lazy_job(width, height, samples, row_aligned=False, slice_rays=None):
    """A RenderJob whose rays come from a source that is never called (only its slices
    are looked at)."""
    from symplectic_raytracing.core.render.shading import Material, ShadingScene, World
    from symplectic_raytracing.pipeline.job import RenderJob

    def never(p0, p1):
        raise AssertionError("not traced")
    field = core.fields.medium(core.paths.profiles.expression("1 + 0*z"))
    scene = ShadingScene([Material()], np.zeros(0, np.int32), None, [], World())
    return RenderJob(Tracing(field, None, {"method": "strang", "step": 0.1, "max_steps": 5}),
                     Scene(scene, core.paths.intersect.no_intersector),
                     Frame(never, width, height, samples=samples, row_aligned=row_aligned,
                           slice_rays=slice_rays))


@pytest.mark.parametrize("width, height, samples, row_aligned, slice_rays", [
    (64, 48, 1, False, None), (64, 48, 16, False, None), (333, 7, 3, True, None),
    (4000, 3, 64, True, None), (8, 6, 4096, False, None), (50, 40, 2, False, 100),
    (50, 40, 5, True, 100), (8, 6, 1, False, None), (8, 6, 2, True, None)])
def test_the_memory_check_bounds_every_slice_the_job_makes(width, height, samples,
                                                           row_aligned, slice_rays):
    """rays_per_slice is what memory_needed multiplies by BYTES_PER_RAY_SLICE: exactly
    what the job's largest slice traces (RenderJob's own slicing, pipeline.job.
    pixels_per_slice, known before the job exists)."""
    job = _lazy_job(width, height, samples, row_aligned, slice_rays)
    largest = max(p1 - p0 for p0, p1 in job.bounds) * samples
    assert build_mod.rays_per_slice(width, width * height, samples, slice_rays,
                                    row_aligned) == largest


def test_the_memory_check_counts_result_images_and_every_workers_slice():
    """Issue 23 item 3: beyond the job's buffers, Blender's Render Result (Combined and
    every pass's channels, per layer and view, and its copy while the file is written),
    the sidebar's Image blocks, and a slice per worker; refused in one line naming the
    resolution, samples and the GB needed and free."""
    box, pixels = (0, 0, 640, 480), 640 * 480
    plain = build_mod.memory_needed(box, 16, True, False)
    assert plain.images == pixels * (4 * 4 + build_mod.BYTES_PER_PIXEL_RESULT_WRITE)
    passes = build_mod.memory_needed(box, 16, True, False, result_channels=2 * (4 + 3 + 1))
    assert passes.images - plain.images == pixels * 4 * (2 * 8 - 4)
    sidebar = build_mod.memory_needed(box, 16, False, False)
    assert sidebar.images == pixels * build_mod.BYTES_PER_PIXEL_IMAGE
    rows = build_mod.rays_per_slice(640, pixels, 16, row_aligned=True)   # F12: whole rows
    assert plain.slices == rows * build_mod.BYTES_PER_RAY_SLICE and plain.workers == 1
    rays = build_mod.rays_per_slice(640, pixels, 16)
    many = build_mod.memory_needed(box, 16, False, False, workers=12)
    assert many.workers == 12 and many.slices == 12 * rays * build_mod.BYTES_PER_RAY_SLICE
    tiny = build_mod.memory_needed((0, 0, 8, 6), 1, False, False, workers=64)
    assert tiny.workers == 1            # one slice: one worker's worth, however many cores
    guides = build_mod.memory_needed(box, 16, True, False, denoising_data=True)
    assert guides.buffers - plain.buffers == pixels * build_mod.BYTES_PER_PIXEL_GUIDES
    # the slices alone can be what does not fit: 64 workers x 8192 rays x 8 KiB = 4.3 GB
    free = (many.buffers + many.images) / 0.8 + 1e6
    build_mod.check_memory(box, 16, False, False, available=free + 12 * rays * 8192 / 0.8)
    with pytest.raises(build_mod.RenderError) as caught:
        build_mod.check_memory(box, 16, False, False, available=free, workers=64)
    message = str(caught.value)
    assert "\n" not in message and message.startswith("Resolution 640x480 with 16 samples "
                                                      "needs about ")
    assert "worker slice" in message and "GB of memory is free" in message
    assert "Threads" in message


def test_a_slice_traced_with_tracemalloc_stays_within_bytes_per_ray_slice(symplectic_extension):
    """BYTES_PER_RAY_SLICE is measured (bench/slice_memory.py): one full slice of the
    Schwarzschild demo and of the heat shimmer, the first one in this process with its
    one-time caches, peaks below it per ray."""
    bpy = pytest.importorskip("bpy")
    import tracemalloc
    package = sys.modules[symplectic_extension]
    bound = package.pipeline.build.BYTES_PER_RAY_SLICE
    for demo in ("schwarzschild", "heat_shimmer"):
        bpy.ops.wm.read_homefile(use_empty=True)
        bpy.ops.symplectic.add_demo_scene(demo=demo)
        scene = bpy.context.scene
        scene.render.resolution_x, scene.render.resolution_y = 64, 36
        scene.render.resolution_percentage = 100
        scene.symplectic.samples = 16
        job, _warnings = package.pipeline.build.build_job(
            scene, bpy.context.evaluated_depsgraph_get())
        p0, p1 = job.bounds[0]
        rays = (p1 - p0) * job.samples
        assert rays >= 4096                 # a full slice (the last may be short)
        tracemalloc.start()
        try:
            base = tracemalloc.get_traced_memory()[0]
            tracemalloc.reset_peak()
            job.trace_slice(0)
            peak = tracemalloc.get_traced_memory()[1] - base
        finally:
            tracemalloc.stop()
        assert 200 < peak / rays < bound, (demo, peak / rays)


class _PidJob:
    """A one-slice job whose slice records the process that traced it."""

    total = 1

    def __init__(self):
        self.stored = np.zeros(1, bool)
        self.done, self.seconds, self.pids = 0, 0.0, []

    def trace_slice(self, k):
        return os.getpid()

    def store(self, pid):
        self.pids.append(pid)
        self.stored[0] = True
        self.done = 1

    def step(self):
        if not self.stored[0]:
            self.store(self.trace_slice(0))
        return False


@pytest.mark.parametrize("workers", [1, 4])
def test_keep_caller_free_traces_even_one_slice_in_a_child_process(workers):
    """Issue 23 item 3: the sidebar's modal render (Threads 1, or a one-slice image)
    must not trace on Blender's UI thread; scripts and the background keep inline."""
    job = _PidJob()
    run = parallel_mod.ParallelRun(job, workers, keep_caller_free=True).start()
    assert run.mode in ("processes", "threads")
    run.wait()
    if run.mode == "processes":
        assert job.pids and job.pids[0] != os.getpid()
    assert job.done == 1
    inline = _PidJob()
    run = parallel_mod.ParallelRun(inline, workers).start()
    assert run.mode == "inline"
    run.wait()
    assert inline.pids == [os.getpid()]


def test_the_sidebar_modal_render_traces_in_a_worker_process(symplectic_extension,
                                                              monkeypatch):
    """The operator's invoke path (a window: the modal timer only collects) with
    Threads 1 and a one-slice image: its run is a worker process, not the UI thread.
    (Under the bpy module there is no window: invoke is called on a stand-in operator
    and context, with ``bpy.app.background`` False as in Blender's window.)"""
    bpy = pytest.importorskip("bpy")
    import types
    render_mod = sys.modules[symplectic_extension].operators.render
    operator = render_mod.SYMPLECTIC_OT_render
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    camera.location = (0.0, 0.0, 4.0)
    scene.camera = camera
    scene.render.resolution_x, scene.render.resolution_y = 8, 6
    scene.render.resolution_percentage = 100
    scene.render.threads_mode, scene.render.threads = 'FIXED', 1
    scene.symplectic.phenomenon = 'NONE'
    scene.symplectic.use_denoising = False

    class WindowManager:
        def __getattr__(self, name):            # progress bar, timers, modal handler
            return lambda *args, **kwargs: object()

    class Context:
        window, area, window_manager = object(), None, WindowManager()
        scene = bpy.context.scene

        @staticmethod
        def evaluated_depsgraph_get():
            return bpy.context.evaluated_depsgraph_get()

    class Stand_in:
        _job = _run = _timer = _area = _denoiser = None
        invoke, _prepare, _header, _end = (operator.invoke, operator._prepare,
                                           operator._header, operator._end)

        def __init__(self):
            self.reports = []

        def report(self, level, text):
            self.reports.append((level, text))

    monkeypatch.setattr(render_mod, "bpy", types.SimpleNamespace(
        app=types.SimpleNamespace(background=False)))
    op = Stand_in()
    assert op.invoke(Context(), None) == {'RUNNING_MODAL'}, op.reports
    try:
        assert op._job.total == 1 and op._job.workers == 1
        assert op._run.mode == "processes"
        assert [w.pid for w in op._run.procs] != [os.getpid()]
        op._run.wait()
        assert op._job.finished
    finally:
        op._run.cancel()
        op._end(Context())
    assert not render_mod._RUNNING
    monkeypatch.undo()                          # scripts and the background: inline
    run = parallel_mod.ParallelRun(op._job, 1)
    assert run.start().mode == "inline"


def test_min_and_max_treat_nan_alike_for_values_and_duals():
    """Issue 23 item 6: np.minimum / np.maximum propagate NaN; the dual path did for one
    argument only (NaN <= x is False, so it picked the other). Now NaN in either
    argument gives NaN, value and derivative; elsewhere nothing changes."""
    x = np.array([np.nan, 1.0, 2.0, 0.5, np.nan])
    y = np.array([1.0, np.nan, 1.0, 3.0, np.nan])
    for f, name in ((np.minimum, "min"), (np.maximum, "max")):
        plain = f(x, y)
        dx, dy = dual.variables(x, y)
        d = f(dx, dy)
        np.testing.assert_array_equal(d.val, plain)
        expression = compile_expression(f"{name}(x, y) + 0*z")
        np.testing.assert_array_equal(expression(x, y, 0.0), plain)
        e = expression(*dual.variables(x, y, np.zeros(5)))
        np.testing.assert_array_equal(e.val, plain)
        for der in (d.der, e.der[:, :2]):
            assert np.all(np.isnan(der[[0, 1, 4]]))          # NaN in either: NaN partials
            first = (x[2:4] <= y[2:4]) if f is np.minimum else (x[2:4] >= y[2:4])
            np.testing.assert_array_equal(der[2:4], np.stack([first, ~first], 1).astype(float))
        for a, b in ((dx, 1.0), (1.0, dy), (dx[0], dy[0])):   # a constant, 0-d duals
            v = f(a, b)
            np.testing.assert_array_equal(dual.value(v), f(dual.value(a), dual.value(b)))
        # the rule table says the same
        pa, pb = (rule(x, y, None) for rule in dual.RULES[f])
        assert np.all(np.isnan(pa[[0, 1, 4]])) and np.all(np.isnan(pb[[0, 1, 4]]))
    # inf beside a finite value is still selected, not multiplied (0 * inf)
    inf = dual.variables(np.array([np.inf, 1.0]))[0]
    assert np.all(np.isfinite(np.minimum(inf, 2.0).der))


def test_the_world_bake_child_reads_its_arguments_after_a_double_dash(symplectic_extension,
                                                                      tmp_path):
    """Issue 23 item 6: under the bpy module the separate bake ran ``python child.py
    ARGS`` and the child read what follows the first "--": a World named "--" (or "-P")
    broke it. Both commands put "--" before the arguments; the child bakes such a world."""
    bpy = pytest.importorskip("bpy")
    world_bake = sys.modules[symplectic_extension].bridge.world_bake
    args = ["a.blend", "--", "out.npy", "-P", "1", "0.0", "8", "4", "1", "0", "1"]
    command = world_bake.child_command("child.py", args)
    cut = command.index("--")
    assert command[cut + 1:] == args and "child.py" in command[:cut]
    bpy.ops.wm.read_homefile(use_empty=True)
    for name in ("--", "-P"):
        world = bpy.data.worlds.new(name)
        colour = (0.25, 0.5, 0.75)          # a new world has its Background node
        world.node_tree.nodes["Background"].inputs["Color"].default_value = colour + (1.0,)
        pixels = world_bake._bake_in_child(world, 1, 0.0, 8, 4, 1, 0, 1)
        assert pixels.shape == (4, 8, 4) and np.all(np.isfinite(pixels))
        np.testing.assert_allclose(pixels[..., :3].mean(axis=(0, 1)), colour, rtol=0.02)


def test_f12_and_the_sidebar_refuse_to_run_beside_each_other(symplectic_extension):
    """Issue 23 item 6: a second pool beside the first takes twice the memory. F12
    refuses (error_set and one report line) while a sidebar render runs, the sidebar
    while an F12 render of this engine runs."""
    bpy = pytest.importorskip("bpy")
    package = sys.modules[symplectic_extension]
    running = package.operators.running
    engine = package.operators.engine
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    camera.location = (0.0, 0.0, 4.0)
    scene.camera = camera
    scene.render.engine = "SYMPLECTIC"
    scene.render.resolution_x, scene.render.resolution_y = 8, 6
    scene.render.resolution_percentage = 100
    scene.symplectic.phenomenon = 'NONE'
    scene.symplectic.use_denoising = False
    package.operators.render._RUNNING.add("a modal render")
    try:
        with pytest.raises(RuntimeError, match="from the sidebar is running"):
            bpy.ops.render.render()         # error_set: the operator fails
        assert engine.LAST_RENDER["error"] == running.SIDEBAR_BUSY
        assert [line for _level, line in engine.LAST_RENDER["reports"]] == [running.SIDEBAR_BUSY]
    finally:
        package.operators.render._RUNNING.discard("a modal render")
    bpy.ops.render.render()
    assert engine.LAST_RENDER.get("ok"), engine.LAST_RENDER.get("error")
    assert not running.F12                  # an F12 render counts only while it runs
    running.F12.add("an F12 render")
    try:
        with pytest.raises(RuntimeError, match="F12 render is running"):
            bpy.ops.symplectic.render()
    finally:
        running.F12.discard("an F12 render")
    assert bpy.ops.symplectic.render() == {'FINISHED'}
    assert "\n" not in running.SIDEBAR_BUSY and "\n" not in running.F12_BUSY


def test_opening_a_file_writes_nothing_into_its_scenes(symplectic_extension, tmp_path):
    """Issue 23 item 6: load_post stamped every scene (a write: the file came up
    modified), linked ones included. Now an up-to-date file's scenes and a scene
    linked from a library are left exactly as saved; only a scene that needs its old
    defaults gets them. (bpy.data.is_dirty is always True under the bpy module, so the
    scenes' ID properties are compared instead.)"""
    bpy = pytest.importorskip("bpy")
    props = sys.modules[symplectic_extension].properties
    bpy.ops.wm.read_homefile(use_empty=True)
    assert props._STAMP not in bpy.context.scene.symplectic.keys()   # nothing written
    bpy.context.scene.name = "Never Used"
    used = bpy.data.scenes.new("Used")
    used.render.engine = "SYMPLECTIC"
    used.symplectic.samples = 3
    library = str(tmp_path / "library.blend")
    bpy.ops.wm.save_as_mainfile(filepath=library, copy=True)

    def snapshot():
        return {s.name: {k: (v if isinstance(v, (int, float, str)) else repr(v))
                         for k, v in s.symplectic.items()} for s in bpy.data.scenes}
    saved = snapshot()
    assert saved["Used"][props._STAMP] == props.DEFAULTS_VERSION       # stamped on save
    bpy.ops.wm.open_mainfile(filepath=library)
    assert snapshot() == saved
    # an old scene, unstamped, linked from a library: left alone (read-only there)
    bpy.ops.wm.read_homefile(use_empty=True)
    old = bpy.data.scenes.new("Old")
    old.render.engine = "SYMPLECTIC"
    old.symplectic.samples = 2
    old_file = str(tmp_path / "old.blend")
    handlers = list(bpy.app.handlers.save_pre)
    bpy.app.handlers.save_pre.clear()                     # saved as an older version
    try:
        bpy.ops.wm.save_as_mainfile(filepath=old_file, copy=True)
    finally:
        bpy.app.handlers.save_pre.extend(handlers)
    bpy.ops.wm.read_homefile(use_empty=True)
    with bpy.data.libraries.load(old_file, link=True) as (source, target):
        target.scenes = ["Old"]
    linked = bpy.data.scenes["Old", bpy.data.libraries[0].filepath]
    assert linked.library is not None
    before = dict(linked.symplectic.items())
    assert props.keep_old_defaults(linked) == [] and dict(linked.symplectic.items()) == before
    # opened as the file itself, the old scene gets its old meaning (and only that)
    bpy.ops.wm.open_mainfile(filepath=old_file)
    loaded = bpy.data.scenes["Old"].symplectic
    assert loaded.indirect_light is False and props._STAMP not in loaded.keys()
    assert props._STAMP not in bpy.data.scenes["Scene"].symplectic.keys()


def _build_script():
    import importlib.util
    spec = importlib.util.spec_from_file_location(
        "build_extension_reliability", os.path.join(ROOT, "scripts", "build_extension.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_tree_without_git_lists_its_files_by_walking(tmp_path):
    """Issue 23 item 6: a source tarball (no .git) could not be built (`git ls-files`
    only). Without a checkout the tree is walked: dot-folders and dot-files, caches,
    environments and build outputs skipped, the manifest's exclude patterns applied; the
    same files as the tracked ones the packer keeps."""
    import shutil
    script = _build_script()
    if not os.path.exists(os.path.join(ROOT, ".git")) or shutil.which("git") is None:
        pytest.skip("needs the git checkout to know the tracked files")
    tracked = script.tracked_files()
    tree = tmp_path / "symplectic_raytracing-0.1.0"
    for rel in tracked:
        if os.path.isfile(os.path.join(ROOT, rel)):
            (tree / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(os.path.join(ROOT, rel), tree / rel)
    strays = ["core/__pycache__/tracer.cpython-311.pyc", ".venv/lib/x.py", "dist/a.zip",
              "wheels/embreex.whl", ".env", ".ci/run.sh", "renders/hole.png", "core/x.pyc",
              "scene.blend1", "tmp/scratch.py"]
    for rel in strays:
        (tree / rel).parent.mkdir(parents=True, exist_ok=True)
        (tree / rel).write_text("not for shipping")
    assert not (tree / ".git").exists()
    patterns = script.exclude_patterns(str(tree))
    kept = sorted(rel for rel in tracked if os.path.isfile(os.path.join(ROOT, rel))
                  and not script.excluded(rel, patterns) and not rel.startswith("."))
    walked = sorted(script.source_files(str(tree)))
    assert walked == kept and "core/paths/tracer.py" in walked
    assert "blender_manifest.toml" in walked and not any(w.startswith("tests/") for w in walked)
    assert script.source_files() == tracked           # a checkout still uses git


def test_install_paths_are_compared_by_components():
    """Issue 23 item 6: tests/test_extension.py compared paths as strings, so a temp
    folder whose path begins with the checkout's (/src/x and /src/x-tmp) failed."""
    pytest.importorskip("bpy")
    sys.path.insert(0, os.path.join(ROOT, "tests"))
    try:
        import test_extension
    finally:
        sys.path.pop(0)
    inside, installed_copy = test_extension.inside, test_extension.installed_copy
    assert inside("/src/x/a.py", "/src/x") and not inside("/src/x-tmp/a.py", "/src/x")
    assert installed_copy("/src/x-tmp/ext/__init__.py", "/src/x-tmp", "/src/x")
    assert not installed_copy("/src/x/__init__.py", "/src/x-tmp", "/src/x")
    assert installed_copy("/src/x/.tmp/ext/__init__.py", "/src/x/.tmp", "/src/x")


def test_f12_counts_blenders_render_result_of_every_layer_and_view(symplectic_extension,
                                                                    monkeypatch):
    """The Render Result holds Combined and every enabled pass of each view layer
    rendered (and each view) until the render ends: F12's memory check counts them and
    refuses in one line when they do not fit."""
    bpy = pytest.importorskip("bpy")
    package = sys.modules[symplectic_extension]
    engine = package.operators.engine
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    layer = scene.view_layers[0]
    assert engine.render_result_channels(scene, layer) == 4              # Combined
    layer.use_pass_z, layer.use_pass_normal = True, True
    assert engine.render_result_channels(scene, layer) == 4 + 1 + 3
    second = scene.view_layers.new("Second")
    assert engine.render_result_channels(scene, layer) == 8 + 4
    scene.render.use_single_layer = True
    assert engine.render_result_channels(scene, second) == 4
    scene.render.use_single_layer = False
    second.use = False
    scene.symplectic.diagnostics = True                 # Steps, Hamiltonian Error, Termination
    assert engine.render_result_channels(scene, layer) == 8 + 3
    scene.render.use_multiview = True                   # stereo: both views are held
    assert engine.render_result_channels(scene, layer) == 2 * 11
    scene.render.use_multiview = False
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    scene.render.engine = "SYMPLECTIC"
    scene.render.resolution_x, scene.render.resolution_y = 1920, 1080
    scene.render.resolution_percentage = 100
    scene.symplectic.phenomenon = 'NONE'
    scene.symplectic.use_denoising = False
    build = package.pipeline.build
    need = build.memory_needed((0, 0, 1920, 1080), scene.symplectic.samples, True, True,
                               workers=1, result_channels=11)
    scene.render.threads_mode, scene.render.threads = 'FIXED', 1
    monkeypatch.setattr(build, "available_memory", lambda: (need.total - 1e6) / 0.8)
    with pytest.raises(RuntimeError, match="Render Result"):
        bpy.ops.render.render()
    error = engine.LAST_RENDER["error"]
    assert error.startswith("Resolution 1920x1080 with ") and "\n" not in error
    monkeypatch.setattr(build, "available_memory", lambda: (need.total + 1e6) / 0.8)
    scene.render.resolution_percentage = 1                    # 19x10: renders
    bpy.ops.render.render()
    assert engine.LAST_RENDER.get("ok"), engine.LAST_RENDER.get("error")
