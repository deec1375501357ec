"""The shape of the code base: plain imports, registries that drive the UI and the docs.

(Issue 7: the data path operators -> bridge -> core must be visible to readers and
tools; adding an integrator touches one file.)
"""
import ast
import os
import runpy
import subprocess
import sys

import numpy as np
import pytest

from symplectic_raytracing import core
from symplectic_raytracing.core.paths import integrators
from symplectic_raytracing.reference.exact_flows import (oscillator_exact, oscillator_field,
                                                        rotor_exact, rotor_field)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ("core", "bridge", "pipeline", "operators", "ui")
OWN = {"core", "bridge", "pipeline", "operators", "ui", "properties", "symplectic_raytracing"}


def _python_files(tops=(".",) + PACKAGES + ("scripts", "bench", "tests", "reference")):
    for top in tops:
        folder = os.path.join(ROOT, top)
        for base, dirs, names in os.walk(folder):
            dirs[:] = [] if top == "." else [d for d in dirs if d != "__pycache__"]
            for name in sorted(names):
                path = os.path.join(base, name)
                if name.endswith(".py") and os.path.isfile(path):
                    yield os.path.relpath(path, ROOT)


def _shipped_files():
    """The extension's own modules (what the zip holds): the root's and the packages'."""
    return list(_python_files((".",) + PACKAGES))


def _module_name(rel):
    parts = rel[:-3].split(os.sep)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts) if parts and parts != ["."] else ""


def _imports(rel):
    """(line, imported module, names) for every import of the extension's own modules in
    ``rel`` (relative ones resolved; function-level ones included: a late import is still
    a dependency)."""
    module = _module_name(rel)
    package = module if rel.endswith("__init__.py") else module.rpartition(".")[0]
    tree = ast.parse(open(os.path.join(ROOT, rel), encoding="utf-8").read())
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.level:
            base = package.split(".") if package else []
            base = base[:len(base) - (node.level - 1)] if node.level > 1 else base
            target = ".".join(base + ([node.module] if node.module else []))
            for alias in node.names:
                sub = f"{target}.{alias.name}" if target else alias.name
                if os.path.exists(os.path.join(ROOT, *sub.split("."))) or os.path.exists(
                        os.path.join(ROOT, *sub.split(".")) + ".py"):
                    out.append((node.lineno, sub, ()))        # a module taken by name
                else:
                    out.append((node.lineno, target, (alias.name,)))
    return out


def test_no_function_of_the_shipped_package_takes_more_than_twelve_parameters():
    """Issue 19: what a render needs travels in records (core.render.records), not in
    argument lists; a new feature adds a field to one record."""
    offenders = []
    for rel in _shipped_files():
        tree = ast.parse(open(os.path.join(ROOT, rel), encoding="utf-8").read())
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                a = node.args
                names = [x.arg for x in a.posonlyargs + a.args + a.kwonlyargs]
                names += [x.arg for x in (a.vararg, a.kwarg) if x is not None]
                if names[:1] in (["self"], ["cls"]):
                    names = names[1:]
                if len(names) > 12:
                    offenders.append(f"{rel}:{node.lineno} {node.name} ({len(names)})")
    assert offenders == [], offenders


def test_core_has_two_layers_and_light_paths_know_nothing_of_pictures():
    """core/paths (how light moves) never imports core/render (how a picture is made),
    nor anything outside core; core/render imports nothing outside core."""
    offenders = []
    for rel in _python_files(("core",)):
        for line, target, _names in _imports(rel):
            if not target.startswith("core"):
                offenders.append(f"{rel}:{line} {target}")
            elif rel.startswith(os.path.join("core", "paths")) and \
                    target.startswith("core.render"):
                offenders.append(f"{rel}:{line} {target}")
    assert offenders == [], offenders
    assert sorted(d for d in os.listdir(os.path.join(ROOT, "core"))
                  if os.path.isdir(os.path.join(ROOT, "core", d)) and d != "__pycache__") \
        == ["paths", "render"]


#: who may import whom: each folder only the ones below it (UI -> pipeline -> bridge -> core)
LAYERS = {"core": {"core"}, "bridge": {"bridge", "core"},
          "pipeline": {"pipeline", "bridge", "core"},
          "operators": {"operators", "pipeline", "bridge", "core"},
          "ui": {"ui", "operators", "pipeline", "core"},
          "properties": {"core", "pipeline"}, "": {"operators", "properties", "ui"}}


def test_the_folders_read_blender_ui_then_pipeline_then_bridge_then_core():
    offenders = []
    for rel in _shipped_files():
        top = _module_name(rel).split(".")[0]
        for line, target, _names in _imports(rel):
            if target.split(".")[0] not in LAYERS[top]:
                offenders.append(f"{rel}:{line} {target}")
    assert offenders == [], offenders


def test_no_import_cycle_and_no_private_name_crosses_a_module():
    graph, offenders = {}, []
    for rel in _shipped_files():
        module = _module_name(rel)
        for line, target, names in _imports(rel):
            if target != module:
                graph.setdefault(module, set()).add(target)
            offenders += [f"{rel}:{line} {target}.{n}" for n in names
                          if n.startswith("_") and not n.startswith("__")]
        # module._private through a module imported by name (``from . import shading``)
        tree = ast.parse(open(os.path.join(ROOT, rel), encoding="utf-8").read())
        modules = {alias.asname or alias.name for node in ast.walk(tree)
                   if isinstance(node, ast.ImportFrom) and node.level
                   for alias in node.names}
        modules -= {n for _l, _t, names in _imports(rel) for n in names}
        offenders += [f"{rel}:{node.lineno} {node.value.id}.{node.attr}"
                      for node in ast.walk(tree) if isinstance(node, ast.Attribute)
                      and isinstance(node.value, ast.Name) and node.value.id in modules
                      and node.attr.startswith("_") and not node.attr.startswith("__")]
    assert offenders == [], offenders

    # a cycle between modules (a package counts as its __init__, which imports its
    # members: an edge to a package member is not an edge back to that package)
    state, cycles = {}, []

    def visit(node, stack):
        state[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if nxt.startswith(node + "."):
                continue
            if state.get(nxt) == 1:
                cycles.append(stack[stack.index(nxt):] + [nxt] if nxt in stack else [node, nxt])
            elif nxt not in state:
                visit(nxt, stack + [nxt])
        state[node] = 2

    for node in sorted(graph):
        if node not in state:
            visit(node, [node])
    assert cycles == [], cycles


def test_no_run_time_imports_of_the_projects_own_modules():
    offenders = []
    for rel in _python_files():
        tree = ast.parse(open(os.path.join(ROOT, rel), encoding="utf-8").read())
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(
                    node.func, "id", None)) in ("import_module", "__import__"):
                offenders.append(f"{rel}:{node.lineno}")
    assert offenders == [], offenders


def test_extension_modules_import_their_siblings_relatively():
    """Inside the package, a sibling is imported as ``from .. import core``, never as a
    top-level ``core`` that only exists when the root is on sys.path."""
    offenders = []
    for rel in _python_files():
        if rel.split(os.sep)[0] not in PACKAGES + ("__init__.py", "properties.py"):
            continue
        tree = ast.parse(open(os.path.join(ROOT, rel), encoding="utf-8").read())
        for node in ast.walk(tree):
            names = ([a.name.split(".")[0] for a in node.names] if isinstance(node, ast.Import)
                     else [node.module.split(".")[0]] if isinstance(node, ast.ImportFrom)
                     and node.level == 0 and node.module else [])
            offenders += [f"{rel}:{node.lineno} {n}" for n in names if n in OWN]
    assert offenders == [], offenders


def test_core_still_imports_alone_from_the_root():
    code = ("import sys, core; assert core.fields.schwarzschild(1.0).r_g == 1.0; "
            "assert not {'bpy', 'embreex', 'scipy'} & set(sys.modules)")
    subprocess.run([sys.executable, "-c", code], cwd=ROOT, check=True)


def test_status_is_defined_once():
    from symplectic_raytracing.core.render import diagnostics, shading
    from symplectic_raytracing.core.paths import tracer
    assert tracer.Status is core.Status is core.paths.result.Status is diagnostics.Status
    assert shading.HIT is core.Status.HIT and shading.FAILED is core.Status.FAILED


# ------------------------------------------------------------------ integrator registry
_G1 = 1.0 / (2.0 - 2.0 ** 0.2)
_G2 = -(2.0 ** 0.2) / (2.0 - 2.0 ** 0.2)
#: Yoshida (1990): the triple jump of a 4th-order symmetric method is of order 6
YOSHIDA6 = tuple(g * w for g in (_G1, _G2, _G1) for w in integrators.YOSHIDA4)


@pytest.fixture
def yoshida6():
    method = integrators.register(integrators.Integrator(
        "yoshida6", "6th order (triple jump of 4th)", 6, True,
        "Triple jump of the triple jump: symplectic, sixth order",
        "Yoshida, Phys. Lett. A 150 (1990), eq. 5.4", weights=YOSHIDA6))
    yield method
    integrators.unregister("yoshida6")


def _order(field, exact, method, q0, p0, total, counts):
    errs = []
    for n in counts:
        h = total / n
        q, p = q0.copy(), p0.copy()
        for _ in range(n):
            q, p, ok = integrators.get(method).step(field, q, p, h)
            assert ok.all()
        qe, pe = exact(q0, p0, total)
        errs.append(np.max(np.abs(np.concatenate([q - qe, p - pe], axis=1))))
    return np.polyfit(np.log([total / n for n in counts]), np.log(errs), 1)[0], errs


def test_a_registered_sixth_order_method_reaches_order_six(yoshida6):
    q0 = np.array([[0.0, 0.0, 0.3], [0.1, -0.2, -0.2]])
    p0 = np.array([[0.6, 0.2, 0.5], [0.3, 0.1, -0.4]])
    slope, errs = _order(oscillator_field(), oscillator_exact, "yoshida6", q0, p0, 4.0,
                         [8, 12, 16, 24])
    assert abs(slope - 6) <= 0.3, (slope, errs)
    slope, errs = _order(rotor_field(), rotor_exact, "yoshida6", 0.5 * q0 + 0.3, 0.5 * p0, 3.0,
                         [8, 12, 16, 24])
    assert abs(slope - 6) <= 0.3, (slope, errs)


def test_a_registered_method_traces_and_appears_everywhere(yoshida6):
    # the tracer takes it by name, and it beats yoshida4 on the same exact deflection
    from symplectic_raytracing.reference.schwarzschild import deflection, fan, measured_deflection
    field = core.fields.schwarzschild(1.0, form="isotropic")
    q0, p0 = fan(field, [4.0, 6.0])
    errors = {}
    for method in ("yoshida4", "yoshida6"):
        res = core.trace_canonical(field, q0, p0, method=method, step=0.1)
        assert (res.status == core.Status.ESCAPED).all()
        errors[method] = np.max(np.abs(measured_deflection(field, q0, p0, res)
                                       - [deflection(4.0), deflection(6.0)]))
    assert errors["yoshida6"] < 0.2 * errors["yoshida4"], errors
    # the UI's menu, scripts/render.py --method and the docs table come from the registry
    assert ("YOSHIDA6", "6th order (triple jump of 4th)",
            "Triple jump of the triple jump: symplectic, sixth order") in integrators.enum_items()
    assert "| `yoshida6` | 6th order (triple jump of 4th) | 6 | yes |" in integrators.markdown_table()
    from symplectic_raytracing.pipeline import settings
    assert settings.method_name({"integrator": "YOSHIDA6"}) == "yoshida6"
    script = runpy.run_path(os.path.join(ROOT, "scripts", "render.py"))
    args = script["parse_args"](["--method", "yoshida6"], methods=integrators.METHODS)
    assert args.method == "yoshida6"
    with pytest.raises(SystemExit):
        script["parse_args"](["--method", "leapfrog8"], methods=integrators.METHODS)


def test_registry_refuses_inconsistent_declarations():
    with pytest.raises(ValueError, match="sum to 1"):
        integrators.Integrator("bad", "bad", 2, True, "", "", weights=(0.5, 0.4))
    with pytest.raises(ValueError, match="lower-case identifier"):
        integrators.Integrator("Bad Name", "bad", 2, True, "", "", weights=(1.0,))
    with pytest.raises(ValueError, match="already registered"):
        integrators.register(integrators.METHODS["strang"])
    with pytest.raises(TypeError):
        integrators.register("strang")


def test_generated_docs_are_fresh():
    subprocess.run([sys.executable, os.path.join(ROOT, "scripts", "generate_docs.py"), "--check"],
                   check=True)
