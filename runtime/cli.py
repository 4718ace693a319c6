"""The ``amble`` command line. Every user mistake ends in one message and exit code 2."""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
from collections.abc import Callable
from pathlib import Path

# The tick's matrix products are tiny; BLAS threads only add wake-up latency (measured:
# 8 ms instead of 0.07 ms for 10,000 agents on two cores). Must precede numpy's import.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


import runtime  # noqa: E402
from drivers.dynamixel import bus_cli  # noqa: E402

from drivers.backend import Reports  # noqa: E402
from runtime.base import config  # noqa: E402
from runtime.base.errors import AmbleError, InputError  # noqa: E402
from runtime.output.progress import LogHandler, ProgressLine  # noqa: E402

EXIT_USAGE = 2
BENCHMARKS = ("core", "walk", "bus", "sim")  # bench/bench_NAME.py


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="amble", description="Behaviour runtime for walking characters and "
                                "robots (Ashida et al., 2001: Pedestrians).")
    p.add_argument("--version", action="version", version=f"amble {runtime.__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    run = sub.add_parser("run", help="run agents on a body and write a trace")
    run.add_argument("--agent", default="neutral", metavar="PRESET",
                     help="agent preset name or YAML path; a comma list is cycled over the agents "
                     f"(shipped: {', '.join(config.shipped('agents'))})")
    run.add_argument("--agents", type=int, default=1, metavar="N", help="number of agents (default 1)")
    run.add_argument("--seconds", type=float, default=30.0, metavar="S", help="runtime seconds (default 30)")
    run.add_argument("--seed", type=int, default=0, metavar="K", help="random seed (default 0)")
    run.add_argument("--rate", type=float, default=30.0, metavar="HZ", help="tick rate (default 30)")
    run.add_argument("--realtime", action="store_true", help="follow the wall clock (default: as fast as possible)")
    run.add_argument("--backend", metavar="NAME", help="body to drive: record, sim, dynamixel (default record; "
                     "sim when --scene, --render or --gui is given)")
    run.add_argument("--scene", metavar="NAME", help="world for --backend sim, shipped name or YAML path "
                     f"(default plain; shipped: {', '.join(config.shipped('scenes'))})")
    run.add_argument("--render", metavar="PATH", help="also write a video of the sim (.mp4, or .gif without ffmpeg)")
    run.add_argument("--render-size", metavar="WxH", help="video size in pixels (default: the scene camera's)")
    run.add_argument("--gui", action="store_true", help="show the sim in a pybullet window with emotion sliders "
                     "for --view-agent (needs a display; follows the wall clock)")
    run.add_argument("--rig", metavar="NAME", help="servo rig for --backend dynamixel, shipped name or YAML path "
                     f"(default upper_body_xl430; shipped: {', '.join(config.shipped('rigs'))})")
    run.add_argument("--port", metavar="P", help="servo bus serial port, or 'emulated' for an in-process emulated "
                     "bus (default: the rig's)")
    run.add_argument("--baud", type=int, metavar="BPS", help="servo bus baud rate (default: the rig's)")
    run.add_argument("--observations", default="default", metavar="NAME",
                     help="observed distribution, shipped name or YAML path (default: default)")
    run.add_argument("--script", metavar="PATH", help="planned actions (YAML) for the planned queue")
    run.add_argument("--identical", action="store_true",
                     help="give every agent the population base rates (no between-subject dispersion)")
    run.add_argument("--trace", default="out/trace.jsonl", metavar="PATH", help="trace file (JSON Lines)")
    run.add_argument("--joints", metavar="PATH.npz", help="also write joint samples")
    run.add_argument("--bvh", metavar="PATH.bvh", help="also write one agent's motion as BVH")
    run.add_argument("--plot", metavar="PATH.png", help="also draw one agent's stick-figure key frames")
    run.add_argument("--view-agent", type=int, default=0, metavar="K", help="the agent for --bvh and --plot")
    run.add_argument("--configs", metavar="DIR", help="a folder of your own configs over the shipped ones: its "
                     "actions.yaml, styles/happy.yaml, agents/mine.yaml, ... replace or add to them")
    chatter = run.add_mutually_exclusive_group()
    chatter.add_argument("-q", "--quiet", action="store_true", help="log only warnings and errors (a lost servo, "
                         "a torque off that failed), not start-up and end-of-run messages")
    chatter.add_argument("-v", "--verbose", action="store_true", help="also log debug messages")

    check = sub.add_parser("check", help="validate config files (all shipped ones when none are given)")
    check.add_argument("configs", nargs="*", metavar="CONFIG")
    check.add_argument("--configs", dest="overlay", metavar="DIR", help="check with this folder over the shipped "
                       "configs, as `run --configs DIR` reads them (default files: all of DIR's)")

    fit = sub.add_parser("fit", help="fit an observed distribution from annotated video")
    fit.add_argument("annotations", metavar="ANNOTATIONS", help="CSV/TSV (subject, action, start_s, end_s) "
                     "or ELAN tab-delimited export")
    fit.add_argument("-o", "--output", required=True, metavar="DISTRIBUTION",
                     help="observations YAML to write, e.g. configs/observations/mine.yaml")
    fit.add_argument("--format", choices=("auto", "csv", "elan"), default="auto")
    fit.add_argument("--window-s", type=float, metavar="S", help="observation window per subject, s")
    fit.add_argument("--map", action="append", default=[], metavar="LABEL=ACTION",
                     help="map an annotation label to an action name (repeatable)")

    report = sub.add_parser("report", help="counts vs expected rates, and a timeline picture")
    report.add_argument("trace", metavar="TRACE")
    report.add_argument("--timeline", metavar="PNG", help="draw the timeline to this PNG")
    report.add_argument("--show-agents", metavar="LIST", help="agents to draw, e.g. 0,1,2 (default first 4)")
    report.add_argument("--until", type=float, metavar="S", help="draw the timeline up to this time")

    bench = sub.add_parser("bench", help="run the benchmarks (from a source checkout, as make bench does)")
    bench.add_argument("which", nargs="*", default=list(BENCHMARKS), metavar="NAME",
                       help=f"some of: {', '.join(BENCHMARKS)} (default all)")
    bus_cli.add_bus_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    try:
        args = _parser().parse_args(argv)
        return {"run": _run, "check": _check, "fit": _fit, "report": _report,
                "bus": bus_cli.run_bus, "bench": _bench}[args.command](args)
    except AmbleError as exc:
        print(f"amble: error: {exc}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("amble: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (``amble check | head -1``): stop quietly
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141  # 128 + SIGPIPE, what a shell reports for a program killed by the closed pipe


def _log_to_stderr(level: int) -> None:
    """Messages of the ``amble.*`` loggers (the bodies') to stderr, on lines of their own beside the progress."""
    logger = logging.getLogger("amble")
    for handler in [h for h in logger.handlers if isinstance(h, LogHandler)]:  # main() may run twice in a process
        logger.removeHandler(handler)
    logger.addHandler(LogHandler(sys.stderr))
    logger.setLevel(level)
    logger.propagate = False


def _run(args: argparse.Namespace) -> int:
    from runtime.builder import build
    from runtime.output.samples import JointRecorder
    from runtime.output.trace import TraceWriter

    _log_to_stderr(logging.WARNING if args.quiet else logging.DEBUG if args.verbose else logging.INFO)
    for name, value in (("--seconds", args.seconds), ("--rate", args.rate)):
        if not 0 < value < float("inf"):
            raise InputError(f"{name} must be a positive number, got {value:g}")
    args.backend = args.backend or ("sim" if args.scene or args.render or args.gui else "record")
    if (args.scene or args.render or args.gui) and args.backend != "sim":
        raise InputError("--scene, --render and --gui apply to --backend sim only")
    options = {k: v for k, v in (("rig", args.rig), ("port", args.port), ("baud_bps", args.baud)) if v is not None}
    if options and args.backend != "dynamixel":
        raise InputError("--rig, --port and --baud apply to --backend dynamixel only")
    if args.backend == "sim":
        options["gui"] = args.gui
    if args.agents < 1:
        raise InputError(f"--agents must be at least 1, got {args.agents}")
    rt = build(args.agent, args.agents, seed=args.seed, rate_hz=args.rate, backend=args.backend, scene=args.scene,
               observations=args.observations, script=args.script, individual=not args.identical,
               configs=args.configs, **options)
    backend, agents = rt.backend, rt.agents
    size_px = (0, 0)
    if args.render:
        from sim.render import check_path, parse_size
        size_px = parse_size(args.render_size) if args.render_size else backend.scene.camera.size_px
        check_path(args.render, size_px)
    realtime = args.realtime or args.gui or backend.wall_clock  # hardware follows the wall clock
    if not 0 <= args.view_agent < args.agents:
        raise InputError(f"--view-agent {args.view_agent}: the run has agents 0..{args.agents - 1}")
    rt.trace = TraceWriter(args.trace, rt.header(args.seed, args.backend), rt.behaviour.catalog.names)
    # SIGTERM ends the run like Ctrl-C: through the finally below (or open's own clean-up), so the body is left safe.
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))
    try:
        rt.open()
    except BaseException:
        rt.trace.close()
        raise
    if args.joints or args.bvh or args.plot:
        rt.recorder = JointRecorder(args.joints, rt.joint_names, tuple(j.name for j in backend.joints))
    status = backend.status if isinstance(backend, Reports) else None
    progress = _Progress(args.seconds, status)
    on_tick: list[Callable[[object], None]] = []
    if args.render:  # the video's progress bar replaces the plain one
        from sim.render import Recording
        progress = Recording(backend, args.render, args.seconds, size_px, agents.presets)
    if args.gui:
        from sim.gui import EmotionSliders
        on_tick.append(EmotionSliders(backend, agents, args.view_agent))
    on_tick.append(progress)
    try:
        stats = rt.run(args.seconds, realtime=realtime, on_tick=lambda r: [f(r) for f in on_tick])
    finally:
        rt.close()
        progress.done()
    print(f"ran {agents.n} agent(s) for {rt.t_s:.1f} s at {args.rate:g} Hz: {stats.ticks} ticks"
          + (f", {stats.overruns} overruns" if realtime else ""))
    if status is not None:
        print(f"{args.backend}: {status()}")
    print(f"trace: {args.trace}")
    if args.render:
        print(f"video: {args.render} ({progress.frames} frames at {progress.fps:g} fps, {size_px[0]}x{size_px[1]})")
    if rt.recorder is not None:
        _write_motion(args, rt)
    return 0


def _write_motion(args: argparse.Namespace, rt: object) -> None:
    """The optional outputs made from the recorded joint samples: npz, BVH, key-frame picture."""
    from runtime.output.trace import read_trace

    samples = rt.recorder.arrays()  # type: ignore[attr-defined]
    skeleton = getattr(rt.animation, "sk", None)  # type: ignore[attr-defined]
    if args.joints:
        rt.recorder.save(samples)  # type: ignore[attr-defined]
        print(f"joints: {args.joints}")
    if skeleton is None:
        return
    k = args.view_agent
    if args.bvh:
        from runtime.output.bvh import write_bvh
        write_bvh(args.bvh, skeleton, samples["targets_rad"][:, k].astype(float), samples["root_m"][:, k],
                  samples["heading_rad"][:, k], rt.period_s)  # type: ignore[attr-defined]
        print(f"bvh: {args.bvh} (agent {k})")
    if args.plot:
        from runtime.output.plot import key_frames
        _, events, _ = read_trace(args.trace)
        key_frames(skeleton, samples, events, args.plot, k,
                   title=f"amble: agent {k} ({rt.agents.presets[k]})")  # type: ignore[attr-defined]
        print(f"plot: {args.plot} (agent {k})")


class _Progress:
    """The loop's ``on_tick`` without a video: simulated time, speed and, for a bus, its health."""

    def __init__(self, seconds: float, status: Callable[[], str] | None = None) -> None:
        self.seconds, self.status, self.line = seconds, status, ProgressLine()

    def __call__(self, rt: object) -> None:
        if self.line.due():
            t_s = rt.t_s  # type: ignore[attr-defined]
            text = f"  {t_s:8.1f} / {self.seconds:g} s  ({self.line.speed(t_s):.1f}x real time)"
            if self.status is not None:  # a body with a bus: tick rate, overruns, comm errors, lost joints
                stats = rt.stats  # type: ignore[attr-defined]
                text += f"  {self.line.speed(stats.ticks):.0f} ticks/s, {stats.overruns} overruns, {self.status()}"
            self.line.show(text)

    def done(self) -> None:
        self.line.clear()


def _check(args: argparse.Namespace) -> int:
    with config.overlay(args.overlay):
        return _check_files(args, [Path(p) for p in args.configs] or [Path(args.overlay or config.config_root())])


def _check_files(args: argparse.Namespace, given_paths: list[Path]) -> int:
    from runtime.behaviour.agent import load_physiology, load_preset
    from runtime.behaviour.catalog import load_catalog
    from runtime.behaviour.distribution import load_distribution
    from runtime.behaviour.fit import fit_table
    from runtime.behaviour.modulation import load_modulation
    from runtime.behaviour.script import load_script

    catalog = load_catalog()
    paths = []
    for given in given_paths:
        paths += sorted(given.rglob("*.yaml")) if given.is_dir() else [given]
    for path in paths:
        kind = _kind(path)
        if kind == "actions":
            load_catalog(path)
        elif kind == "modulation":
            load_modulation(catalog, path)
        elif kind == "physiology":
            load_physiology(path)
        elif kind == "walk":
            from runtime.body.walk import load_walk
            load_walk(path)
        elif kind == "agents":
            load_preset(path)
        elif kind == "observations":
            dist = load_distribution(path, catalog)
            if args.configs:
                print(fit_table(dist))
        elif kind == "scripts":
            load_script(path, catalog, n_agents=10**9)
        elif kind is None:
            raise InputError(f"{path}: not a config amble knows (expected a file in configs/agents, "
                             "configs/observations or configs/scripts, or actions/modulation/physiology/walk.yaml)")
        elif kind == "rigs":
            from drivers.dynamixel.rig import load_rig
            load_rig(path)
        elif kind == "scenes":
            from sim.scene import load_scene
            load_scene(path)
        else:  # styles, bodies: read by later parts of the runtime; here only parsed
            config.load(path)
        print(f"ok  {path}")
    return 0


def _kind(path: Path) -> str | None:
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    if path.stem in ("actions", "modulation", "physiology", "walk"):
        return path.stem
    parent = path.resolve().parent.name
    return parent if parent in ("agents", "observations", "scripts", "styles", "bodies", "rigs", "scenes") else None


def _fit(args: argparse.Namespace) -> int:
    from runtime.behaviour.catalog import load_catalog
    from runtime.behaviour.distribution import fit
    from runtime.behaviour.fit import fit_table, read_annotations, write_observations

    mapping = {}
    for item in args.map:
        label, sep, action = item.partition("=")
        if not sep or not label or not action:
            raise InputError(f"--map {item!r}: expected LABEL=ACTION, e.g. --map 'head scratch=scratch_head'")
        mapping[label] = action
    catalog = load_catalog()
    obs = read_annotations(Path(args.annotations), catalog, args.format, args.window_s, mapping)
    print(fit_table(fit(obs)))
    write_observations(obs, Path(args.output))
    print(f"wrote {args.output} ({len(obs.subjects)} subjects); use it with "
          f"`amble run --observations {args.output}`")
    return 0


def _bench(args: argparse.Namespace) -> int:
    """Run bench/bench_NAME.py in this interpreter; the benchmarks are not part of the wheel."""
    import runpy

    folder = Path(runtime.__file__).resolve().parent.parent / "bench"
    if not folder.is_dir():
        raise InputError(f"amble bench needs a source checkout: {folder} not found (clone the repository and "
                         "run `make bench` there)")
    if unknown := [name for name in args.which if name not in BENCHMARKS]:
        raise InputError(f"amble bench {' '.join(unknown)}: no such benchmark; choose from {', '.join(BENCHMARKS)}")
    for name in args.which:
        script = str(folder / f"bench_{name}.py")
        sys.argv = [script]  # each benchmark parses its own (default) options
        runpy.run_path(script, run_name="__main__")
    return 0


def _report(args: argparse.Namespace) -> int:
    from runtime.output.report import summarize, timeline
    from runtime.output.trace import read_trace

    header, events, summary = read_trace(args.trace)
    print(summarize(header, events, summary))
    if args.timeline:
        agents = None
        if args.show_agents:
            try:
                agents = [int(a) for a in args.show_agents.split(",")]
            except ValueError:
                raise InputError(f"--show-agents {args.show_agents!r}: expected a comma list of agent numbers") \
                    from None
        timeline(header, events, args.timeline, agents, args.until)
        print(f"timeline: {args.timeline}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
