"""Benchmark the settling solver (quick-sim) against MuJoCo drop-and-settle (deep-sim).

    python scripts/bench_settle.py [--json PATH] [--spec SPEC] [--spacing 0.02] [--repeats 7]

On a rough terrain (a Golombek rock field plus fBm roughness on a 5 cm grid) it settles
the poses of a drive (an S-curve at --spacing) and reports:

* warm-started settles/s along the path (``settle_path``, one compiled loop) and through
  single ``settle(..., initial=previous)`` calls, with iterations (median, p90, max);
* the same poses settled cold (``settle`` without a warm start);
* the floor of a single warm call: the same chain of warm settles through the kernel
  ``settle()`` calls, in one compiled loop (no Python between the calls);
* MuJoCo: for --mujoco-poses of them, the wall time for the MJCF rover (wheels locked)
  to come to rest from a drop, (a) from the settle() pose lifted 1 cm and (b) from the
  nominal stance, level, 1 cm above the ground; the ratio to one settle(); and the
  attitude/suspension agreement at rest.

Timings are medians over --repeats (and the best, which the machine's other load
disturbs least), wall time and (``per CPU s``) this process's CPU time; one core.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rehearsal.kinematics.arm import STOW  # noqa: E402
from rehearsal.model import constants as C  # noqa: E402
from rehearsal.kinematics.settle import settle, settle_path  # noqa: E402
from rehearsal.model.terrain import Terrain  # noqa: E402

DEFAULT_SPEC = "rocks:k=0.07,seed=3,size=12,resolution=0.05,roughness=0.01"
#: MuJoCo is at rest when the free joint and suspension speeds stay below this for REST_STEPS.
REST_SPEED = 1e-3
REST_STEPS = 100
MAX_SIM_TIME = 5.0


def drive_path(terrain: Terrain, spacing: float):
    """An S-curve across the map, 1 m clear of its edges, poses every `spacing` m."""
    (x0, x1), (y0, y1) = terrain.bounds
    length = (x1 - x0) - 2.0
    s = np.arange(0.0, length, spacing)
    xs = x0 + 1.0 + s
    amp = 0.15 * (y1 - y0)
    ys = 0.5 * (y0 + y1) + amp * np.sin(2 * np.pi * s / length)
    hs = np.arctan2(amp * 2 * np.pi / length * np.cos(2 * np.pi * s / length), 1.0)
    return xs, ys, hs


def timed(fn, repeats, cpu=None):
    """(result, median wall s, best wall s); with a list `cpu`, this process's CPU times
    are appended to it (on a shared machine, less disturbed than wall time)."""
    times = []
    for _ in range(repeats):
        c0 = time.process_time()
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
        if cpu is not None:
            cpu.append(time.process_time() - c0)
    return out, float(np.median(times)), float(np.min(times))


def kernel_chain(terrain, xs, ys, hs):
    """The warm chain of single settles (each from the one before, no extrapolation) in one
    compiled loop over the kernel settle() calls (a path of one pose each): the floor of
    settle()'s per-call cost."""
    from numba import njit

    from rehearsal.kinematics import settle as S

    kern = S._settle_path_kernel

    @njit
    def chain(elev, res, ox, oy, poses, steer, geo, rim, tread, out):
        q0 = np.zeros(6)
        basis = np.full(6, -1, dtype=np.int64)
        for k in range(poses.shape[0]):
            row = out[k * S._O_SIZE:(k + 1) * S._O_SIZE]
            row[S._O_POS] = poses[k, 0]
            row[S._O_POS + 1] = poses[k, 1]
            row[S._O_HEADING] = poses[k, 2]
            kern(elev, res, ox, oy, steer, geo, rim, tread, q0, basis, k > 0, row, basis)
            for i in range(6):
                q0[i] = row[S._O_Q + i]

    rv = S._rover(None)
    geo = S._pack_rover(rv, None)
    rim, tread = S._rim_tables(rv, terrain.resolution)
    elev, res, ox, oy = terrain.kernel_args
    poses = np.stack((xs, ys, hs), axis=1)
    out = np.empty(len(xs) * S._O_SIZE)
    return lambda: chain(elev, res, ox, oy, poses, np.zeros((1, 4)), geo, rim, tread, out)


def iteration_stats(its):
    its = np.asarray(its)
    return {"median": float(np.median(its)), "p90": float(np.percentile(its, 90)), "max": int(its.max()),
            "mean": float(its.mean())}


class MujocoDrop:
    """The scene compiled once; each drop resets the data."""

    def __init__(self, terrain):
        import mujoco

        from rehearsal.model.scene import build_model

        self.mj = mujoco
        self.m = build_model(terrain)
        m = self.m
        self.jid = {n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)
                    for n in (C.ROOT_JOINT, *C.ROCKER_JOINTS, *C.BOGIE_JOINTS, *C.DRIVE_JOINTS, *C.IDD_JOINTS,
                              *C.PMA_JOINTS, *C.HGA_JOINTS)}
        # wheels locked (parked gearheads), arm (stowed), mast and antenna held: settle() treats them as rigid
        for n in C.DRIVE_JOINTS + C.IDD_JOINTS + C.PMA_JOINTS + C.HGA_JOINTS:
            m.dof_damping[m.jnt_dofadr[self.jid[n]]] = 1e6
        root = m.jnt_dofadr[self.jid[C.ROOT_JOINT]]
        self.watch = list(range(root, root + 6)) + [m.jnt_dofadr[self.jid[n]]
                                                    for n in C.ROCKER_JOINTS + C.BOGIE_JOINTS]
        self.body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, C.ROVER_BODY)
        self.d = mujoco.MjData(m)

    def drop(self, position, heading, pitch, roll, suspension):
        from rehearsal.model.frames import mj_pose_from_site, site_pose_from_mj

        mj, m, d = self.mj, self.m, self.d
        mj.mj_resetData(m, d)
        pos, quat = mj_pose_from_site(position, heading, pitch, roll)
        a = m.jnt_qposadr[self.jid[C.ROOT_JOINT]]
        d.qpos[a:a + 3], d.qpos[a + 3:a + 7] = pos, quat
        for n, v in zip(C.ROCKER_JOINTS + C.BOGIE_JOINTS, suspension):
            d.qpos[m.jnt_qposadr[self.jid[n]]] = v
        for n, v in zip(C.IDD_JOINTS, STOW):  # settle()'s centre of mass has the arm stowed
            d.qpos[m.jnt_qposadr[self.jid[n]]] = v
        d.ctrl[:] = 0.0
        still = 0
        t0 = time.perf_counter()
        while d.time < MAX_SIM_TIME and still < REST_STEPS:
            mj.mj_step(m, d)
            still = still + 1 if np.abs(d.qvel[self.watch]).max() < REST_SPEED else 0
        wall = time.perf_counter() - t0
        p, h, pi, ro = site_pose_from_mj(d.xpos[self.body], d.xmat[self.body])
        joints = np.array([d.qpos[m.jnt_qposadr[self.jid[n]]] for n in C.ROCKER_JOINTS + C.BOGIE_JOINTS])
        return {"wall_s": wall, "sim_s": float(d.time), "rest": still >= REST_STEPS, "position": p, "heading": h,
                "pitch": pi, "roll": ro, "joints": joints}


def bench_mujoco(terrain, xs, ys, hs, n_poses, repeats):
    sim = MujocoDrop(terrain)
    idx = np.linspace(0, len(xs) - 1, n_poses).astype(int)
    rows = []
    for k in idx:
        r = settle(terrain, xs[k], ys[k], hs[k])
        _, t_cold, _ = timed(lambda: settle(terrain, xs[k], ys[k], hs[k]), repeats)
        near = settle(terrain, xs[k] + 0.02, ys[k], hs[k])  # a warm start from 2 cm away
        _, t_warm, _ = timed(lambda: settle(terrain, xs[k], ys[k], hs[k], initial=near), repeats)
        lifted = sim.drop(r.position - np.array([0.0, 0.0, 0.01]), r.heading, r.pitch, r.roll,
                          [*r.rocker, *r.bogie])
        # nominal stance, level at the settle() attitude's heading, lowest rim 1 cm above ground
        flat = settle(Terrain.from_array(np.zeros((3, 3)), 10.0, (-10, -10)), 0.0, 0.0, hs[k])
        ground = terrain.elevation_at(flat.contact_points[:, 0] + xs[k], flat.contact_points[:, 1] + ys[k])
        start = np.array([xs[k], ys[k], -(float(np.max(ground)) + flat.elevation + 0.01)])
        nominal = sim.drop(start, hs[k], 0.0, 0.0, [0.0, 0.0, 0.0, 0.0])
        # agreement at MuJoCo's resting (x, y, heading)
        agree = {}
        for name, res in (("from_settle_pose", lifted), ("from_nominal", nominal)):
            r2 = settle(terrain, res["position"][0], res["position"][1], res["heading"], initial=r)
            agree[name] = float(np.degrees(np.max(np.abs([res["roll"] - r2.roll, res["pitch"] - r2.pitch,
                                                          *(res["joints"] - np.r_[r2.rocker, r2.bogie])]))))
        rows.append({"pose": int(k), "settle_cold_s": t_cold, "settle_warm_s": t_warm,
                     "mujoco_from_settle_pose_s": lifted["wall_s"], "mujoco_from_settle_pose_sim_s": lifted["sim_s"],
                     "mujoco_from_nominal_s": nominal["wall_s"], "mujoco_from_nominal_sim_s": nominal["sim_s"],
                     "at_rest": bool(lifted["rest"] and nominal["rest"]),
                     "max_disagreement_deg": agree})
    med = lambda key: float(np.median([row[key] for row in rows]))  # noqa: E731
    return {
        "poses": len(rows),
        "timestep_s": float(sim.m.opt.timestep),
        "median_settle_cold_s": med("settle_cold_s"),
        "median_settle_warm_s": med("settle_warm_s"),
        "median_mujoco_from_settle_pose_s": med("mujoco_from_settle_pose_s"),
        "median_mujoco_from_settle_pose_sim_s": med("mujoco_from_settle_pose_sim_s"),
        "median_mujoco_from_nominal_s": med("mujoco_from_nominal_s"),
        "median_mujoco_from_nominal_sim_s": med("mujoco_from_nominal_sim_s"),
        "ratio_mujoco_nominal_to_settle_cold": med("mujoco_from_nominal_s") / med("settle_cold_s"),
        "ratio_mujoco_nominal_to_settle_warm": med("mujoco_from_nominal_s") / med("settle_warm_s"),
        "ratio_mujoco_settle_pose_to_settle_warm": med("mujoco_from_settle_pose_s") / med("settle_warm_s"),
        "all_at_rest": all(row["at_rest"] for row in rows),
        "max_disagreement_deg": {
            name: float(max(row["max_disagreement_deg"][name] for row in rows))
            for name in ("from_settle_pose", "from_nominal")},
        "median_disagreement_deg": {
            name: float(np.median([row["max_disagreement_deg"][name] for row in rows]))
            for name in ("from_settle_pose", "from_nominal")},
        "rows": rows,
    }


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--spec", default=DEFAULT_SPEC, help="terrain generator spec")
    ap.add_argument("--spacing", type=float, default=0.02, help="pose spacing along the path, m")
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--mujoco-poses", type=int, default=40)
    args = ap.parse_args(argv)

    terrain = Terrain.from_spec(args.spec)
    xs, ys, hs = drive_path(terrain, args.spacing)
    n = len(xs)
    settle_path(terrain, xs[:3], ys[:3], hs[:3])  # compile (or load the cache) outside the timings
    settle(terrain, xs[0], ys[0], hs[0])

    cpu_path, cpu_single, cpu_cold, cpu_chain = [], [], [], []
    path, t_med, t_best = timed(lambda: settle_path(terrain, xs, ys, hs), args.repeats, cpu_path)

    def single_warm():
        r = settle(terrain, xs[0], ys[0], hs[0])
        its = []
        for k in range(1, n):
            r = settle(terrain, xs[k], ys[k], hs[k], initial=r)
            its.append(r.iterations)
        return its

    its_single, ts_med, ts_best = timed(single_warm, max(1, args.repeats // 2), cpu_single)
    chain = kernel_chain(terrain, xs, ys, hs)
    chain()  # compile
    _, tk_med, _ = timed(chain, max(1, args.repeats // 2), cpu_chain)

    def cold():
        return [settle(terrain, xs[k], ys[k], hs[k]) for k in range(n)]

    colds, tc_med, tc_best = timed(cold, max(1, args.repeats // 3), cpu_cold)

    def per_cpu_s(ts, k):
        return k / float(np.median(ts))

    results = {
        "benchmark": "settle",
        "terrain": {"spec": args.spec, "shape": list(terrain.shape), "resolution": terrain.resolution,
                    "max_elevation": float(terrain.elevation.max())},
        "path": {"poses": n, "spacing_m": args.spacing, "length_m": float(n * args.spacing)},
        "machine": {"python": platform.python_version(), "platform": platform.platform(),
                    "cpus": os.cpu_count(), "threads": 1},
        "repeats": args.repeats,
        "warm_path": {
            "settles_per_s_median": n / t_med, "settles_per_s_best": n / t_best,
            "settles_per_cpu_s_median": per_cpu_s(cpu_path, n),
            "iterations": iteration_stats(path.iterations), "converged": float(path.converged.mean()),
            "max_residual_m": float(path.residual.max()), "min_clearance_m": float(path.clearance.min()),
            "poses_with_lifted_wheel": int((~path.in_contact).any(axis=1).sum()),
            "poses_at_a_stop": int(path.limits_active.any(axis=1).sum()),
        },
        "warm_single_calls": {
            "settles_per_s_median": (n - 1) / ts_med, "settles_per_s_best": (n - 1) / ts_best,
            "settles_per_cpu_s_median": per_cpu_s(cpu_single, n - 1),
            "iterations": iteration_stats(its_single),
        },
        "warm_kernel_chain": {
            "settles_per_s_median": n / tk_med, "settles_per_cpu_s_median": per_cpu_s(cpu_chain, n),
        },
        "cold": {
            "settles_per_s_median": n / tc_med, "settles_per_s_best": n / tc_best,
            "settles_per_cpu_s_median": per_cpu_s(cpu_cold, n),
            "iterations": iteration_stats([r.iterations for r in colds]),
            "converged": float(np.mean([r.converged for r in colds])),
            "max_difference_from_warm_rad": float(np.max(np.abs(
                np.array([r.coordinates[1:] for r in colds]) - path.coordinates[:, 1:]))),
            "poses_differing_from_warm": int(np.sum(np.max(np.abs(
                np.array([r.coordinates for r in colds]) - path.coordinates), axis=1) > 1e-5)),
        },
    }
    if args.mujoco_poses > 0:
        results["mujoco"] = bench_mujoco(terrain, xs, ys, hs, args.mujoco_poses, args.repeats)

    w, s, c, k = results["warm_path"], results["warm_single_calls"], results["cold"], results["warm_kernel_chain"]
    print(f"terrain {args.spec}: {terrain.shape[0]}x{terrain.shape[1]} at {terrain.resolution} m; "
          f"path {n} poses at {args.spacing} m")
    print(f"warm settle_path : {w['settles_per_s_median']:9.0f} settles/s (best {w['settles_per_s_best']:.0f}); "
          f"iterations median {w['iterations']['median']:.0f}, p90 {w['iterations']['p90']:.0f}, "
          f"max {w['iterations']['max']}; converged {100 * w['converged']:.1f} %; "
          f"{w['settles_per_cpu_s_median']:.0f} per CPU s")
    print(f"warm settle()    : {s['settles_per_s_median']:9.0f} settles/s (best {s['settles_per_s_best']:.0f}); "
          f"iterations median {s['iterations']['median']:.0f}, max {s['iterations']['max']}; "
          f"{s['settles_per_cpu_s_median']:.0f} per CPU s")
    print(f"kernel chain     : {k['settles_per_s_median']:9.0f} settles/s; {k['settles_per_cpu_s_median']:.0f} per CPU s "
          "(the same warm single settles in one compiled loop: settle()'s floor)")
    print(f"cold settle()    : {c['settles_per_s_median']:9.0f} settles/s (best {c['settles_per_s_best']:.0f}); "
          f"iterations median {c['iterations']['median']:.0f}, max {c['iterations']['max']} (both cold starts); "
          f"{c['poses_differing_from_warm']} poses rest differently from the warm path; "
          f"{c['settles_per_cpu_s_median']:.0f} per CPU s")
    if "mujoco" in results:
        mj = results["mujoco"]
        print(f"mujoco drop      : from settle pose {1e3 * mj['median_mujoco_from_settle_pose_s']:.1f} ms "
              f"({mj['median_mujoco_from_settle_pose_sim_s']:.2f} s simulated), from nominal stance "
              f"{1e3 * mj['median_mujoco_from_nominal_s']:.1f} ms ({mj['median_mujoco_from_nominal_sim_s']:.2f} s); "
              f"settle() cold {1e6 * mj['median_settle_cold_s']:.0f} us, warm {1e6 * mj['median_settle_warm_s']:.0f} us")
        print(f"cost ratio       : MuJoCo(nominal drop)/settle cold {mj['ratio_mujoco_nominal_to_settle_cold']:.0f}x, "
              f"/settle warm {mj['ratio_mujoco_nominal_to_settle_warm']:.0f}x; "
              f"MuJoCo(from settle pose)/settle warm {mj['ratio_mujoco_settle_pose_to_settle_warm']:.0f}x")
        print(f"agreement at rest: worst angle per pose, median {mj['median_disagreement_deg']['from_settle_pose']:.2f} deg, "
              f"max {mj['max_disagreement_deg']['from_settle_pose']:.2f} deg (from settle pose); median "
              f"{mj['median_disagreement_deg']['from_nominal']:.2f}, max {mj['max_disagreement_deg']['from_nominal']:.2f} deg "
              f"(from nominal); all at rest: {mj['all_at_rest']}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2, default=float))
        print(f"wrote {args.json}")
    return results


if __name__ == "__main__":
    main()
