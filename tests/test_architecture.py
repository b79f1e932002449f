"""The dependency rule of ARCHITECTURE.md: flight <- bench <- groundstation, and no import circle.

A package may import only packages to its left; ``qrbp`` (the CLI) sits above all three. Inside
``flight``, the link never imports the simulated PX4 (``flight/px4sim``, which is built on the
link) nor the opener above both (``flight/connect.py``). No module may reach itself through
imports. The tests read the imports of every module with ``ast``, so a lazy import inside a
function counts too (it closes a circle as surely, only later); imports under
``if TYPE_CHECKING:`` never run and do not count.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ["flight", "bench", "groundstation"]
PACKAGES = [*LAYERS, "qrbp"]
# Inside flight: a folder and the modules it must never import (they are built on it).
INNER_RULES = {
    "flight/link": ("flight.px4sim", "flight.connect"),
    "flight/px4sim": ("flight.connect",),
}
# IO libraries that must not appear in pure modules (model, control, trajectory, fitting, plans).
IO_LIBS = {"pymavlink", "mavsdk", "can", "cantools", "mcap", "viser", "serial", "socket"}
PURE_DIRS = [
    "flight/model",
    "flight/control",
    "flight/trajectory",
    "flight/guidance",
    "bench/fitting",
    "bench/plans",
]


def imported_top_levels(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def forbidden_for(layer: str) -> set[str]:
    i = LAYERS.index(layer)
    return set(LAYERS[i + 1 :]) | {"qrbp"}


@pytest.mark.parametrize("layer", LAYERS)
def test_layer_imports_only_to_its_left(layer: str) -> None:
    offenders = []
    for path in sorted((ROOT / layer).rglob("*.py")):
        bad = imported_top_levels(path) & forbidden_for(layer)
        if bad:
            offenders.append(f"{path.relative_to(ROOT)} imports {sorted(bad)}")
    assert not offenders, "dependency rule broken:\n" + "\n".join(offenders)


@pytest.mark.parametrize("pure_dir", PURE_DIRS)
def test_pure_modules_do_no_io(pure_dir: str) -> None:
    offenders = []
    for path in sorted((ROOT / pure_dir).rglob("*.py")):
        bad = imported_top_levels(path) & IO_LIBS
        if bad:
            offenders.append(f"{path.relative_to(ROOT)} imports {sorted(bad)}")
    assert not offenders, "pure module does IO:\n" + "\n".join(offenders)


def test_rule_detects_a_violation(tmp_path: Path) -> None:
    bad = tmp_path / "m.py"
    bad.write_text("def f():\n    from groundstation.services import x\n")
    assert "groundstation" in imported_top_levels(bad) & forbidden_for("flight")


def test_link_never_imports_what_is_built_on_it() -> None:
    offenders = []
    graph = import_graph(ROOT, PACKAGES)
    for folder, above in INNER_RULES.items():
        prefix = folder.replace("/", ".")
        for module, deps in sorted(graph.items()):
            if module == prefix or module.startswith(prefix + "."):
                bad = sorted(d for d in deps if any(d == a or d.startswith(a + ".") for a in above))
                if bad:
                    offenders.append(f"{module} imports {bad}")
    assert not offenders, "inner dependency rule broken:\n" + "\n".join(offenders)


# ---- import circles


def _module_name(root: Path, path: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _ancestors(module: str) -> list[str]:
    parts = module.split(".")
    return [".".join(parts[:i]) for i in range(1, len(parts))]


def _is_type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _import_nodes(tree: ast.AST) -> list[ast.Import | ast.ImportFrom]:
    """Every import that can run: module level, in functions and classes; not TYPE_CHECKING."""
    found: list[ast.Import | ast.ImportFrom] = []
    stack: list[ast.AST] = [tree]
    while stack:
        node = stack.pop()
        for child in ast.iter_child_nodes(node):
            if isinstance(child, (ast.Import, ast.ImportFrom)):
                found.append(child)
            elif isinstance(child, ast.If) and _is_type_checking(child):
                stack.extend(child.orelse)
            else:
                stack.append(child)
    return found


def _imported_names(node: ast.Import | ast.ImportFrom, module: str, is_package: bool) -> list[str]:
    """Dotted names an import may load: the module, and ``module.name`` for ``from`` imports
    (``from flight.link import px4`` loads the module ``flight.link.px4``)."""
    if isinstance(node, ast.Import):
        return [alias.name for alias in node.names]
    if node.level:
        base = module.split(".") if is_package else module.split(".")[:-1]
        base = base[: len(base) - node.level + 1]
        source = ".".join(base + ([node.module] if node.module else []))
    else:
        source = node.module or ""
    return [source] + [f"{source}.{alias.name}" for alias in node.names]


def import_graph(root: Path, packages: list[str]) -> dict[str, set[str]]:
    """Module -> the project modules its imports execute.

    Importing ``a.b.c`` runs the ``__init__`` of ``a`` and ``a.b`` first, so those are edges too,
    except the importer's own enclosing packages (already running when it runs: a package that
    imports its own submodules is no circle).
    """
    files = {
        _module_name(root, path): path for pkg in packages for path in (root / pkg).rglob("*.py")
    }
    graph: dict[str, set[str]] = {}
    for module, path in files.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        own = set(_ancestors(module)) | {module}
        deps: set[str] = set()
        for node in _import_nodes(tree):
            for name in _imported_names(node, module, path.name == "__init__.py"):
                if name in files:
                    deps.update(m for m in [*_ancestors(name), name] if m in files and m not in own)
        graph[module] = deps
    return graph


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One circle ``[a, b, ..., a]`` per strongly connected group of modules (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    groups: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(sorted(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return [_circle_through(graph, group) for group in groups]


def _circle_through(graph: dict[str, set[str]], group: list[str]) -> list[str]:
    """A shortest import path from the group's first module back to itself."""
    start, members = group[0], set(group)
    came_from: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & members):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(came_from[path[-1]])
                    return [start, *reversed(path[:-1]), start]
                if w not in came_from:
                    came_from[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"no circle in strongly connected group {group}")


def test_no_import_circle() -> None:
    circles = import_cycles(import_graph(ROOT, PACKAGES))
    assert not circles, "import circles:\n" + "\n".join(" -> ".join(c) for c in circles)


def _write(root: Path, files: dict[str, str]) -> None:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)


def test_a_planted_circle_is_found_even_through_a_lazy_import(tmp_path: Path) -> None:
    _write(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/link.py": "def open_sim():\n    from pkg.sim import url\n    return url\n",
            "pkg/sim/__init__.py": "",
            "pkg/sim/url.py": "from . import vehicle\n",
            "pkg/sim/vehicle.py": "from pkg.link import open_sim\n",
        },
    )
    circles = import_cycles(import_graph(tmp_path, ["pkg"]))
    assert circles == [["pkg.link", "pkg.sim.url", "pkg.sim.vehicle", "pkg.link"]]


def test_a_package_importing_its_own_modules_or_type_only_imports_are_no_circle(
    tmp_path: Path,
) -> None:
    _write(
        tmp_path,
        {
            "pkg/__init__.py": "from pkg.a import f\n",
            "pkg/a.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from pkg.b import g\n"
            "def f():\n    return 1\n",
            "pkg/b.py": "from pkg.a import f\ndef g():\n    return f()\n",
        },
    )
    graph = import_graph(tmp_path, ["pkg"])
    assert graph == {"pkg": {"pkg.a"}, "pkg.a": set(), "pkg.b": {"pkg.a"}}
    assert import_cycles(graph) == []


def test_importing_a_module_runs_its_package_first(tmp_path: Path) -> None:
    # pkg.sim's __init__ imports the link; the link importing pkg.sim.url runs that __init__
    _write(
        tmp_path,
        {
            "pkg/__init__.py": "",
            "pkg/link.py": "import pkg.sim.url\n",
            "pkg/sim/__init__.py": "from pkg import link\n",
            "pkg/sim/url.py": "",
        },
    )
    assert import_cycles(import_graph(tmp_path, ["pkg"])) == [["pkg.link", "pkg.sim", "pkg.link"]]
