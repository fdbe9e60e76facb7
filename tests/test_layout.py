"""The package layout: imports run downward through the layers and no module imports itself back in a cycle
(function-level imports included, since they are cycles all the same once both functions run)."""

from __future__ import annotations

import ast
from pathlib import Path

import visuomotor

ROOT = Path(visuomotor.__file__).parent

#: the layers, lowest first; a module may import its own package and lower layers only
LAYERS: dict[str, int] = {
    "_jit": -1, "io": 0, "stats": 0, "spatial": 0, "jobs": 0, "doctor": 0, "reporting": 1,
    "camera": 1, "features": 1, "robots": 1,
    "servo": 2, "kinematics": 2, "vision": 2,
    "sim": 3, "learn": 3, "contact": 3,
    "envs": 4, "disassembly": 4,
    "rl": 5, "teleop": 5, "perception": 5,
    "planning": 6,
    "console": 7,
    "bench": 8,
    "cli": 9,
}


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports() -> dict[str, set[str]]:
    modules = {_module_name(p): p for p in ROOT.rglob("*.py")}
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for mod, path in modules.items():
        package = mod if path.name == "__init__.py" else mod.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                names = [target] + [f"{target}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            graph[mod] |= {n for n in names if n in modules and n != mod}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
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
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycles():
    assert _cycles(_imports()) == []


def test_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_imports_run_down_the_layers():
    def layer_of(mod: str) -> str | None:
        parts = mod.split(".")
        return parts[1] if len(parts) > 1 else None  # the top-level package (version, registration) is exempt

    upward = []
    for mod, targets in _imports().items():
        src = layer_of(mod)
        if src is None:
            continue
        assert src in LAYERS, f"{src}: a new package needs a layer in tests/test_layout.py"
        for t in targets:
            dst = layer_of(t)
            if dst is not None and dst != src and LAYERS[dst] >= LAYERS[src]:
                upward.append(f"{mod} -> {t}")
    assert upward == []
