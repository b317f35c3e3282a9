"""The package's layout: no import cycles among vlmplan's modules, the core never imports the
application layers, and ``import vlmplan`` stays light.

The import graph is read with ``ast`` from every module under ``vlmplan/``: module-level imports and
imports inside functions or ``if TYPE_CHECKING:`` blocks alike (a cycle hidden in a function is
still a cycle). ``import a.b.c`` is an edge to the module ``a.b.c``; ``from a.b import c`` is an
edge to ``a.b.c`` if that is a module, else to ``a.b``; relative imports are resolved first.
``importlib.import_module`` calls (the registries' lazy plugins) are not imports here. Edges to the
root package ``vlmplan`` are left out: its ``__init__`` imports nothing but loads names lazily.
"""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "vlmplan"

# Import cycles tolerated for now, each as the set of modules of its strongly connected component
# (none: keep it that way).
KNOWN_CYCLES: tuple[frozenset[str], ...] = ()

# Layers on top of the core: the core (every other module) never imports them.
# (the pipeline layer is plan() with its config and result types: pipeline, plan_config, plan_result)
APPLICATION = ("vlmplan.cli", "vlmplan.pipeline", "vlmplan.plan_config", "vlmplan.plan_result", "vlmplan.viz",
               "vlmplan.experiments", "vlmplan.eval", "vlmplan.sft")
FORBIDDEN_FOR_CORE = ("vlmplan.cli", "vlmplan.pipeline", "vlmplan.plan_config", "vlmplan.plan_result", "vlmplan.viz",
                      "vlmplan.experiments", "vlmplan.eval")  # ground truth for judges and metrics: vlmplan.truth
HEAVY = ("torch", "transformers", "openai", "jax", "ray", "open3d")


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _in(name: str, prefixes) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def import_graph() -> dict[str, set[str]]:
    """{module: the vlmplan modules it imports}, edges to the root package left out."""
    modules = _modules()
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for name, path in modules.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")
                    base = base[:len(base) - (node.level - 1)]
                    source = ".".join(base + ([node.module] if node.module else []))
                else:
                    source = node.module
                for a in node.names:
                    full = f"{source}.{a.name}"
                    targets.append(full if full in modules else source)
            for t in targets:
                if t in modules and t != "vlmplan":
                    graph[name].add(t)
    return graph


def strongly_connected(graph: dict[str, set[str]]) -> list[list[str]]:
    """The components of ``graph`` that hold a cycle (Tarjan), each as sorted module names."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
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
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1 or v in graph[v]:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def one_cycle(graph: dict[str, set[str]], component: list[str]) -> list[str]:
    """A cycle through the first module of ``component``, as a path that returns to it."""
    start, members = component[0], set(component)
    paths = {start: [start]}
    frontier = [start]
    while frontier:  # breadth first: the shortest way back to start
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & members):
                if w == start:
                    return paths[v] + [start]
                if w not in paths:
                    paths[w] = paths[v] + [w]
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"{component} holds no cycle")


def test_graph_sees_every_kind_of_import():
    """Control: module-level, relative, in-function and ``from package import module`` imports."""
    g = import_graph()
    assert "vlmplan.scene" in g["vlmplan.scenes.builder"]  # from ..scene import ...
    assert "vlmplan.scenes.builder" in g["vlmplan.scenes.harbor"]  # from .builder import ...
    assert "vlmplan.scenes._shapes" in g["vlmplan.scenes.harbor"]  # from . import _shapes
    assert "vlmplan.scenes" in g["vlmplan.cli"]  # inside a function
    assert "vlmplan" not in set().union(*g.values())  # the lazy root is left out
    assert not g["vlmplan.scenes.registry"] & {f"vlmplan.scenes.{n}" for n in ("harbor", "lab")}  # importlib


def test_strongly_connected_finds_cycles():
    """Control for the cycle check: a hand-made graph with a 3-cycle, a self-loop and a tree."""
    g = {"a": {"b"}, "b": {"c"}, "c": {"a", "d"}, "d": set(), "e": {"e"}, "f": {"d"}}
    assert sorted(strongly_connected(g)) == [["a", "b", "c"], ["e"]]
    assert one_cycle(g, ["a", "b", "c"]) == ["a", "b", "c", "a"]


def test_no_import_cycles():
    graph = import_graph()
    components = strongly_connected(graph)
    new = [c for c in components if frozenset(c) not in KNOWN_CYCLES]
    assert not new, "import cycles among vlmplan modules:\n" + "\n".join(
        f"  {' -> '.join(one_cycle(graph, c))}   (component: {', '.join(c)})" for c in new)
    gone = [sorted(k) for k in KNOWN_CYCLES if list(sorted(k)) not in components]
    assert not gone, f"known cycles that no longer exist (remove them from KNOWN_CYCLES): {gone}"


def test_core_does_not_import_the_application_layers():
    graph = import_graph()
    bad = sorted(f"{m} imports {t}" for m, targets in graph.items() if not _in(m, APPLICATION)
                 for t in targets if _in(t, FORBIDDEN_FOR_CORE))
    assert not bad, "core modules import cli / pipeline / viz / experiments / eval:\n  " + "\n  ".join(bad)


def _heavy_after(code: str) -> tuple[str, list[str]]:
    """(vlmplan.__file__, the heavy packages in sys.modules) after ``code`` runs in a fresh process."""
    probe = (f"import json, sys, vlmplan\n{code}\n"
             f"print(json.dumps([vlmplan.__file__, [m for m in {list(HEAVY)!r} if m in sys.modules]]))\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")]))}
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, check=True,
                         cwd=ROOT, env=env)
    path, heavy = json.loads(out.stdout.strip().splitlines()[-1])
    return path, heavy


def test_import_vlmplan_is_light():
    """In a fresh process, ``import vlmplan`` loads none of the heavy packages."""
    path, heavy = _heavy_after("")
    assert Path(path).resolve().parent == PACKAGE  # this checkout's vlmplan
    assert heavy == [], f"import vlmplan imported {heavy}"


def test_the_light_import_check_sees_imports():
    """Control for the test above: the same probe reports jax once the trajopt kernel is made."""
    pytest.importorskip("jax")
    _, heavy = _heavy_after("from vlmplan.trajopt._kernel import _kernels; _kernels()")
    assert "jax" in heavy
