"""No import cycles in dpctl: between modules, and between packages (rooms).

The imports are read with `ast` from the package's files, never by importing them, in two
graphs: module level (what runs on import; `if TYPE_CHECKING:` blocks left out, they never run)
and function level (deferred imports inside a def). A cycle at module level, between two modules
or between two packages, fails. Function-level imports are the sanctioned way to let a room call
a later one on demand (e.g. `dpctl.scenario.schema` asking the sweep room for its schema); they
are checked separately: they must not close a cycle between modules of the same package.
A root module (dpctl/x.py) counts as a room of its own.
"""

from __future__ import annotations

import ast
import functools
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "dpctl"


def module_name(path: Path) -> str:
    rel = path.relative_to(PACKAGE.parent).with_suffix("")
    parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted(PACKAGE.rglob("*.py"))}


def _is_type_checking(node: ast.If) -> bool:
    t = node.test
    return (isinstance(t, ast.Name) and t.id == "TYPE_CHECKING") or (
        isinstance(t, ast.Attribute) and t.attr == "TYPE_CHECKING")


def _targets(node: ast.Import | ast.ImportFrom, here: str) -> Iterator[str]:
    """The dpctl modules an import statement loads."""
    if isinstance(node, ast.Import):
        for a in node.names:
            yield a.name
        return
    if node.level:  # relative: from .x import y
        base = here.split(".")
        is_pkg = MODULES[here].name == "__init__.py"
        base = base[: len(base) - node.level + (1 if is_pkg else 0)]
        mod = ".".join([*base, node.module] if node.module else base)
    else:
        mod = node.module or ""
    yield mod
    for a in node.names:  # from dpctl import criteria: the submodule
        if f"{mod}.{a.name}" in MODULES:
            yield f"{mod}.{a.name}"


def imports(name: str) -> tuple[set[str], set[str]]:
    """(module-level, function-level) dpctl modules imported by module `name` (its own
    packages left out: Python has loaded them before it runs `name`)."""
    own = _ancestors(name)
    tree = ast.parse(MODULES[name].read_text(encoding="utf-8"))
    top: set[str] = set()
    deferred: set[str] = set()

    def walk(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and _is_type_checking(child):
                for sub in child.orelse:  # the TYPE_CHECKING branch never runs
                    walk(ast.Module(body=[sub], type_ignores=[]), in_function)
            elif isinstance(child, ast.Import | ast.ImportFrom):
                dest = deferred if in_function else top
                dest.update(t for t in _targets(child, name)
                            if t in MODULES and t != name and t not in own)
            else:
                walk(child, in_function or isinstance(
                    child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda))

    walk(tree, False)
    return top, deferred


def _ancestors(name: str) -> set[str]:
    """dpctl.log.writer -> {dpctl, dpctl.log}."""
    return {".".join(name.split(".")[:i]) for i in range(1, name.count(".") + 1)}


def with_packages(name: str, targets: set[str]) -> set[str]:
    """The targets and the packages Python runs first to import them (`dpctl.log` for
    `dpctl.log.writer`), but not the importer's own packages: those are loading already."""
    own = _ancestors(name)
    out = set()
    for t in targets:
        parts = t.split(".")
        out.update(p for p in (".".join(parts[:i]) for i in range(1, len(parts) + 1))
                   if p in MODULES and p != name and p not in own)
    return out


def graphs(explicit: bool = False) -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """Module-level and function-level import graphs (with the packages each import runs,
    unless `explicit`)."""
    top: dict[str, set[str]] = {}
    deferred: dict[str, set[str]] = {}
    for name in MODULES:
        t, d = imports(name)
        top[name], deferred[name] = (t, d) if explicit else (
            with_packages(name, t), with_packages(name, d))
    return top, deferred


def room(name: str) -> str:
    """dpctl.sweep.models -> dpctl.sweep; a root module dpctl.verdict is its own room."""
    parts = name.split(".")
    if len(parts) >= 3:
        return ".".join(parts[:2])
    return name


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one node (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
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

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def room_graph(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    rooms: dict[str, set[str]] = {}
    for a, bs in graph.items():
        ra = room(a)
        rooms.setdefault(ra, set()).update(room(b) for b in bs if room(b) != ra)
    return rooms


# -- the walker itself ----------------------------------------------------------------------------

def test_the_walker_sees_every_kind_of_import(tmp_path, monkeypatch) -> None:
    pkg = tmp_path / "dpctl"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "a.py").write_text(
        "from typing import TYPE_CHECKING\nimport dpctl.b\nfrom dpctl import c\n"
        "if TYPE_CHECKING:\n    from dpctl.sub import d\n"
        "try:\n    from dpctl.sub.e import x\nexcept ImportError:\n    pass\n"
        "def f():\n    from dpctl import b\n    import dpctl.sub.d\n")
    for m in ("b", "c"):
        (pkg / f"{m}.py").write_text("from . import a\n" if m == "b" else "")
    (pkg / "sub" / "d.py").write_text("")
    (pkg / "sub" / "e.py").write_text("from ..a import f\n")
    here = sys.modules[__name__]
    monkeypatch.setattr(here, "PACKAGE", pkg)
    monkeypatch.setattr(here, "MODULES", {module_name(p): p for p in sorted(pkg.rglob("*.py"))})
    top, deferred = imports("dpctl.a")
    assert top == {"dpctl.b", "dpctl.c", "dpctl.sub.e"}  # not dpctl: loaded before dpctl.a
    assert deferred == {"dpctl.b", "dpctl.sub.d"}
    assert imports("dpctl.sub.e")[0] == {"dpctl.a"}
    assert with_packages("dpctl.sub.e", {"dpctl.a", "dpctl.sub.d"}) == {"dpctl.a", "dpctl.sub.d"}
    assert with_packages("dpctl.a", {"dpctl.sub.d"}) == {"dpctl.sub", "dpctl.sub.d"}
    g, deferred_g = graphs()
    assert cycles(g) == [["dpctl.a", "dpctl.b", "dpctl.sub.e"]]  # a <-> b, a -> sub.e -> a
    assert cycles(room_graph(g)) == [["dpctl.a", "dpctl.b", "dpctl.sub"]]
    assert deferred_g["dpctl.b"] == set()
    assert deferred_g["dpctl.a"] == {"dpctl.b", "dpctl.sub", "dpctl.sub.d"}


# -- dpctl --------------------------------------------------------------------------------------

@functools.cache
def dpctl_graphs(explicit: bool) -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    return graphs(explicit)


def test_no_module_level_cycle_between_modules() -> None:
    top, _ = dpctl_graphs(False)
    assert len(top) > 40
    assert cycles(top) == []


def test_no_module_level_cycle_between_rooms() -> None:
    top, _ = dpctl_graphs(False)
    assert cycles(room_graph(top)) == []


#: deferred imports that still close a cycle, each with why it is left and how it goes away
#: (the test fails on any other, and on these once they are gone: then drop the entry)
KNOWN_INSIDE_ROOM: dict[tuple[str, str], str] = {}
KNOWN_BACK_EDGES: dict[tuple[str, str], str] = {}


def _reaches(graph: dict[str, set[str]], a: str, b: str) -> bool:
    seen, todo = set(), [a]
    while todo:
        x = todo.pop()
        if x == b:
            return True
        if x not in seen:
            seen.add(x)
            todo.extend(graph.get(x, ()))
    return False


def test_deferred_imports_close_no_cycle_inside_a_room() -> None:
    top, deferred = dpctl_graphs(False)
    both = {k: top[k] | deferred[k] for k in top}
    inside = {tuple(c) for c in cycles(both) if len({room(m) for m in c}) == 1}
    assert inside == set(KNOWN_INSIDE_ROOM)


def test_deferred_imports_between_rooms_point_forward() -> None:
    """A deferred import into a room that, at module level, already depends on the importing
    room would tie the two rooms together."""
    top, deferred = dpctl_graphs(True)
    rooms = room_graph(top)
    back = {(a, b) for a, bs in deferred.items() for b in bs
            if room(a) != room(b) and _reaches(rooms, room(b), room(a))}
    assert back == set(KNOWN_BACK_EDGES)


@pytest.mark.parametrize("module", ["dpctl.log.writer", "dpctl.log.reader",
                                    "dpctl.report.recompute", "dpctl.scenario.loader",
                                    "dpctl.criteria", "dpctl.modes", "dpctl.verdict"])
def test_reading_and_judging_never_load_the_kernel(module: str) -> None:
    """The kernel (numba) is loaded only by what simulates: these rooms reach it only through
    deferred imports."""
    top, _ = dpctl_graphs(False)
    seen, todo = set(), [module]
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        todo.extend(top[m])
    assert "dpctl.core.kernel" not in seen, sorted(seen)


#: the modules that may read the kernel's slot numbers: the core itself, the bridge into it
#: (pack), the modules that turn its arrays into named results (simulate, trajectory, the
#: metric registry, a log read back as kernel rows: log.data), and the name tables derived
#: from its row layouts (log.schemas: the log's message fields; units)
LAYOUT_READERS = {"dpctl.pack", "dpctl.simulate", "dpctl.trajectory", "dpctl.log.schemas",
                  "dpctl.units", "dpctl.metrics", "dpctl.log.data"}


def test_only_the_core_and_the_named_results_read_the_layout() -> None:
    top, deferred = graphs(explicit=True)
    readers = {m for m in MODULES if "dpctl.core.layout" in top[m] | deferred[m]
               and not m.startswith("dpctl.core")}
    assert readers == LAYOUT_READERS
