"""The package's import graph points down: every arrow, every file, every function-local import.

Reads every `import` / `from ... import` in src/compliant with `ast` (module level
and inside functions) and every `import_module` / `__import__` call (a literal
name, or one listed in `DYNAMIC`), resolves relative imports to modules and maps
each module to its room (`compliant._layers.LAYERS`, the order docs/architecture.md shows).
Fails on an import of a later room, on a cycle between files, and on a
function-local import that is not a marked optional or heavy dependency.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

from compliant import _layers

SRC = Path(__file__).resolve().parents[1] / "src" / "compliant"
DOC = Path(__file__).resolve().parents[1] / "docs" / "architecture.md"
MARK = re.compile(r"#\s*noqa:\s*PLC0415\s*\((?P<why>[^)]+)\)")
# In-package function-local imports allowed, with the reason each must state on its line.
LAZY_IN_PACKAGE = {
    # numpy may load only after main() set OPENBLAS_NUM_THREADS (a threaded BLAS stalls the cycle)
    ("compliant.app.cli", "compliant.app.commands"),
    # matplotlib, only when a run's figures are drawn
    ("compliant.tasks.runner", "compliant.analysis.figures"),
    ("compliant.tasks.runner", "compliant.analysis.report"),  # the thesis's values on the figures (imports them)
}
# Calls of `importlib.import_module` / `__import__` whose module name is not a string literal, by module:
# the module-level dict whose string values are the names it imports (relative to its package), or None
# when every name is outside the package (third-party). A literal name is an edge like any import.
DYNAMIC = {
    "compliant.drivers": "_NAMES",  # lazy driver classes: pymodbus loads only with the WAGO reader
    "compliant.bench.timing": None,  # the versions of numpy, scipy, pinocchio, mujoco, pyarrow in a report
}
DYNAMIC_CALLS = ("import_module", "__import__")


def package_modules(root: Path = SRC) -> dict[str, Path]:
    out = {}
    for p in sorted(root.rglob("*.py")):
        parts = list(p.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = p
    return out


def _longest(name: str, mods) -> str | None:
    parts = name.split(".")
    for i in range(len(parts), 0, -1):
        if ".".join(parts[:i]) in mods:
            return ".".join(parts[:i])
    return None


def _targets(node, module: str, is_pkg: bool, mods) -> list[str]:
    if isinstance(node, ast.Import):
        return [_longest(a.name, mods) or a.name for a in node.names]
    if node.level:
        pkg = module.split(".") if is_pkg else module.split(".")[:-1]
        pkg = pkg[: len(pkg) - (node.level - 1)]
        base = ".".join(pkg + ([node.module] if node.module else []))
    else:
        base = node.module
    out = []
    for a in node.names:
        sub = f"{base}.{a.name}"
        out.append(sub if sub in mods else (_longest(base, mods) or base))
    return out


def _resolve(target: str, module: str, is_pkg: bool, mods) -> str:
    """A module name as `import_module(target, __package__)` reads it, mapped to a module of the package."""
    if target.startswith("."):
        level = len(target) - len(target.lstrip("."))
        pkg = module.split(".") if is_pkg else module.split(".")[:-1]
        pkg = pkg[: len(pkg) - (level - 1)]
        target = ".".join(pkg + ([target.lstrip(".")] if target.lstrip(".") else []))
    return _longest(target, mods) or target


def _dynamic(call, module: str, is_pkg: bool, mods, tree) -> list[str] | None:
    """The modules an `import_module(...)` / `__import__(...)` call imports; None if not such a call."""
    f = call.func
    fname = f.id if isinstance(f, ast.Name) else f.attr if isinstance(f, ast.Attribute) else None
    if fname not in DYNAMIC_CALLS or not call.args:
        return None
    arg = call.args[0]
    if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
        return [_resolve(arg.value, module, is_pkg, mods)]
    if module not in DYNAMIC:
        return ["<a name computed at run time>"]
    if DYNAMIC[module] is None:
        return []
    for st in tree.body:  # the module-level dict whose values name the imported modules
        if (isinstance(st, ast.Assign) and isinstance(st.value, ast.Dict)
                and any(isinstance(t, ast.Name) and t.id == DYNAMIC[module] for t in st.targets)):
            return [_resolve(v.value, module, is_pkg, mods) for v in st.value.values]
    return ["<a name computed at run time>"]


def _visit(node, local, name, is_pkg, lines, mods, res, tree=None):
    tree = node if tree is None else tree
    for ch in ast.iter_child_nodes(node):
        loc = local or isinstance(ch, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
        if isinstance(ch, (ast.Import, ast.ImportFrom)):
            for t in _targets(ch, name, is_pkg, mods):
                res.append((name, t, loc, ch.lineno, lines[ch.lineno - 1]))
        elif isinstance(ch, ast.Call) and (ts := _dynamic(ch, name, is_pkg, mods, tree)) is not None:
            for t in ts:  # a lazy import by name: checked for direction and cycles, held by DYNAMIC
                res.append((name, t, False, ch.lineno, lines[ch.lineno - 1]))
        _visit(ch, loc, name, is_pkg, lines, mods, res, tree)


def imports(root: Path = SRC):
    """(importer, imported, local, line number, source line) for every import in the package."""
    mods = package_modules(root)
    mods_ext = dict(mods, **{"compliant._native": None, "compliant._plant": None})
    res = []
    for name, path in mods.items():
        text = path.read_text()
        _visit(ast.parse(text), False, name, path.name == "__init__.py", text.splitlines(), mods_ext, res)
    return res


def room_of(module: str) -> tuple[int, str] | None:
    best = None
    for i, (room, prefixes) in enumerate(_layers.LAYERS):
        for p in prefixes:
            # the top package's name is its __init__ only: a module no room names has no room
            if module == p or (p != "compliant" and module.startswith(p + ".")):
                if best is None or len(p) > best[0]:
                    best = (len(p), i, room)
    return None if best is None else best[1:]


def upward(edges):
    out = []
    for a, b, _loc, ln, _line in edges:
        if not b.startswith("compliant"):
            continue
        ra, rb = room_of(a), room_of(b)
        if ra is not None and rb is not None and rb[0] > ra[0]:
            out.append(f"{a}:{ln} ({ra[1]}) imports {b} ({rb[1]})")
    return out


def cycles(edges):
    """Strongly connected components of more than one file (Tarjan), and self-imports."""
    graph: dict[str, set[str]] = {}
    for a, b, *_ in edges:
        if b.startswith("compliant") and a != b:
            graph.setdefault(a, set()).add(b)
            graph.setdefault(b, set())
    index, low, stack, on, comps, counter = {}, {}, [], set(), [], [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                strong(w)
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
                comps.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return comps


def bad_local_imports(edges):
    out = []
    for a, b, loc, ln, line in edges:
        if not loc:
            continue
        why = MARK.search(line)
        if b.startswith("compliant"):
            ok = (a, b) in LAZY_IN_PACKAGE and why
        else:
            ok = b.split(".")[0] in _layers.LAZY_OK and why
        if not ok:
            out.append(f"{a}:{ln} imports {b} inside a function: {line.strip()}")
    return out


EDGES = imports()


def test_every_module_has_a_room():
    assert [m for m in package_modules() if room_of(m) is None] == []


def test_every_import_by_name_is_known():
    assert [f"{a}:{ln}: {line.strip()}" for a, b, _l, ln, line in EDGES if b.startswith("<")] == []


def test_no_import_points_up():
    assert upward(EDGES) == []


def test_no_cycle_between_files():
    assert cycles(EDGES) == []


def test_function_local_imports_are_marked_optional_or_heavy():
    assert bad_local_imports(EDGES) == []


def test_nothing_inside_imports_an_alias_module():
    top = len(_layers.LAYERS) - 1
    assert _layers.LAYERS[top][0] == "aliases"
    bad = [f"{a}:{ln} imports alias {b}" for a, b, _l, ln, _s in EDGES
           if b.startswith("compliant") and room_of(b)[0] == top and room_of(a)[0] != top]
    assert bad == []


def test_architecture_doc_shows_the_same_layer_order():
    text = DOC.read_text()
    m = re.search(r"<!-- layers -->\n(.*?)<!-- /layers -->", text, re.S)
    assert m, "docs/architecture.md lacks the layer list between <!-- layers --> markers"
    rooms = re.findall(r"^\d+\. `([a-z_]+)`", m.group(1), re.M)
    assert rooms == [room for room, _ in _layers.LAYERS]


def test_the_import_aliases_are_the_moved_modules():
    import importlib

    import compliant.model as model
    from compliant.model import kinematics, robot

    assert importlib.import_module("compliant.robots").rx160 is model.rx160
    assert importlib.import_module("compliant.robots.model") is robot
    assert importlib.import_module("compliant.robots.ik") is model.ik
    from compliant.robots.rx160 import dh_table  # a submodule whose name its package re-binds to a function

    assert dh_table is importlib.import_module("compliant.model.rx160").dh_table
    assert importlib.import_module("compliant.dynamics").rne is model.rne
    assert importlib.import_module("compliant.dynamics.friction") is model.friction
    assert importlib.import_module("compliant.kinematics") is kinematics
    from compliant.plant import faults, interfaces

    assert importlib.import_module("compliant.runtime.faults") is faults
    assert importlib.import_module("compliant.runtime.interfaces") is interfaces
    from compliant.app.cli import main
    from compliant.cli import main as alias_main

    assert alias_main is main
    from compliant.plant import Reading
    from compliant.plant.faulty import PlantReading
    from compliant.sim import Reading as SimReading

    assert PlantReading is Reading and SimReading is Reading


@pytest.mark.parametrize("src, expect", [
    ("from ..tasks import setup\n", "up"),
    ("def f():\n    import json\n", "local"),
    ("from importlib import import_module\nS = import_module('..tasks.setup', __package__)\n", "up"),
    ("import importlib\n\n\ndef f(name):\n    return importlib.import_module(name)\n", "by name"),
])
def test_the_checks_catch_what_they_should(tmp_path, src, expect):
    pkg = tmp_path / "compliant"
    (pkg / "spatial").mkdir(parents=True)
    (pkg / "tasks").mkdir()
    for f in ("__init__.py", "spatial/__init__.py", "tasks/__init__.py", "tasks/setup.py"):
        (pkg / f).write_text("")
    (pkg / "spatial" / "x.py").write_text(src)
    (pkg / "tasks" / "setup.py").write_text("from ..spatial import x\n")
    edges = imports(pkg)
    if expect == "up":
        assert upward(edges) and cycles(edges)
    elif expect == "by name":
        assert [b for _a, b, *_ in edges if b.startswith("<")]
    else:
        assert bad_local_imports(edges) and not upward(edges)


def test_a_module_no_room_names_has_none():
    assert room_of("compliant") is not None and room_of("compliant.config") is not None
    assert room_of("compliant.newroom") is None and room_of("compliant.newroom.x") is None
