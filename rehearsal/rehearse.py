"""Sequence rehearsal: simple-sim, quick-sim and deep-sim of a command sequence
(seed, section 2.4), and the report a rover planner reads.

1. simple-sim: parse the sequence (every argument checked), load the terrain,
   set the initial state (the rover settled at START).
2. quick-sim: every command through :class:`rehearsal.quick.engine.QuickSim`.
3. deep-sim (``mode="deep"|"both"``): the same commands through
   :class:`rehearsal.deep.engine.DeepSim`, the flight-software stand-ins driving the
   MuJoCo rover; with ``both``, each command's quick and deep results compared.

Timing. A command without a time tag starts when the previous one ends; ``A t``
starts it at t from the sequence start (a previous command still running is an
OVERLAP); ``R t`` starts it t after the previous one ends. A predicted duration
past ``timeout=`` is WINDOW_EXCEEDED.

A failure inside a simulator never loses what was already rehearsed: the
command that failed gets an alert (SIM_UNSTABLE for deep-sim) and the
rehearsal stops there with its report and outputs.
"""
from __future__ import annotations

import functools
import gc
import logging
from dataclasses import replace
from pathlib import Path

import numpy as np

from rehearsal import alerts as A
from rehearsal.alerts import AlertThresholds, Code
from rehearsal.errors import ArgumentError, RehearsalError, seed_value
from rehearsal.outputs.report import CommandRecord, Report
from rehearsal.sequence import Command, Sequence, parse_source
from rehearsal.model.terrain import Terrain

log = logging.getLogger(__name__)

MODES = ("quick", "deep", "both")
#: Least wall time between two progress updates within a deep-sim command (s): a terminal
#: line a few times a second, whatever the simulator's update rate.
PROGRESS_INTERVAL_S = 0.5


class _DeepProgress:
    """Progress within a command, in sim seconds, on the rehearsal's progress bar (a tqdm
    over the commands): "deep-sim DRIVE line 12: 34.0 / 78.0 s", the second figure quick-sim's
    duration of the command (``--mode both``), else its timeout. Installed as
    :attr:`rehearsal.deep.engine.DeepSim.progress`; at most one update per
    :data:`PROGRESS_INTERVAL_S` of wall time."""

    def __init__(self, bar):
        import time

        self.bar, self.clock, self.expected, self.last = bar, time.monotonic, None, None

    def start(self, expected: float | None) -> None:
        self.expected, self.last = expected, self.clock()

    def __call__(self, command, elapsed: float) -> None:
        now = self.clock()
        if self.last is not None and now - self.last < PROGRESS_INTERVAL_S:
            return
        self.last = now
        of = f" / {self.expected:.1f} s" if self.expected is not None else " s"
        self.bar.set_postfix_str(f"deep-sim {command.name} line {command.line}: {elapsed:.1f}{of}", refresh=True)

    def done(self) -> None:
        self.bar.set_postfix_str("", refresh=False)


def _terrain(terrain) -> Terrain:
    if terrain is None:
        from rehearsal.examples import default_terrain

        terrain = default_terrain()
    return Terrain.load(terrain)


def _sequence_name(seq: Sequence) -> str:
    return Path(seq.source).name if seq.source not in ("<string>", "<bytes>") else seq.source


def start_time(cmd: Command, previous_end: float) -> tuple[float, A.Alert | None]:
    """When `cmd` starts, and the OVERLAP alert if its absolute time tag falls
    while the previous command still runs."""
    tag = cmd.time_tag
    if tag.kind == "A":
        if tag.seconds < previous_end - 1e-9:
            return previous_end, A.error(
                Code.OVERLAP, cmd, f"{cmd.name} is tagged to start at {tag} but the previous command runs until "
                f"{previous_end:.1f} s ({previous_end - tag.seconds:.1f} s of overlap); it starts when that one ends")
        return float(tag.seconds), None
    if tag.kind == "R":
        return previous_end + float(tag.seconds), None
    return previous_end, None


def window_alert(cmd: Command, duration: float) -> A.Alert | None:
    if cmd.timeout is not None and duration > cmd.timeout + 1e-9:
        return A.error(Code.WINDOW_EXCEEDED, cmd, f"{cmd.name} needs {duration:.1f} s, past its timeout of "
                       f"{cmd.timeout:g} s: the rover would stop it unfinished")
    return None


#: Allocations between two young-generation garbage collections while a rehearsal runs
#: (Python's default is 700). A rehearsal makes hundreds of thousands of short-lived
#: objects (states, messages, matplotlib artists) and almost no reference cycles; with the
#: default, collecting them is ~4 % of a quick-sim run from a shell (0.14 s, the bundled
#: example), each collection also walking the young survivors of the imports.
GC_YOUNG_THRESHOLD = 20_000


def _paced_collections(run):
    """Run ``run`` with the young-generation threshold raised to :data:`GC_YOUNG_THRESHOLD`
    (never lowered), restored afterwards: the same collections, less often."""
    @functools.wraps(run)
    def paced(*args, **kwargs):
        old = gc.get_threshold()
        if old[0] >= GC_YOUNG_THRESHOLD or not gc.isenabled():
            return run(*args, **kwargs)
        gc.set_threshold(GC_YOUNG_THRESHOLD, *old[1:])
        try:
            return run(*args, **kwargs)
        finally:
            if gc.get_threshold()[0] == GC_YOUNG_THRESHOLD:  # unless the run set its own
                gc.set_threshold(*old)
    return paced


@_paced_collections
def rehearse(sequence, terrain=None, *, mode: str = "quick", rover: str = "opportunity", soil="rigid",
             slip_table=None, out=None, video: bool = False, seed: int | None = None, progress: bool | None = None,
             thresholds: AlertThresholds | None = None, epoch: str | None = None, visodom=None,
             video_size=None, video_fps=None, video_speed=None, camera=None) -> Report:
    """Rehearse `sequence` (a path, text or parsed Sequence) on `terrain` (a
    Terrain, path or generator spec; default the bundled example terrain).

    ``soil`` (a name, a soil file or a :class:`rehearsal.deep.soil.Soil`; default
    ``"rigid"``) is deep-sim's wheel-soil model (:mod:`rehearsal.deep.soil`).
    ``epoch`` (an ISO 8601 time or ``sol=N``, :mod:`rehearsal.outputs.epoch`) is when the
    sequence starts, the time base of ``telemetry.mcap``.
    ``visodom`` (a :class:`fsw_stubs.visodom.VisodomParams`; default the rover's) is
    deep-sim's visual-odometry sensor: its noise and failure rate (quick-sim's VO is exact).
    `slip_table` (None or "none": kinematic, no slip; "default"; a packaged table's name;
    a CSV path; a :class:`rehearsal.slip.tables.SlipTable`) slip-adjusts quick-sim's
    drives, and with deep-sim each drive's measured slip is compared with it
    (``comparison["slip"]``, SLIP_EXCEEDS_TABLE).

    Returns the :class:`Report`; its ``to_dict()`` is ``report.json``. Output
    files are written only when `out` is given; ``video=True`` adds rehearsal.mp4,
    shaped by `video_size` ("WxH"), `video_fps`, `video_speed` (playback speed-up,
    default: the run in under about 2 minutes) and `camera`
    (:mod:`rehearsal.outputs.video.cameras`)."""
    if mode not in MODES:
        raise ArgumentError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    video_options = None
    if video:  # bad video options are bad input: say so before simulating
        from rehearsal.outputs.video import VideoOptions

        video_options = VideoOptions.make(size=video_size, fps=video_fps, speed=video_speed, camera=camera)
    from rehearsal.model.constants import check_rover

    rover = check_rover(rover)
    seed = seed_value(seed)
    if thresholds is not None and not isinstance(thresholds, AlertThresholds):
        raise ArgumentError(f"thresholds must be an AlertThresholds or None, got {type(thresholds).__name__} "
                            f"{thresholds!r:.60}")
    # bad options are bad input: say so before anything runs
    from rehearsal.deep.soil import load_soil
    from rehearsal.outputs.epoch import parse_epoch
    from rehearsal.slip.tables import load_slip_table

    epoch_ns = parse_epoch(epoch, rover)
    soil = load_soil(soil)
    table = load_slip_table(slip_table)
    from fsw_stubs.visodom import VisodomParams

    if visodom is not None and not isinstance(visodom, VisodomParams):
        raise ArgumentError(f"visodom must be a fsw_stubs.visodom.VisodomParams or None, got {visodom!r:.60}")
    # 1. simple-sim
    seq = parse_source(sequence)
    terrain = _terrain(terrain)
    log.info("rehearsing %s (%d commands) on %s: %s-sim, %s, soil %s, slip table %s", _sequence_name(seq),
             len(seq.commands), terrain.name, mode, rover, soil.name, table.label if table else "none")
    thresholds = thresholds or AlertThresholds()
    report = Report(sequence=_sequence_name(seq), terrain=terrain.name, rover=rover, mode=mode, soil=soil.name)
    if table is not None:
        report.slip_table, report.slip_table_rows = table.label, table.rows()
    if out is not None:  # an unusable output folder is bad input: say so before simulating
        from rehearsal.outputs.writer import prepare_folder, remove_stale

        prepare_folder(out)
        remove_stale(Path(out))  # a run that starts: the previous run's set is no longer the folder's

    if mode in ("quick", "both"):  # first run after an install: the later kernels compile on a second core
        from rehearsal import precompile

        precompile.start()
    quick = deep = None
    kinematic = None  # quick-sim's no-slip path, pieces, when a slip table is used
    try:
        if mode in ("quick", "both"):
            from rehearsal.quick.engine import QuickSim

            quick = QuickSim(terrain, rover, thresholds=thresholds, slip_table=table)
            report.states["quick"] = [quick.start(seq.start)]
            if table is not None:
                kinematic = [np.asarray(report.states["quick"][0].pose.position[:2], float)[None]]
        if mode in ("deep", "both"):
            from rehearsal.deep.engine import DEFAULT_DEEPSIM_PARAMS, DeepSim

            from rehearsal.deep import arm as deepsim_arm, heads as deepsim_heads

            params = None if visodom is None else replace(DEFAULT_DEEPSIM_PARAMS, visodom=visodom)
            deep = DeepSim(terrain, rover, seed=seed, params=params, thresholds=thresholds, soil=soil)
            deepsim_arm.install(deep)  # the IDD controller, with its servo feed-forward during the reset too
            deepsim_heads.install(deep)
            deep.reset((seq.start.x, seq.start.y, seq.start.heading))
            report.states["deep"] = []
    except KeyboardInterrupt:  # SIGINT before the first command: a report that says so
        report.status = "interrupted"
        report.states = {k: v for k, v in report.states.items() if v}
        if out is not None:
            from rehearsal.outputs.writer import write_outputs

            write_outputs(report, out, terrain, video=False, rover=rover, epoch_ns=epoch_ns, sequence=seq)
        raise

    commands = seq.commands
    if progress is None:
        progress = False
    deep_progress = None
    if progress and (len(commands) > 1 or deep is not None):
        from tqdm import tqdm

        commands = tqdm(commands, desc="rehearsing", unit="cmd", leave=False)
        if deep is not None:  # within a command too: deep-sim's long drives
            deep_progress = deep.progress = _DeepProgress(commands)

    t_quick = t_deep = 0.0
    rows, slip_rows = [], []
    off_map = {"quick": False, "deep": False}  # per mode: is the rover off the map now
    for key in ("quick", "deep"):
        if report.states.get(key):
            _add(report, _off_map_alert(terrain, seq, None, report.states[key][-1], off_map, key))
    if deep is not None:
        _add(report, _off_map_alert(terrain, seq, None, deep.state(), off_map, "deep"))
    cmd = None
    marks = None
    try:
        for cmd in commands:
            marks = (len(report.commands), len(report.alerts), len(rows), len(slip_rows),
                     {k: len(v) for k, v in report.states.items()})  # to undo an unfinished command
            record = CommandRecord(cmd.index, cmd.line, cmd.name, 0.0, 0.0)
            report.commands.append(record)
            primary = None
            if quick is not None:
                t0, overlap = start_time(cmd, t_quick)
                outcome = quick.run(cmd, t0)
                report.states["quick"].extend(outcome.states[1:] if outcome.states[0].t == t0 else outcome.states)
                record.start_s, record.duration_s = t0, outcome.duration
                record.quick = {"end_pose": outcome.end.pose, **_details(outcome.details)}
                _add(report, overlap, *outcome.alerts, window_alert(cmd, outcome.duration))
                t_quick = t0 + outcome.duration
                primary = outcome
                if kinematic is not None and outcome.kinematic_path is not None:
                    kinematic.append(outcome.kinematic_path)
                _add(report, _off_map_alert(terrain, seq, cmd, report.states["quick"][-1], off_map, "quick",
                                            outcome.alerts))
            if deep is not None:
                t0, overlap = start_time(cmd, t_deep)
                if deep_progress is not None:
                    deep_progress.start(primary.duration if primary is not None else cmd.timeout)
                d = deep.run(cmd)
                if deep_progress is not None:
                    deep_progress.done()
                record.deep = _deep_record(d)
                samples = d.states[1:] if report.states["deep"] else d.states  # t = 0 repeats the last end
                report.states["deep"].extend(s.evolve(t=t0 + s.t) for s in samples)
                deep_alerts = [a if a.t is None else _shift(a, t0) for a in d.alerts]
                if quick is None:
                    record.start_s, record.duration_s = t0, d.duration
                    _add(report, overlap, *deep_alerts, window_alert(cmd, d.duration))
                else:
                    _add(report, *deep_alerts)
                t_deep = t0 + d.duration
                if not d.unstable:
                    _add(report, _off_map_alert(terrain, seq, cmd, d.end, off_map, "deep", d.alerts))
                if primary is not None:
                    rows.append(_compare(cmd, primary, d, thresholds))
                    _add(report, _divergence_alert(cmd, rows, thresholds, primary.states, d.states))
                if table is not None:
                    from rehearsal.slip.crosscheck import slip_row

                    row, alert = slip_row(cmd, d, table, thresholds)
                    if row is not None:
                        slip_rows.append(row)
                        if rows and rows[-1]["index"] == cmd.index:
                            rows[-1].update({k: row[k] for k in ("table_slip", "measured_slip")})
                    _add(report, alert)
                if getattr(d, "unstable", False):
                    break
            log.debug("command %d (line %d) %s: %.1f s from %.1f s", cmd.index, cmd.line, cmd.name,
                      record.duration_s, record.start_s)
            marks = None
    except KeyboardInterrupt:  # SIGINT: keep the commands finished so far, say so, then stop
        if marks is not None:
            n_cmd, n_alerts, n_rows, n_slip, n_states = marks
            del report.commands[n_cmd:], report.alerts[n_alerts:], rows[n_rows:], slip_rows[n_slip:]
            for k, n in n_states.items():
                del report.states[k][n:]
        report.status = "interrupted"
        _finish(report, deep, rows, slip_rows, kinematic)
        if out is not None:
            from rehearsal.outputs.writer import write_outputs

            write_outputs(report, out, terrain, video=False, rover=rover, epoch_ns=epoch_ns, sequence=seq)
        raise
    except RehearsalError as exc:  # the rover would reject this command: keep what was made
        _add(report, A.error(Code.COMMAND_REJECTED, cmd, f"{cmd.name} cannot be executed: {exc}; "
                             "the rehearsal stops here"))
    except Exception as exc:  # a simulator failed: keep what was made, say where it stopped
        log.debug("rehearsal stopped at command %s", cmd.index, exc_info=True)
        _add(report, A.error(Code.SIM_UNSTABLE, cmd, f"the rehearsal stopped at {cmd.name}: "
                             f"{type(exc).__name__}: {exc}"))
    if quick is not None:  # its clearance checker serves this process's next rehearsal
        quick.close()

    _finish(report, deep, rows, slip_rows, kinematic)
    if out is not None:
        from rehearsal.outputs.writer import write_outputs

        # quick-sim's navigation map of this terrain (hazard checks, autonav), where it made one,
        # is the one the outputs draw
        navmap = quick.mobility.made_navmap if quick is not None else None
        write_outputs(report, out, terrain, video=video, rover=rover, epoch_ns=epoch_ns, sequence=seq,
                      video_options=video_options, progress=bool(progress),
                      navmap=navmap)  # failures land in output_errors
        log.info("wrote %s to %s", ", ".join(sorted(report.files)) or "nothing", out)
    return report


def _finish(report: Report, deep, rows: list[dict], slip_rows: list[dict], kinematic) -> None:
    """Final poses, the comparison summary, the slip cross-check and the kinematic path."""
    if report.states.get("quick"):
        report.final_pose["quick"] = report.states["quick"][-1].pose
    if deep is not None and report.states.get("deep"):
        report.final_pose["deep"] = report.states["deep"][-1].pose
    elif deep is not None:
        report.final_pose["deep"] = deep.pose()
    if rows:
        report.comparison.update(_comparison_summary(rows))
    if slip_rows:
        report.comparison["slip"] = slip_rows
    if kinematic is not None:
        report.paths["kinematic"] = np.vstack(kinematic)


def _off_map_alert(terrain: Terrain, seq: Sequence, cmd: Command | None, state, off_map: dict, mode: str,
                   alerts=()) -> A.Alert | None:
    """OFF_MAP where the rover (any wheel, else its origin) is off the terrain map at the end
    of ``cmd`` (``None``: at START) in ``mode``, and was not off before: past the map the
    terrain is extrapolated, so nothing rehearsed there is known. A simulator's own
    OFF_MAP for the command (the wheel that left mid-drive) stands for it."""
    wheels = getattr(state, "wheel_centers", None)
    pts = np.asarray(wheels if wheels is not None else np.asarray(state.pose.position)[None], float)
    inside = terrain.contains_all(pts)
    was_off, off_map[mode] = off_map[mode], not inside
    if inside or was_off or any(a.code is Code.OFF_MAP for a in alerts):
        return None
    (x0, x1), (y0, y1) = terrain.bounds
    x, y = float(state.pose.position[0]), float(state.pose.position[1])
    where = (f"the rover is off the terrain map at x={x:.2f} m, y={y:.2f} m (map: x {x0:.1f}..{x1:.1f}, "
             f"y {y0:.1f}..{y1:.1f}); the terrain there is unknown")
    if cmd is None:
        line = seq.start.line or 0
        index = seq.commands[0].index if seq.commands else 0
        return A.Alert(A.Severity.ERROR, Code.OFF_MAP, line, index, f"START ({mode}-sim): {where}", 0.0)
    return A.error(Code.OFF_MAP, cmd, f"{cmd.name} ({mode}-sim) ends with {where}")


def _add(report: Report, *alerts) -> None:
    report.alerts.extend(a for a in alerts if a is not None)


def _shift(alert: A.Alert, t0: float) -> A.Alert:
    return replace(alert, t=alert.t + t0)


def _details(details: dict) -> dict:
    return {k: v for k, v in details.items() if k != "end_pose"}


def _deep_record(d) -> dict:
    rec = {"end_pose": d.end_pose, "duration_s": float(d.duration)}
    for key in ("slip", "status", "wheel_contacts", "contact_fraction", "details"):
        value = getattr(d, key, None)
        if value is not None:
            rec[key] = value
    return rec


def _compare(cmd: Command, quick_outcome, deep_outcome, thresholds: AlertThresholds) -> dict:
    from rehearsal.deep.compare import compare

    states = quick_outcome.states
    path = float(np.sum(np.hypot(np.diff([s.pose.position[0] for s in states]),
                                 np.diff([s.pose.position[1] for s in states])))) if len(states) > 1 else 0.0
    row = compare(quick_outcome.end.pose, deep_outcome.end_pose, quick_outcome.duration, deep_outcome.duration,
                  path, thresholds)
    return {"index": cmd.index, "line": cmd.line, "name": cmd.name, **row}


def _divergence_alert(cmd: Command, rows: list[dict], thresholds: AlertThresholds, quick_states=(),
                      deep_states=()) -> A.Alert | None:
    """QUICK_DEEP_DIVERGENCE where this command makes quick and deep part: its row
    diverges and its errors grew past a threshold since the last alerted command (a
    difference made earlier and carried along is not raised again on every command).

    The alert's time (where the outputs mark it) is quick-sim's first sample of the command
    farther from deep-sim's path than the row's position limit, added to the position error
    of the last alerted command (:func:`rehearsal.deep.compare.first_parting`); where the
    paths do not part so (heading or attitude alone), the command's end, where they were
    compared."""
    row = rows[-1]
    if not row.get("diverged"):
        return None
    alerted = [r for r in rows[:-1] if r.get("alerted")]
    last = alerted[-1] if alerted else {}
    if alerted:
        limits = {"position_error_m": row.get("position_limit_m", thresholds.divergence_position_floor),
                  "heading_error_deg": np.degrees(thresholds.divergence_heading),
                  "attitude_error_deg": np.degrees(thresholds.divergence_attitude)}
        if not any(row.get(k, 0.0) - last.get(k, 0.0) > v for k, v in limits.items()):
            return None
    row["alerted"] = True
    what = ", ".join(row.get("diverged_quantities", [])) or "pose"
    t = None
    if quick_states:
        from rehearsal.deep.compare import first_parting

        limit = row.get("position_limit_m", thresholds.divergence_position_floor) + last.get("position_error_m", 0.0)
        k = first_parting([s.pose.position[:2] for s in quick_states], [s.pose.position[:2] for s in deep_states],
                          limit) if deep_states else None
        t = float(quick_states[-1 if k is None else k].t)
    return A.warning(Code.QUICK_DEEP_DIVERGENCE, cmd, f"quick-sim and deep-sim part on {cmd.name} ({what}): "
                     f"position {row.get('position_error_m', float('nan')):.3f} m, heading "
                     f"{row.get('heading_error_deg', float('nan')):.2f} deg apart at its end", t)


def _comparison_summary(rows: list[dict]) -> dict:
    def worst(key):
        vals = [r[key] for r in rows if isinstance(r.get(key), (int, float))]
        return max(vals) if vals else None

    return {
        "commands": rows,
        "max_position_error_m": worst("position_error_m"),
        "max_heading_error_deg": worst("heading_error_deg"),
        "max_attitude_error_deg": worst("attitude_error_deg"),
        "diverged": [r["index"] for r in rows if r.get("diverged")],
    }
