"""rehearsal.outputs.forked: the telemetry and the navigation-map figure written by a forked
helper while the rehearsing process draws the other figures; the same files as one process
writes, a failure still recorded per output, nothing lost when the helper is."""
from __future__ import annotations

import os
import signal
import time

import pytest

from rehearsal import Terrain, rehearse, second_core
from rehearsal.outputs import forked, writer
from rehearsal.outputs.writer import OUTPUT_NAMES, write_outputs

pytestmark = pytest.mark.skipif(not hasattr(os, "fork"), reason="no os.fork here")

SEQUENCE = "DRIVE distance=1.5 timeout=100\nTURN angle=20 timeout=60\nHGA_POINT az=90 el=30 timeout=60\n"


@pytest.fixture(scope="module")
def run():
    terrain = Terrain.load("rocks:k=0.05,seed=4,size=6")
    return rehearse(SEQUENCE, terrain), terrain


def _write(run, out, monkeypatch, *, fork: bool):
    report, terrain = run
    report.files.clear()
    report.output_errors.clear()
    monkeypatch.setattr(forked, "usable", lambda: fork)
    write_outputs(report, out, terrain)
    return report


def test_forked_and_serial_write_the_same_files(run, tmp_path, monkeypatch):
    serial = _write(run, tmp_path / "serial", monkeypatch, fork=False)
    serial_files = dict(serial.files)
    both = _write(run, tmp_path / "forked", monkeypatch, fork=True)
    assert not both.output_errors and list(both.files) == list(serial_files)
    assert list(both.files) == [n for n in OUTPUT_NAMES if n in both.files]  # writing order
    for name in serial_files:
        assert (tmp_path / "serial" / name).read_bytes() == (tmp_path / "forked" / name).read_bytes(), name
    assert not list((tmp_path / "forked").glob(".*"))  # no temporaries left


def test_a_failure_in_the_helper_is_recorded_for_its_output(run, tmp_path, monkeypatch):
    from rehearsal.outputs import navmap_plot

    def broken(*args, **kwargs):
        raise RuntimeError(f"no map drawn in {os.getpid()}")

    monkeypatch.setattr(navmap_plot, "plot_navmap", broken)
    report = _write(run, tmp_path / "out", monkeypatch, fork=True)
    assert list(report.output_errors) == ["navmap.png"]
    assert report.output_errors["navmap.png"].startswith("RuntimeError: no map drawn in")
    assert str(os.getpid()) not in report.output_errors["navmap.png"]  # the helper failed it
    assert set(report.files) == {"report.json", "telemetry.mcap", "path.png", "attitude.png"}
    assert not (tmp_path / "out" / "navmap.png").exists()


def test_outputs_of_a_helper_that_dies_are_written_here(run, tmp_path, monkeypatch):
    from rehearsal.outputs import telemetry

    parent, write_mcap = os.getpid(), telemetry.write_mcap

    def dies_in_the_helper(*args, **kwargs):
        if os.getpid() != parent:
            os._exit(9)
        return write_mcap(*args, **kwargs)

    monkeypatch.setattr(telemetry, "write_mcap", dies_in_the_helper)
    report = _write(run, tmp_path / "out", monkeypatch, fork=True)
    assert not report.output_errors
    assert list(report.files) == ["report.json", "telemetry.mcap", "path.png", "attitude.png", "navmap.png"]
    assert all((tmp_path / "out" / name).stat().st_size > 0 for name in report.files)


def test_no_fork_to_be_had_writes_everything_here(run, tmp_path, monkeypatch):
    def no_fork():
        raise OSError("fork refused")

    monkeypatch.setattr(os, "fork", no_fork)
    report = _write(run, tmp_path / "out", monkeypatch, fork=True)
    assert not report.output_errors and len(report.files) == 5


@pytest.mark.parametrize("sigint_ignored", [False, True])
def test_interrupted_helper_answers_with_what_it_finished(tmp_path, sigint_ignored):
    """Also where this process ignores SIGINT (a background job of a shell without job
    control), which the forked child would inherit."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if sigint_ignored else None
    try:
        _interrupt_a_helper(tmp_path)
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)


def _interrupt_a_helper(tmp_path):
    files, failures = {}, {}

    def attempt(name, write):
        try:
            write(tmp_path / name)
            files[name] = str(tmp_path / name)
        except Exception as exc:  # noqa: BLE001 -- as the writer's attempt
            failures[name] = str(exc)

    def slow(path):
        time.sleep(60)

    helper = forked.Helper([("a", lambda p: p.write_text("a")), ("b", lambda p: 1 / 0), ("c", slow)],
                           attempt, files, failures)
    deadline = time.monotonic() + 20
    while not (tmp_path / "a").exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    time.sleep(0.2)  # into the slow job
    started = time.monotonic()
    got = helper.stop()
    assert time.monotonic() - started < 10  # it did not sleep the minute
    assert got == ({"a": str(tmp_path / "a")}, {"b": "division by zero"}, True)
    assert files == {} and failures == {}  # the child's records, not this process's


def test_usable_only_with_fork_two_cores_and_not_turned_off(monkeypatch):
    monkeypatch.delenv(forked.SERIAL_ENV, raising=False)
    monkeypatch.setattr(second_core, "cores", lambda: 2)
    assert forked.usable()
    monkeypatch.setenv(forked.SERIAL_ENV, "1")
    assert not forked.usable()
    monkeypatch.setenv(forked.SERIAL_ENV, "0")
    assert forked.usable()
    monkeypatch.setattr(second_core, "cores", lambda: 1)
    assert not forked.usable()
    monkeypatch.setattr(second_core, "cores", lambda: 2)
    monkeypatch.delattr(os, "fork")
    assert not forked.usable()


def test_helper_outputs_are_outputs():
    assert set(writer.HELPER_OUTPUTS) <= set(OUTPUT_NAMES)


def test_finish_and_stop_after_finish_answer_none(tmp_path):
    helper = forked.Helper([("a", lambda p: None)], lambda name, write: write(tmp_path / name), {}, {})
    assert helper.finish() == ({}, {}, False)
    assert helper.finish() is None and helper.stop() is None


def test_an_interrupted_helper_interrupts_the_run(run, tmp_path, monkeypatch):
    """Ctrl-C reaching only the helper still ends the run as interrupted, with what was
    written and report.json saying so."""
    import json

    from rehearsal.outputs import navmap_plot

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(navmap_plot, "plot_navmap", interrupted)
    report, terrain = run
    report.files.clear()
    report.output_errors.clear()
    monkeypatch.setattr(forked, "usable", lambda: True)
    with pytest.raises(KeyboardInterrupt):
        write_outputs(report, tmp_path / "out", terrain)
    try:
        assert report.status == "interrupted"
        assert json.loads((tmp_path / "out" / "report.json").read_text())["status"] == "interrupted"
        assert set(report.files) == {"report.json", "telemetry.mcap", "path.png", "attitude.png"}
        assert not list((tmp_path / "out").glob(".*"))
    finally:
        report.status = "complete"


def test_a_batch_case_writes_its_outputs_in_its_own_process(monkeypatch):
    """A batch case (local pool or Ray worker) never forks an outputs helper: the
    workers already fill the cores, and a Ray worker must not fork; the setting is the
    caller's again afterwards."""
    from rehearsal.batch import cases
    from rehearsal.batch.manifest import Case

    monkeypatch.delenv(forked.SERIAL_ENV, raising=False)
    monkeypatch.setattr(second_core, "cores", lambda: 2)
    seen = []

    def fake_rehearse(*args, **kwargs):
        seen.append(forked.usable())
        raise RuntimeError("stop here")

    import sys

    monkeypatch.setattr(sys.modules["rehearsal.rehearse"], "rehearse", fake_rehearse)
    out = cases.run_case(Case("c", "nowhere.seq"))
    assert seen == [False] and out.entry["status"] == "failed"
    assert forked.usable()
