"""Whether a helper process may be forked onto a second core here.

Two helpers use one (:mod:`rehearsal.outputs.forked`, writing outputs;
:mod:`rehearsal.precompile`, compiling kernels on the first run), each with an environment
variable that turns it off. Both need the same things: POSIX ``fork``, at least two cores
this process may run on (``os.sched_getaffinity``), and not being a worker of a process
pool (a batch's workers already fill the cores; a Ray worker, which is no multiprocessing
child, is kept off by :func:`serial` around each batch case).
"""
from __future__ import annotations

import contextlib
import os


def cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def turned_off(env: str) -> bool:
    """Whether the environment variable ``env`` turns the helper off (set, and not 0)."""
    return os.environ.get(env, "").strip() not in ("", "0")


@contextlib.contextmanager
def serial(env: str):
    """Within this block ``env`` is 1: the helper it names does not start."""
    before = os.environ.get(env)
    os.environ[env] = "1"
    try:
        yield
    finally:
        if before is None:
            os.environ.pop(env, None)
        else:
            os.environ[env] = before


def may_fork(env: str) -> bool:
    """Whether a helper turned off by ``env`` may be forked onto a second core here."""
    if turned_off(env) or not hasattr(os, "fork") or cores() < 2:
        return False
    import multiprocessing

    return multiprocessing.parent_process() is None
