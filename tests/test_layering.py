"""The package's layering: no import cycle, no private name imported across modules.

The import graph is read from the source (``ast``), every ``import`` and ``from ... import``
counted, those inside functions included (a cycle through a function-level import is a cycle
all the same; it only fails later). Imports under ``if TYPE_CHECKING:`` are left out: they never
run. An edge goes from a module to the module it names (``from .controllers.blf_core import x``
is an edge to ``blfcontrol.controllers.blf_core``; ``from . import x`` to ``x`` if it is a
module, else to the package).
"""

from __future__ import annotations

import ast
from pathlib import Path

import blfcontrol

ROOT = Path(blfcontrol.__file__).parent


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(p): p for p in ROOT.rglob("*.py")}


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def imports_of(name: str) -> list[tuple[str, str, int]]:
    """``(target module, imported name or '', line)`` for every import that runs in ``name``."""
    path = MODULES[name]
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out: list[tuple[str, str, int]] = []

    def visit(node: ast.AST) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                for sub in child.orelse:
                    visit(sub)
                continue
            if isinstance(child, ast.Import):
                out.extend((a.name, "", child.lineno) for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    base = package.split(".")
                    base = base[: len(base) - (child.level - 1)]
                    mod = ".".join(base + ([child.module] if child.module else []))
                else:
                    mod = child.module or ""
                for a in child.names:
                    sub = f"{mod}.{a.name}"
                    out.append((sub if sub in MODULES else mod, a.name, child.lineno))
            visit(child)

    visit(ast.parse(path.read_text(), str(path)))
    return out


def graph() -> dict[str, set[str]]:
    return {m: {t for t, _, _ in imports_of(m) if t in MODULES and t != m} for m in MODULES}


def find_cycle(g: dict[str, set[str]]) -> list[str] | None:
    """A cycle of ``g`` as a list of modules, or None (depth-first search, colours)."""
    WHITE, GREY, BLACK = 0, 1, 2
    colour = dict.fromkeys(g, WHITE)
    stack: list[str] = []

    def dfs(u: str) -> list[str] | None:
        colour[u] = GREY
        stack.append(u)
        for v in sorted(g[u]):
            if colour[v] == GREY:
                return stack[stack.index(v):] + [v]
            if colour[v] == WHITE and (c := dfs(v)):
                return c
        stack.pop()
        colour[u] = BLACK
        return None

    for m in sorted(g):
        if colour[m] == WHITE and (c := dfs(m)):
            return c
    return None


def test_the_cycle_finder_finds_a_cycle() -> None:
    # positive control: the test below would pass vacuously with a finder that never finds one
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": set()}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_the_graph_sees_function_level_imports() -> None:
    g = graph()
    assert "blfcontrol.paths" in g["blfcontrol.controllers.blf"]  # BLFController.realtime's import
    assert "blfcontrol.scenario" not in g["blfcontrol.records"]  # only under TYPE_CHECKING there


def test_no_import_cycle() -> None:
    cycle = find_cycle(graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_no_private_name_is_imported_across_modules() -> None:
    bad = [f"{m}:{line} imports {name} from {target}"
           for m in MODULES for target, name, line in imports_of(m)
           if target.startswith("blfcontrol") and name.startswith("_") and not name.startswith("__")
           and not target.endswith("." + name)]  # a private module itself (blfcontrol._cache) is fine
    assert not bad, "\n".join(bad)


def test_no_module_shadows_the_standard_library() -> None:
    """A Python started in the package's folder finds its modules first: a ``_struct.py`` there
    broke ``import struct`` (the standard library's C helper has that name)."""
    import sys
    from pathlib import Path

    import blfcontrol

    package = Path(blfcontrol.__file__).parent
    names = {p.stem for p in package.rglob("*.py")} | {p.name for p in package.rglob("*") if p.is_dir()}
    assert not names & set(sys.stdlib_module_names), sorted(names & set(sys.stdlib_module_names))
