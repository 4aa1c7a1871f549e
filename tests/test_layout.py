"""The package's layers (DESIGN.md, "Layout"): every import, module-level or inside
a function, points down or sideways, never up, and no import cycle exists.

Layers, lowest first (a module may import its own layer and those below):

0. vocabulary: errors, alerts, state, sequence (the types every layer speaks)
1. model: frames, constants, terrain, the MJCF rover, the MuJoCo scene
2. kinematics: settling, mobility, IDD, arm moves, pointing, clearance; examples
3. fsw_stubs: the flight-software stand-ins (they use kinematics, as the rover's
   flight software shares its kinematics with the ground tools)
4. quick, deep, slip tables: the simulators
5. outputs: report, telemetry, plots, video
6. rehearse: the engine that composes quick/deep and writes outputs; slip study
7. batch
8. cli, the package's ``__init__`` and ``__main__``
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("rehearsal", "fsw_stubs")

#: Longest matching prefix decides a module's layer.
LAYERS = {
    "rehearsal.errors": 0,
    "rehearsal.gl": 0,
    "rehearsal.jit": 0,
    "rehearsal.second_core": 0,
    "rehearsal.alerts": 0,
    "rehearsal.state": 0,
    "rehearsal.sequence": 0,
    "rehearsal.model": 1,
    "rehearsal.kinematics": 2,
    "rehearsal.examples": 2,
    "fsw_stubs": 3,
    "rehearsal.quick": 4,
    "rehearsal.deep": 4,
    "rehearsal.slip": 4,
    "rehearsal.outputs": 5,
    "rehearsal.precompile": 5,
    "rehearsal.rehearse": 6,
    "rehearsal.slip.study": 6,
    "rehearsal.batch": 7,
    "rehearsal.cli": 8,
    "rehearsal.__main__": 8,
}
#: The package's ``__init__`` re-exports the public API from every layer.
TOP = 8


def layer(module: str) -> int:
    """The module's layer; a module no entry of LAYERS covers is a KeyError."""
    if module == "rehearsal":
        return TOP
    covering = [p for p in LAYERS if module == p or module.startswith(p + ".")]
    if not covering:
        raise KeyError(f"{module} has no layer in tests/test_layout.py LAYERS")
    return LAYERS[max(covering, key=len)]


def modules() -> dict[str, Path]:
    found = {}
    for pkg in PACKAGES:
        for f in (ROOT / pkg).rglob("*.py"):
            parts = list(f.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join(parts)] = f
    return found


def imports(name: str, path: Path, known: set[str]) -> set[str]:
    """Project modules that ``name`` imports anywhere in its body (function-level too)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            candidates = {target} | {f"{target}.{a.name}" for a in node.names}
        elif isinstance(node, ast.Import):
            candidates = {a.name for a in node.names}
        else:
            continue
        out |= {c for c in candidates if c in known and c != name}
    # a package's own submodules and its parents are not dependencies of the package
    return {d for d in out if not name.startswith(d + ".")}


def graph() -> dict[str, set[str]]:
    mods = modules()
    return {m: imports(m, f, set(mods)) for m, f in mods.items()}


def upward_imports(g: dict[str, set[str]]) -> list[str]:
    return [f"{m} (layer {layer(m)}) imports {d} (layer {layer(d)})"
            for m, deps in sorted(g.items()) for d in sorted(deps) if layer(d) > layer(m)]


def cycles(g: dict[str, set[str]]) -> list[str]:
    state: dict[str, int] = {}
    found = []

    def visit(u, path):
        state[u] = 1
        for v in sorted(g.get(u, ())):
            if state.get(v) == 1:
                found.append(" -> ".join(path[path.index(v):] + [v]))
            elif v not in state:
                visit(v, path + [v])
        state[u] = 2

    for m in sorted(g):
        if m not in state:
            visit(m, [m])
    return found


def test_every_module_has_a_layer():
    """A new subpackage gets its place in the layers on purpose, not by default."""
    assert "rehearsal.kinematics.settle" in modules()
    for m in modules():
        layer(m)
    with pytest.raises(KeyError, match="rehearsal.somewhere_new"):
        layer("rehearsal.somewhere_new")


def test_no_upward_import():
    assert not (bad := upward_imports(graph())), "\n".join(bad)


def test_no_import_cycle():
    assert not (bad := cycles(graph())), "\n".join(bad)


def test_the_checks_find_what_they_look_for():
    """The checkers themselves: a planted cycle and a planted upward import are found,
    their harmless twins are not."""
    assert cycles({"a": {"b"}, "b": {"a"}}) == ["a -> b -> a"]
    assert cycles({"a": {"b"}, "b": set()}) == []
    assert upward_imports({"rehearsal.model.terrain": {"rehearsal.quick.engine"}})
    assert not upward_imports({"rehearsal.quick.engine": {"rehearsal.model.terrain"}})
