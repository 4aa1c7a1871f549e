#!/usr/bin/env python
"""Deep-sim benchmark: wheel-terrain contact settings, speed and stability.

The measurements behind ``rehearsal.deep.engine.ContactSettings`` (see that module's
docstring). Every case drives Opportunity straight at 5 cm/s (open loop, all six
wheels at 0.05 / R_w rad/s) from a settled start on a terrain, and reports:

* speed: steps/s and real-time factor (simulated s per s), CPU time of this process
  (one core; the machine may be shared) and wall time;
* contacts: wheel-height-field contacts per wheel, mean and max per step, and the
  steps where a wheel-field pair reached MuJoCo's cap of 50 contacts per pair;
* stability: MuJoCo warnings, largest penetration (mm), largest differential drift
  ``|rocker_left + rocker_right|`` (deg);
* accuracy: the end position against the same wheel shape at 2 ms (mm).

Sections: (1) wheel shape x time step x impratio on the bundled terrain
(``rehearsal/examples/meridiani_patch.npz``, 5 cm cells); (2) height-field
resolution (the bundled terrain resampled from 0.5 to 20 cm cells); (3) the disk model:
the settled elevation across a 10 deg lateral slope, deep (each shape) against
quick-sim's :func:`rehearsal.kinematics.settle.settle`; (4) creep at rest on a 20 deg slope;
(5) closed loop: :class:`rehearsal.deep.engine.DeepSim` with the flight-software
executive (DRIVE, ARC, TURN) and the quick-sim comparison; (6) soil: the same closed-loop
DRIVE on rigid ground and with the terramechanics model (:mod:`rehearsal.deep.soil`),
real-time factor (CPU, one core) and the time of the soil model itself per step; (7) cells:
the bundled example's six mobility commands (DRIVE, ARC, GOTO_WAYPOINT, TURN_TO, VISODOM,
GOTO_WAYPOINT with visual odometry) in closed loop with the executive, on the bundled
terrain at its 5 cm cells and resampled to 2 cm, the wheels on the height field
(``HFIELD_CONTACT``, the contact before the local ground) and on the local ground
(:mod:`rehearsal.deep.local_ground`, the default): real-time factor (CPU, one core, best
of ``--repeats``), contacts per wheel, and the end of every command against the height
field's; and the local ground placed every step (``local_every_step``) or every 16 steps, once
an update (``local_every_16``), instead of every 8, and without the terrain gate
(``local_no_gate``, :mod:`rehearsal.deep.part_gate`), each command's end also against the
default's;
(8) impratio: a 30 deg TURN in place on flat ground after a 1 m DRIVE, how far short of
its heading it ends on the height field (impratio 10) and on the local ground (10, 30, 100).

    python scripts/bench_deepsim.py [--quick] [--json PATH] [--only soil|cells] [--repeats N]
"""
from __future__ import annotations

import argparse
import json
import math
import os
import platform
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from rehearsal.deep.compare import compare  # noqa: E402
from rehearsal.deep.contact import HFIELD_CONTACT, ContactSettings, apply_contact_settings  # noqa: E402
from rehearsal.deep.engine import DeepSim, DeepSimParams  # noqa: E402
from rehearsal.deep.physics import RoverPhysics  # noqa: E402
from rehearsal.model.rover import load_rover  # noqa: E402
from rehearsal.model.scene import build_model  # noqa: E402
from rehearsal.kinematics.settle import settle  # noqa: E402
from rehearsal.model.terrain import Terrain  # noqa: E402

BUNDLED = ROOT / "rehearsal" / "examples" / "meridiani_patch.npz"
SPEED = 0.05  # m/s, MER top speed
CAP = 50  # MuJoCo's contacts per geom pair with a height field


def rover_on(terrain: Terrain, settings: ContactSettings, start=(0.0, 0.0, 0.0)):
    """The rover settled on ``terrain``, MuJoCo stepping alone: the wheels on the height
    field whatever ``settings.wheel_ground`` says (sections 1-4 measure that contact)."""
    model = apply_contact_settings(build_model(terrain), settings)
    data = mujoco.MjData(model)
    phys = RoverPhysics(model, data, load_rover())
    phys.place(settle(terrain, *start), lift=0.002)
    for _ in range(int(round(0.5 / model.opt.timestep))):  # let the contacts find their depth
        mujoco.mj_step(model, data)
    phys.warning_counts = np.array(data.warning.number)
    return model, data, phys


def drive_case(terrain: Terrain, settings: ContactSettings, seconds: float, start=(0.0, 0.0, 0.0)) -> dict:
    """Open-loop straight drive: contact statistics step by step, then timing with nstep."""
    model, data, phys = rover_on(terrain, settings, start)
    rate = SPEED / load_rover().wheel_radius
    n = int(round(seconds / model.opt.timestep))
    state0 = (data.qpos.copy(), data.qvel.copy(), data.act.copy(), data.time)
    data.ctrl[phys.a_drive] = rate
    counts = np.zeros((n, 6), int)
    pen, drift = 0.0, 0.0
    for k in range(n):
        mujoco.mj_step(model, data)
        counts[k] = phys.contact_counts()
        if data.ncon:
            g = np.asarray(data.contact.geom)[: data.ncon]
            wheel = np.isin(g, phys.wheel_geoms).any(axis=1)
            if wheel.any():
                pen = max(pen, -float(np.min(np.asarray(data.contact.dist)[: data.ncon][wheel])))
        drift = max(drift, abs(float(data.qpos[phys.q_rocker].sum())))
    warnings = [mujoco.mjtWarning(i).name for i, w in enumerate(data.warning.number) if w]
    end = phys.pose().position.copy()
    # timing: the same drive again, stepped by MuJoCo alone
    best_cpu, best_wall = math.inf, math.inf
    for _ in range(2):
        data.qpos[:], data.qvel[:], data.act[:] = state0[0], state0[1], state0[2]
        data.time = state0[3]
        mujoco.mj_forward(model, data)
        c0, w0 = time.process_time(), time.perf_counter()
        mujoco.mj_step(model, data, nstep=n)
        best_cpu = min(best_cpu, time.process_time() - c0)
        best_wall = min(best_wall, time.perf_counter() - w0)
    return {
        "wheel_geom": settings.wheel_geom, "timestep": model.opt.timestep, "impratio": model.opt.impratio,
        "cells_m": terrain.resolution, "sim_s": seconds, "steps": n,
        "steps_per_s_cpu": round(n / best_cpu), "rtf_cpu": round(seconds / best_cpu, 1),
        "rtf_wall": round(seconds / best_wall, 1),
        "contacts_per_wheel_mean": round(float(counts.mean()), 2),
        "contacts_per_wheel_max": int(counts.max()),
        "steps_at_cap": int(np.count_nonzero((counts >= CAP).any(axis=1))),
        "wheels_without_contact_fraction": round(float(np.mean(counts == 0)), 3),
        "max_penetration_mm": round(1000 * pen, 3),
        "max_differential_drift_deg": round(math.degrees(drift), 4),
        "warnings": warnings, "end_xy": [round(float(v), 5) for v in end[:2]],
        "travel_m": round(float(np.hypot(*(end[:2] - np.array(start[:2])))), 4),
    }


def section_candidates(terrain, seconds, quick) -> list[dict]:
    rows = []
    geoms = ("cylinder", "ellipsoid", "sphere")
    steps = (0.002, 0.005, 1.0 / 128) if quick else (0.002, 0.004, 0.005, 1.0 / 128, 0.01)
    for geom in geoms:
        ref = None
        for dt in steps:
            for imp in ((1.0, 10.0) if geom == "ellipsoid" and dt == 1.0 / 128 else (10.0,)):
                row = drive_case(terrain, ContactSettings(wheel_geom=geom, timestep=dt, impratio=imp), seconds)
                if ref is None:
                    ref = np.array(row["end_xy"])
                row["end_vs_2ms_mm"] = round(1000 * float(np.linalg.norm(np.array(row["end_xy"]) - ref)), 2)
                rows.append(row)
                print(_fmt(row), flush=True)
    return rows


def resample(base: Terrain, cell: float, half: float) -> Terrain:
    x = np.arange(-half, half + 1e-9, cell)
    return Terrain.from_array(base.elevation_at(x[:, None], x[None, :]), cell, origin=(-half, -half),
                              name=f"{base.name}@{cell:g}m")


def section_resolution(base, seconds, quick) -> list[dict]:
    rows = []
    cells = (0.005, 0.01, 0.025, 0.05, 0.1, 0.2) if not quick else (0.025, 0.05, 0.1)
    for cell in cells:
        # fine grids on a smaller patch (the drive covers 1 m); the seconds drop for 5 mm
        terrain = resample(base, cell, 1.5 if cell < 0.008 else 3.0 if cell < 0.02 else 6.0)
        for geom in ("cylinder", "ellipsoid"):
            row = drive_case(terrain, ContactSettings(wheel_geom=geom), min(seconds, 5.0) if cell < 0.008 else seconds)
            rows.append(row)
            print(_fmt(row), flush=True)
    return rows


def section_disk_model() -> list[dict]:
    """Wheels on ground tilted across them: a roof whose two faces fall away from the
    rover's centre line at 10 deg, so the rover stands level and each wheel meets a
    10 deg cross-slope. Quick-sim's wheel is a disk; the deep shapes' elevation against it."""
    rows = []
    cell, half = 0.05, 4.0
    y = np.arange(-half, half + 1e-9, cell)
    elev = np.tile(-math.tan(math.radians(10.0)) * np.abs(y), (len(y), 1))
    terrain = Terrain.from_array(elev, cell, origin=(-half, -half), name="roof:10deg")
    ref = settle(terrain, 0.0, 0.0, 0.0)
    for geom in ("cylinder", "ellipsoid", "sphere"):
        model, data, phys = rover_on(terrain, ContactSettings(wheel_geom=geom))
        for _ in range(int(round(1.5 / model.opt.timestep))):
            mujoco.mj_step(model, data)
        pose = phys.pose()
        rows.append({"wheel_geom": geom, "cross_slope_deg": 10.0,
                     "elevation_minus_settle_mm": round(1000 * float(ref.position[2] - pose.position[2]), 2),
                     "rocker_minus_settle_deg": round(math.degrees(pose.rocker[0] - ref.rocker[0]), 3)})
        print(rows[-1], flush=True)
    return rows


def section_creep(seconds) -> list[dict]:
    rows = []
    terrain = Terrain.load("plane:slope=20,aspect=0")
    for imp in (1.0, 10.0):
        for noslip in (0, 5):
            params = DeepSimParams(contact=ContactSettings(impratio=imp), rest_speed=0.0)
            sim = DeepSim(terrain, params=params)
            sim.model.opt.noslip_iterations = noslip
            sim.reset((0.0, 0.0, 0.0))
            p0 = sim.pose().position.copy()
            from rehearsal.sequence import parse

            c0 = time.process_time()
            out = sim.run(parse(f"WAIT duration={seconds:g}").commands[0])
            cpu = time.process_time() - c0
            rows.append({"impratio": imp, "noslip_iterations": noslip, "slope_deg": 20, "held_s": seconds,
                         "creep_mm": round(1000 * float(np.linalg.norm(out.end_pose.position - p0)), 2),
                         "rtf_cpu": round(seconds / cpu, 1)})
            print(rows[-1], flush=True)
    return rows


def section_closed_loop(terrain, quick) -> list[dict]:
    from rehearsal.quick.engine import QuickSim
    from rehearsal.sequence import StartPose, parse

    text = "DRIVE distance=2\nARC radius=4 length=1.5\nTURN angle=45" if not quick else "DRIVE distance=1"
    rows = []
    for cmd in parse(text).commands:
        sim = DeepSim(terrain)
        sim.reset((0.0, 0.0, 0.0))
        c0, w0 = time.process_time(), time.perf_counter()
        out = sim.run(cmd)
        cpu, wall = time.process_time() - c0, time.perf_counter() - w0
        qs = QuickSim(terrain)
        qs.start(StartPose())
        qo = qs.run(cmd, 0.0)
        xy = np.array([s.pose.position[:2] for s in qo.states])
        path = float(np.sum(np.linalg.norm(np.diff(xy, axis=0), axis=1)))
        cmp = compare(qo.end.pose, out.end_pose, qo.duration, out.duration, path)
        rows.append({"command": cmd.to_text(), "status": out.status, "duration_s": out.duration,
                     "quick_duration_s": round(qo.duration, 3), "steps": out.details["steps"],
                     "rtf_cpu": round(out.duration / cpu, 1), "rtf_wall": round(out.duration / wall, 1),
                     "steps_per_s_cpu": round(out.details["steps"] / cpu), "slip": round(out.slip, 4),
                     "position_error_m": round(cmp["position_error_m"], 4),
                     "position_error_pct_path": (round(100 * cmp["position_error_m"] / path, 2)
                                                 if path > 0.05 else None),
                     "heading_error_deg": round(cmp["heading_error_deg"], 3),
                     "attitude_error_deg": round(cmp["attitude_error_deg"], 3), "diverged": cmp["diverged"]})
        print(rows[-1], flush=True)
    return rows


def section_soil(terrain, quick, repeats: int = 3) -> list[dict]:
    """Closed-loop DRIVE on the bundled terrain: rigid against each soil (best of
    ``repeats``: the machine is shared), and the soil model's own share per step."""
    from rehearsal.deep.soil import SOILS, wheel_forces
    from rehearsal.sequence import parse

    distance = 1.0 if quick else 2.0
    cmd = parse(f"DRIVE distance={distance:g}").commands[0]
    rows = []
    for soil in ("rigid", "mer_nominal", "dry_sand"):
        best = None
        for _ in range(repeats):
            sim = DeepSim(terrain, soil=soil)
            sim.reset((0.0, 0.0, 0.0))
            c0, w0 = time.process_time(), time.perf_counter()
            out = sim.run(cmd)
            cpu, wall = time.process_time() - c0, time.perf_counter() - w0
            if best is None or cpu < best[0]:
                best = (cpu, wall, out)
        cpu, wall, out = best
        rows.append({"soil": soil, "command": cmd.to_text(), "status": out.status, "duration_s": out.duration,
                     "steps": out.details["steps"], "rtf_cpu": round(out.duration / cpu, 1),
                     "rtf_wall": round(out.duration / wall, 1),
                     "steps_per_s_cpu": round(out.details["steps"] / cpu), "slip": round(out.slip, 4),
                     "sinkage_m": out.details.get("sinkage_m")})
        print(rows[-1], flush=True)
    # the model alone: six wheels, warm start, as deep-sim calls it each step
    soil = SOILS["mer_nominal"]
    load, slip, guess = np.full(6, 107.0), np.full(6, 0.2), np.zeros(6)
    wheel_forces(soil, load, slip, 0.0, 0.13, 0.16, guess=guess)
    n = 2000
    c0 = time.process_time()
    for k in range(n):
        wheel_forces(soil, load + (k % 7), slip, 0.0, 0.13, 0.16, guess=guess)
    rows.append({"soil_model_us_per_call_cpu": round(1e6 * (time.process_time() - c0) / n, 1),
                 "note": "six wheels, warm-started sinkage search, Python call included"})
    print(rows[-1], flush=True)
    return rows


#: The bundled example's mobility commands (rehearsal/examples/approach_and_contact.seq, lines 2-7).
CELLS_SEQUENCE = """DRIVE distance=3.0 timeout=120
ARC radius=8.0 length=2.0 timeout=90
GOTO_WAYPOINT x=5.6 y=1.4 tolerance=0.10 timeout=200
TURN_TO heading=14 timeout=60
VISODOM mode=on
GOTO_WAYPOINT x=7.0 y=1.75 tolerance=0.05 timeout=900
"""


def _ends_apart(outs, ref, key: str) -> dict:
    """How far each command's end is from the reference run's: position (mm), attitude
    and heading (deg)."""
    return {
        f"{key}_end_position_mm": [round(1000 * float(np.linalg.norm(a.end_pose.position - b.end_pose.position)), 2)
                                   for a, b in zip(outs, ref)],
        f"{key}_end_attitude_deg": [round(math.degrees(max(abs(a.end_pose.pitch - b.end_pose.pitch),
                                                          abs(a.end_pose.roll - b.end_pose.roll))), 3)
                                    for a, b in zip(outs, ref)],
        f"{key}_end_heading_deg": [round(abs(math.degrees(a.end_pose.heading - b.end_pose.heading)), 3)
                                   for a, b in zip(outs, ref)],
    }


def section_cells(base: Terrain, quick: bool, repeats: int) -> list[dict]:
    """Closed loop at 5 and 2 cm cells, height field against local ground (module docstring)."""
    from rehearsal.sequence import parse

    commands = parse(CELLS_SEQUENCE).commands[:2 if quick else None]
    rows = []
    for cell in (0.05, 0.02):
        terrain = base if cell == base.resolution else Terrain.from_array(
            base.elevation_at(*np.meshgrid(np.arange(-12.0, 12.0 + 1e-9, cell), np.arange(-12.0, 12.0 + 1e-9, cell),
                                           indexing="ij")), cell, origin=(-12.0, -12.0), name=f"{base.name}@{cell:g}m")
        ref = local = None
        for label, contact in (("hfield", HFIELD_CONTACT), ("local", ContactSettings()),
                               ("local_every_step", ContactSettings(ground_update_steps=1)),
                               ("local_every_16", ContactSettings(ground_update_steps=16)),
                               ("local_no_gate", ContactSettings(part_gate=False))):
            best = None
            for _ in range(repeats):
                sim = DeepSim(terrain, params=DeepSimParams(contact=contact))
                sim.reset((0.0, 0.0, 0.0))
                outs, cpu, counts = [], 0.0, []
                for c in commands:
                    c0 = time.process_time()
                    out = sim.run(c)
                    cpu += time.process_time() - c0
                    outs.append(out)
                    counts.append(sim.physics.contact_counts())
                if best is None or cpu < best[0]:
                    best = (cpu, outs, counts)
            cpu, outs, counts = best
            sim_s = sum(o.duration for o in outs)
            steps = sum(o.details.get("steps", 0) for o in outs)
            integrated = steps * sim.model.opt.timestep
            row = {"cells_m": cell, "wheel_ground": label, "commands": len(outs), "simulated_s": round(sim_s, 2),
                   "integrated_s": round(integrated, 2), "cpu_s": round(cpu, 3),
                   "rtf_cpu": round(sim_s / cpu, 1), "rtf_integrated_cpu": round(integrated / cpu, 1),
                   "steps_per_s_cpu": round(steps / cpu), "statuses": [o.status for o in outs],
                   "alerts": sorted({a.code.value for o in outs for a in o.alerts}),
                   "contacts_per_wheel_at_ends": round(float(np.mean(counts)), 2)}
            if ref is None:
                ref = outs
            else:
                row.update(_ends_apart(outs, ref, "vs_hfield"))
            if label == "local":
                local = outs
            elif local is not None:
                row.update(_ends_apart(outs, local, "vs_local"))
            rows.append(row)
            print(row, flush=True)
    return rows


def section_impratio() -> list[dict]:
    """How MuJoCo's soft friction, with one contact a wheel on the local ground, lets a turn
    in place end short of its heading, against impratio (module docstring, section 8)."""
    from rehearsal.sequence import parse

    terrain = Terrain.load("plane:slope=0,aspect=0")
    drive, turn = parse("DRIVE distance=1\nTURN angle=-30\n").commands
    rows = []
    for label, contact in (("hfield", HFIELD_CONTACT), ("local", ContactSettings(impratio=10.0)),
                           ("local", ContactSettings(impratio=30.0)), ("local", ContactSettings(impratio=100.0))):
        sim = DeepSim(terrain, params=DeepSimParams(contact=contact))
        sim.reset((0.0, 0.0, 0.0))
        sim.run(drive)
        out = sim.run(turn)
        rows.append({"wheel_ground": label, "impratio": contact.impratio, "status": out.status,
                     "heading_deg": round(math.degrees(out.end_pose.heading), 3),
                     "short_of_turn_deg": round(30.0 + math.degrees(out.end_pose.heading), 3)})
        print(rows[-1], flush=True)
    return rows


def _fmt(r: dict) -> str:
    return (f"{r['wheel_geom']:9s} dt {1000 * r['timestep']:5.2f} ms imp {r['impratio']:4g} "
            f"cells {100 * r['cells_m']:4.1f} cm: "
            f"{r['steps_per_s_cpu']:6d} steps/s  RTF {r['rtf_cpu']:6.1f} (wall {r['rtf_wall']:6.1f})  contacts/wheel "
            f"{r['contacts_per_wheel_mean']:5.2f} (max {r['contacts_per_wheel_max']:3d}, at cap {r['steps_at_cap']})  "
            f"pen {r['max_penetration_mm']:.2f} mm  drift {r['max_differential_drift_deg']:.3f} deg  "
            f"{'vs 2 ms %.1f mm' % r['end_vs_2ms_mm'] if 'end_vs_2ms_mm' in r else ''} {r['warnings'] or ''}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer cases and shorter drives (about a minute)")
    ap.add_argument("--json", type=Path, help="write the results as JSON here")
    ap.add_argument("--seconds", type=float, default=None, help="simulated seconds per open-loop drive")
    ap.add_argument("--only", choices=("soil", "cells", "impratio"), default=None, help="run only this section")
    ap.add_argument("--repeats", type=int, default=3, help="closed-loop cells runs per case (best CPU time)")
    args = ap.parse_args(argv)
    seconds = args.seconds or (6.0 if args.quick else 20.0)
    base = Terrain.load(str(BUNDLED))
    out = {"mujoco": mujoco.__version__, "python": platform.python_version(), "machine": platform.machine(),
           "terrain": str(BUNDLED.relative_to(ROOT)), "cells_m": base.resolution, "drive_speed_mps": SPEED}
    print(f"MuJoCo {mujoco.__version__}; {base}")
    out["load_average"] = list(os.getloadavg())
    if args.only == "impratio":
        print("\n(8) impratio: a 30 deg TURN on flat ground, height field against local ground")
        out["impratio"] = section_impratio()
    if args.only == "cells":
        print("\n(7) cells: the executive in the loop at 5 and 2 cm, height field against local ground")
        out["cells"] = section_cells(base, args.quick, args.repeats)
    if args.only == "soil":
        print("\n(6) soil: closed-loop DRIVE, rigid against terramechanics")
        out["soil"] = section_soil(base, args.quick)
    if args.only:
        out["load_average_end"] = list(os.getloadavg())
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(out, indent=2))
            print(f"\nwrote {args.json}")
        return 0
    print("\n(1) wheel shape x time step x impratio, bundled terrain")
    out["candidates"] = section_candidates(base, seconds, args.quick)
    print("\n(2) height-field resolution (bundled terrain resampled)")
    out["resolution"] = section_resolution(base, seconds, args.quick)
    print("\n(3) disk model: wheels on a 10 deg cross-slope (roof), elevation against settle()")
    out["disk_model"] = section_disk_model()
    print("\n(4) creep at rest, 20 deg slope, wheels held")
    out["creep"] = section_creep(20.0 if args.quick else 60.0)
    print("\n(5) closed loop (DeepSim + flight-software executive) against quick-sim")
    out["closed_loop"] = section_closed_loop(base, args.quick)
    print("\n(6) soil: closed-loop DRIVE, rigid against terramechanics")
    out["soil"] = section_soil(base, args.quick)
    print("\n(7) cells: the executive in the loop at 5 and 2 cm, height field against local ground")
    out["cells"] = section_cells(base, args.quick, args.repeats)
    print("\n(8) impratio: a 30 deg TURN on flat ground, height field against local ground")
    out["impratio"] = section_impratio()
    out["load_average_end"] = list(os.getloadavg())
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2))
        print(f"\nwrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
