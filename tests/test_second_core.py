"""rehearsal.second_core: when a helper process may be forked onto a second core."""
from __future__ import annotations

import multiprocessing
import os

from rehearsal import second_core

ENV = "REHEARSAL_TEST_SECOND_CORE"


def test_cores_are_the_affinity():
    assert second_core.cores() == len(os.sched_getaffinity(0))


def test_turned_off_by_any_value_but_0(monkeypatch):
    monkeypatch.delenv(ENV, raising=False)
    assert not second_core.turned_off(ENV)
    for value, off in (("0", False), (" 0 ", False), ("", False), ("1", True), ("yes", True)):
        monkeypatch.setenv(ENV, value)
        assert second_core.turned_off(ENV) is off, value


def test_serial_sets_and_restores(monkeypatch):
    monkeypatch.delenv(ENV, raising=False)
    with second_core.serial(ENV):
        assert os.environ[ENV] == "1" and second_core.turned_off(ENV)
    assert ENV not in os.environ
    monkeypatch.setenv(ENV, "0")
    with second_core.serial(ENV):
        assert second_core.turned_off(ENV)
    assert os.environ[ENV] == "0"


def test_may_fork_needs_two_cores_no_pool_and_not_turned_off(monkeypatch):
    monkeypatch.delenv(ENV, raising=False)
    monkeypatch.setattr(second_core, "cores", lambda: 2)
    assert second_core.may_fork(ENV)
    monkeypatch.setattr(second_core, "cores", lambda: 1)
    assert not second_core.may_fork(ENV)
    monkeypatch.setattr(second_core, "cores", lambda: 2)
    with second_core.serial(ENV):
        assert not second_core.may_fork(ENV)
    monkeypatch.setattr(multiprocessing, "parent_process", lambda: object())  # a pool worker
    assert not second_core.may_fork(ENV)
