"""No import cycle among the project's modules, counting imports inside functions; data flows one
way through the layers (docs/architecture.md); nothing but the entry point imports the CLI.

The layers, lowest first (a module imports its own layer and those below, never one above):

0. base: the top-level modules of ``railmr_mj`` (names, messages, JSON, numba's cache folder,
   the forkserver, the metric registry, manifests) and the package itself, whose public API
   loads the upper layers lazily, by name;
1. ``railmr_mj.model``: parameters and their data, matrices, track, the MR damper;
2. ``controllers``: the laws, which see the model (what a vehicle measures) and nothing that
   runs them;
3. ``railmr_mj.sim``: the run contract, devices and the engines, which step the controllers;
4. ``railmr_mj.analysis``: metrics (registered into the base registry) and cross-checks of runs;
5. ``railmr_mj.reproduction``: the paper's tables, claims, report and figures;
6. ``railmr_mj.apps``: the command line, sweeps, comparisons, recordings.

An import inside ``if TYPE_CHECKING:`` never runs and is not counted.
"""

from __future__ import annotations

import ast
import functools
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("railmr_mj", "controllers")


def _modules() -> dict[str, Path]:
    mods = {}
    for pkg in PACKAGES:
        for path in (ROOT / pkg).rglob("*.py"):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join(parts)] = path
    return mods


LAYERS = ("base", "railmr_mj.model", "controllers", "railmr_mj.sim", "railmr_mj.analysis",
          "railmr_mj.reproduction", "railmr_mj.apps")


def layer(module: str) -> int:
    """Index in :data:`LAYERS` of ``module`` (a dotted name of the two packages)."""
    for i, prefix in enumerate(LAYERS[1:], start=1):
        if module == prefix or module.startswith(prefix + "."):
            return i
    assert module == "railmr_mj" or module.count(".") == 1, f"{module} is in no layer"
    return 0


def _type_checking_only(tree: ast.AST) -> set[ast.AST]:
    """The nodes inside ``if TYPE_CHECKING:`` blocks (imports for annotations only)."""
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING":
            for child in node.body:
                skip |= set(ast.walk(child))
    return skip


def _edges(name: str, path: Path, mods: dict[str, Path]) -> set[str]:
    is_pkg = path.name == "__init__.py"
    out = set()
    tree = ast.parse(path.read_text())
    skip = _type_checking_only(tree)
    for node in ast.walk(tree):  # every import, also inside functions
        if node in skip:
            continue
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = name.split(".") if is_pkg else name.split(".")[:-1]
                pkg = pkg[: len(pkg) - node.level + 1]
                base = ".".join(pkg + ([base] if base else []))
            targets = [base] + [f"{base}.{a.name}" for a in node.names]
        else:
            continue
        out |= {t for t in targets if t in mods and t != name}
    return out


def _graph() -> dict[str, set[str]]:
    mods = _modules()
    return {m: _edges(m, p, mods) for m, p in mods.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out, counter = {}, {}, [], set(), [], [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    """The packages' import graph, parsed once for the tests below that read it."""
    return _graph()


def test_no_import_cycles(graph):
    assert len(graph) > 30
    assert _cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_nothing_imports_the_cli(graph):
    importers = [m for m, deps in graph.items() if "railmr_mj.apps.cli" in deps]
    assert importers == ["railmr_mj.apps.launch"]  # the entry point


def _upward(graph: dict[str, set[str]]) -> list[str]:
    return sorted(f"{m} -> {d}" for m, deps in graph.items() for d in deps if layer(d) > layer(m))


def test_imports_flow_one_way_through_the_layers(graph):
    assert {layer(m) for m in graph} == set(range(len(LAYERS)))  # every layer has modules
    assert _upward(graph) == []


def test_the_layer_rule_sees_an_import_inside_a_function(tmp_path):
    """A late import counts as much as a top-level one; a TYPE_CHECKING one does not."""
    path = tmp_path / "runspec.py"
    path.write_text("from typing import TYPE_CHECKING\n"
                    "if TYPE_CHECKING:\n    from railmr_mj.apps.sweep import Case\n"
                    "def paper_level():\n    from railmr_mj.reproduction import paper_table3\n")
    mods = {**_modules(), "railmr_mj.sim.runspec": path}
    deps = _edges("railmr_mj.sim.runspec", path, mods)
    assert "railmr_mj.reproduction.paper_table3" in deps and "railmr_mj.apps.sweep" not in deps
    assert _upward({"railmr_mj.sim.runspec": deps}) == [
        "railmr_mj.sim.runspec -> railmr_mj.reproduction",
        "railmr_mj.sim.runspec -> railmr_mj.reproduction.paper_table3"]


@pytest.mark.slow
def test_a_run_needs_no_reproduction_and_a_result_no_analysis(graph):
    """The seams the layers exist for (issue 21): ``railmr run``'s paper level comes from the
    parameter data, ``Result.rms`` reads the registry below sim/, the manifest is a base
    module."""

    def reach(start: str) -> set[str]:
        seen, todo = set(), [start]
        while todo:
            for d in graph[todo.pop()] - seen:
                seen.add(d)
                todo.append(d)
        return seen

    assert not {m for m in reach("railmr_mj.sim.runspec") if layer(m) >= layer("railmr_mj.analysis")}
    assert "railmr_mj.metric_registry" in graph["railmr_mj.sim.scenario"]
    assert layer("railmr_mj.manifest") < layer("railmr_mj.reproduction")


@pytest.mark.slow
def test_a_run_spec_loads_neither_analysis_nor_reproduction():
    """At run time too: building a RunSpec's scenario at the paper level (what `railmr run`
    does before it steps) imports nothing above sim/."""
    code = ("import sys; from railmr_mj.sim.runspec import RunSpec; "
            "RunSpec(mode='semiactive', track='fra6', duration=0.1).scenario(); "
            "print(sorted({m.split('.')[1] for m in sys.modules if m.startswith('railmr_mj.')}))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout
    loaded = set(ast.literal_eval(out))
    assert {"model", "sim"} <= loaded and not loaded & {"analysis", "reproduction", "apps"}


@functools.cache
def _assigned() -> dict[str, frozenset[str]]:
    """Module → the names it assigns at module level (each file parsed once per test run)."""
    out = {}
    for mod, path in _modules().items():
        names = set()
        for node in ast.parse(path.read_text()).body:
            targets = node.targets if isinstance(node, ast.Assign) else \
                [node.target] if isinstance(node, ast.AnnAssign) else []
            names.update(t.id for t in targets if isinstance(t, ast.Name))
        out[mod] = frozenset(names)
    return out


def _definers(name: str) -> list[str]:
    """Modules that assign ``name`` at module level (an import of it is not a definition)."""
    return [mod for mod, names in _assigned().items() if name in names]


@pytest.mark.slow
def test_one_name_one_meaning():
    """Names that once meant two things in two layers (issue 21) are defined once: MODES is the
    controller registry (Scenario's own modes are SCENARIO_MODES), ESTIMATORS the LQG's
    estimator kinds (the reproduction's replayed rows are REPLAYED_ESTIMATORS)."""
    for name in ("MODES", "ESTIMATORS"):  # wherever controllers/ keeps them
        assert [layer(m) for m in _definers(name)] == [layer("controllers")], name
    assert _definers("SCENARIO_MODES") == ["railmr_mj.sim.scenario"]
    assert _definers("REPLAYED_ESTIMATORS") == ["railmr_mj.reproduction.plan"]
    for name in ("PACKAGES", "REFERENCES", "CRITERION"):
        assert len(_definers(name)) <= 1, name
