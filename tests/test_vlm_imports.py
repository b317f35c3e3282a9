"""How vlmplan.vlm is wired: no module of vlmplan/vlm imports another one inside a function or
under ``if TYPE_CHECKING:`` (the way hidden import cycles are dodged), no cycle among them, and
the test doubles of vlmplan.testing are never imported by the library."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import vlmplan

ROOT = Path(vlmplan.__file__).parent
VLM = ROOT / "vlm"


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(node: ast.AST, module: str, is_package: bool) -> list[str]:
    """The vlmplan modules (or packages) an import statement names, absolute."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split(".")[0] == "vlmplan"]
    if not isinstance(node, ast.ImportFrom):
        return []
    if node.level:
        base = module.split(".") if is_package else module.split(".")[:-1]
        base = base[:len(base) - node.level + 1]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
    if target.split(".")[0] != "vlmplan":
        return []
    return [f"{target}.{a.name}" for a in node.names] + [target]


def nested_imports(tree: ast.Module):
    """Import statements that are not plain module-level statements (inside a function or class,
    or under ``if TYPE_CHECKING:``)."""
    def is_type_checking(test) -> bool:
        return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
            isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")

    def walk(node, nested: bool):
        for child in ast.iter_child_nodes(node):
            inner = nested or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.Lambda))
            if isinstance(child, ast.If) and is_type_checking(child.test):
                inner = True
            if isinstance(child, (ast.Import, ast.ImportFrom)) and nested:
                yield child
            yield from walk(child, inner)

    yield from walk(tree, False)


def vlm_modules() -> dict[str, Path]:
    return {module_name(p): p for p in sorted(VLM.rglob("*.py"))}


def test_no_function_level_imports_inside_vlm():
    mods = vlm_modules()
    offenders = []
    for name, path in mods.items():
        tree = ast.parse(path.read_text())
        for node in nested_imports(tree):
            for target in imported(node, name, path.name == "__init__.py"):
                if target == "vlmplan.vlm" or target.startswith("vlmplan.vlm."):
                    offenders.append(f"{path.relative_to(ROOT.parent)}:{node.lineno} imports {target}")
    assert not offenders, "\n".join(offenders)


def test_the_checker_sees_nested_imports():
    """Control for the test above."""
    tree = ast.parse("import os\ndef f():\n    from . import parse\nif TYPE_CHECKING:\n    from .base import VLM\n")
    found = [imported(n, "vlmplan.vlm.base", False) for n in nested_imports(tree)]
    assert found == [["vlmplan.vlm.parse", "vlmplan.vlm"], ["vlmplan.vlm.base.VLM", "vlmplan.vlm.base"]]


def test_no_import_cycle_among_vlm_modules():
    mods = vlm_modules()
    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text())):
            for target in imported(node, name, path.name == "__init__.py"):
                while target not in mods and "." in target:
                    target = target.rsplit(".", 1)[0]
                if target in mods and target != name and target != "vlmplan.vlm":
                    deps.add(target)
        graph[name] = deps
    state: dict[str, int] = {}

    def visit(m, stack):
        state[m] = 1
        for d in graph[m]:
            assert state.get(d) != 1, "import cycle: " + " -> ".join(stack + [m, d])
            if d not in state:
                visit(d, stack + [m])
        state[m] = 2

    for m in graph:
        if m not in state:
            visit(m, [])


def test_the_library_never_imports_the_test_doubles():
    offenders = []
    for path in sorted(ROOT.rglob("*.py")):
        if (ROOT / "testing") in path.parents or (ROOT / "experiments") in path.parents:
            continue  # the test doubles themselves, and benchmarks that serve a stand-in VLM on purpose
        name = module_name(path)
        for node in ast.walk(ast.parse(path.read_text())):
            if any(t == "vlmplan.testing" or t.startswith("vlmplan.testing.")
                   for t in imported(node, name, path.name == "__init__.py")):
                offenders.append(str(path.relative_to(ROOT.parent)))
    assert not offenders
    code = "import sys, vlmplan, vlmplan.vlm; assert 'vlmplan.testing' not in sys.modules"
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)
    import vlmplan.testing

    assert "test doubles" in vlmplan.testing.__doc__.lower() and "never" in vlmplan.testing.__doc__
