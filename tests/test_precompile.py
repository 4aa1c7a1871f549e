"""The first run's compile helper (rehearsal.precompile): it compiles the kernels a run needs
into numba's cache with the signatures the run uses, a later process loads them without
compiling, a helper killed midway leaves a cache every process can use, and the cache lock
serialises the saves."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from rehearsal import precompile, second_core

ROOT = Path(__file__).resolve().parents[1]
#: Two cheap kernels of KERNELS: the helper's mechanism is the same for all of them.
CHEAP = [("rehearsal.kinematics.idd", "_limits_ok"), ("rehearsal.model.terrain.kernels", "bilinear_many")]

needs_fork = pytest.mark.skipif(not hasattr(os, "fork"), reason="the helper is forked")


def _python(code: str, cache: Path | None = None, **env) -> str:
    e = dict(os.environ, **env)
    if cache is not None:
        e["NUMBA_CACHE_DIR"] = str(cache)
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900, cwd=ROOT,
                       env=e, check=False)
    assert p.returncode == 0, p.stderr[-3000:]
    return p.stdout.strip().splitlines()[-1]


_RUN_SIGNATURES = """
import json
from rehearsal import precompile, rehearse
from rehearsal.examples import demo_paths

seq, terrain = demo_paths()
rehearse(seq, terrain, mode="quick", progress=False)
sigs = precompile.signatures()
print(json.dumps({f"{m}.{n}": [[str(t) for t in s] for s in precompile._dispatcher(m, n).signatures]
                  + [[str(t) for t in sigs[(m, n)]]] for m, n in precompile.KERNELS}))
"""


#: The pieces of the settle kernel's tree among KERNELS: compiled code calls them, so a
#: process whose settle kernel comes from the cache never types them (no signatures).
SETTLE_PIECES = [k for k in precompile.KERNELS if k[0] == "rehearsal.kinematics.settle"]


def test_the_helpers_signatures_are_the_ones_a_run_calls():
    """After the bundled example's quick-sim run (no helper), every kernel of KERNELS holds
    one specialisation, the one the helper compiles: a helper compiling another would fill
    the cache with code the run never loads."""
    got = json.loads(_python(_RUN_SIGNATURES, **{precompile.SERIAL_ENV: "1"}))
    assert set(got) == {f"{m}.{n}" for m, n in precompile.KERNELS}
    for name, (*run, helper) in got.items():
        if tuple(name.rsplit(".", 1)) not in SETTLE_PIECES:
            assert run == [helper], name


_SETTLE_SIGNATURES = """
import json
from rehearsal import precompile
from rehearsal.examples import demo_paths
from rehearsal.kinematics.settle import settle
from rehearsal.model.terrain import Terrain

settle(Terrain.load(demo_paths()[1]), 0.0, 0.0, 0.3)
sigs = precompile.signatures()
print(json.dumps({f"{m}.{n}": [[str(t) for t in s] for s in precompile._dispatcher(m, n).signatures]
                  + [[str(t) for t in sigs[(m, n)]]] for m, n in json.loads('%s')}))
"""


def test_the_settle_pieces_signatures_are_the_ones_the_settle_kernel_calls(tmp_path):
    """The settle kernel compiled in a fresh process (an empty cache: its tree is typed)
    calls each settle piece of KERNELS with the one specialisation the helper compiles."""
    assert SETTLE_PIECES
    got = json.loads(_python(_SETTLE_SIGNATURES % json.dumps(SETTLE_PIECES), cache=tmp_path / "numba",
                             **{precompile.SERIAL_ENV: "1"}))
    assert len(got) == len(SETTLE_PIECES)
    for name, (*run, helper) in got.items():
        assert run == [helper], name


_FILL = """
import json, sys
from rehearsal import precompile
kernels = [tuple(k) for k in json.loads(sys.argv[1])]
assert precompile.missing(kernels) == kernels  # an empty cache
h = precompile.Helper(kernels)
h.wait(600)
print(json.dumps([os.WEXITSTATUS(h.status), precompile.missing(kernels)]))
""".replace("import json, sys", "import json, os, sys")

_LOAD = """
import json, sys
import numpy as np
from rehearsal import precompile
kernels = [tuple(k) for k in json.loads(sys.argv[1])]
sigs = precompile.signatures()
stats = {}
for k in kernels:
    d = precompile._dispatcher(*k)
    d.compile(sigs[k])
    stats[".".join(k)] = [sum(d.stats.cache_hits.values()), sum(d.stats.cache_misses.values())]
from rehearsal.kinematics import idd
from rehearsal.model.terrain import kernels as tk
lim = np.array([[-1.0, 1.0]] * 5)
h = np.arange(12.0).reshape(3, 4)
h.flags.writeable = False
x, y = np.array([0.5, 1.25]), np.array([0.5, 0.75])
values = [bool(idd._limits_ok(lim)), bool(idd._limits_ok(lim[:, ::-1].copy())),
          [a.tolist() for a in tk.bilinear_many(h, 1.0, 0.0, 0.0, x, y)],
          [a.tolist() for a in tk.bilinear_many.py_func(h, 1.0, 0.0, 0.0, x, y)]]
print(json.dumps([stats, values]))
"""


def _code(src: str, kernels) -> str:
    return src.replace("sys.argv[1]", repr(json.dumps(kernels)))


@needs_fork
def test_a_helper_fills_an_empty_cache_that_a_fresh_process_loads(tmp_path):
    """The helper (forked, on an empty cache folder) compiles its kernels and exits 0; a
    fresh process then finds them all in the cache (numba counts a hit, no miss) and they
    compute what the Python originals do."""
    cache = tmp_path / "numba"
    status, left = json.loads(_python(_code(_FILL, CHEAP), cache))
    assert status == 0 and left == []
    stats, values = json.loads(_python(_code(_LOAD, CHEAP), cache))
    assert stats == {".".join(k): [1, 0] for k in CHEAP}
    assert values[:2] == [True, False] and values[2] == values[3]


_KILL = """
import json, os, signal, sys, time
from rehearsal import precompile
kernels = [tuple(k) for k in json.loads(sys.argv[1])]
precompile.install_cache_lock()
h = precompile.Helper(kernels)
time.sleep(float(sys.argv[2]))
os.kill(h.pid, signal.SIGKILL)
h.stop()
print(json.dumps(os.WIFSIGNALED(h.status) or os.WEXITSTATUS(h.status) == 0))
"""


@needs_fork
@pytest.mark.parametrize("after", [0.0, 0.4, 1.2])
def test_a_helper_killed_midway_leaves_a_cache_every_process_can_use(tmp_path, after):
    """Killed (SIGKILL) at some point of its work, the helper leaves nothing a later process
    trips on: that process loads what was saved, compiles the rest and computes the same."""
    cache = tmp_path / "numba"
    assert json.loads(_python(_code(_KILL, CHEAP).replace("sys.argv[2]", repr(str(after))), cache))
    stats, values = json.loads(_python(_code(_LOAD, CHEAP), cache))
    assert all(hits + misses == 1 for hits, misses in stats.values()), stats
    assert values[:2] == [True, False] and values[2] == values[3]
    assert precompile.missing.__name__  # the module imports in the test process
    stats, _ = json.loads(_python(_code(_LOAD, CHEAP), cache))
    assert stats == {".".join(k): [1, 0] for k in CHEAP}  # what the second process compiled was saved


def test_no_helper_where_it_is_turned_off_or_cannot_help(monkeypatch):
    """REHEARSAL_SERIAL_COMPILE=1, a single core, a pool worker or a batch case: no helper,
    and start() says so (None) before it looks at the cache."""
    monkeypatch.setenv(precompile.SERIAL_ENV, "1")
    assert not precompile.usable()
    assert precompile.start() is None
    monkeypatch.setenv(precompile.SERIAL_ENV, "0")
    monkeypatch.setattr(second_core, "cores", lambda: 1)
    assert not precompile.usable()
    monkeypatch.setattr(second_core, "cores", lambda: 2)
    import multiprocessing

    monkeypatch.setattr(multiprocessing, "parent_process", lambda: object())
    assert not precompile.usable()
    monkeypatch.undo()
    monkeypatch.setattr(second_core, "cores", lambda: 2)
    with precompile.serial():  # a batch case
        assert not precompile.usable()


def test_the_cache_lock_serialises_saves(tmp_path):
    """With the lock installed, a numba cache save waits while another holder (the other
    process, here another open file) has the lock, then writes its index entry."""
    import fcntl

    from numba.core.caching import IndexDataCacheFile

    precompile.install_cache_lock()
    precompile.install_cache_lock()  # once is enough: not wrapped twice
    assert IndexDataCacheFile.save.rehearsal_locked
    assert not getattr(IndexDataCacheFile.save.__wrapped__, "rehearsal_locked", False)
    f = IndexDataCacheFile(str(tmp_path), "k-1.py", ("stamp", 1))
    fd = os.open(tmp_path / precompile.LOCK_NAME, os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX)
    saver = threading.Thread(target=f.save, args=("key", b"data"))
    saver.start()
    time.sleep(0.3)
    blocked = saver.is_alive() and not (tmp_path / "k-1.py.nbi").exists()
    os.close(fd)
    saver.join(10)
    assert blocked and not saver.is_alive()
    assert f._load_index() == {"key": "k-1.py.1.nbc"} and f.load("key") == b"data"


def test_a_quick_sim_rehearsal_starts_the_helper_before_it_settles(monkeypatch):
    """rehearse starts the helper (where it can help) once, before quick-sim's first
    settle, the first kernel a run compiles."""
    import rehearsal.kinematics.settle as settle_module
    from rehearsal import rehearse

    calls = []
    monkeypatch.setattr(precompile, "start", lambda *a, **k: calls.append("start"))
    real = settle_module.settle
    monkeypatch.setattr(settle_module, "settle", lambda *a, **k: (calls.append("settle"), real(*a, **k))[1])
    rehearse("START x=0 y=0 heading=0\nDRIVE distance=0.5\n", "plane:slope=0,aspect=0,size=10", progress=False)
    assert calls[0] == "start" and calls.count("start") == 1 and "settle" in calls


def test_a_cache_found_whole_is_not_read_again_in_the_process(monkeypatch):
    """Once the cache holds every kernel, a later start() in the process (a script calling
    rehearse in a loop) returns None without reading the index files again; a cache found
    lacking one is read again at the next start()."""
    monkeypatch.setattr(precompile, "usable", lambda: True)
    monkeypatch.setattr(precompile, "_cached_whole", set())
    reads = []
    monkeypatch.setattr(precompile, "missing", lambda kernels=precompile.KERNELS: reads.append(1) or [])
    assert precompile.start(CHEAP) is None and precompile.start(CHEAP) is None
    assert len(reads) == 1
    started = []
    monkeypatch.setattr(precompile, "missing", lambda kernels=precompile.KERNELS: reads.append(1) or list(kernels))
    monkeypatch.setattr(precompile, "Helper", lambda todo: started.append(todo) or None)
    monkeypatch.setattr(precompile, "install_cache_lock", lambda: None)
    precompile.start(precompile.KERNELS)
    precompile.start(precompile.KERNELS)
    assert len(reads) == 3 and started == [list(precompile.KERNELS)] * 2


def test_pieces_of_a_cached_caller_are_not_missing(monkeypatch):
    """A kernel compiled only inside its caller's tree (WITHIN) is missing only while the
    caller is not cached: a cached settle kernel holds its LP step and final pose, and a
    helper compiling them would do work no run loads."""
    assert set(precompile.WITHIN) <= set(precompile.KERNELS)
    monkeypatch.setattr(precompile, "_cached", lambda dispatcher, sig: False)  # nothing cached by signature
    for caller_cached in (True, False):
        monkeypatch.setattr(precompile, "_cached_any", lambda dispatcher, c=caller_cached: c)
        got = precompile.missing()
        pieces = [k for k in got if k in precompile.WITHIN]
        assert pieces == ([] if caller_cached else [k for k in precompile.KERNELS if k in precompile.WITHIN])
        assert [k for k in got if k not in precompile.WITHIN] == [k for k in precompile.KERNELS
                                                                  if k not in precompile.WITHIN]
