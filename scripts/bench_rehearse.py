#!/usr/bin/env python
"""Benchmark: quick-sim of a 100 m drive (DRIVE/ARC mix) on rough terrain, end to end.

Prints and writes JSON (--json PATH). Figures are medians over --repeat runs:
- rehearse_s: rehearsal.rehearse(sequence, terrain) with the terrain loaded
  (parse, settle every 2 cm, alerts, body-collision checks, report);
- with_outputs_s: the same writing report.json, telemetry.mcap and the plots (where the
  outputs' forked helper is usable, rehearsal.outputs.forked: two cores or more, it writes
  telemetry.mcap and navmap.png on a second core; with_outputs_one_process_s is then the
  same in one process, REHEARSAL_SERIAL_OUTPUTS=1, interleaved: the one-core figure);
- outputs_s: each output on its own, written from the last run's report by the
  functions rehearsal.outputs calls, with the same arguments: report.json
  (json.dumps of report.to_dict()), telemetry.mcap (rehearsal.outputs.telemetry.write_mcap),
  path.png (rehearsal.outputs.plots.plot_path), attitude.png (rehearsal.outputs.plots.plot_attitude)
  and navmap.png (rehearsal.outputs.navmap_plot.plot_navmap, the map made once beforehand);
  outputs_cpu_s the same in CPU time of this process, with_outputs_cpu_s and
  rehearse_cpu_s likewise (a loaded machine's wall clock blurs what this process costs);
- terrain_load_s: loading the terrain from its npz file.
The first run (numba compilation, model build) is reported apart as warm_up_s.
With --slip-table (a path or "default") it also times rehearse() with that table in
the same session (slip_rehearse_s) and reports the overhead of the slip adjustment
(slip_overhead: slip_rehearse_s / rehearse_s - 1), and the same in process CPU time
(rehearse_cpu_s, slip_rehearse_cpu_s, slip_overhead_cpu).
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from rehearsal import Terrain, rehearse, second_core  # noqa: E402
from rehearsal.outputs import forked
from rehearsal.outputs.forked import SERIAL_ENV
from rehearsal.outputs.plots import plot_attitude, plot_path  # noqa: E402
from rehearsal.outputs.telemetry import write_mcap  # noqa: E402

SEQUENCE = "\n".join(["DRIVE distance=6", "ARC radius=5 length=4"] * 10) + "\n"  # 100 m
TERRAIN = "rocks:k=0.04,seed=11,size=60,resolution=0.05,roughness=0.01,dmax=0.3"  # rocks the rover drives over


def time_outputs(report, terrain, out: Path, repeat: int) -> tuple[dict[str, float], dict[str, float]]:
    """Median wall and CPU seconds of each output, written as rehearsal.outputs.write_outputs
    writes it."""
    from fsw_stubs.nav import NavMap
    from rehearsal.outputs.navmap_plot import plot_navmap

    out.mkdir(parents=True, exist_ok=True)
    navmap = NavMap.from_terrain(terrain)
    timeline = report.states.get("quick") or report.states.get("deep") or []
    others = {k: v for k, v in report.states.items() if k != "quick"}
    writers = {
        "report.json": lambda path: path.write_text(json.dumps(report.to_dict(), indent=2) + "\n"),
        "telemetry.mcap": lambda path: write_mcap(
            path, timeline, report.alerts, sequence_name=report.sequence, terrain_name=report.terrain,
            mode=report.mode, extra_timelines=others),
        "path.png": lambda path: plot_path(path, terrain, timeline, report.alerts,
                                           title=f"{report.sequence} ({report.mode}-sim)", others=others),
        "attitude.png": lambda path: plot_attitude(path, timeline, report.alerts),
        "navmap.png": lambda path: plot_navmap(path, terrain, navmap, timeline, report.alerts),
    }
    times: dict[str, list[float]] = {name: [] for name in writers}
    cpu: dict[str, list[float]] = {name: [] for name in writers}
    for _ in range(repeat):
        for name, write in writers.items():
            t, c = time.perf_counter(), time.process_time()
            write(out / name)
            times[name].append(time.perf_counter() - t)
            cpu[name].append(time.process_time() - c)
    return ({name: statistics.median(values) for name, values in times.items()},
            {name: statistics.median(values) for name, values in cpu.items()})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", default="bench_rehearse.json")
    ap.add_argument("--slip-table", default=None, help="also time quick-sim with this slip table (path or 'default')")
    args = ap.parse_args()

    work = Path(tempfile.mkdtemp())
    npz = Terrain.load(TERRAIN).save(work / "terrain.npz")
    t = time.perf_counter()
    report = rehearse(SEQUENCE, npz)
    warm_up = time.perf_counter() - t
    loads, runs, with_out, runs_cpu, with_out_cpu, serial, serial_cpu = [], [], [], [], [], [], []
    helper = forked.usable()  # with_outputs_s then has the outputs' helper on a second core
    load_before = os.getloadavg()[0]
    for k in range(args.repeat):
        t = time.perf_counter()
        terrain = Terrain.load(npz)
        loads.append(time.perf_counter() - t)
        t, c = time.perf_counter(), time.process_time()
        report = rehearse(SEQUENCE, terrain)
        runs.append(time.perf_counter() - t)
        runs_cpu.append(time.process_time() - c)
        t, c = time.perf_counter(), time.process_time()
        rehearse(SEQUENCE, terrain, out=work / f"out{k}")
        with_out.append(time.perf_counter() - t)
        with_out_cpu.append(time.process_time() - c)
        if helper:  # and in one process, interleaved (the one-core figure)
            os.environ[SERIAL_ENV] = "1"
            try:
                t, c = time.perf_counter(), time.process_time()
                rehearse(SEQUENCE, terrain, out=work / f"serial{k}")
                serial.append(time.perf_counter() - t)
                serial_cpu.append(time.process_time() - c)
            finally:
                del os.environ[SERIAL_ENV]
    slip_runs, slip_cpu, plain_cpu = [], [], []
    if args.slip_table:
        rehearse(SEQUENCE, terrain, slip_table=args.slip_table)  # warm: the table and the second settle
        for _ in range(args.repeat):  # interleaved with plain runs, so machine load hits both alike
            t, c = time.perf_counter(), time.process_time()
            rehearse(SEQUENCE, terrain, slip_table=args.slip_table)
            slip_runs.append(time.perf_counter() - t)
            slip_cpu.append(time.process_time() - c)
            t, c = time.perf_counter(), time.process_time()
            rehearse(SEQUENCE, terrain)
            runs.append(time.perf_counter() - t)
            plain_cpu.append(time.process_time() - c)
    outputs, outputs_cpu = time_outputs(report, terrain, work / "outputs", args.repeat)
    samples = len(report.states["quick"])
    path = sum(abs(c.quick.get("distance_m", 0.0)) for c in report.commands)
    result = {
        "sequence": "10 x (DRIVE 6 m, ARC r=5 m l=4 m)", "terrain": TERRAIN, "path_m": path,
        "samples": samples, "alerts": len(report.alerts), "warm_up_s": warm_up,
        "rehearse_s": statistics.median(runs), "with_outputs_s": statistics.median(with_out),
        "outputs_s": outputs, "terrain_load_s": statistics.median(loads), "repeat": args.repeat,
        "rehearse_cpu_s": statistics.median(runs_cpu), "with_outputs_cpu_s": statistics.median(with_out_cpu),
        "outputs_cpu_s": outputs_cpu, "load_average": [load_before, os.getloadavg()[0]],
        "cores": second_core.cores(), "outputs_helper": helper,
    }
    if serial:
        result["with_outputs_one_process_s"] = statistics.median(serial)
        result["with_outputs_one_process_cpu_s"] = statistics.median(serial_cpu)
    if slip_runs:
        result["slip_table"] = args.slip_table
        result["slip_rehearse_s"] = statistics.median(slip_runs)
        result["slip_overhead"] = result["slip_rehearse_s"] / result["rehearse_s"] - 1.0
        # CPU time of this process: what a loaded machine's wall clock blurs
        result["rehearse_cpu_s"] = statistics.median(plain_cpu)
        result["slip_rehearse_cpu_s"] = statistics.median(slip_cpu)
        result["slip_overhead_cpu"] = result["slip_rehearse_cpu_s"] / result["rehearse_cpu_s"] - 1.0
    print(f"quick-sim of a {path:.0f} m drive ({samples} settled poses) on {TERRAIN}")
    print(f"  rehearse():            {result['rehearse_s']:.3f} s (median of {args.repeat}; "
          f"CPU {result['rehearse_cpu_s']:.3f} s)")
    if slip_runs:
        print(f"  with slip table {args.slip_table}: {result['slip_rehearse_s']:.3f} s "
              f"({100 * result['slip_overhead']:+.1f} %); CPU {result['slip_rehearse_cpu_s']:.3f} s against "
              f"{result['rehearse_cpu_s']:.3f} s ({100 * result['slip_overhead_cpu']:+.1f} %)")
    print(f"  with all outputs:      {result['with_outputs_s']:.3f} s (CPU {result['with_outputs_cpu_s']:.3f} s"
          + (", this process; the outputs' helper on a second core)" if helper else ", one process)"))
    if serial:
        print(f"  with all outputs, one process: {result['with_outputs_one_process_s']:.3f} s "
              f"(CPU {result['with_outputs_one_process_cpu_s']:.3f} s)")
    for name, seconds in outputs.items():
        print(f"    {name + ':':20s} {seconds:.3f} s (CPU {outputs_cpu[name]:.3f} s)")
    print(f"  terrain load (npz):    {result['terrain_load_s']:.3f} s")
    print(f"  first run (compile):   {warm_up:.3f} s")
    print(f"  load average {load_before:.1f} before, {os.getloadavg()[0]:.1f} after")
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print(f"  wrote {args.json}")


if __name__ == "__main__":
    main()
