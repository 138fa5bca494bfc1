"""Layers that point one way: physics -> evaluation -> execution -> studies -> report -> commands and CLI.

The import graph is read statically from the source (every ``import`` statement, at module level or inside a
function: a lazy import is still an arrow). Known arrows that others are removing are listed by name in
:data:`KNOWN_CYCLES` and :data:`KNOWN_UPWARD` and run as strict expected failures, so each one's test starts to
pass (and must then be taken off the list) the day it is fixed.
"""

import ast
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGE = SRC / "linkwear"

PHYSICS = ("linkwear.kinematics", "linkwear.dynamics", "linkwear.wear", "linkwear.gait", "linkwear.mechanism")
"""The physics stages: they import nothing from the layers above them."""
ABOVE_PHYSICS = (
    "linkwear.evaluate",
    "linkwear.execution",
    "linkwear.studies",
    "linkwear.report",
    "linkwear.commands",
    "linkwear.cli",
)

KNOWN_CYCLES: dict = {}
"""Import cycles that are being removed elsewhere: each is an expected failure until it is gone."""

KNOWN_UPWARD: dict = {}
"""Imports from the studies into the report layer that are being removed elsewhere (expected failures)."""

KNOWN_SAVEFIG: dict = {}
"""Modules other than :mod:`linkwear.report.figures` that still call ``savefig`` themselves (expected failures)."""


# ------------------------------------------------------------------------------------------ the graph
def _modules() -> dict:
    """``{dotted name: (path, is_package)}`` of every module of the package."""
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        package = parts[-1] == "__init__"
        out[".".join(parts[:-1] if package else parts)] = (path, package)
    return out


def _targets(node, name: str, package: bool, modules: dict) -> set:
    """The linkwear modules one import statement of module ``name`` names."""
    if isinstance(node, ast.Import):
        return {a.name for a in node.names}
    base = name.split(".") if package else name.split(".")[:-1]
    if node.level:
        base = base[: len(base) - node.level + 1]
        source = ".".join(base + ([node.module] if node.module else []))
    else:
        source = node.module or ""
    found = set()
    for alias in node.names:  # `from . import io` imports the module linkwear.studies.io
        candidate = f"{source}.{alias.name}"
        found.add(candidate if candidate in modules else source)
    return found


def _type_only(tree) -> set:
    """The import statements under ``if TYPE_CHECKING:``: they never run, so they are no edge of the graph."""
    out = set()
    for node in ast.walk(tree):
        test = getattr(node, "test", None)
        if isinstance(node, ast.If) and getattr(test, "id", getattr(test, "attr", None)) == "TYPE_CHECKING":
            out |= {id(n) for stmt in node.body for n in ast.walk(stmt)}
    return out


def import_graph() -> dict:
    """``{module: set of linkwear modules it imports}``, from every import statement that runs (function-level too)."""
    modules = _modules()
    graph = {}
    for name, (path, package) in modules.items():
        targets, tree = set(), ast.parse(path.read_text(encoding="utf-8"))
        skip = _type_only(tree)
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)) and id(node) not in skip:
                targets |= _targets(node, name, package, modules)
        graph[name] = {t for t in targets if t in modules and t != name}
    return graph


def cycles(graph: dict) -> list:
    """The strongly connected components with more than one module (Tarjan), each a set of names."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(component)

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def _within(name: str, prefix: str) -> bool:
    return name == prefix or name.startswith(prefix + ".")


@pytest.fixture(scope="module")
def graph():
    return import_graph()


# ------------------------------------------------------------------------------------------ the rules
def test_the_graph_sees_lazy_and_relative_imports(graph):
    assert "linkwear.studies.io" in graph["linkwear.studies.sensitivity"]  # `from . import io`
    assert "linkwear.report.drawing" in graph["linkwear.commands.draw"]  # imported inside the command
    assert "linkwear.fast_codegen" in graph["linkwear.fast"]  # a lazy import


def test_no_import_cycle_beyond_the_known_ones(graph):
    unexpected = [sorted(c) for c in cycles(graph) if c not in KNOWN_CYCLES.values()]
    assert unexpected == []


@pytest.mark.parametrize("name", sorted(KNOWN_CYCLES))
@pytest.mark.xfail(strict=True, reason="a known cycle, being removed elsewhere; take it off KNOWN_CYCLES when gone")
def test_known_cycle_is_gone(graph, name):
    assert KNOWN_CYCLES[name] not in cycles(graph)


def _upward(graph: dict) -> set:
    return {(m, t) for m in graph if _within(m, "linkwear.studies") for t in graph[m] if _within(t, "linkwear.report")}


def test_the_studies_import_nothing_from_the_report(graph):
    assert sorted(_upward(graph) - set(KNOWN_UPWARD)) == []


@pytest.mark.parametrize("edge", sorted(KNOWN_UPWARD), ids=lambda e: f"{e[0]}->{e[1]}")
@pytest.mark.xfail(strict=True, reason="a known import of the report by a study, being removed elsewhere")
def test_known_upward_import_is_gone(graph, edge):
    assert edge not in _upward(graph)


def test_the_report_writes_files_through_the_files_module_not_the_studies_io(graph):
    assert [m for m in graph if _within(m, "linkwear.report") and "linkwear.studies.io" in graph[m]] == []


def test_physics_imports_nothing_from_the_layers_above(graph):
    wrong = {m: sorted(t for t in graph[m] if any(_within(t, p) for p in ABOVE_PHYSICS)) for m in PHYSICS}
    assert {m: t for m, t in wrong.items() if t} == {}


def test_the_fast_path_modules_point_one_way(graph):
    # fast_core is the leaf; fast_batch, fast_ir and fast_codegen import from it (and each other, in that
    # order); linkwear.fast imports them all and none of them imports it
    fast = {m for m in graph if m.startswith("linkwear.fast")}
    assert {t for t in graph["linkwear.fast_core"] if t.startswith("linkwear.")} == set()
    assert graph["linkwear.fast_batch"] & fast <= {"linkwear.fast_core"}
    assert graph["linkwear.fast_ir"] & fast <= {"linkwear.fast_core", "linkwear.fast_batch"}
    assert graph["linkwear.fast_codegen"] & fast <= {"linkwear.fast_core", "linkwear.fast_batch", "linkwear.fast_ir"}


def test_the_generic_stage_runner_knows_no_recipe(graph):
    assert graph["linkwear.studies.stages"] <= {"linkwear", "linkwear.studies.io"}


def _savefig_callers() -> set:
    """The modules that call a ``.savefig(...)`` method themselves."""
    found = set()
    for name, (path, _) in _modules().items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "savefig":
                found.add(name)
    return found


def test_one_function_saves_a_figure():
    assert sorted(_savefig_callers() - set(KNOWN_SAVEFIG)) == ["linkwear.report.figures"]


@pytest.mark.parametrize("name", sorted(KNOWN_SAVEFIG))
@pytest.mark.xfail(strict=True, reason="saves its figures itself; to go through report.figures.save_figure")
def test_known_savefig_caller_is_gone(name):
    assert name not in _savefig_callers()


def test_no_module_imports_pyplot_or_calls_matplotlib_use():
    for name, (path, _) in _modules().items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        imported |= {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom) and n.module}
        assert "matplotlib.pyplot" not in imported, name
        uses = [n for n in ast.walk(tree) if isinstance(n, ast.Call) and ast.unparse(n.func) == "matplotlib.use"]
        assert uses == [], name  # the CLI selects the backend (linkwear.cli.use_agg_backend), nothing else


# ------------------------------------------------------------------------------------------ the backend
_IMPORT_EVERYTHING = textwrap.dedent(
    """
    import importlib, pkgutil, sys
    import matplotlib
    matplotlib.use("svg")  # a user's choice (any non-default backend)
    import linkwear
    for info in pkgutil.walk_packages(linkwear.__path__, "linkwear."):
        importlib.import_module(info.name)
    print(matplotlib.get_backend(), "matplotlib.pyplot" in sys.modules)
    """
)


def _python(code: str) -> str:
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}
    env["PYTHONPATH"] = os.pathsep.join([str(SRC), env.get("PYTHONPATH", "")])
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout.split()


def test_importing_every_module_keeps_the_users_backend_and_never_imports_pyplot():
    assert _python(_IMPORT_EVERYTHING) == ["svg", "False"]


def test_importing_linkwear_chooses_no_backend():
    code = "import matplotlib, linkwear.report.paper, linkwear.cli; print(matplotlib.get_backend(auto_select=False))"
    assert _python(code) == ["None"]  # nothing resolved the backend: still matplotlib's (or the user's) to pick


def test_the_command_line_selects_agg_without_importing_matplotlib():
    code = (
        "import sys, contextlib, io; from linkwear.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()): main(['mechanisms'])\n"
        "print('matplotlib' in sys.modules); import matplotlib; print(matplotlib.get_backend().lower())"
    )
    assert _python(code) == ["False", "agg"]


def test_no_function_of_the_package_is_over_60_lines():
    """Issue 13: every function is short (decorators and docstring included); the generated kernels are not
    source files of the package, so they are not counted."""
    long = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                first = min([node.lineno] + [d.lineno for d in node.decorator_list])
                if node.end_lineno - first + 1 > 60:
                    long.append(
                        f"{path.relative_to(PACKAGE)}:{node.lineno} {node.name} ({node.end_lineno - first + 1})"
                    )
    assert not long
