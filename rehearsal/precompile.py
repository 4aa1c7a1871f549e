"""Compiling the kernels a quick-sim run needs later in a second process, on the first run
after an install.

A run on an empty numba cache compiles every kernel it calls, one after the other, and
about half of that time is the quick-sim settle kernel, which the run needs first; the
rest (the IDD solver, the clearance checks, the navigation map, the terrain queries) it
needs only later. :func:`start` forks a helper process that compiles those into numba's
cache meanwhile, on a second core, and first two pieces of the settle kernel's own tree
that the run's compile of it reaches only after its larger half (the LP step and the
final pose): the :data:`KERNELS`. When the run reaches one, numba finds it in the cache
and loads it instead of compiling. The helper compiles them in the reverse
of the order the run first calls them, so that the run, which compiles itself whatever is
not cached yet when it gets there, and the helper meet in the middle rather than compile
the same kernels side by side.

Nothing depends on the helper: if it dies, is killed or is slow, the run compiles what
is missing itself, as without it. It is quiet (its output goes to ``/dev/null``), never
outlives the run by much (the run kills it at exit, and on Linux the kernel kills it when
the run dies: ``PR_SET_PDEATHSIG``), and it compiles nothing the cache already holds.

Numba writes each cache file atomically (a temporary file, then ``os.replace``) but
updates a kernel's index and its data files without a lock: two processes saving two
different specialisations of one kernel at once could leave the index naming a data file
that holds the other one. :func:`install_cache_lock` therefore serialises every cache save
of both processes on a lock file in the cache folder (``fcntl.flock``; the kernel releases
it when a process dies). Without ``fcntl`` or ``fork`` there is no helper.

Used only where it can help and is safe (:func:`usable`): at least two cores this process
may run on (``os.sched_getaffinity``), not inside a worker of a process pool nor in a batch
case (:func:`serial`: a batch's workers already fill the cores), numba's cache in use,
some of :data:`KERNELS` missing from it (:func:`missing`: the index files are read,
nothing compiles), and not turned off with ``REHEARSAL_SERIAL_COMPILE=1``.
:func:`rehearsal.rehearse.rehearse` starts it for quick-sim (``quick`` and ``both``). The
results are the same either way: a kernel loaded from the cache is the code the run
would have compiled.

On the bundled example (``scripts/bench_compile.py``, a loaded 2-core machine) the run
itself compiles 25 s of CPU time instead of 42-54 s, the helper 21 s beside it.
"""
from __future__ import annotations

import atexit
import contextlib
import functools
import importlib
import os
import signal

from rehearsal import second_core

#: Set to 1 to compile every kernel in the rehearsing process (no helper process).
SERIAL_ENV = "REHEARSAL_SERIAL_COMPILE"
#: The lock file :func:`install_cache_lock` takes in each numba cache folder.
LOCK_NAME = "rehearsal-cache.lock"

#: The kernels the helper compiles, (module, function), in the order it compiles them: the
#: reverse of the order the bundled example's quick-sim run first calls them (after the
#: settle kernels). Each compiles with the one specialisation the run uses (:func:`signatures`).
KERNELS = (
    # first, two pieces of the settle kernel's own tree that the run's compile of it reaches
    # late (after the rim contact's subtree, about half of it): the run loads them instead
    ("rehearsal.kinematics.settle", "_lp"),
    ("rehearsal.kinematics.settle", "_finish"),
    ("rehearsal.kinematics.idd_chassis", "_clear_many"),
    ("rehearsal.kinematics.idd", "_ranked"),
    ("rehearsal.kinematics.idd", "_limits_ok"),
    ("rehearsal.kinematics.clearance_geometry", "_pair_bound_many"),
    ("rehearsal.kinematics.clearance_geometry", "_closest_point"),
    ("rehearsal.kinematics.clearance_geometry", "_clearance_many"),
    ("fsw_stubs.nav", "_measures"),
    ("rehearsal.kinematics.clearance_geometry", "_lower_bounds"),
    ("rehearsal.model.terrain.kernels", "bilinear_many"),
)


def signatures() -> dict[tuple[str, str], tuple]:
    """The argument types each of :data:`KERNELS` is called with in a run: C-contiguous
    arrays, read-only where the caller passes a frozen array (the terrain's heights, the
    clearance checker's geometry tables), writable where it passes an output or a fresh
    array. ``tests/test_precompile.py`` checks them against a run."""
    from numba import types as t

    f8, i8, b1 = t.float64, t.int64, t.boolean

    def a(dtype, ndim, readonly=False):
        return t.Array(dtype, ndim, "C", readonly=readonly)

    def ro(dtype, ndim):
        return a(dtype, ndim, readonly=True)

    # the clearance checker's posed geoms: types, centres, axes, sizes, bounding radii, ...
    geoms = (ro(i8, 1), ro(f8, 2), ro(f8, 3), ro(f8, 2), ro(f8, 1), ro(f8, 2))
    return {
        ("rehearsal.kinematics.settle", "_lp"): (
            a(f8, 2), a(f8, 1), a(f8, 1), a(i8, 1), a(f8, 2), a(f8, 2), a(f8, 1), a(f8, 1), i8),
        ("rehearsal.kinematics.settle", "_finish"): (ro(f8, 2), f8, f8, f8, f8, f8, a(f8, 1), a(f8, 1)),
        ("rehearsal.kinematics.idd_chassis", "_clear_many"): (
            a(f8, 2), ro(f8, 2), ro(f8, 3), ro(i8, 1), ro(i8, 1), ro(f8, 3), ro(f8, 1), ro(b1, 2), ro(i8, 1),
            ro(f8, 2), ro(f8, 3), ro(f8, 2), f8, a(b1, 1)),
        ("rehearsal.kinematics.idd", "_ranked"): (a(f8, 1), a(f8, 1), ro(f8, 1), ro(f8, 2), f8, a(f8, 1), b1),
        ("rehearsal.kinematics.idd", "_limits_ok"): (a(f8, 2),),
        ("rehearsal.kinematics.clearance_geometry", "_pair_bound_many"): (
            ro(f8, 3), ro(f8, 4), ro(i8, 1), ro(f8, 2), ro(f8, 1), ro(i8, 1), ro(i8, 1), f8, a(f8, 1)),
        ("rehearsal.kinematics.clearance_geometry", "_closest_point"): (
            i8, ro(f8, 1), ro(f8, 2), ro(f8, 1), f8, f8, f8, f8),
        ("rehearsal.kinematics.clearance_geometry", "_clearance_many"): (
            *geoms, f8, f8, f8, f8, f8, a(f8, 2), a(b1, 1)),
        ("fsw_stubs.nav", "_measures"): (
            a(f8, 2), a(f8, 2), a(f8, 2), a(f8, 2), f8, f8, f8, f8, f8, f8, i8, i8, f8, f8, a(f8, 2), a(f8, 2),
            a(f8, 2)),
        ("rehearsal.kinematics.clearance_geometry", "_lower_bounds"): (
            *geoms, f8, f8, f8, ro(f8, 1), i8, a(f8, 2)),
        ("rehearsal.model.terrain.kernels", "bilinear_many"): (ro(f8, 2), f8, f8, f8, a(f8, 1), a(f8, 1)),
    }


def _dispatcher(module: str, name: str):
    return getattr(importlib.import_module(module), name)


def _cached(dispatcher, sig) -> bool:
    """Whether numba's cache holds ``dispatcher`` compiled for ``sig`` on this machine and
    for its current source (the index file is read; nothing compiles or loads)."""
    cache = dispatcher._cache
    cache_file = getattr(cache, "_cache_file", None)
    if cache_file is None:  # a dispatcher without a cache: nothing to fill
        return True
    key = cache._index_key(sig, dispatcher.targetctx.codegen())
    return key in cache_file._load_index()


#: Kernels of :data:`KERNELS` a run compiles only inside the tree of their caller: needed
#: only while the cache lacks that caller (a cached settle kernel holds them already).
WITHIN = {
    ("rehearsal.kinematics.settle", "_lp"): ("rehearsal.kinematics.settle", "_settle_path_kernel"),
    ("rehearsal.kinematics.settle", "_finish"): ("rehearsal.kinematics.settle", "_settle_path_kernel"),
}


def _cached_any(dispatcher) -> bool:
    """Whether numba's cache holds ``dispatcher`` for its current source, any signature."""
    cache_file = getattr(dispatcher._cache, "_cache_file", None)
    return cache_file is None or bool(cache_file._load_index())


def missing(kernels=KERNELS) -> list[tuple[str, str]]:
    """Those of ``kernels`` that numba's cache does not hold for the signature a run uses
    (and, of those :data:`WITHIN` a caller, only while the caller is not cached)."""
    sigs = signatures()
    callers = {c: _cached_any(_dispatcher(*c)) for c in {WITHIN[k] for k in kernels if k in WITHIN}}
    return [k for k in kernels if not (k in WITHIN and callers[WITHIN[k]]) and not _cached(_dispatcher(*k), sigs[k])]


def serial():
    """Within this block no helper starts (a batch case: the batch's workers, local or Ray,
    already fill the cores, and a Ray worker must not fork)."""
    return second_core.serial(SERIAL_ENV)


def usable() -> bool:
    """Whether a helper may compile here (see the module docstring); :func:`missing` decides
    whether one is needed."""
    if not second_core.may_fork(SERIAL_ENV):
        return False
    try:
        import fcntl  # noqa: F401  (the cache lock)
    except ImportError:
        return False
    from numba.core import caching, config

    return not config.DISABLE_JIT and hasattr(caching, "IndexDataCacheFile")


def install_cache_lock() -> None:
    """Make every numba cache save of this process (and of the processes it forks from now
    on) hold an exclusive ``flock`` on :data:`LOCK_NAME` in the cache folder, so that the
    run and its helper never interleave the index and data writes of one kernel."""
    import fcntl

    from numba.core.caching import IndexDataCacheFile

    save = IndexDataCacheFile.save
    if getattr(save, "rehearsal_locked", False):
        return

    @functools.wraps(save)
    def locked_save(self, key, data):
        try:
            fd = os.open(os.path.join(self._cache_path, LOCK_NAME), os.O_RDWR | os.O_CREAT, 0o644)
        except OSError:  # an unwritable cache folder: numba's own save fails as it would
            return save(self, key, data)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            return save(self, key, data)
        finally:
            os.close(fd)  # releases the lock

    locked_save.rehearsal_locked = True
    IndexDataCacheFile.save = locked_save


def compile_kernels(kernels=KERNELS, parent: int | None = None) -> None:
    """Compile each of ``kernels`` for its run's signature, into numba's cache (loaded, not
    compiled, where the cache holds it already). With ``parent``, stop as soon as that
    process is gone. A kernel that fails to compile is left to the run (which says why)."""
    sigs = signatures()
    for k in kernels:
        if parent is not None and os.getppid() != parent:
            return
        with contextlib.suppress(Exception):
            _dispatcher(*k).compile(sigs[k])


def _die_with_parent(parent: int) -> None:
    """Linux: have the kernel SIGKILL this process when its parent dies."""
    with contextlib.suppress(Exception):
        import ctypes

        pr_set_pdeathsig = 1
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0)
    if os.getppid() != parent:  # it died before the prctl took
        os._exit(0)


class Helper:
    """A forked child compiling ``kernels`` into numba's cache (:func:`compile_kernels`)."""

    def __init__(self, kernels):
        self.kernels = list(kernels)
        parent = os.getpid()
        self.pid = os.fork()
        if self.pid == 0:  # the child: never returns into the caller's code
            code = 1
            try:
                _die_with_parent(parent)
                signal.signal(signal.SIGINT, signal.SIG_DFL)  # Ctrl-C: gone without a traceback
                devnull = os.open(os.devnull, os.O_RDWR)
                for fd in (0, 1, 2):
                    os.dup2(devnull, fd)
                compile_kernels(self.kernels, parent)
                code = 0
            finally:
                os._exit(code)
        self.status: int | None = None
        atexit.register(self.stop)

    def running(self) -> bool:
        """Whether the helper still runs (reaped once it has ended: its wait status in ``status``)."""
        if self.status is None:
            try:
                pid, status = os.waitpid(self.pid, os.WNOHANG)
            except ChildProcessError:  # reaped elsewhere
                pid, status = self.pid, -1
            if pid:
                self.status = status
        return self.status is None

    def wait(self, timeout: float | None = None) -> bool:
        """Wait for the helper to finish (at most ``timeout`` s); whether it has."""
        import time

        end = None if timeout is None else time.monotonic() + timeout
        while self.running():
            if end is not None and time.monotonic() >= end:
                return False
            time.sleep(0.05)
        return True

    def stop(self) -> None:
        """Kill the helper if it still runs (what it saved stays in the cache) and reap it."""
        with contextlib.suppress(OSError):
            if self.running():
                os.kill(self.pid, signal.SIGKILL)
                _, self.status = os.waitpid(self.pid, 0)
        atexit.unregister(self.stop)


#: The helper :func:`start` started last in this process.
_helper: Helper | None = None
#: The kernel sets found whole in numba's cache by this process: a cache does not lose
#: entries under a run, so a later rehearsal in the process (a script calling rehearse in a
#: loop) does not read the index files again (~4 ms a call).
_cached_whole: set[tuple] = set()


def helping() -> bool:
    """Whether a helper :func:`start` started in this process still compiles."""
    return _helper is not None and _helper.running()


def start(kernels=KERNELS) -> Helper | None:
    """Start a helper compiling those of ``kernels`` that numba's cache lacks, when one can
    help (:func:`usable`); None where it cannot, nothing is missing or this process's helper
    still runs (a second rehearsal in one process). Anything going wrong here leaves the
    run as it would be without a helper."""
    global _helper
    try:
        if not usable() or helping() or tuple(kernels) in _cached_whole:
            return None
        todo = missing(kernels)
        if not todo:
            _cached_whole.add(tuple(kernels))
            return None
        install_cache_lock()
        _helper = Helper(todo)
        return _helper
    except Exception:  # noqa: BLE001  (numba's internals moved, no fork: compile in the run)
        return None
