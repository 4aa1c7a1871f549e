"""`rehearse`: exit codes, error messages, outputs, the bundled demo."""
import json
import subprocess
import sys

import numpy as np


from rehearsal.cli import main

FLAT = "plane:slope=0,aspect=0"


def test_check_ok_and_bad(seq, capsys):
    assert main(["check", str(seq("DRIVE distance=1\nTURN angle=10\n"))]) == 0
    assert "2 commands" in capsys.readouterr().out
    bad = seq("DRIVE distance=1\nDRIVE distance=oops\nTURN angel=3\n", "bad.seq")
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:2:" in err and f"{bad}:3:" in err and "Traceback" not in err


def test_run_exit_codes(seq, tmp_path, capsys):
    assert main(["run", str(seq("DRIVE distance=0.5\n")), "--terrain", FLAT, "--out", str(tmp_path / "a"),
                 "--quiet"]) == 0
    report = json.loads((tmp_path / "a" / "report.json").read_text())
    assert report["schema"] == "rehearsal-report/1" and report["commands"][0]["line"] == 1
    assert main(["run", str(seq("DRIVE distance=0.5 timeout=2\n", "late.seq")), "--terrain", FLAT,
                 "--out", str(tmp_path / "b"), "--quiet"]) == 1
    assert main(["run", str(seq("DRIVE distance=\n", "bad.seq")), "--terrain", FLAT,
                 "--out", str(tmp_path / "c")]) == 2
    assert "bad.seq:1:" in capsys.readouterr().err


def test_bad_terrain_and_missing_files(seq, tmp_path, capsys):
    s = seq("DRIVE distance=0.5\n")
    assert main(["run", str(s), "--terrain", "volcano:height=3", "--out", str(tmp_path / "x")]) == 2
    assert "volcano" in capsys.readouterr().err
    assert main(["run", str(s), "--terrain", str(tmp_path / "nope.npz"), "--out", str(tmp_path / "x")]) == 2
    assert "nope.npz" in capsys.readouterr().err
    assert main(["run", str(tmp_path / "missing.seq"), "--terrain", FLAT]) == 2
    assert "missing.seq" in capsys.readouterr().err


def test_default_out_is_named_after_the_sequence(seq, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["run", str(seq("WAIT duration=1\n", "sol42.seq")), "--terrain", FLAT, "--quiet"]) == 0
    assert (tmp_path / "sol42_rehearsal" / "report.json").exists()


def test_demo_end_to_end(tmp_path):
    """`rehearse demo` as an installed console command, in a scratch folder."""
    out = tmp_path / "demo"
    p = subprocess.run([sys.executable, "-m", "rehearsal", "demo", "--out", str(out)], capture_output=True,
                       text=True, timeout=600, cwd=tmp_path)
    assert p.returncode == 0, p.stderr[-2000:]
    report = json.loads((out / "report.json").read_text())
    names = [c["name"] for c in report["commands"]]
    assert "GOTO_WAYPOINT" in names and "IDD_PLACE" in names and "HGA_POINT" in names
    assert not [a for a in report["alerts"] if a["severity"] == "error"], report["alerts"]
    for f in ("telemetry.mcap", "path.png", "attitude.png"):
        assert (out / f).stat().st_size > 0


def test_broken_terrain_file_is_named(seq, tmp_path, capsys):
    import numpy as np

    bad = tmp_path / "holes.npz"
    e = np.zeros((50, 50))
    e[10, 10] = np.nan
    np.savez(bad, elevation=e, resolution=0.1)
    assert main(["run", str(seq("DRIVE distance=0.5\n")), "--terrain", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "holes.npz" in err and "Traceback" not in err
    assert main(["run", str(seq("DRIVE distance=0.5\n")), "--slip-table", "t.csv", "--out", str(tmp_path / "p")]) == 2
    assert "slip table" in capsys.readouterr().err


def test_odd_files_get_clear_messages(seq, tmp_path, capsys):
    import numpy as np

    npy = tmp_path / "grid.npz"
    np.save(tmp_path / "grid.npy", np.zeros((5, 5)))
    (tmp_path / "grid.npy").rename(npy)
    assert main(["run", str(seq("DRIVE distance=0.5\n")), "--terrain", str(npy), "--out", str(tmp_path / "o")]) == 2
    assert "not an .npz archive" in capsys.readouterr().err
    assert main(["check", str(tmp_path)]) == 2  # a directory
    assert str(tmp_path) in capsys.readouterr().err
    assert main(["check", str(seq("# nothing here\n", "empty.seq"))]) == 0
    assert "no commands" in capsys.readouterr().err


def test_an_output_that_cannot_be_written_keeps_the_report_and_exit_status(seq, tmp_path, capsys, monkeypatch):
    import rehearsal.outputs.plots

    def broken(*args, **kwargs):
        raise RuntimeError("no fonts")

    monkeypatch.setattr(rehearsal.outputs.plots, "plot_attitude", broken)
    s = seq("DRIVE distance=0.5 timeout=2\n")
    assert main(["run", str(s), "--terrain", FLAT, "--out", str(tmp_path / "o"), "--quiet"]) == 1  # the alert's
    assert (tmp_path / "o" / "report.json").exists() and (tmp_path / "o" / "path.png").exists()
    assert "attitude.png not written: RuntimeError: no fonts" in capsys.readouterr().err
    (tmp_path / "file").write_text("x")
    assert main(["run", str(s), "--terrain", FLAT, "--out", str(tmp_path / "file" / "o")]) == 2
    assert "cannot create output folder" in capsys.readouterr().err


def test_dem_terrain_and_epoch(seq, tmp_path, capsys):
    """A GeoTIFF with crop/cell options as --terrain, --epoch on the MCAP clock; a bad
    epoch or a refused DEM is bad input (exit 2, named)."""
    import numpy as np
    import rasterio
    from rasterio.transform import Affine

    from rehearsal.outputs.telemetry import read_mcap

    dem = tmp_path / "flat.tif"
    with rasterio.open(dem, "w", driver="GTiff", height=81, width=81, count=1, dtype="float32",
                       crs="EPSG:32618", transform=Affine(0.1, 0, -4.05, 0, -0.1, 4.05)) as dst:
        dst.write(np.zeros((81, 81), np.float32), 1)
    sequence = str(seq("DRIVE distance=0.5\n"))
    out = tmp_path / "dem"
    assert main(["run", sequence, "--terrain", f"{dem}:crop=-3,-3,3,3,cell=0.2", "--out", str(out),
                 "--epoch", "2004-01-25T05:05:00Z", "--quiet"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["terrain"] == f"{dem}:crop=-3,-3,3,3,cell=0.2"
    tel = read_mcap(out / "telemetry.mcap")
    assert min(m.log_time for m in tel.messages) == 1_075_007_100 * 10**9
    assert tel["/scene/terrain"][0]["entities"][0]["metadata"][1] == {"key": "drawn_cell_m", "value": "0.2"}
    assert main(["run", sequence, "--terrain", str(dem), "--epoch", "sol=0", "--out", str(tmp_path / "x")]) == 2
    assert "epoch 'sol=0'" in capsys.readouterr().err
    assert main(["run", sequence, "--terrain", f"{dem}:crop=-9,-3,3,3", "--out", str(tmp_path / "y")]) == 2
    assert "reaches beyond the DEM" in capsys.readouterr().err


def test_every_option_has_help_and_verbose_logs(tmp_path, capsys):
    """Every option of every subcommand says what it does; -v turns the library's logging on
    stderr on, -q is --quiet."""
    import argparse

    from rehearsal.cli import _parser

    parser = _parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    missing = [f"{name} {a.option_strings or a.dest}" for name, p in sub.choices.items() for a in p._actions
               if not isinstance(a, argparse._HelpAction) and not a.help]
    assert not missing, missing
    seq = tmp_path / "s.seq"
    seq.write_text("DRIVE distance=0.3 timeout=60\n")
    assert main(["-vv", "run", str(seq), "--terrain", "plane:slope=0,size=4", "--out", str(tmp_path / "o"), "-q"]) == 0
    err = capsys.readouterr().err
    assert "rehearse: DEBUG" in err or "rehearse: INFO" in err


class _Terminal:
    """A stand-in stderr that says it is a terminal and keeps what is written to it."""

    def __init__(self):
        import io

        self.buffer = io.StringIO()

    def isatty(self):
        return True

    def write(self, text):
        return self.buffer.write(text)

    def flush(self):
        pass


def test_deep_sim_progress_within_a_command_on_a_terminal(seq, tmp_path, monkeypatch):
    """On a terminal (forced) and without --quiet, a deep-sim drive reports its sim seconds
    as it goes, against its timeout (deep-sim alone) or quick-sim's duration (both); the
    figures advance. --quiet, or stderr not a terminal: no progress line."""
    import importlib
    import re

    engine = importlib.import_module("rehearsal.rehearse")  # the module (the package exports the function)
    monkeypatch.setattr(engine, "PROGRESS_INTERVAL_S", 0.0)  # every update, not two a second
    s = seq("DRIVE distance=0.6 timeout=60\n")
    line = re.compile(r"deep-sim DRIVE line 1: (\d+\.\d) / (\d+\.\d) s")

    def run(*extra, terminal=True):
        err = _Terminal()
        with monkeypatch.context() as m:
            m.setattr(sys, "stderr", err if terminal else _NotTerminal(err))
            code = main(["run", str(s), "--terrain", FLAT, "--mode", *extra, "--out", str(tmp_path / "o")])
        return code, [(float(a), float(b)) for a, b in line.findall(err.buffer.getvalue())]

    code, seen = run("deep")
    assert code == 0 and len(seen) >= 10, seen[:5]
    elapsed = [a for a, _ in seen]
    assert all(b == 60.0 for _, b in seen)  # the timeout
    assert np.all(np.diff(elapsed) >= 0) and elapsed[-1] - elapsed[0] > 5.0  # it advances
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert elapsed[-1] <= report["commands"][0]["duration_s"] + 1e-6
    code, seen = run("both")
    duration = json.loads((tmp_path / "o" / "report.json").read_text())["commands"][0]["duration_s"]
    assert code == 0 and seen and seen[-1][1] == round(duration, 1)  # quick-sim's duration
    assert run("deep", "--quiet")[1] == [] and run("deep", terminal=False)[1] == []


class _NotTerminal(_Terminal):
    def __init__(self, inner):
        self.buffer = inner.buffer

    def isatty(self):
        return False


def test_the_first_compile_is_announced_once_and_the_notice_goes(capsys):
    """A numba compile (a cache miss: the first run after an install) prints the notice,
    once however many kernels compile; the listener is gone after the block, and quiet
    runs print nothing."""
    from numba import njit

    from rehearsal.cli import _announce_compiles

    def fresh():  # a new function each time: always a compile, never a cache hit
        return njit(lambda x: x + 1)

    with _announce_compiles():
        fresh()(1)
        fresh()(2.0)
    err = capsys.readouterr().err
    assert err.count("rehearse: compiling kernels, once after install (about ") == 1, err
    fresh()(3)
    with _announce_compiles(quiet=True):
        fresh()(4)
    assert capsys.readouterr().err == ""


def test_the_notice_gives_the_shorter_estimate_while_the_compile_helper_runs(capsys, monkeypatch):
    """With rehearsal.precompile's helper compiling the later kernels on a second core, the
    run compiles only the settle kernels itself: the notice says the shorter estimate."""
    from numba import njit

    from rehearsal import cli, precompile

    for helping, about in ((True, cli.FIRST_RUN_COMPILE_HELPED_S), (False, cli.FIRST_RUN_COMPILE_S)):
        monkeypatch.setattr(precompile, "helping", lambda h=helping: h)
        with cli._announce_compiles():
            njit(lambda x: x + 1)(1)  # a new function: a compile
        assert f"(about {about} s)" in capsys.readouterr().err
    assert cli.FIRST_RUN_COMPILE_HELPED_S < cli.FIRST_RUN_COMPILE_S


def test_the_console_script_is_main_then_freezes_the_collector(seq, monkeypatch):
    """``rehearse`` (cli.entry): main's exit status, and what is alive at the end moved out
    of the garbage collector's reach (the exit frees it), for main's success and failure."""
    import gc

    from rehearsal.cli import entry

    good, bad = str(seq("DRIVE distance=1\n")), str(seq("DRIVE distance=oops\n", "bad.seq"))
    try:
        for path, status in ((good, 0), (bad, 2)):
            gc.unfreeze()
            monkeypatch.setattr(sys, "argv", ["rehearse", "check", path])
            assert gc.get_freeze_count() == 0
            assert entry() == status == main(["check", path])
            assert gc.get_freeze_count() > 0
    finally:
        gc.unfreeze()
    # the installed command runs it
    text = subprocess.run([sys.executable, "-m", "rehearsal", "check", good], capture_output=True, text=True, check=False)
    assert text.returncode == 0 and "1 commands" in text.stdout
