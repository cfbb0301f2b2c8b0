"""The host's layers (docs/architecture.md, "Host layers"): every import of every ``feedrig``
module, read from its source (AST, imports inside functions included), must run one way.

Fails on an import cycle among feedrig modules, a module over 800 lines, or a private name
(leading underscore) imported from another feedrig module. Reads the sources only: nothing
is imported or run."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

pytestmark = pytest.mark.unit

PKG = Path(__file__).resolve().parents[2] / "host" / "feedrig"
MAX_LINES = 800
#: the pybind11 module of the linked rig (host/native): the package's own binding, not a module here
NATIVE = "feedrig._native"


def _modules() -> dict[str, Path]:
    """``feedrig.x.y`` -> its source file (a package is its ``__init__.py``)."""
    out: dict[str, Path] = {}
    for p in sorted(PKG.rglob("*.py")):
        parts = list(p.relative_to(PKG.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = p
    return out


MODULES = _modules()


def _resolve(mod: str, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = mod.split(".")
    if not MODULES[mod].name == "__init__.py":
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(mod: str) -> list[tuple[str, str | None, int]]:
    """(imported feedrig module, name taken from it or None, line) for every import in ``mod``."""
    tree = ast.parse(MODULES[mod].read_text(), filename=str(MODULES[mod]))
    out: list[tuple[str, str | None, int]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name == "feedrig" or a.name.startswith("feedrig."):
                    out.append((a.name, None, node.lineno))
        elif isinstance(node, ast.ImportFrom):
            src = _resolve(mod, node)
            if src != "feedrig" and not src.startswith("feedrig."):
                continue
            for a in node.names:
                sub = f"{src}.{a.name}"
                if sub == NATIVE:  # the compiled binding: no Python source, no imports of its own
                    continue
                if sub in MODULES:  # `from feedrig import metrics`: the module itself
                    out.append((sub, None, node.lineno))
                else:
                    out.append((src, a.name, node.lineno))
    return out


def _graph() -> dict[str, set[str]]:
    g: dict[str, set[str]] = {m: set() for m in MODULES}
    for m in MODULES:
        for target, _, _ in _imports(m):
            if target in MODULES and target != m:
                g[m].add(target)
    return g


def _cycles(g: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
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
        for w in sorted(g[v]):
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

    for v in sorted(g):
        if v not in index:
            visit(v)
    return out


def test_the_walk_sees_the_package() -> None:
    # the checks below are only as good as the walk: it finds the modules and their imports
    assert {"feedrig", "feedrig.rig", "feedrig.metrics", "feedrig.cli"} <= set(MODULES)
    assert len(MODULES) > 40
    g = _graph()
    assert "feedrig.metrics" in g["feedrig.optim.evaluator"]  # a relative import (`from ..metrics`)
    assert sum(len(v) for v in g.values()) > 100


def test_no_import_cycle() -> None:
    cycles = _cycles(_graph())
    assert not cycles, "import cycles among feedrig modules: " + "; ".join(" <-> ".join(c) for c in cycles)


def test_no_module_over_800_lines() -> None:
    long = {m: n for m, p in MODULES.items() if (n := len(p.read_text().splitlines())) > MAX_LINES}
    assert not long, f"modules over {MAX_LINES} lines: {long}"


def test_no_private_name_imported_across_modules() -> None:
    bad = []
    for m in MODULES:
        for target, name, line in _imports(m):
            if name is not None and name.startswith("_") and not name.startswith("__") and target != m:
                bad.append(f"{MODULES[m].relative_to(PKG.parent)}:{line}: {name} from {target}")
    assert not bad, "private names imported across modules:\n" + "\n".join(bad)


def test_a_cycle_is_found() -> None:
    # the cycle finder itself, on a graph with one cycle and a tail
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_matplotlib_only_when_a_figure_is_drawn() -> None:
    # importing a feedrig module loads no matplotlib and switches no backend: its imports sit
    # in the functions that draw (the CLI starts without it; a notebook keeps its backend)
    bad = []
    for m, p in MODULES.items():
        tree = ast.parse(p.read_text())
        top = [n for n in tree.body if not isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef))]
        for stmt in top:
            for node in ast.walk(stmt):
                names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                         [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
                if any(n == "matplotlib" or n.startswith("matplotlib.") for n in names):
                    bad.append(f"{p.relative_to(PKG.parent)}:{node.lineno}")
    assert not bad, "matplotlib imported at module level: " + ", ".join(bad)
