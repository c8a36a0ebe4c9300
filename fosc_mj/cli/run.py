"""`fosc-mj run`: one scenario, Yao's indices, and on request its metrics, recording and figure."""

from __future__ import annotations

import argparse
import ipaddress
import json
import warnings
from pathlib import Path

from fosc_mj import outputs
from fosc_mj.catalog.controllers import CONTROLLERS
from fosc_mj.cli.common import (
    AUTO,
    DEFAULT_URL,
    EXIT_DIVERGED,
    EXIT_OK,
    FIGURE_SUFFIXES,
    GLOSSARY,
    INTERRUPT_EXIT,
    RECORDING_BYTES_PER_SAMPLE,
    VIDEO_SUFFIXES,
    ProgressBar,
    add_scenario_arguments,
    chain_progress,
    format_metrics,
    output_path,
    received_signal,
    render_video,
    report_written,
    scenario_from_args,
)
from fosc_mj.errors import ConfigError, unknown_name
from fosc_mj.sim import metrics
from fosc_mj.sim.simulation import ControllerFault


def _controller(name: str) -> str:
    """A registered controller's name; argparse reports anything else in one line, with a suggestion."""
    if name not in CONTROLLERS:
        raise argparse.ArgumentTypeError(str(unknown_name("controller", name, CONTROLLERS)))
    return name


def add_parser(sub: argparse._SubParsersAction, raw: type[argparse.HelpFormatter]) -> None:
    run = sub.add_parser(
        "run",
        help="run one scenario and print Yao's indices",
        description=(
            "Run one scenario (default: the paper's experiment) and print Yao's indices L2[e], e_M, e_F, L2[u], "
            "u_M, c_u, the saturation and the outcome, with a warning where one misleads."
        ),
        epilog=(
            "examples:\n  fosc-mj run\n  fosc-mj run --controller lqr --duration-s 10 --metrics out.json\n"
            "  fosc-mj run sinusoid --set arc.k1=25 --save runs/arc.rrd --plot runs/arc.png\n"
            "  fosc-mj run my_scenario.toml\n  fosc-mj run --from-recording runs/arc.rrd --metrics again.json\n"
            "  fosc-mj run --duration-s 4 --video runs/arc.mp4\n\n" + GLOSSARY
        ),
        formatter_class=raw,
    )
    add_scenario_arguments(run)
    run.add_argument(
        "--controller",
        type=_controller,
        metavar="NAME",
        help=f"controller: {', '.join(CONTROLLERS)} (default: the scenario's; `fosc-mj controllers`)",
    )
    run.add_argument(
        "--metrics", nargs="?", const=AUTO, metavar="PATH.json", help="write the metrics JSON (default name: runs/…)"
    )
    run.add_argument("--json", action="store_true", help="print the metrics JSON instead of the summary")
    run.add_argument(
        "--save", nargs="?", const=AUTO, metavar="PATH.rrd", help="write a Rerun recording (default name: runs/…)"
    )
    run.add_argument(
        "--plot", nargs="?", const=AUTO, metavar="PATH.png", help="draw Fig. 2, Fig. 3 and theta_hat (default: runs/…)"
    )
    run.add_argument(
        "--video",
        nargs="?",
        const=AUTO,
        metavar="PATH.mp4",
        help="render the carts offscreen at 50 Hz with z1 overlaid, as MP4 (default name: runs/…)",
    )
    run.add_argument(
        "--log",
        nargs="?",
        const=AUTO,
        metavar="PATH.csv",
        help="write what a rig logs: time, the command and the counts the sensing produced (.csv, .mat or .parquet; "
        "docs/identify.md)",
    )
    run.add_argument(
        "--from-recording", metavar="RUN.rrd", help="re-run the scenario and controller recorded in RUN.rrd"
    )
    live = run.add_argument_group("live viewing (streams in chunks of 0.1 s of simulated time)")
    live.add_argument(
        "--connect", nargs="?", const=DEFAULT_URL, metavar="URL", help=f"stream to a viewer ({DEFAULT_URL})"
    )
    live.add_argument(
        "--serve-web",
        action="store_true",
        help="serve a web viewer (on 127.0.0.1 unless --bind) while the run goes; it stops with the run "
        "unless --keep-viewer",
    )
    live.add_argument(
        "--keep-viewer",
        action="store_true",
        help="keep the --serve-web viewer serving after the run: its address and PID are printed, stop it with "
        "`kill PID`",
    )
    live.add_argument(
        "--bind", default="127.0.0.1", metavar="ADDR", help="address --serve-web binds to (the viewer has no login)"
    )
    live.add_argument(
        "--spawn", action="store_true", help="spawn a native Rerun viewer (rerun-sdk's, on 127.0.0.1:9876)"
    )


def execute(args: argparse.Namespace) -> int:
    from fosc_mj.run.single import run_scenario

    if args.from_recording:
        from fosc_mj.scenario import from_recorded
        from fosc_mj.viz import readback

        given = {"SCENARIO": args.scenario is not None, "--set": args.set, "--effect": args.effect}
        ignored = [name for name, value in {**given, "--seed": args.seed is not None}.items() if value]
        if ignored:
            raise ConfigError(
                f"--from-recording re-runs the recorded scenario as it was, so {', '.join(ignored)} would be "
                "ignored; allowed: --controller, --duration-s and the output flags with it"
            )
        recording = readback.read(args.from_recording)
        text = recording.properties.get("scenario:json")
        if not isinstance(text, str):
            recording.scenario_json()  # says, in one line, that the recording holds no scenario
        scenario = from_recorded(text, args.from_recording)
        if args.duration_s is not None:
            scenario = scenario.replace(duration_s=args.duration_s)
    else:
        scenario = scenario_from_args(args)
    if args.controller:
        scenario = scenario.replace(controller=args.controller)
    stem = f"{scenario.name}_{scenario.controller}"
    args.metrics = output_path(args.metrics, "--metrics", "metrics", stem, (".json",))
    args.save = output_path(args.save, "--save", "recording", stem, (".rrd",))
    args.plot = output_path(args.plot, "--plot", "figure", stem, FIGURE_SUFFIXES)
    args.video = output_path(args.video, "--video", "video", stem, VIDEO_SUFFIXES)
    args.log = output_path(args.log, "--log", "log", stem, (".csv", ".mat", ".parquet"))
    if args.save:
        samples = scenario.duration_s / scenario.control_period_s
        outputs.require_space(
            Path(args.save), samples * RECORDING_BYTES_PER_SAMPLE, flag="--save", what="the recording"
        )
    if args.keep_viewer and not args.serve_web:
        raise ConfigError("--keep-viewer without --serve-web; allowed: --serve-web --keep-viewer")
    _warn_beyond_loopback(args)
    streams = []
    try:
        if args.connect or args.serve_web or args.spawn or args.save:
            from fosc_mj.run.single import lyapunov_rate
            from fosc_mj.viz.live import FILE_CHUNK_S, LiveSink, LiveStream

            lyapunov = lyapunov_rate(scenario, scenario.controller)
            if args.save:  # written while the run goes: a long or interrupted run keeps what it computed
                streams.append(LiveStream(LiveSink(save_path=args.save, chunk_s=FILE_CHUNK_S), lyapunov=lyapunov))
            if args.connect or args.serve_web or args.spawn:  # started now: one that cannot start stops here
                sink = LiveSink(connect_url=args.connect, serve_web=args.serve_web, spawn=args.spawn, bind=args.bind)
                streams.append(LiveStream(sink, lyapunov=lyapunov))
        bar = None if args.quiet or args.json else ProgressBar(scenario.controller, scenario.duration_s)
        fault = None
        try:
            run = run_scenario(scenario, progress=chain_progress(*streams, bar))
        except ControllerFault as exc:  # write what exists, then report the fault (exit 4)
            fault, run = exc, exc.run
        finally:
            if bar is not None:
                bar.close()
    except BaseException:  # refused or stopped before a result exists: no half files, no idle viewers
        for stream in streams:
            stream.abandon()
        raise
    # The outputs are written whole: a signal now is acted on once they are (the exit code says it).
    with outputs.signals_deferred(redeliver=False) as caught:
        if streams:
            from fosc_mj.run.single import theta_reference

            try:
                for stream in streams:
                    stream.finish(run.result, run.provenance(), theta_reference(scenario))
            finally:  # a failed write must not leave a viewer serving that nobody asked to keep
                _stop_web_viewer(streams, keep=args.keep_viewer, quiet=args.quiet or args.json)
        if args.metrics:
            metrics.write_json(run.metrics, args.metrics)
        if args.plot:
            run.save_figure(args.plot)
        if args.log:
            from fosc_mj.identify import playback, rig_log

            source = f"fosc-mj run {scenario.name} --controller {scenario.controller}"
            rig_log.write(args.log, playback.log_of(run.result, scenario, source=source))
    if args.video:  # minutes of rendering, stopped by Ctrl-C within a frame: the frames so far are kept
        label = f"{scenario.name} / {scenario.controller}"
        render_video(args.video, scenario, run.result, label=label, quiet=args.quiet)
    if args.json:
        print(json.dumps(metrics.document(run.metrics), indent=2))
    elif not args.quiet:
        estimates = any(n.startswith("theta_hat_") for n in run.result.signal_names)
        print(format_metrics(scenario.name, scenario.controller, run.metrics, has_estimates=estimates))
        if run.result.stop_reason:
            print(f"stopped: {run.result.stop_reason}")
        written = (
            ("metrics", args.metrics),
            ("recording", args.save),
            ("figure", args.plot),
            ("video", args.video),
            ("log", args.log),
        )
        report_written(written)
    if fault is not None:
        raise fault
    if caught:
        received_signal[0] = caught[-1]
    if run.result.interrupted or caught:
        return INTERRUPT_EXIT.get(received_signal[0], 130)
    return EXIT_DIVERGED if run.result.diverged else EXIT_OK


def _warn_beyond_loopback(args: argparse.Namespace) -> None:
    """One line where a viewer is reachable from, or the run streams to, another machine."""
    if args.serve_web and not is_loopback(args.bind):
        warnings.warn(
            f"--bind {args.bind} serves the viewer, without authentication, to every host that reaches this machine",
            stacklevel=2,
        )
    if args.connect:
        from fosc_mj.viz.live import viewer_address

        host, _ = viewer_address(args.connect)
        if not is_loopback(host):
            warnings.warn(f"--connect streams the run to {host}, another machine", stacklevel=2)


def is_loopback(host: str) -> bool:
    """True for localhost and the loopback addresses (127.0.0.0/8, ::1)."""
    if host.strip("[]") == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def _stop_web_viewer(streams: list, *, keep: bool, quiet: bool) -> None:
    """The --serve-web viewer ends with the run unless it was asked to stay (its PID was printed)."""
    from fosc_mj.viz.live import stop

    for stream in streams:
        process = getattr(stream, "viewer_process", None)
        if process is None or not stream.sink.serve_web:
            continue
        if keep:
            if not quiet:
                print(f"the web viewer keeps serving (PID {process.pid}): stop it with `kill {process.pid}`")
        else:
            stop(process)
