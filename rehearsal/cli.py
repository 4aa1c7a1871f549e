"""`rehearse`: the command line (DESIGN.md, "Command line").

Exit status: 0 the sequence rehearses with no error alert; 1 error alerts;
2 the input is bad (file and line named, no traceback); 3 no error alert, but a
requested output (e.g. ``--video``, or the video of ``render``) could not be written
(the reason on stderr; the other outputs are still written). Error alerts keep
status 1 whatever the outputs did.
"""
from __future__ import annotations

import argparse
import contextlib
import gc
import sys
from pathlib import Path

from rehearsal.errors import ArgumentError, RehearsalError

EXIT_OK, EXIT_ALERTS, EXIT_BAD_INPUT, EXIT_OUTPUT_FAILED = 0, 1, 2, 3


def _video_options(p: argparse.ArgumentParser) -> None:
    """The video options of run, demo and render (rehearsal.outputs.video.VideoOptions)."""
    g = p.add_argument_group("video")
    g.add_argument("--video-size", default=None, metavar="WxH", help="frame size (default 1280x720)")
    g.add_argument("--video-fps", default=None, metavar="N", help="frames per second of the MP4 (default 15)")
    g.add_argument("--video-speed", default=None, metavar="X",
                   help="playback speed-up (default: 1, or the 1-2-2.5-5 step that keeps the video under 2 min)")
    g.add_argument("--camera", default=None, metavar="NAME",
                   help="chase (default), overhead, side, pancam or site:x,y,z (site frame, m; z down)")


def _version() -> str:
    """The installed distribution's version (importlib.metadata)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("mer-rehearsal")
    except PackageNotFoundError:  # run from a checkout that was never installed
        return "unknown (not installed)"


def _parser() -> argparse.ArgumentParser:
    from rehearsal.sequence import describe_commands

    p = argparse.ArgumentParser(prog="rehearse", description="Rehearse MER command sequences on a terrain model before uplink.")
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    p.add_argument("-v", "--verbose", action="count", default=0,
                   help="log what the engine does on stderr (-v: info, -vv: debug)")
    sub = p.add_subparsers(dest="command", required=True, metavar="{run,check,batch,navmap,demo,render,slip-study}")

    run = sub.add_parser("run", help="rehearse a sequence (simple-sim, quick-sim, deep-sim)")
    run.add_argument("sequence", help="sequence file")
    run.add_argument("--terrain", default=None,
                     help="terrain file (.npz, .obj/.ply/.stl/.glb, a GeoTIFF or PDS DEM with optional "
                          ":crop=x0,y0,x1,y1,cell=R,nodata=nearest) or generator spec such as "
                          "plane:slope=20,aspect=90 (default: the bundled example terrain)")
    run.add_argument("--mode", choices=("quick", "deep", "both"), default="quick",
                     help="quick: configuration kinematics; deep: the MuJoCo rover driven by the flight-software stand-ins; both: quick and deep, compared command by command (default: %(default)s)")
    run.add_argument("--rover", choices=("opportunity", "spirit"), default="opportunity",
                     help="the rover whose IDD calibration and model to use (default: %(default)s)")
    run.add_argument("--soil", default="rigid", metavar="NAME|PATH",
                     help="deep-sim wheel-soil model: rigid, mer_nominal, dry_sand, lete_sand or a .toml/.json "
                          "soil file (default: rigid)")
    run.add_argument("--slip-table", default="none", metavar="PATH|default|mer_nominal|flight_ops|none",
                     help="slip table for quick-sim's drives (CSV slope_deg,slip[,lateral_drift,...]; "
                          "'default': the packaged table; 'none': kinematic, no slip; default: %(default)s)")
    run.add_argument("--out", default=None, help="output folder (default: named after the sequence)")
    run.add_argument("--video", action="store_true", help="also render rehearsal.mp4")
    run.add_argument("--seed", type=int, default=None,
                     help="seed of deep-sim's sensor noise and visual-odometry failures (default 0): the same seed, the same report")
    run.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    run.add_argument("--epoch", default=None, metavar="ISO|sol=N",
                     help="when the sequence starts, the telemetry's time base: an ISO 8601 time "
                          "(2004-02-20T12:00:00Z) or sol=N of the rover's mission (landing + N-1 sols); "
                          "default: the Unix epoch")
    _video_options(run)

    check = sub.add_parser("check", help="simple-sim only: parse and validate a sequence",
                           epilog=describe_commands(), formatter_class=argparse.RawDescriptionHelpFormatter)
    check.add_argument("sequence", help="sequence file")

    navmap = sub.add_parser("navmap", help="the onboard navigation map of a terrain alone (navmap.png, .npz, .json)")
    navmap.add_argument("--terrain", default=None,
                        help="terrain file or generator spec (default: the bundled example terrain)")
    navmap.add_argument("--out", default="navmap", help="output folder (default: %(default)s)")
    navmap.add_argument("--cell", type=float, default=None, help="cell size, m (default 0.20)")

    _batch_parser(sub)

    demo = sub.add_parser("demo", help="rehearse the bundled example end to end")
    demo.add_argument("--out", default="rehearsal_demo", help="output folder (default: %(default)s)")
    demo.add_argument("--mode", choices=("quick", "deep", "both"), default="quick",
                      help="quick: configuration kinematics; deep: the MuJoCo rover driven by the flight-software stand-ins; both: quick and deep, compared command by command (default: %(default)s)")
    demo.add_argument("--video", action="store_true", help="also render rehearsal.mp4")
    demo.add_argument("--soil", default="rigid", metavar="NAME|PATH", help="deep-sim soil (default: rigid)")
    _video_options(demo)

    render = sub.add_parser("render", help="render the video of a finished run from its telemetry (no rehearsal)")
    render.add_argument("folder", help="a run's output folder (with telemetry.mcap)")
    render.add_argument("-o", "--output", default=None, help="MP4 to write (default: FOLDER/rehearsal.mp4)")
    render.add_argument("--from", dest="t_from", default=None, metavar="S", help="start, s from the sequence start")
    render.add_argument("--to", dest="t_to", default=None, metavar="S", help="end, s from the sequence start")
    render.add_argument("--no-ghost", action="store_true", help="with --mode both runs: no quick-sim ghost")
    render.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    _video_options(render)


    study = sub.add_parser("slip-study", help="deep-sim climbs straight up plane slopes: slip against slope")
    study.add_argument("--slopes", default=None, help="comma-separated slopes in degrees, 0 to 45 "
                                                      "(default: 0,5,10,15,20,25,30,32)")
    study.add_argument("--soil", default="mer_nominal", metavar="NAME|PATH", help="default: %(default)s")
    study.add_argument("--rover", choices=("opportunity", "spirit"), default="opportunity",
                       help="the rover whose IDD calibration and model to use (default: %(default)s)")
    study.add_argument("--distance", default=None, help="odometry distance of each climb, m (default 1)")
    study.add_argument("--out", default="slip_study", help="output folder (default: %(default)s)")
    return p


#: What the first run after an install spends compiling the kernels, s, on one core: the bundled
#: demo's 57 s at load 2 on a 2-core machine, about 47 s scaled to a quiet one
#: (scripts/bench_compile.py, the README's first_demo row); a busy machine takes longer.
FIRST_RUN_COMPILE_S = 50
#: The same where rehearsal.precompile's helper compiles the kernels needed after settle on a
#: second core: the run itself compiles the settle kernels, about 53 % of the compile CPU time
#: (scripts/bench_compile.py, three runs each interleaved at load 2-3: median 25.4 of 48.3 s),
#: about 26 s of the quiet machine's 49 s; 30 s leaves room for a busier one.
FIRST_RUN_COMPILE_HELPED_S = 30


@contextlib.contextmanager
def _announce_compiles(quiet: bool = False):
    """Say so on stderr when numba starts compiling the kernels (the first run after an
    install, or after the cache was cleared: numba caches them under the user cache folder),
    with the shorter estimate where rehearsal.precompile's helper compiles part of them on a
    second core. Numba raises its compile event only on a cache miss, so a warm run prints
    nothing. The listener goes when the block ends (``main`` may run many times in one
    process)."""
    if quiet:
        yield
        return
    from numba.core import event

    class _Notice(event.Listener):
        said = False

        def on_start(self, ev):
            if not self.said:
                from rehearsal import precompile

                self.said = True
                about = FIRST_RUN_COMPILE_HELPED_S if precompile.helping() else FIRST_RUN_COMPILE_S
                print(f"rehearse: compiling kernels, once after install (about {about} s) ...",
                      file=sys.stderr, flush=True)

        def on_end(self, ev):
            pass

    notice = _Notice()
    event.register("numba:compile", notice)
    try:
        yield
    finally:
        event.unregister("numba:compile", notice)


def _default_out(args) -> Path:
    return Path(f"{Path(args.sequence).stem}_rehearsal")


def _batch_parser(sub) -> None:
    batch = sub.add_parser("batch", help="rehearse every case and Monte Carlo block of a TOML manifest")
    batch.add_argument("manifest", help="manifest (TOML: [[case]], [[sweep]], [[montecarlo]] tables)")
    batch.add_argument("--out", required=True, help="output folder: one folder per case, summary.json, summary.csv")
    batch.add_argument("--workers", type=int, default=None, help="worker processes (default: one per core)")
    batch.add_argument("--engine", choices=("local", "ray"), default="local",
                       help="local process pool, or Ray tasks (pip install 'mer-rehearsal[ray]')")
    batch.add_argument("--address", default=None, help="Ray cluster address (default: a local Ray)")
    batch.add_argument("--resume", action="store_true", help="skip cases already finished in --out")
    batch.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")


def _batch(args) -> int:
    """Exit 0 every case ok, 1 a case with error alerts or failed, 2 a bad manifest, 130 Ctrl-C."""
    from rehearsal.batch import load_manifest, run_batch

    manifest = load_manifest(args.manifest)  # every key and value checked before anything runs
    result = run_batch(manifest, args.out, engine=args.engine, workers=args.workers, address=args.address,
                       resume=args.resume, progress=not args.quiet and sys.stderr.isatty())
    if not args.quiet:
        counts = result.counts()
        print(f"{len(result.entries)} cases: {counts['ok']} ok, {counts['alerts']} with alerts, "
              f"{counts['failed']} failed" + (f"; {len(result.skipped)} already done" if result.skipped else ""))
        for e in result.entries:
            if e["status"] == "failed":
                print(f"  failed {e['name']}: {e['error']}")
        print(f"  summary in {Path(args.out) / 'summary.json'}")
    if result.interrupted:
        print("rehearse: interrupted; finished cases kept (run again with --resume)", file=sys.stderr)
        return 130
    return result.exit_status


def _run(args) -> int:
    from rehearsal.rehearse import rehearse

    if args.out is not None and not args.out.strip():
        raise ArgumentError("--out is empty: name an output folder (or leave --out out for "
                            f"{Path(args.sequence).stem}_rehearsal)")
    out = Path(args.out) if args.out else _default_out(args)
    with _announce_compiles(args.quiet):
        report = rehearse(Path(args.sequence), args.terrain, mode=args.mode, rover=args.rover,
                          soil=args.soil, slip_table=args.slip_table, out=out, video=args.video, seed=args.seed,
                          progress=None if args.quiet else sys.stderr.isatty(), epoch=args.epoch,
                          **_video_kwargs(args))
    if not args.quiet:
        print(report.summary())
        print(f"  outputs in {out}/: {', '.join(sorted(report.files))}")
    return _output_status(report, out, report.exit_status)


def _video_kwargs(args) -> dict:
    return {"video_size": args.video_size, "video_fps": args.video_fps, "video_speed": args.video_speed,
            "camera": args.camera}


def _output_status(report, out, status: int) -> int:
    """A requested output that could not be written fails a run that would otherwise pass
    (EXIT_OUTPUT_FAILED), saying why; error alerts keep their status."""
    for name, why in report.output_errors.items():
        level = "error" if name == "report.json" or status == EXIT_OK else "warning"
        print(f"rehearse: {level}: {out / name} not written: {why}", file=sys.stderr)
    if "report.json" in report.output_errors:  # the report is the product: without it the run failed
        return EXIT_BAD_INPUT
    return EXIT_OUTPUT_FAILED if report.output_errors and status == EXIT_OK else status


def _check(args) -> int:
    """Simple-sim: every bad line is reported (file:line:column), not only the first."""
    import math

    from rehearsal.sequence import check_errors, parse, read

    source = str(args.sequence)
    text = read(source)  # an unreadable, oversized file or a bad byte raises, naming the file
    problems, total = check_errors(text, source)  # the first MAX_REPORTED_ERRORS, and the count
    for err in problems:
        print(f"rehearse: error: {err}", file=sys.stderr)
    if total > len(problems):
        print(f"rehearse: error: ... and {total - len(problems)} more", file=sys.stderr)
    if problems:
        return EXIT_BAD_INPUT
    seq = parse(text, source)
    if not seq.commands:
        print(f"rehearse: warning: {source} has no commands", file=sys.stderr)
    print(f"{seq.source}: {len(seq.commands)} commands; start x={seq.start.x:g} m y={seq.start.y:g} m "
          f"heading={math.degrees(seq.start.heading):g} deg: OK")
    return EXIT_OK


def _navmap(args) -> int:
    """The GESTALT-style navigation map of a terrain (fsw_stubs.nav): navmap.png, navmap.npz
    (the per-cell measures, goodness and classes) and navmap.json (its summary)."""
    import json
    from dataclasses import replace

    import numpy as np

    from fsw_stubs.nav import DEFAULT_NAV_PARAMS, NavMap
    from rehearsal.errors import ArgumentError
    from rehearsal.model.terrain import Terrain
    from rehearsal.outputs.navmap_plot import plot_navmap
    from rehearsal.outputs.writer import prepare_folder
    from rehearsal.rehearse import _terrain

    terrain: Terrain = _terrain(args.terrain)
    params = DEFAULT_NAV_PARAMS
    if args.cell is not None:
        if not args.cell > 0.0:
            raise ArgumentError(f"--cell must be > 0 m, got {args.cell:g}")
        params = replace(params, cell_size=args.cell)
    m = NavMap.from_terrain(terrain, params)
    out = prepare_folder(args.out)
    plot_navmap(out / "navmap.png", terrain, m, title=f"navigation map of {Path(terrain.name).name}")
    np.savez_compressed(out / "navmap.npz", origin=np.asarray(m.origin), cell_size=m.cell_size, step=m.step,
                        tilt=m.tilt, roughness=m.roughness, goodness=m.goodness, classes=m.classes, cause=m.cause)
    summary = m.summary()
    (out / "navmap.json").write_text(json.dumps(summary, indent=2) + "\n")
    causes = ", ".join(f"{k} {v}" for k, v in summary["hazard_causes"].items())
    print(f"{terrain.name}: {m.shape[0]}x{m.shape[1]} cells of {m.cell_size:g} m; hazard "
          f"{100 * summary['hazard_fraction']:.2f} % of the cells ({causes})")
    print(f"  outputs in {out}/: navmap.json, navmap.npz, navmap.png")
    return EXIT_OK


def _demo(args) -> int:
    from rehearsal.examples import demo_paths
    from rehearsal.rehearse import rehearse

    seq, terrain = demo_paths()
    out = Path(args.out)
    print(f"rehearsing the bundled example {seq.name} on {terrain.name} ...")
    with _announce_compiles():
        report = rehearse(seq, terrain, mode=args.mode, soil=args.soil, out=out, video=args.video,
                          progress=sys.stderr.isatty(), **_video_kwargs(args))
    print(report.summary())
    print(f"  outputs in {out}/: {', '.join(sorted(report.files))}")
    return _output_status(report, out, EXIT_OK)  # the demo shows alerts; it succeeds when it runs end to end


def _render(args) -> int:
    """The video of a finished run, from its telemetry.mcap: no rehearsal."""
    from rehearsal.outputs.video.replay import load_run
    from rehearsal.outputs.video import VideoOptions, write_video

    options = VideoOptions.make(size=args.video_size, fps=args.video_fps, speed=args.video_speed,
                                camera=args.camera, t_from=args.t_from, t_to=args.t_to, ghost=not args.no_ghost)
    run = load_run(args.folder)
    output = Path(args.output) if args.output else Path(args.folder) / "rehearsal.mp4"
    try:
        result = write_video(output, run.terrain, run.timelines, run.story, options, rover=run.rover,
                             progress=not args.quiet and sys.stderr.isatty())
    except Exception as exc:  # a requested output that cannot be made fails the command, saying why
        why = str(exc) if isinstance(exc, RehearsalError) else f"{type(exc).__name__}: {exc}"
        print(f"rehearse: error: {output} not written: {why}", file=sys.stderr)
        return EXIT_OUTPUT_FAILED
    if not args.quiet:
        print(f"{output}: {result.frames} frames at {result.fps:g} frames/s, x{result.speed:g}, "
              f"{result.t_from:.1f}-{result.t_to:.1f} s of the run, {result.size[0]}x{result.size[1]}")
    return EXIT_OK


def _slip_study(args) -> int:
    from rehearsal.slip.study import parse_distance, parse_slopes, run_study

    slopes = parse_slopes(args.slopes)
    distance = parse_distance(args.distance)
    result = run_study(slopes, soil=args.soil, rover=args.rover, distance=distance, out=Path(args.out),
                       progress=sys.stderr.isatty())
    print(result.summary())
    print(f"  outputs in {args.out}/: {', '.join(sorted(result.files))}")
    return EXIT_OK


class _NewFolder:
    """Removes the output folder ``out`` on leaving if this command created it and
    it is still empty (a rehearsal that failed before writing anything)."""

    def __init__(self, out):
        self.out = None if out is None else Path(out)
        self.existed = self.out is None or self.out.exists()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if not self.existed and self.out.is_dir() and not any(self.out.iterdir()):
            self.out.rmdir()
        return False


_LOG_HANDLER = None


def _logging(verbose: int) -> None:
    """The library logs through ``logging`` (logger ``rehearsal``) and prints nothing; the
    CLI shows it on stderr with -v (info) or -vv (debug)."""
    import logging

    global _LOG_HANDLER
    logger = logging.getLogger("rehearsal")
    if _LOG_HANDLER is not None:
        logger.removeHandler(_LOG_HANDLER)
        _LOG_HANDLER = None
    if verbose:
        _LOG_HANDLER = logging.StreamHandler(sys.stderr)
        _LOG_HANDLER.setFormatter(logging.Formatter("rehearse: %(levelname)s %(name)s: %(message)s"))
        logger.addHandler(_LOG_HANDLER)
        logger.setLevel(logging.DEBUG if verbose > 1 else logging.INFO)


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    _logging(args.verbose)
    try:
        with _NewFolder(getattr(args, "out", None) or (args.command == "run" and _default_out(args)) or None):
            return {"run": _run, "check": _check, "batch": _batch, "navmap": _navmap, "demo": _demo, "render": _render,
                    "slip-study": _slip_study}[args.command](args)
    except RehearsalError as exc:
        print(f"rehearse: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("rehearse: interrupted", file=sys.stderr)
        return 130


def entry() -> int:
    """The ``rehearse`` command (the console script; ``python -m rehearsal``): :func:`main`
    in a process that ends when it returns. What is still alive then is freed by the exit
    itself, so it is first moved out of the garbage collector's reach (``gc.freeze``): the
    interpreter's finalisation would otherwise collect over every object of numpy, numba,
    MuJoCo, matplotlib and the run's states again, 0.4 s of a 4 s quick-sim run
    (``scripts/bench_cli.py``). :func:`main`, which scripts and tests call in processes
    that go on, leaves the collector as it was."""
    try:
        return main()
    finally:
        gc.freeze()


if __name__ == "__main__":  # pragma: no cover
    sys.exit(entry())
