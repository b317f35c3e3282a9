"""vlmplan.route's place in the layout: what it may import, relative imports only, one binding per limit."""

from __future__ import annotations

import ast
from pathlib import Path

import vlmplan

PACKAGE = Path(vlmplan.__file__).parent
ROUTE = PACKAGE / "route"
ALLOWED = {"errors", "geometry", "prm", "perceive", "scene", "render", "task", "route"}
LIMITS = ("DP_MAX_TABLE", "DP_MAX_CLUSTERS", "BRUTE_MAX_CLUSTERS")


def _imports(path: Path) -> list[tuple[int, str, bool]]:
    """(line, imported vlmplan module, absolute?) for every import in the file, nested ones included."""
    out = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name, True) for a in node.names if a.name.split(".")[0] == "vlmplan"]
        elif isinstance(node, ast.ImportFrom):
            if node.level == 0:
                if (node.module or "").split(".")[0] == "vlmplan":
                    out.append((node.lineno, node.module, True))
                continue
            base = "vlmplan.route"  # level 1 in route/*.py, __init__ included
            for _ in range(node.level - 1):
                base = base.rsplit(".", 1)[0]
            if node.module:
                out.append((node.lineno, f"{base}.{node.module}", False))
            else:  # from . import x: x is a module of base
                out += [(node.lineno, f"{base}.{a.name}", False) for a in node.names]
    return out


def test_route_imports_only_the_stages_below_it():
    seen = set()
    for path in sorted(ROUTE.glob("*.py")):
        for line, module, _ in _imports(path):
            seen.add(module)
            top = module.split(".")[1] if "." in module else ""
            assert top in ALLOWED, f"{path.name}:{line} imports {module}; route may import only {sorted(ALLOWED)}"
    assert {"vlmplan.errors", "vlmplan.perceive", "vlmplan.route.solve"} <= seen  # the walk does find imports


def test_route_submodules_import_each_other_relatively():
    for path in sorted(ROUTE.glob("*.py")):
        for line, module, absolute in _imports(path):
            assert not absolute, f"{path.name}:{line} imports {module} absolutely; use a relative import"


def test_each_limit_is_bound_in_one_module_only():
    """The limits are read where they are defined: no module binds a second copy by importing one."""
    defined = {name: [] for name in LIMITS}
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text())
        for node in tree.body:
            targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(
                node, ast.AnnAssign) else []
            for t in targets:
                if isinstance(t, ast.Name) and t.id in defined:
                    defined[t.id].append(path.relative_to(PACKAGE).as_posix())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                bound = {a.asname or a.name for a in node.names} & set(LIMITS)
                assert not bound, f"{path.name}:{node.lineno} binds {sorted(bound)} a second time"
    assert defined == {"DP_MAX_TABLE": ["route/search.py"], "DP_MAX_CLUSTERS": ["route/solve.py"],
                       "BRUTE_MAX_CLUSTERS": ["route/search.py"]}
