"""The `fosc-mj` command line. Errors are one line on stderr: exit 2 bad input, 3 diverged."""

from __future__ import annotations

import argparse
import signal
import sys

from fosc_mj import metrics
from fosc_mj.errors import ConfigError, FoscError
from fosc_mj.scenario import CONTROLLERS, SCENARIOS, get_scenario

DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"

EXIT_OK, EXIT_BAD_INPUT, EXIT_DIVERGED = 0, 2, 3
_INTERRUPT_EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143}
_received_signal = [signal.SIGINT]


def _terminate(signum, frame):  # SIGTERM stops a run like Ctrl-C does: what exists is kept
    _received_signal[0] = signum
    raise KeyboardInterrupt


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's usage dump -> one line, exit 2
        self.exit(EXIT_BAD_INPUT, f"fosc-mj: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="fosc-mj", description="Adaptive robust control of the floating oscillator in MuJoCo.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = sub.add_parser(
        "run",
        help="run one scenario and print Yao's indices",
        description="Run one scenario (default: the paper's experiment) and print Yao's indices.",
        epilog=(
            "examples:\n  fosc-mj run\n  fosc-mj run --controller lqr --duration-s 10 --metrics out.json\n"
            "  fosc-mj run --save runs/arc.rrd\n  fosc-mj run --from-recording runs/arc.rrd --metrics again.json"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    run.add_argument("scenario", nargs="?", default="paper", help=f"scenario name ({', '.join(SCENARIOS)})")
    run.add_argument("--controller", choices=CONTROLLERS, help="controller (default: the scenario's)")
    run.add_argument("--duration-s", type=float, help="simulated seconds (default: the scenario's)")
    run.add_argument("--seed", type=int, help="random seed (default: the scenario's)")
    run.add_argument("--metrics", metavar="PATH.json", help="write the metrics JSON here")
    run.add_argument("--save", metavar="PATH.rrd", help="write a Rerun recording (headless) here")
    live = run.add_argument_group("live viewing (streams in chunks of 0.1 s of simulated time)")
    live.add_argument(
        "--connect", nargs="?", const=DEFAULT_URL, metavar="URL", help=f"stream to a viewer ({DEFAULT_URL})"
    )
    live.add_argument("--serve-web", action="store_true", help="serve a web viewer (on 127.0.0.1 unless --bind)")
    live.add_argument("--bind", default="127.0.0.1", metavar="ADDR", help="address --serve-web binds to")
    live.add_argument("--spawn", action="store_true", help="spawn a native Rerun viewer")
    run.add_argument("--plot", metavar="PATH.png", help="draw the paper's Fig. 2 and 3 and theta_hat here")
    run.add_argument(
        "--from-recording", metavar="RUN.rrd", help="re-run the scenario and controller recorded in RUN.rrd"
    )
    run.add_argument("--quiet", action="store_true", help="print nothing but errors")
    plot = sub.add_parser(
        "plot",
        help="draw the paper's figures from a recording",
        description="Draw Fig. 2 (reference, y1, tracking error), Fig. 3 (voltage) and theta_hat from a recording.",
        epilog="example:\n  fosc-mj plot runs/arc.rrd --out runs/arc.png",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    plot.add_argument("recording", metavar="RUN.rrd")
    plot.add_argument("--out", metavar="PATH.png", help="output image (default: RUN.png beside the recording)")
    return parser


def cmd_plot(args: argparse.Namespace) -> int:
    from pathlib import Path

    from fosc_mj.viz import figures, readback

    entities = ["/tracking/position", "/control/voltage", "/adaptation/theta_hat"]
    rec = readback.read(args.recording, entities)
    if "/tracking/position" not in rec.series:
        raise ConfigError(f"recording {args.recording!r} holds no tracking signals; allowed: a fosc-mj recording")
    t, position = rec.series["/tracking/position"]
    _, voltage = rec.series["/control/voltage"]
    theta = rec.series.get("/adaptation/theta_hat", (None, None))[1]
    out = Path(args.out) if args.out else Path(args.recording).with_suffix(".png")
    title = f"{rec.properties.get('scenario:name', '')} / {rec.properties.get('scenario:controller', '')}"
    figures.plot(out, t, position[:, 0], position[:, 1], voltage[:, 0], theta, title=title)
    print(f"figure written to {out}")
    return EXIT_OK


def cmd_run(args: argparse.Namespace) -> int:
    from fosc_mj.runner import run_scenario

    if args.from_recording:
        from fosc_mj.scenario import from_dict
        from fosc_mj.viz import readback

        recorded = readback.read(args.from_recording).scenario_json()
        scenario = from_dict(recorded["scenario"]).replace(controller=recorded["controller"])
    else:
        scenario = get_scenario(args.scenario)
    changes = {}
    if args.controller:
        changes["controller"] = args.controller
    if args.duration_s is not None:
        changes["duration_s"] = args.duration_s
    if args.seed is not None:
        changes["seed"] = args.seed
    scenario = scenario.replace(**changes)
    stream = None
    if args.connect or args.serve_web or args.spawn:
        from fosc_mj.runner import lyapunov_rate
        from fosc_mj.viz.live import LiveSink, LiveStream

        sink = LiveSink(connect_url=args.connect, serve_web=args.serve_web, spawn=args.spawn, bind=args.bind)
        stream = LiveStream(sink, lyapunov=lyapunov_rate(scenario, scenario.controller))
    run = run_scenario(scenario, progress=stream)
    if stream is not None:
        from fosc_mj.runner import theta_reference

        stream.finish(run.result, run.provenance(), theta_reference(scenario))
    if args.metrics:
        metrics.write_json(run.metrics, args.metrics)
    if args.save:
        run.save_recording(args.save)
    if args.plot:
        run.save_figure(args.plot)
    if not args.quiet:
        print(format_metrics(scenario.name, scenario.controller, run.metrics))
        if run.result.stop_reason:
            print(f"stopped: {run.result.stop_reason}")
        for label, path in (("metrics", args.metrics), ("recording", args.save), ("figure", args.plot)):
            if path:
                print(f"{label} written to {path}")
    if run.result.interrupted:
        return _INTERRUPT_EXIT.get(_received_signal[0], 130)
    return EXIT_DIVERGED if run.result.diverged else EXIT_OK


def format_metrics(scenario: str, controller: str, m: dict) -> str:
    mm = 1e3
    return (
        f"{scenario} / {controller}: RMS e {m['e_rms_m'] * mm:.4f} mm, max e {m['e_max_m'] * mm:.4f} mm, "
        f"e_F (last {m['e_final_window_s']:g} s) {m['e_final_max_m'] * mm:.4f} mm, "
        f"RMS u {m['u_rms_v']:.3f} V, max u {m['u_max_v']:.3f} V, c_u {m['c_u']:.4f}, "
        f"saturated {100 * m['saturation_fraction']:.1f} %, theta_hat in bounds: {m['theta_hat_in_bounds']}, "
        f"{m['steps']} steps in {m['wall_time_s']:.2f} s"
    )


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if argv is None:  # the console script: SIGTERM behaves like Ctrl-C
        signal.signal(signal.SIGTERM, _terminate)
    try:
        if args.command == "run":
            return cmd_run(args)
        if args.command == "plot":
            return cmd_plot(args)
    except FoscError as exc:
        print(f"fosc-mj: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("fosc-mj: interrupted", file=sys.stderr)
        return _INTERRUPT_EXIT.get(_received_signal[0], 130)
    return EXIT_BAD_INPUT


if __name__ == "__main__":
    sys.exit(main())
