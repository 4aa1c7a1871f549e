"""Hostile input (issue 13): one reproducer per defect class, each asserting the contract
(exit 0/1/2 with a message and no traceback, bounded memory, no silent wrong result,
outputs whole or marked as not)."""
from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from fsw_stubs.autonav import AutoNavParams
from fsw_stubs.mobility import ExecutiveParams
from fsw_stubs.nav import NavParams
from fsw_stubs.visodom import VisodomParams
from rehearsal import Terrain, rehearse
from rehearsal.alerts import AlertThresholds, Code
from rehearsal.cli import main
from rehearsal.errors import ArgumentError, OutputError, SequenceError, TerrainError
from rehearsal.model.terrain import limits
from rehearsal.outputs import writer
from rehearsal.outputs.report import CommandRecord, Report
from rehearsal.sequence import (
    MAX_COMMANDS, MAX_REPORTED_ERRORS, MAX_SEQUENCE_BYTES, MAX_TIME_TAG_S, check_errors, parse, read,
)

FLAT = "plane:size=24"
ROOT = Path(__file__).resolve().parents[1]


def strict_json(path: Path) -> dict:
    """Parse as strict JSON: NaN, Infinity and -Infinity are refused."""
    def refuse(name):
        raise AssertionError(f"non-strict JSON constant {name} in {path}")
    return json.loads(Path(path).read_text(), parse_constant=refuse)


def cli(*args, env=None, timeout=300):
    """The CLI in a fresh interpreter: (exit status, stdout, stderr)."""
    full_env = {**os.environ, **(env or {})}
    p = subprocess.run([sys.executable, "-m", "rehearsal", *args], capture_output=True, text=True, env=full_env,
                       timeout=timeout, cwd=ROOT)
    return p.returncode, p.stdout, p.stderr


def npz_with_header(path: Path, shape, dtype="<f8", data: bytes = b"", compression=zipfile.ZIP_DEFLATED,
                    extra=None) -> Path:
    """An .npz whose 'elevation' header claims ``shape`` while holding only ``data``."""
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": dtype, "fortran_order": False, "shape": tuple(shape)})
    with zipfile.ZipFile(path, "w", compression) as zf:
        zf.writestr("elevation.npy", buf.getvalue() + data)
        res = io.BytesIO()
        np.save(res, np.float64(0.05))
        zf.writestr("resolution.npy", res.getvalue())
        for name, arr in (extra or {}).items():
            b = io.BytesIO()
            np.save(b, arr)
            zf.writestr(f"{name}.npy", b.getvalue())
    return path


# --- 1. exit non-zero when the outputs were not written -------------------------------------

def test_out_folder_in_the_way_is_bad_input_before_rehearsing(seq, tmp_path, capsys):
    s = seq("DRIVE distance=0.5\n")
    out = tmp_path / "o"
    (out / "report.json").mkdir(parents=True)
    assert main(["run", str(s), "--terrain", FLAT, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "report.json" in err and "folder of that name" in err and "Traceback" not in err
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["run", str(s), "--terrain", FLAT, "--out", str(blocker / "sub"), "--quiet"]) == 2
    assert "cannot create output folder" in capsys.readouterr().err


def test_unwritable_out_folder_is_found_before_rehearsing(seq, tmp_path, monkeypatch, capsys):
    # root ignores chmod: a read-only or immutable folder is the probe's mkstemp failing
    def refuse(*a, **k):
        raise PermissionError(13, "Permission denied")
    monkeypatch.setattr(writer.tempfile, "mkstemp", refuse)
    calls = []
    monkeypatch.setattr("rehearsal.quick.engine.QuickSim.run", lambda *a, **k: calls.append(1))
    assert main(["run", str(seq("DRIVE distance=0.5\n")), "--terrain", FLAT, "--out", str(tmp_path / "ro"),
                 "--quiet"]) == 2
    assert "cannot write into output folder" in capsys.readouterr().err and not calls


def test_report_write_failure_is_non_zero_and_named(seq, tmp_path, monkeypatch, capsys):
    def broken(report):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(writer, "report_json", broken)
    out = tmp_path / "o"
    assert main(["run", str(seq("DRIVE distance=0.5\n")), "--terrain", FLAT, "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert f"{out / 'report.json'} not written" in err and "No space left" in err
    assert not (out / "report.json").exists() and not list(out.glob(".*partial*"))


def test_empty_out_is_refused(seq, capsys):
    assert main(["run", str(seq("DRIVE distance=0.5\n")), "--terrain", FLAT, "--out", "", "--quiet"]) == 2
    assert "--out is empty" in capsys.readouterr().err
    with pytest.raises(OutputError, match="empty"):
        writer.prepare_folder("  ")


# --- 2. wrong results with no alert ---------------------------------------------------------

def test_start_off_the_map_then_wait_is_off_map_in_quick(tmp_path):
    r = rehearse("START x=100 y=0 heading=0\nWAIT duration=5\n", FLAT)
    off = [a for a in r.alerts if a.code is Code.OFF_MAP]
    assert r.exit_status == 1 and len(off) == 1 and off[0].line == 1 and "x=100.00" in off[0].message


def test_rover_on_the_map_has_no_off_map():
    r = rehearse("START x=10 y=0 heading=0\nWAIT duration=5\n", FLAT)  # wheels within +-12 m
    assert not [a for a in r.alerts if a.code is Code.OFF_MAP] and r.exit_status == 0


def test_wait_after_leaving_the_map_is_not_repeated():
    r = rehearse("START x=100\nWAIT duration=1\nWAIT duration=1\n", FLAT)
    assert [a.code for a in r.alerts].count(Code.OFF_MAP) == 1


def test_deep_drive_blocked_by_a_step_is_stalled():
    """A 50 cm wall (2.5x MER's 20 cm step capability) blocks the drive. The front wheels
    jam against its near-vertical face and either spin there until the drive has run its
    distance by odometry (STALLED) or, on Coulomb friction up the face, ride up it until a
    rocker or bogie reaches its bumper stop (SUSPENSION_LIMIT, the executive stops the
    drive). Before the drives had their motors' inertia (mjcf/mer/README.md) the wheels
    chattered at the face and mostly spun there; now they carry their traction up it
    until the bogie reaches its stop. Either way an error, and the truth shows the rover
    did not pass while its wheels turned on."""
    r = rehearse("DRIVE distance=3\n", "step:height=0.5,x=1,size=10", mode="deep")
    blocked = [a for a in r.alerts if a.code in (Code.STALLED, Code.SUSPENSION_LIMIT)]
    assert r.exit_status == 1 and len(blocked) == 1 and blocked[0].severity.value == "error"
    details = r.commands[0].deep["details"]
    assert details["actual_distance_m"] < 0.5  # past 0.5 m the front wheels (0.62 m ahead) would be over its edge
    assert details["odometry_distance_m"] > details["actual_distance_m"] + 0.3  # slipping at the face first
    if blocked[0].code is Code.STALLED:
        assert details["odometry_distance_m"] > 1.5


def test_deep_drive_on_flat_ground_is_not_stalled():
    r = rehearse("DRIVE distance=1\n", "plane:size=10", mode="deep")
    assert not [a for a in r.alerts if a.code is Code.STALLED], r.summary()


def test_deep_start_off_the_map_is_off_map():
    r = rehearse("START x=100\nWAIT duration=2\n", FLAT, mode="deep")
    assert [a.code for a in r.alerts].count(Code.OFF_MAP) == 1 and r.exit_status == 1


# --- 3. bounded memory ----------------------------------------------------------------------

def test_npz_header_claiming_a_huge_map_is_refused_before_allocation(tmp_path):
    p = npz_with_header(tmp_path / "big.npz", (100_000, 100_000), data=b"\0" * 800)
    with pytest.raises(TerrainError, match=r"100000x100000 \(10000000000 elements\).*at most 25000000"):
        Terrain.load(p)


def test_npz_just_over_max_cells_is_refused_and_at_it_accepted_by_header(tmp_path):
    assert 5000 * 5000 == limits.MAX_CELLS
    with pytest.raises(TerrainError, match="5001x5001"):
        Terrain.load(npz_with_header(tmp_path / "a.npz", (5001, 5001)))
    # 5000 x 5000 passes the header check: the (short) data is what then fails, not the size
    with pytest.raises(TerrainError, match="cannot read"):
        Terrain.load(npz_with_header(tmp_path / "b.npz", (5000, 5000)))


def test_zip_bomb_is_refused(tmp_path):
    n = 2048  # 32 MB of float64 zeros: bzip2 packs it a million-fold
    p = npz_with_header(tmp_path / "bomb.npz", (n, n), data=bytes(8 * n * n), compression=zipfile.ZIP_BZIP2)
    with pytest.raises(TerrainError, match="expands .*-fold.*not a compressed array"):
        Terrain.load(p)


def test_member_larger_than_its_header_is_refused(tmp_path):
    p = npz_with_header(tmp_path / "lie.npz", (4, 4), data=bytes(8 * 16 + 10_000))
    with pytest.raises(TerrainError, match="stores .* bytes but its header says"):
        Terrain.load(p)


@pytest.mark.parametrize("dtype,why", [("<c16", "complex"), ("|O", "dtype object"), ("|b1", "dtype bool"),
                                       ("<U4", "dtype <U4")])
def test_npz_non_real_dtypes_are_refused_from_the_header(tmp_path, dtype, why):
    with pytest.raises(TerrainError, match=why):
        Terrain.load(npz_with_header(tmp_path / "d.npz", (3, 3), dtype=dtype))


def test_npz_oversized_side_fields_are_refused(tmp_path):
    ok = np.zeros((3, 3)).tobytes()
    with pytest.raises(TerrainError, match="'origin' is 3"):
        Terrain.load(npz_with_header(tmp_path / "o.npz", (3, 3), data=ok, extra={"origin": np.zeros(3)}))


def test_absurd_rock_specs_are_refused():
    with pytest.raises(TerrainError, match=r"asks for about 3\.07e\+07 rocks, more than 500000"):
        Terrain.load("rocks:dmin=1e-6")
    t = Terrain.load("rocks:k=0.05,dmin=0.001,size=10")  # small rocks, a bounded count
    assert 20_000 < len(t.rocks) < 40_000


def test_small_dmin_diameters_follow_golombek():
    """The Pareto proposal used below PARETO_BELOW samples the same law as the exponential one."""
    from rehearsal.model.terrain.rocks import PARETO_BELOW, golombek_number_density, golombek_q, \
        sample_rock_diameters

    k, dmin = 0.05, 1e-3
    assert golombek_q(k) * dmin < PARETO_BELOW
    d = sample_rock_diameters(k, 200_000, np.random.default_rng(3), dmin)
    assert d.min() >= dmin
    for D in (2 * dmin, 10 * dmin, 100 * dmin):
        expected = golombek_number_density(k, D) / golombek_number_density(k, dmin)
        assert abs(np.mean(d >= D) - expected) < 4 * np.sqrt(expected / len(d)) + 1e-4


def test_arc_of_tiny_radius_is_rejected_not_sampled_forever():
    t0 = time.perf_counter()
    r = rehearse("ARC radius=0.001 length=100\n", FLAT)
    assert time.perf_counter() - t0 < 60
    (a,) = [a for a in r.alerts if a.code is Code.COMMAND_REJECTED]
    assert "MAX_SAMPLES_PER_COMMAND" in a.message and r.exit_status == 1


def test_sequence_command_cap(seq, capsys):
    assert MAX_COMMANDS == 10_000  # the documented value (README, sequence.MAX_COMMANDS)
    text = "WAIT duration=1\n" * 10_001
    with pytest.raises(SequenceError, match="more than 10000 commands") as e:
        parse(text)
    assert e.value.line == 10_001
    assert len(parse("WAIT duration=1\n" * 10_000)) == 10_000


def test_sequence_byte_cap(seq, tmp_path):
    assert MAX_SEQUENCE_BYTES == 2 * 1024 * 1024  # the documented 2 MiB
    p = tmp_path / "big.seq"
    p.write_bytes(b"#" * (2 * 1024 * 1024 + 1))
    with pytest.raises(SequenceError, match="larger than 2097152 bytes"):
        read(p)
    p.write_bytes(b"#" * (2 * 1024 * 1024))
    assert len(read(p)) == 2 * 1024 * 1024


def test_check_lists_a_bounded_number_of_errors(seq, capsys):
    assert MAX_REPORTED_ERRORS == 100  # the documented value
    assert main(["check", str(seq("BOGUS\n" * 300))]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 101 and err[-1] == "rehearse: error: ... and 200 more"
    assert main(["check", str(seq("BOGUS\n" * 100))]) == 2
    assert len(capsys.readouterr().err.splitlines()) == 100  # exactly the cap: no "... and 0 more"
    errors, total = check_errors("BOGUS\n" * 300)
    assert len(errors) == 100 and total == 300
    # past the cap the errors are only counted (no near-miss search); the listed ones keep
    # their hints, and so does every later parse
    errors, total = check_errors("DRIV\n" * 150)
    assert total == 150 and "did you mean DRIVE?" in str(errors[-1])
    with pytest.raises(SequenceError, match="did you mean DRIVE"):
        parse("DRIV")


def test_check_dev_zero_is_refused_by_size():
    rc, out, err = cli("check", "/dev/zero", timeout=120)
    assert rc == 2 and "larger than" in err and "Traceback" not in err


# --- 4. tracebacks --------------------------------------------------------------------------

def test_negative_seed_is_bad_input(seq, capsys):
    assert main(["run", str(seq("WAIT duration=1\n")), "--terrain", FLAT, "--seed", "-1", "--quiet"]) == 2
    assert "seed must be an integer >= 0, got -1" in capsys.readouterr().err
    with pytest.raises(ArgumentError, match="seed"):
        rehearse("WAIT duration=1", FLAT, seed=1.5)


def test_tiny_drive_rehearses_correctly():
    r = rehearse("DRIVE distance=1e-12\n", FLAT)
    assert r.exit_status == 0 and not r.alerts
    assert abs(r.final_pose["quick"].position[0]) < 1e-9


def test_check_needs_no_rendering():
    rc, out, err = cli("check", str(ROOT / "rehearsal/examples/approach_and_contact.seq"),
                       env={"MUJOCO_GL": "bogus"}, timeout=120)
    assert rc == 0 and "OK" in out and "Traceback" not in err


# --- 5. outputs that lie --------------------------------------------------------------------

def test_failed_output_leaves_no_stale_file(seq, tmp_path, monkeypatch):
    out = tmp_path / "o"
    s = seq("DRIVE distance=0.5\n")
    rehearse(s, FLAT, out=out)
    (out / "rehearsal.mp4").write_bytes(b"an older run's video")
    assert (out / "telemetry.mcap").stat().st_size > 1000

    def broken(path, *a, **k):
        Path(path).write_bytes(b"42 bytes of a half-written MCAP..........")
        raise OverflowError("time out of range")
    monkeypatch.setattr("rehearsal.outputs.telemetry.write_mcap", broken)
    r = rehearse(s, FLAT, out=out)
    assert "telemetry.mcap" in r.output_errors and not (out / "telemetry.mcap").exists()
    assert not (out / "rehearsal.mp4").exists()  # the previous run's, not rewritten: removed
    assert not list(out.glob(".*partial*")) and (out / "report.json").exists()
    assert oct((out / "report.json").stat().st_mode & 0o777) == oct(0o666 & ~_umask())


def _umask():
    m = os.umask(0)
    os.umask(m)
    return m


def test_out_of_range_time_tag_is_a_parse_error_and_keeps_the_last_good_run(seq, tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", str(seq("DRIVE distance=0.5\n")), "--terrain", FLAT, "--out", str(out), "--quiet"]) == 0
    good = (out / "telemetry.mcap").read_bytes()
    assert main(["run", str(seq("A 999999999:00:00 WAIT duration=1\n", "late.seq")), "--terrain", FLAT,
                 "--out", str(out), "--quiet"]) == 2
    assert "past the latest time tag" in capsys.readouterr().err
    assert (out / "telemetry.mcap").read_bytes() == good
    parse(f"A {int(MAX_TIME_TAG_S // 3600)}:00:00 WAIT duration=1")  # ten sols is at the limit: accepted


def test_sigint_writes_an_interrupted_report_and_exits_130(tmp_path):
    s = tmp_path / "long.seq"
    s.write_text("DRIVE distance=2\nDRIVE distance=-2\n" * 2000)
    out = tmp_path / "o"
    # the child takes SIGINT as a terminal's Ctrl-C, also where this test runs with SIGINT
    # ignored (a background job of a shell without job control), which it would inherit
    p = subprocess.Popen([sys.executable, "-m", "rehearsal", "run", str(s), "--terrain", "plane:size=10",
                          "--out", str(out), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, cwd=ROOT, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    deadline = time.monotonic() + 240
    while not out.exists() and time.monotonic() < deadline and p.poll() is None:
        time.sleep(0.2)  # the folder appears once parsing and the terrain are done
    time.sleep(3.0)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=240)
    assert p.returncode == 130, err
    assert "Traceback" not in err and "interrupted" in err
    report = strict_json(out / "report.json")
    assert report["status"] == "interrupted"
    n = len(report["commands"])
    assert 0 < n < 4000 and [c["index"] for c in report["commands"]] == list(range(n))
    assert all("quick" in c for c in report["commands"])  # every command kept is a finished one


# --- 6. values JSON cannot hold -------------------------------------------------------------

def test_elevation_outside_the_physical_range_is_refused():
    e = np.zeros((4, 4))
    e[1, 2] = 1e300
    with pytest.raises(TerrainError, match=r"1e\+300 m at index \(1, 2\) is outside \+-10000 m"):
        Terrain.from_array(e, 0.1)
    e[1, 2] = -limits.MAX_ABS_ELEVATION
    Terrain.from_array(e, 0.1)  # the limit itself is accepted


def test_complex_elevation_is_refused():
    with pytest.raises(TerrainError, match="complex"):
        Terrain.from_array(np.zeros((3, 3)) + 1j, 0.1)


def test_report_is_strict_json_with_nulls():
    r = Report("s", "t", "opportunity", "deep")
    r.commands.append(CommandRecord(0, 1, "DRIVE", 0.0, float("nan"), deep={"slip": float("inf"), "v": [np.nan]}))
    d = json.loads(r.to_json(), parse_constant=lambda c: pytest.fail(c))
    assert d["commands"][0]["duration_s"] is None and d["commands"][0]["deep"] == {"slip": None, "v": [None]}
    assert d["status"] == "complete"


# --- 7. the Python API's edges --------------------------------------------------------------

def test_api_edges():
    from rehearsal import idd

    with pytest.raises(ArgumentError, match="thresholds must be an AlertThresholds"):
        rehearse("WAIT duration=1", FLAT, thresholds="x")
    with pytest.raises(ArgumentError, match="tilt_error must be a finite number"):
        AlertThresholds(tilt_error=float("nan"))
    with pytest.raises(ArgumentError, match="standoff must be >= 0 m"):
        idd.ik_normal([0.8, 0.0, 0.2], [0, 0, -1], "MI", -1)
    with pytest.raises(ArgumentError, match=r"finite, got nan at index \(0,\) \(q1\)"):
        idd.fk([np.nan] * 5, "MI")
    with pytest.raises(ArgumentError, match=r"got inf at index \(1, 3\) \(q4\)"):
        idd.fk([[0.0] * 5, [0, 0, 0, np.inf, 0]], "MI")
    q = np.array([0.1, -0.4, 1.2, 0.3, 0.0])
    good = idd.fk(q, "MI")
    b = idd.ik_batch([[np.nan, 0, 0], good.position, good.position], [0, good.az, np.inf],
                     [1.0, good.el, good.el], "MI")
    assert not b.reachable[0].any() and not b.valid[0].any() and np.all(b.margin[0] == -np.inf)
    assert b.valid[1].any() and not b.reachable[2].any()
    with pytest.raises(ArgumentError, match="not int 3"):
        rehearse(3, FLAT)


# --- 8. writes outside the output folder ----------------------------------------------------

def test_numba_cache_goes_to_the_user_cache_folder(tmp_path):
    code = "import os, rehearsal, numba; print(os.environ['NUMBA_CACHE_DIR']); print(numba.config.CACHE_DIR)"
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout
    want = str(tmp_path / "cache" / "mer-rehearsal" / "numba")
    assert out.split() == [want, want]
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "mine")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True).stdout
    assert out.split() == [str(tmp_path / "mine")] * 2


@pytest.mark.parametrize("params, field, value, named", [
    (NavParams, "cell_size", 0.0, "nav parameter cell_size must be finite and > 0, got 0.0"),
    (NavParams, "view_range", "far", "nav parameter view_range must be finite and > 0, got 'far'"),
    (ExecutiveParams, "limit_floor", float("nan"),
     "executive parameter limit_floor must be finite and >= 0, got nan"),
    (AutoNavParams, "max_unknown_fraction", 1.5,
     "autonav parameter max_unknown_fraction must be in [0, 1], got 1.5"),
    (VisodomParams, "sigma_floor", -1e-3,
     "visual-odometry parameter sigma_floor must be finite and >= 0, got -0.001"),
])
def test_flight_software_parameter_ranges_name_the_field_and_value(params, field, value, named):
    """Every stand-in's parameter set refuses an out-of-range or non-numeric field by name
    (one validator, rehearsal.errors.check_ranges, serves them all)."""
    with pytest.raises(ArgumentError) as e:
        params(**{field: value})
    assert str(e.value) == named
