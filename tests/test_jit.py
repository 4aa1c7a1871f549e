"""The kernels' numba options (rehearsal.jit): helpers without Python wrappers are only
called from compiled code, and a quick-sim rehearsal compiles each kernel once (one
type specialisation: a second one is a whole compile more on the first run)."""
from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCES = [*(ROOT / "rehearsal").rglob("*.py"), *(ROOT / "fsw_stubs").rglob("*.py"), *(ROOT / "tests").rglob("*.py"),
           *(ROOT / "scripts").rglob("*.py")]


def _decorators(fn) -> list[str]:
    return [ast.unparse(d) for d in fn.decorator_list]


def _jitted(fn) -> bool:
    return any("njit" in d for d in _decorators(fn))


def test_inner_helpers_are_only_called_from_compiled_code():
    """A helper compiled with INNER has no CPython wrapper: a call from Python crashes the
    interpreter (numba calls its missing entry point). Outside
    jitted function bodies no file names one, in the package, tests or scripts: neither as a
    name it defines or imports, nor as an attribute of a module it imports."""
    inner, trees = set(), {}
    for f in SOURCES:
        trees[f] = tree = ast.parse(f.read_text(), str(f))
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef) and any("INNER" in d for d in _decorators(node)):
                inner.add(node.name)
    assert {"_settle_one", "_sdf", "_branches", "_chain", "_disk_sums"} <= inner  # the check sees them
    outside = []
    for f, tree in trees.items():
        compiled = {id(n) for fn in ast.walk(tree) if isinstance(fn, ast.FunctionDef) and _jitted(fn)
                    for n in ast.walk(fn)}
        imported = {a.asname or a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))
                    for a in n.names}
        functions = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)]
        here = {n.name for n in functions if any("INNER" in d for d in _decorators(n))}
        imported -= {n.name for n in functions} - here  # a function of the file's own of that name
        shadowed = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store)}
        shadowed |= {a.arg for n in ast.walk(tree) if isinstance(n, ast.arguments) for a in n.args + n.kwonlyargs}
        for node in ast.walk(tree):
            if id(node) in compiled:
                continue
            if isinstance(node, ast.Name) and node.id in inner and node.id in (imported | here) - shadowed:
                outside.append(f"{f.relative_to(ROOT)}:{node.lineno} {node.id}")
            if (isinstance(node, ast.Attribute) and node.attr in inner and isinstance(node.value, ast.Name)
                    and node.value.id in imported):
                outside.append(f"{f.relative_to(ROOT)}:{node.lineno} {node.value.id}.{node.attr}")
    assert not outside, outside


_PROBE = """
import json, sys
import numpy as np
from numba.core.registry import CPUDispatcher
from rehearsal import rehearse
from rehearsal.examples import demo_paths
from rehearsal.kinematics.settle import settle, settle_path
from rehearsal.model.terrain import Terrain

seq, terrain = demo_paths()
rehearse(seq, terrain, mode="quick", progress=False)
t = Terrain.load(terrain)
r = settle(t, 2.0, 1.0, 0.3)
settle(t, 2.02, 1.0, 0.3, initial=r, steer=[0.1, 0.1, -0.1, -0.1])
xs, ys, hs = np.linspace(1.0, 1.5, 5), np.full(5, 1.0), np.full(5, 0.3)
settle_path(t, xs, ys, hs)  # steer None: broadcast to (5, 4)
settle_path(t, xs, ys, hs, steer=np.zeros(4))
settle_path(t, xs, ys, hs, steer=np.zeros((5, 4)), initial=r)
many = {}
for name, mod in list(sys.modules.items()):
    if name.startswith(("rehearsal", "fsw_stubs")):
        for obj in vars(mod).values():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == name and len(obj.signatures) > 1:
                many[f"{name}.{obj.py_func.__qualname__}"] = [str(s) for s in obj.signatures]
print(json.dumps(many))
"""

#: Kernels allowed more than one specialisation, and why.
SEVERAL: set[str] = set()


def test_a_quick_rehearsal_compiles_each_kernel_once():
    """In a fresh interpreter (the compiled kernels come from numba's cache or compile), the
    bundled example and the settle API with each steering form (none, (4,), (n, 4)) leave
    every kernel with one type specialisation: the callers pass the same dtypes, layouts
    and read-only flags everywhere."""
    p = subprocess.run([sys.executable, "-c", _PROBE], capture_output=True, text=True, timeout=900, cwd=ROOT,
                       check=False)
    assert p.returncode == 0, p.stderr[-3000:]
    many = json.loads(p.stdout.strip().splitlines()[-1])
    assert set(many) <= SEVERAL, {k: v for k, v in many.items() if k not in SEVERAL}
