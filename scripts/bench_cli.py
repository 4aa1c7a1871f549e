#!/usr/bin/env python
"""Benchmark `rehearse` the way a user meets it: each figure is one process, from its
start to its exit, on one core (pinned; ``--all-cores``: on every allowed core, where the
outputs' forked helper writes on a second one), with the numba cache warm unless said.

    python scripts/bench_cli.py [--repeat 5] [--json bench_cli.json] [--skip-cold] [--skip-both]

Figures (seconds; medians over --repeat runs, wall clock and the CPU the process used,
which a busy machine disturbs less than the wall clock):

- import_cli: ``python -c "import rehearsal.cli"``;
- libraries: the libraries' imports alone (:data:`FLOOR_RUN`: Python, numpy, MuJoCo,
  numba, matplotlib's Figure and canvas), a floor under the quick figure that no code of
  this package can cut;
- libraries_kernel: the same, then one call of a trivial kernel (:data:`TRIVIAL_KERNEL`,
  ``a + b`` on two floats) that numba loads from its cache: numba builds its target
  context (its typing and lowering registries, LLVM) on the first kernel a process loads,
  whatever the kernel. A process that runs any cached kernel and draws a figure pays this
  before any work of its own: the floor under every figure below;
- help: ``rehearse --help``;
- quick: ``rehearse run <bundled example> --out DIR`` (quick-sim, every output: report.json,
  telemetry.mcap, path.png, attitude.png);
- both: the same with ``--mode both`` (quick-sim and deep-sim);
- first_demo: ``rehearse demo`` with an empty numba cache (``NUMBA_CACHE_DIR`` set to a
  new folder), as the first run after a fresh install meets it: the kernels compile;
  once (--cold-repeat more), with the warm ``rehearse demo`` beside it.

The load average before and after is recorded: figures taken with other work running on
the machine are slower than the same run on a quiet one. The runs write bytecode as an
installed package has it (``PYTHONDONTWRITEBYTECODE`` is dropped from their environment;
the first, warm-up run writes it). ``--rehearse`` takes another install's executable, e.g.
a virtual environment with the wheel installed (``pip install .``), as a user runs it.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


#: The libraries' own start, which every run pays before any work of its own: Python,
#: numpy, MuJoCo, numba and matplotlib's Figure and Agg canvas, imported. (Numba's first
#: kernel from its cache then builds numba's target context on top.)
FLOOR_RUN = "import numpy, mujoco, numba, matplotlib.figure, matplotlib.backends.backend_agg"
#: A module with the least kernel numba can cache, for the ``libraries_kernel`` floor.
TRIVIAL_KERNEL = """from numba import njit


@njit(cache=True)
def add(a, b):
    return a + b
"""
#: :data:`FLOOR_RUN`, then the trivial kernel called once (from numba's cache once it is filled).
KERNEL_FLOOR_RUN = FLOOR_RUN + "; import trivial_kernel; trivial_kernel.add(1.0, 2.0)"


def run(cmd, *, env=None, cwd=None, cpu=None) -> tuple[float, float]:
    """(wall s, CPU s) of one process, pinned to core `cpu` when given."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    pin = (lambda: os.sched_setaffinity(0, {cpu})) if cpu is not None else None
    t0 = time.perf_counter()
    done = subprocess.run(cmd, env=env, cwd=cwd, preexec_fn=pin, stdout=subprocess.DEVNULL,
                          stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode not in (0, 1):  # 1: the sequence raised error alerts, a result
        raise SystemExit(f"bench_cli: {' '.join(map(str, cmd))} exited {done.returncode}:\n{done.stderr[-2000:]}")
    cpu_s = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu_s


def measure(cmd, repeat: int, **kw) -> dict:
    runs = [run(cmd, **kw) for _ in range(repeat)]
    walls, cpus = [w for w, _ in runs], [c for _, c in runs]
    return {"command": " ".join(map(str, cmd)), "runs": repeat, "wall_s_median": statistics.median(walls),
            "wall_s_min": min(walls), "cpu_s_median": statistics.median(cpus), "wall_s": walls, "cpu_s": cpus}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5, help="runs per warm figure (median)")
    ap.add_argument("--both-repeat", type=int, default=1, help="runs of --mode both")
    ap.add_argument("--cold-repeat", type=int, default=1, help="first runs with an empty numba cache")
    ap.add_argument("--skip-cold", action="store_true")
    ap.add_argument("--skip-both", action="store_true")
    ap.add_argument("--rehearse", default=str(Path(sys.executable).parent / "rehearse"),
                    help="the rehearse executable (default: beside this Python)")
    ap.add_argument("--cpu", type=int, default=None, help="core to pin to (default: the first allowed one)")
    ap.add_argument("--all-cores", action="store_true",
                    help="pin nothing: every allowed core, so the outputs' forked helper (rehearsal.outputs.forked) "
                         "writes on a second one")
    ap.add_argument("--json", default="bench_cli.json")
    args = ap.parse_args(argv)

    cpu = None if args.all_cores else args.cpu if args.cpu is not None else min(os.sched_getaffinity(0))
    rehearse = args.rehearse
    if not Path(rehearse).exists():
        raise SystemExit(f"bench_cli: no rehearse executable at {rehearse}")
    py = str(Path(rehearse).with_name("python"))
    seq = subprocess.run([py, "-c", "from rehearsal.examples import demo_paths; print(demo_paths()[0])"],
                         check=True, capture_output=True, text=True).stdout.strip()
    work = Path(tempfile.mkdtemp(prefix="bench_cli_"))
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    # A user's install has its modules' bytecode (pip compiles it when it installs the wheel):
    # with PYTHONDONTWRITEBYTECODE set, as on some CI and agent shells, every run here would
    # compile the package's sources again (about 0.2 s a process), which no user pays.
    bytecode_off = env.pop("PYTHONDONTWRITEBYTECODE", None) is not None
    load_before = os.getloadavg()
    results: dict = {}
    try:
        run([rehearse, "run", seq, "--out", work / "warm", "--quiet"], env=env, cpu=cpu)  # the cache is warm
        results["import_cli"] = measure([py, "-c", "import rehearsal.cli"], args.repeat, env=env, cpu=cpu)
        results["libraries"] = measure([py, "-c", FLOOR_RUN], args.repeat, env=env, cpu=cpu)
        kernel_dir = work / "trivial"  # the module and its numba cache (beside it, in __pycache__)
        kernel_dir.mkdir()
        (kernel_dir / "trivial_kernel.py").write_text(TRIVIAL_KERNEL)
        run([py, "-c", KERNEL_FLOOR_RUN], env=env, cwd=kernel_dir, cpu=cpu)  # compiles it into the cache
        results["libraries_kernel"] = measure([py, "-c", KERNEL_FLOOR_RUN], args.repeat, env=env, cwd=kernel_dir,
                                              cpu=cpu)
        results["help"] = measure([rehearse, "--help"], args.repeat, env=env, cpu=cpu)
        results["quick"] = measure([rehearse, "run", seq, "--out", work / "quick", "--quiet"], args.repeat,
                                   env=env, cpu=cpu)
        if not args.skip_both:
            results["both"] = measure([rehearse, "run", seq, "--mode", "both", "--out", work / "both", "--quiet"],
                                      args.both_repeat, env=env, cpu=cpu)
        if not args.skip_cold:
            cold = []
            for k in range(args.cold_repeat):
                cache = work / f"numba_cache{k}"  # empty: every kernel compiles, as after an install
                cenv = dict(env, NUMBA_CACHE_DIR=str(cache))
                cold.append(run([rehearse, "demo", "--out", work / f"demo{k}"], env=cenv, cwd=work, cpu=cpu))
                shutil.rmtree(cache, ignore_errors=True)
            results["first_demo"] = {
                "command": f"NUMBA_CACHE_DIR=<empty> {rehearse} demo", "runs": len(cold),
                "wall_s_median": statistics.median(w for w, _ in cold), "cpu_s_median": statistics.median(c for _, c in cold),
                "wall_s": [w for w, _ in cold], "cpu_s": [c for _, c in cold]}
            results["warm_demo"] = measure([rehearse, "demo", "--out", work / "demo_warm"], args.repeat, env=env,
                                           cwd=work, cpu=cpu)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    out = {"machine": {"python": platform.python_version(), "cpus": os.cpu_count(), "pinned_cpu": cpu,
                       "cores_used": 1 if cpu is not None else len(os.sched_getaffinity(0)),
                       "load_before": load_before, "load_after": os.getloadavg(), "platform": platform.platform(),
                       "unset_PYTHONDONTWRITEBYTECODE": bytecode_off},
           "sequence": seq, "results": results}
    for name, r in results.items():
        print(f"{name:16s}: {r['wall_s_median']:7.2f} s wall, {r['cpu_s_median']:7.2f} s CPU "
              f"(median of {r['runs']})   {r['command']}")
    print(f"load average {load_before[0]:.1f} before, {out['machine']['load_after'][0]:.1f} after "
          f"({os.cpu_count()} cores; runs on {out['machine']['cores_used']})")
    Path(args.json).write_text(json.dumps(out, indent=2) + "\n")


if __name__ == "__main__":
    main()
