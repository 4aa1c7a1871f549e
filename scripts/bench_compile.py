#!/usr/bin/env python
"""Where the first run's time goes: every numba kernel that compiles during one
``rehearse demo`` on an empty numba cache, as the first run after an install meets it.

    python scripts/bench_compile.py [--mode quick|both] [--opt 0..3] [--repeat 1] [--root DIR] [--json bench_compile.json]

Each run is a fresh process (``NUMBA_CACHE_DIR`` a new empty folder, ``NUMBA_OPT`` from
--opt when given) that runs the demo in-process with a listener on numba's
``numba:compile`` events. For every kernel it records each specialisation compiled
(argument types) and the compile time: inclusive (with the callees it compiled on the
way) and self (without them; the self times add up to the compile total), as CPU time
of the process (other work on the machine stretches the wall clock, less so the CPU
time), the wall clock beside it. Also the process's wall and CPU time (the run's own and its
helper processes' apart: the compile helper, the outputs' writer) and the time spent
compiling at top level. ``--root`` profiles another checkout (e.g. main, for a
before/after on the same machine).

Prints a per-kernel table (self time, best first) and the totals; writes the JSON. Each
kernel should show one specialisation: a second one is a caller passing other dtypes,
layouts, contiguity or a readonly array, and costs a whole compile. With --repeat N the
table is the median over N runs; the load average before and after is recorded, since
other work on the machine slows the compile as much as anything else.

With two or more cores the run forks rehearsal.precompile's helper, which compiles the
kernels needed after settle into the cache meanwhile: the table is what the run itself
compiled (the helper's kernels it loads from the cache), the process CPU time includes the
helper's. ``REHEARSAL_SERIAL_COMPILE=1`` compiles everything in the run, as on one core.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def child(mode: str, out_dir: str, result_path: str, root: str) -> None:
    """Run the demo in this process, recording every compile."""
    t_start = time.perf_counter()
    cpu_start = time.process_time()
    sys.path.insert(0, root)
    from numba.core import event

    records: list[dict] = []
    stack: list[dict] = []

    class Listener(event.Listener):
        def on_start(self, ev):
            d = ev.data["dispatcher"]
            py = d.py_func
            stack.append({"kernel": f"{py.__module__}.{py.__qualname__}", "args": str(ev.data["args"]),
                          "t0": time.process_time(), "w0": time.perf_counter(), "children": 0.0,
                          "children_wall": 0.0})

        def on_end(self, ev):
            r = stack.pop()
            incl = time.process_time() - r.pop("t0")
            wall = time.perf_counter() - r.pop("w0")
            r["inclusive_s"], r["inclusive_wall_s"] = incl, wall
            r["self_s"] = incl - r.pop("children")
            r["self_wall_s"] = wall - r.pop("children_wall")
            r["depth"] = len(stack)
            if stack:
                stack[-1]["children"] += incl
                stack[-1]["children_wall"] += wall
            records.append(r)

    event.register("numba:compile", Listener())
    t_import = time.perf_counter()
    from rehearsal.examples import demo_paths
    from rehearsal.rehearse import rehearse

    seq, terrain = demo_paths()
    imported = time.perf_counter()
    rehearse(seq, terrain, mode=mode, out=Path(out_dir), progress=False)
    t_end = time.perf_counter()

    # specialisations every dispatcher holds at the end (compiled or loaded)
    from numba.core.registry import CPUDispatcher

    signatures = {}
    for name, mod in list(sys.modules.items()):
        if not name.startswith(("rehearsal", "fsw_stubs")):
            continue
        for obj in vars(mod).values():
            if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == name:
                key = f"{name}.{obj.py_func.__qualname__}"
                signatures[key] = [str(s) for s in obj.signatures]
    Path(result_path).write_text(json.dumps({
        "records": records, "signatures": signatures,
        "wall_s": t_end - t_start, "cpu_s": time.process_time() - cpu_start,
        "import_s": imported - t_import, "rehearse_s": t_end - imported,
        "numba_opt": os.environ.get("NUMBA_OPT"),
    }))


def one_run(mode: str, opt: int | None, root: str) -> dict:
    with tempfile.TemporaryDirectory(prefix="bench_compile_") as work:
        env = dict(os.environ, NUMBA_CACHE_DIR=str(Path(work) / "numba"), MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
        if opt is not None:
            env["NUMBA_OPT"] = str(opt)
        result = Path(work) / "result.json"
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, __file__, "--child", mode, str(Path(work) / "out"), str(result), root],
                       env=env, check=True, cwd=root)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        r = json.loads(result.read_text())
    r["process_wall_s"] = wall
    r["process_cpu_s"] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return r


def summarise(runs: list[dict]) -> dict:
    per_kernel: dict[str, dict] = {}
    for k, r in enumerate(runs):
        for rec in r["records"]:
            e = per_kernel.setdefault(rec["kernel"], {"self_s": [0.0] * len(runs), "inclusive_s": [0.0] * len(runs),
                                                      "compiles": [0] * len(runs), "args": []})
            e["self_s"][k] += rec["self_s"]
            e["compiles"][k] += 1
            if rec["depth"] == 0:
                e["inclusive_s"][k] += rec["inclusive_s"]
            if k == 0:
                e["args"].append(rec["args"])
    table = {}
    for name, e in per_kernel.items():
        table[name] = {"self_s": statistics.median(e["self_s"]), "top_level_inclusive_s": statistics.median(e["inclusive_s"]),
                       "specialisations": max(e["compiles"]), "args": e["args"]}
    compile_s = [sum(rec["inclusive_s"] for rec in r["records"] if rec["depth"] == 0) for r in runs]
    compile_wall_s = [sum(rec["inclusive_wall_s"] for rec in r["records"] if rec["depth"] == 0) for r in runs]
    def med(key):
        return statistics.median(r[key] for r in runs)

    return {"kernels": dict(sorted(table.items(), key=lambda kv: -kv[1]["self_s"])),
            "compile_s": statistics.median(compile_s), "compile_wall_s": statistics.median(compile_wall_s),
            "process_wall_s": med("process_wall_s"),
            "process_cpu_s": med("process_cpu_s"), "run_cpu_s": med("cpu_s"), "import_s": med("import_s"),
            "rehearse_s": med("rehearse_s"),
            "kernels_compiled": len(table), "specialisations": sum(max(e["compiles"]) for e in per_kernel.values()),
            "runs": len(runs), "records": runs[0]["records"], "process_wall_s_all": [r["process_wall_s"] for r in runs],
            "compile_s_all": compile_s, "signatures_at_end": runs[0]["signatures"]}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mode", choices=("quick", "deep", "both"), default="quick", help="the demo's mode")
    ap.add_argument("--opt", type=int, choices=(0, 1, 2, 3), default=None, help="NUMBA_OPT for the run (default: unset)")
    ap.add_argument("--repeat", type=int, default=1, help="cold runs (medians)")
    ap.add_argument("--root", default=str(ROOT), help="the checkout to profile (default: this one)")
    ap.add_argument("--json", default="bench_compile.json")
    ap.add_argument("--child", nargs=4, metavar=("MODE", "OUT", "RESULT", "ROOT"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        child(*args.child)
        return
    load_before = os.getloadavg()
    root = str(Path(args.root).resolve())
    runs = [one_run(args.mode, args.opt, root) for _ in range(args.repeat)]
    s = summarise(runs)
    s["machine"] = {"python": platform.python_version(), "cpus": os.cpu_count(), "load_before": load_before,
                    "load_after": os.getloadavg(), "platform": platform.platform()}
    s["mode"], s["numba_opt"], s["root"] = args.mode, args.opt, root
    print(f"compile CPU time per kernel, s ({root})")
    print(f"{'kernel':64s} {'self':>7s} {'incl':>7s} {'specs':>5s}")
    for name, k in s["kernels"].items():
        flag = "  <- more than one" if k["specialisations"] > 1 else ""
        print(f"{name[-64:]:64s} {k['self_s']:7.2f} {k['top_level_inclusive_s']:7.2f} {k['specialisations']:5d}{flag}")
    print(f"{s['kernels_compiled']} kernels, {s['specialisations']} specialisations compiled: "
          f"{s['compile_s']:.1f} s CPU compiling ({s['compile_wall_s']:.1f} s wall); process {s['process_wall_s']:.1f} s wall, {s['process_cpu_s']:.1f} s CPU "
          f"(the run's own {s['run_cpu_s']:.1f} s, its helper processes' {s['process_cpu_s'] - s['run_cpu_s']:.1f} s: compile, outputs) "
          f"(import {s['import_s']:.1f} s, rehearse {s['rehearse_s']:.1f} s); median of {s['runs']}, mode {args.mode}, "
          f"NUMBA_OPT {args.opt if args.opt is not None else 'default'}")
    print(f"load average {load_before[0]:.1f} before, {s['machine']['load_after'][0]:.1f} after ({os.cpu_count()} cores)")
    Path(args.json).write_text(json.dumps(s, indent=2) + "\n")


if __name__ == "__main__":
    main()
