"""The `fosc-mj` command line. Errors are one line on stderr: exit 2 bad input, 3 diverged,
130 / 143 interrupted (what was computed is still written)."""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import threading
import time
import warnings
from pathlib import Path

from fosc_mj import outputs
from fosc_mj.errors import ConfigError, FoscError
from fosc_mj.sim import metrics
from fosc_mj.sim.simulation import ControllerFault
from fosc_mj.study.controller_registry import CONTROLLERS
from fosc_mj.study.scenario import SCENARIOS

EXIT_OK, EXIT_BAD_INPUT, EXIT_DIVERGED = 0, 2, 3
_INTERRUPT_EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143}
_received_signal = [signal.SIGINT]
DEFAULT_URL = "rerun+http://127.0.0.1:9876/proxy"
AUTO = "<auto>"  # an output flag given without a path: a name from the scenario and controller
# Bytes of recording per sample (measured: ARC streamed in 10 s chunks, every series and the 50 Hz scene,
# ~330 B), with a margin: --save is refused before the run where the folder has less free space.
RECORDING_BYTES_PER_SAMPLE = 512
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")
TABLE_SUFFIXES = (".csv", ".json")


def _output(value: str | None, flag: str, label: str, stem: str, suffixes: tuple[str, ...]) -> str | None:
    """The file an output flag names, resolved and checked before any work (fosc_mj.outputs):
    runs/<stem><suffix> for a flag given without a path, <folder>/<stem><suffix> for a folder
    (<stem><suffix> one plain file name, so the file stays inside that folder)."""
    from fosc_mj.study.names import default_file_name

    if value is None:
        return None
    value = "runs/" if value == AUTO else value
    default_name = default_file_name(stem, suffixes[0])
    return str(outputs.resolve(value, flag=flag, label=label, default_name=default_name, suffixes=suffixes))


def _report_written(pairs) -> None:
    """A "written to" line for each output that exists under its final name, a warning for one that does not."""
    for label, path in pairs:
        if not path:
            continue
        if outputs.written(path):
            print(f"{label} written to {path}")
        else:
            print(f"fosc-mj: warning: no {label} was written ({path})", file=sys.stderr)


def _terminate(signum, frame):  # SIGTERM stops a run like Ctrl-C does: what exists is kept
    _received_signal[0] = signum
    raise KeyboardInterrupt


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's usage dump -> one line, exit 2
        self.exit(EXIT_BAD_INPUT, f"fosc-mj: error: {message}\n")


def _add_scenario_arguments(p: argparse.ArgumentParser, *, effects: bool = True) -> None:
    p.add_argument(
        "scenario", nargs="?", default="paper", help=f"a name ({', '.join(SCENARIOS)}) or a scenario .toml file"
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override any field, e.g. --set arc.k1=25 --set plant.coulomb_cart1_n=1.5 --set duration_s=5",
    )
    if effects:
        p.add_argument(
            "--effect",
            action="append",
            default=[],
            metavar="NAME[:KEY=VALUE,...]",
            help="add an engine effect, e.g. --effect hard_stiction --effect motor_lag:time_constant_s=0.01",
        )
    p.add_argument("--duration-s", type=float, help="simulated seconds (default: the scenario's)")
    p.add_argument("--seed", type=int, help="random seed (default: the scenario's)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")


def build_parser() -> argparse.ArgumentParser:
    from fosc_mj import __version__

    parser = _Parser(prog="fosc-mj", description="Adaptive robust control of the floating oscillator in MuJoCo.")
    parser.add_argument("--version", action="version", version=f"fosc-mj {__version__}")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="COMMAND")
    raw = argparse.RawDescriptionHelpFormatter

    run = sub.add_parser(
        "run",
        help="run one scenario and print Yao's indices",
        description="Run one scenario (default: the paper's experiment) and print Yao's indices.",
        epilog=(
            "examples:\n  fosc-mj run\n  fosc-mj run --controller lqr --duration-s 10 --metrics out.json\n"
            "  fosc-mj run sinusoid --set arc.k1=25 --save runs/arc.rrd --plot runs/arc.png\n"
            "  fosc-mj run my_scenario.toml\n  fosc-mj run --from-recording runs/arc.rrd --metrics again.json"
        ),
        formatter_class=raw,
    )
    _add_scenario_arguments(run)
    run.add_argument(
        "--controller", choices=tuple(CONTROLLERS), help="controller (default: the scenario's; `fosc-mj controllers`)"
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
        "--from-recording", metavar="RUN.rrd", help="re-run the scenario and controller recorded in RUN.rrd"
    )
    live = run.add_argument_group("live viewing (streams in chunks of 0.1 s of simulated time)")
    live.add_argument(
        "--connect", nargs="?", const=DEFAULT_URL, metavar="URL", help=f"stream to a viewer ({DEFAULT_URL})"
    )
    live.add_argument(
        "--serve-web",
        action="store_true",
        help="serve a web viewer (on 127.0.0.1 unless --bind); it keeps serving after the run: the address and "
        "its PID are printed, stop it with `kill PID`",
    )
    live.add_argument("--bind", default="127.0.0.1", metavar="ADDR", help="address --serve-web binds to")
    live.add_argument(
        "--spawn", action="store_true", help="spawn a native Rerun viewer (rerun-sdk's, on 127.0.0.1:9876)"
    )

    compare = sub.add_parser(
        "compare",
        help="run several controllers on one scenario and tabulate Yao's indices",
        description=(
            "Run controllers on the same scenario; print L2[e], e_M, e_F, L2[u], u_M, c_u, saturation and wall time."
        ),
        epilog=(
            "examples:\n  fosc-mj compare\n  fosc-mj compare p2p_fast --controllers arc,lqr --table runs/fast.csv\n"
            "  fosc-mj compare --json > table.json\n  fosc-mj compare --save runs/all.rrd --plot runs/all.png"
        ),
        formatter_class=raw,
    )
    _add_scenario_arguments(compare)
    compare.add_argument("--controllers", default="arc,drc,pid,lqr", help="comma list (default: arc,drc,pid,lqr)")
    compare.add_argument("--json", action="store_true", help="print a JSON list, one object per controller")
    compare.add_argument(
        "--table",
        nargs="?",
        const=AUTO,
        metavar="PATH.csv|PATH.json",
        help="also write the table (default: runs/….csv)",
    )
    compare.add_argument(
        "--save", nargs="?", const=AUTO, metavar="PATH.rrd", help="one recording with every run side by side"
    )
    compare.add_argument("--plot", nargs="?", const=AUTO, metavar="PATH.png", help="overlay of errors and voltages")

    stress = sub.add_parser(
        "stress",
        help="sweep effect magnitudes and parameter perturbations for several controllers",
        description=(
            "Grids (A,B,C) or Monte-Carlo draws (LOW:HIGH) over effect parameters and plant mismatch; a results "
            "table, a figure per axis and the worst run's recording per controller. Without a scenario or an "
            "axis: the paper's experiment over +-20 %% masses, spring and friction."
        ),
        epilog=(
            "examples:\n  fosc-mj stress --samples 20\n"
            "  fosc-mj stress paper --effect motor_lag.time_constant_s=0.001,0.01,0.03 --controllers arc,lqr\n"
            "  fosc-mj stress --effect mismatch.coulomb_cart1_n=1:3 --samples 12 --out runs/friction --resume\n"
            "  fosc-mj stress --samples 200 --backend ray --address 10.0.0.5:6379 --format parquet"
        ),
        formatter_class=raw,
    )
    _add_scenario_arguments(stress, effects=False)
    stress.add_argument(
        "--effect", dest="axes", action="append", default=[], metavar="SECTION.KEY=RANGE", help="a sweep axis"
    )
    stress.add_argument("--samples", type=int, default=16, help="Monte-Carlo draws (default 16; grids use all points)")
    stress.add_argument("--controllers", default="arc,drc,lqr", help="comma list (default: arc,drc,lqr)")
    stress.add_argument("--workers", type=int, help="processes, or Ray CPUs of a local cluster (default: all cores)")
    stress.add_argument("--out", default=".", metavar="DIR", help="output folder (default: the current directory)")
    stress.add_argument("--resume", action="store_true", help="keep the rows of an earlier sweep in DIR, run the rest")
    stress.add_argument(
        "--format", choices=("csv", "parquet"), default="csv", help="the results table: stress_results.csv or .parquet"
    )
    stress.add_argument(
        "--backend", choices=("process", "ray"), default="process", help="process pool here, or Ray (fosc-mj[ray])"
    )
    stress.add_argument("--address", metavar="HOST:PORT", help="a running Ray cluster (default: start a local one)")
    stress.add_argument(
        "--doubling",
        action="store_true",
        help="for each effect, the magnitude at which each controller's e_F doubles (a Markdown table)",
    )

    sub.add_parser(
        "controllers",
        help="list the registered controllers",
        description="List the registered controllers: what each is, its gains section, the loop that runs it.",
        epilog="examples:\n  fosc-mj controllers\n  fosc-mj compare --controllers arc,arc_paper",
        formatter_class=raw,
    )

    sub.add_parser(
        "effects",
        help="list the engine effects, their parameters and ranges",
        description="List the engine effects: what each breaks in the design model, its parameters and ranges.",
        epilog="examples:\n  fosc-mj effects\n  fosc-mj compare --effect encoder --effect delay:periods=2",
        formatter_class=raw,
    )

    lister = sub.add_parser(
        "list",
        help="list the built-in scenarios",
        description="List the built-in scenarios with a one-line description each.",
        epilog="examples:\n  fosc-mj list\n  fosc-mj list --json",
        formatter_class=raw,
    )
    lister.add_argument("--json", action="store_true", help="print names and descriptions as JSON")

    show = sub.add_parser(
        "show",
        help="print a scenario as TOML (a starting point for your own file)",
        description="Print every field of a scenario as TOML; edit it and pass the file to run or compare.",
        epilog="example:\n  fosc-mj show sinusoid > mine.toml && fosc-mj run mine.toml",
        formatter_class=raw,
    )
    _add_scenario_arguments(show)

    demo = sub.add_parser(
        "demo",
        help="teaching demos that write a recording and a figure",
        description="Run a teaching demo headless; it writes runs/demo_NAME.rrd (with notes) and runs/demo_NAME.png.",
        epilog="examples:\n  fosc-mj demo --list\n  fosc-mj demo why_adapt\n  fosc-mj demo friction --viewer",
        formatter_class=raw,
    )
    demo.add_argument("name", nargs="?", help="the demo to run (see --list)")
    demo.add_argument("--list", action="store_true", help="list the demos")
    demo.add_argument("--out", default="runs", metavar="DIR", help="output folder (default: runs)")
    demo.add_argument("--duration-s", type=float, help="simulated seconds per run (default: the demo's)")
    demo.add_argument("--viewer", action="store_true", help="also show MuJoCo's passive viewer (needs a display)")
    demo.add_argument("--quiet", action="store_true", help="print nothing but errors")

    plot = sub.add_parser(
        "plot",
        help="draw the paper's figures from a recording",
        description="Draw Fig. 2 (reference, y1, tracking error), Fig. 3 (voltage) and theta_hat from a recording.",
        epilog="example:\n  fosc-mj plot runs/arc.rrd --out runs/arc.png",
        formatter_class=raw,
    )
    plot.add_argument("recording", metavar="RUN.rrd")
    plot.add_argument("--out", metavar="PATH.png", help="output image (default: RUN.png beside the recording)")
    return parser


def _scenario(args: argparse.Namespace):
    from fosc_mj.study.scenario import apply_settings, resolve

    scenario = resolve(args.scenario)
    scenario = apply_settings(scenario, args.set)
    fixed = getattr(args, "effect", None)  # run/compare: effects held fixed (stress sweeps its own axes)
    if fixed:
        scenario = scenario.replace(effects={**scenario.effects, **_parse_effects(fixed)})
    changes = {}
    if args.duration_s is not None:
        changes["duration_s"] = args.duration_s
    if args.seed is not None:
        changes["seed"] = args.seed
    return scenario.replace(**changes) if changes else scenario


def _parse_effects(items: list[str]) -> dict:
    """`--effect NAME[:key=value,key=value]` items: values are TOML literals (fosc_mj.study.assignments)."""
    from fosc_mj.study.assignments import parse_assignment

    effects = {}
    for item in items:
        name, _, params = item.partition(":")
        invalid = f"--effect {item!r} is invalid; allowed: NAME or NAME:key=value,key=value"
        pairs = (parse_assignment(pair, error=invalid) for pair in filter(None, params.split(",")))
        effects[name.strip()] = {pair.key: pair.value for pair in pairs}
    return effects


def cmd_stress(args: argparse.Namespace) -> int:
    from fosc_mj.study import compare, stress

    scenario = _scenario(args)
    controllers = compare.parse_controllers(args.controllers)
    if args.address is not None and args.backend != "ray":
        raise ConfigError(f"--address {args.address!r} needs --backend ray; allowed: --backend ray --address HOST:PORT")
    warning = stress.untrusted_cluster_warning(args.address)
    if warning:
        print(f"fosc-mj: warning: {warning}", file=sys.stderr)
    if args.doubling:
        return _stress_doubling(args, scenario, controllers)
    axes = [stress.parse_axis(a) for a in (args.axes or stress.DEFAULT_AXES)]
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers {args.workers} is invalid; allowed: an integer >= 1")
    out = outputs.folder(args.out, flag="--out")
    table = out / f"stress_results.{args.format}"
    points = stress.plan(axes, args.samples, scenario.seed, controllers=len(controllers))
    previous = stress.read_rows(table, points, controllers) if args.resume else []
    done = {(r.run, r.controller) for r in previous}
    writer = stress.TableWriter(table, axes, previous)  # rewritten as rows finish: a kill keeps them
    rows: list = []
    start = time.perf_counter()

    def on_row(row, n, total):
        rows.append(row)
        writer.add(row)
        if sys.stderr.isatty() and not args.quiet:
            elapsed = time.perf_counter() - start
            eta = elapsed / n * (total - n)
            sys.stderr.write(f"\rstress [{'#' * int(30 * n / total):30s}] {n}/{total} runs  eta {eta:5.1f} s")
            sys.stderr.flush()

    interrupted = False
    try:
        stress.sweep(
            scenario, axes, controllers, samples=args.samples, seed=scenario.seed, workers=args.workers,
            done=done, on_row=on_row, backend=args.backend, address=args.address,
        )  # fmt: skip
    except KeyboardInterrupt:  # keep every finished row; --resume runs the rest
        interrupted = True
    elapsed = time.perf_counter() - start
    if sys.stderr.isatty() and not args.quiet:
        sys.stderr.write("\r" + " " * 70 + "\r")
    all_rows = previous + rows
    writer.write()
    if interrupted:
        print(f"stopped: interrupted after {len(rows)} runs; {table} holds {len(all_rows)} (use --resume)")
        return _INTERRUPT_EXIT.get(_received_signal[0], 130)
    figures = stress.summary_figures(all_rows, axes, out)
    worst = stress.worst_recordings(scenario, all_rows, out)
    if not args.quiet:
        print(f"{len(rows)} runs in {elapsed:.1f} s ({len(rows) / max(elapsed, 1e-9):.2f} runs/s); table: {table}")
        for line in stress.summary_lines(all_rows, controllers):
            print(line)
        for path in (*figures, *worst):
            if outputs.written(path):
                print(f"written: {path}")
    return EXIT_OK


def _stress_doubling(args: argparse.Namespace, scenario, controllers) -> int:
    from fosc_mj.study import stress

    if args.axes:
        raise ConfigError("--doubling sweeps its own grids (stress.DOUBLING_AXES); allowed: no --effect with it")
    start = time.perf_counter()
    axes, rows = stress.doubling_sweep(
        scenario, controllers, workers=args.workers, backend=args.backend, address=args.address
    )
    table = stress.doubling_table(axes, rows, controllers)
    out = outputs.folder(args.out, flag="--out") / f"stress_doubling.{args.format}"
    stress.write_table(rows, out)
    if not args.quiet:
        print(f"{len(rows)} runs in {time.perf_counter() - start:.1f} s; table: {out}")
        print(f"\nmagnitude at which e_F doubles (scenario {scenario.name}):\n")
        print("| effect axis | " + " | ".join(controllers) + " |")
        print("|---" * (len(controllers) + 1) + "|")
        for entry in table:
            print(f"| `{entry['axis']}` | " + " | ".join(entry[c] for c in controllers) + " |")
    return EXIT_OK


def cmd_controllers(args: argparse.Namespace) -> int:
    from fosc_mj.study.controller_registry import describe

    print(describe())
    return EXIT_OK


def cmd_effects(args: argparse.Namespace) -> int:
    from fosc_mj.plant.effects import describe

    print(describe())
    return EXIT_OK


class _ProgressBar:
    """A one-line progress bar on stderr, for a terminal only, shown once a run takes over 1 s."""

    def __init__(self, label: str, duration_s: float):
        self.label, self.duration_s, self.start = label, duration_s, time.perf_counter()
        self.enabled = sys.stderr.isatty()

    def __call__(self, result, rows: int) -> None:
        elapsed = time.perf_counter() - self.start
        if not self.enabled or elapsed < 1.0:
            return
        t = rows * result.control_period_s
        done = min(1.0, t / self.duration_s)
        eta = elapsed * (1 - done) / max(done, 1e-9)
        bar = "#" * int(30 * done)
        sys.stderr.write(f"\r{self.label:10s} [{bar:30s}] {100 * done:5.1f} %  t = {t:6.2f} s  eta {eta:4.1f} s")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled and time.perf_counter() - self.start >= 1.0:
            sys.stderr.write("\r" + " " * 80 + "\r")


def _chain(*callbacks):
    active = [c for c in callbacks if c is not None]
    if not active:
        return None

    def progress(result, rows):
        for callback in active:
            callback(result, rows)

    return progress


def cmd_run(args: argparse.Namespace) -> int:
    from fosc_mj.study.runner import run_scenario

    if args.from_recording:
        from fosc_mj.study.scenario import from_recorded
        from fosc_mj.viz import readback

        recording = readback.read(args.from_recording)
        text = recording.properties.get("scenario:json")
        if not isinstance(text, str):
            recording.scenario_json()  # says, in one line, that the recording holds no scenario
        scenario = from_recorded(text, args.from_recording)
        if args.duration_s is not None:
            scenario = scenario.replace(duration_s=args.duration_s)
    else:
        scenario = _scenario(args)
    if args.controller:
        scenario = scenario.replace(controller=args.controller)
    stem = f"{scenario.name}_{scenario.controller}"
    args.metrics = _output(args.metrics, "--metrics", "metrics", stem, (".json",))
    args.save = _output(args.save, "--save", "recording", stem, (".rrd",))
    args.plot = _output(args.plot, "--plot", "figure", stem, FIGURE_SUFFIXES)
    if args.save:
        samples = scenario.duration_s / scenario.control_period_s
        outputs.require_space(
            Path(args.save), samples * RECORDING_BYTES_PER_SAMPLE, flag="--save", what="the recording"
        )
    streams = []
    try:
        if args.connect or args.serve_web or args.spawn or args.save:
            from fosc_mj.study.runner import lyapunov_rate
            from fosc_mj.viz.live import FILE_CHUNK_S, LiveSink, LiveStream

            lyapunov = lyapunov_rate(scenario, scenario.controller)
            if args.save:  # written while the run goes: a long or interrupted run keeps what it computed
                streams.append(LiveStream(LiveSink(save_path=args.save, chunk_s=FILE_CHUNK_S), lyapunov=lyapunov))
            if args.connect or args.serve_web or args.spawn:  # started now: one that cannot start stops here
                sink = LiveSink(connect_url=args.connect, serve_web=args.serve_web, spawn=args.spawn, bind=args.bind)
                streams.append(LiveStream(sink, lyapunov=lyapunov))
        bar = None if args.quiet or args.json else _ProgressBar(scenario.controller, scenario.duration_s)
        fault = None
        try:
            run = run_scenario(scenario, progress=_chain(*streams, bar))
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
            from fosc_mj.study.runner import theta_reference

            for stream in streams:
                stream.finish(run.result, run.provenance(), theta_reference(scenario))
        if args.metrics:
            metrics.write_json(run.metrics, args.metrics)
        if args.plot:
            run.save_figure(args.plot)
    if args.json:
        print(json.dumps(metrics.jsonable(run.metrics), indent=2))
    elif not args.quiet:
        print(format_metrics(scenario.name, scenario.controller, run.metrics))
        if run.result.stop_reason:
            print(f"stopped: {run.result.stop_reason}")
        _report_written((("metrics", args.metrics), ("recording", args.save), ("figure", args.plot)))
    if fault is not None:
        raise fault
    if caught:
        _received_signal[0] = caught[-1]
    if run.result.interrupted or caught:
        return _INTERRUPT_EXIT.get(_received_signal[0], 130)
    return EXIT_DIVERGED if run.result.diverged else EXIT_OK


def cmd_compare(args: argparse.Namespace) -> int:
    from fosc_mj.study import compare

    scenario = _scenario(args)
    names = compare.parse_controllers(args.controllers)
    stem = f"{scenario.name}_compare"
    args.table = _output(args.table, "--table", "table", stem, TABLE_SUFFIXES)
    args.save = _output(args.save, "--save", "recording", stem, (".rrd",))
    args.plot = _output(args.plot, "--plot", "figure", stem, FIGURE_SUFFIXES)
    if args.save:
        samples = len(names) * scenario.duration_s / scenario.control_period_s
        outputs.require_space(
            Path(args.save), samples * RECORDING_BYTES_PER_SAMPLE, flag="--save", what="the recording"
        )
    runs = {}
    for name in names:
        bar = None if args.quiet or args.json else _ProgressBar(name, scenario.duration_s)
        try:
            runs.update(compare.compare(scenario, (name,), progress=bar))
        finally:
            if bar is not None:
                bar.close()
        if runs[name].result.interrupted:
            break
    if args.table:
        compare.write_table(runs, args.table)
    if args.save:
        compare.save_recording(runs, args.save)
    if args.plot:
        compare.save_figure(runs, args.plot, title=f"{scenario.name}: {', '.join(runs)}")
    if args.json:
        print(json.dumps([metrics.jsonable(r) for r in compare.rows(runs)], indent=2))
    elif not args.quiet:
        print(f"{scenario.name}: {scenario.description}")
        print(compare.markdown(runs, color=sys.stdout.isatty()))
        for name, run in runs.items():
            if run.result.stop_reason:
                print(f"{name} stopped: {run.result.stop_reason}")
        _report_written((("table", args.table), ("recording", args.save), ("figure", args.plot)))
    if any(run.result.interrupted for run in runs.values()):
        return _INTERRUPT_EXIT.get(_received_signal[0], 130)
    return EXIT_DIVERGED if any(run.result.diverged for run in runs.values()) else EXIT_OK


def cmd_list(args: argparse.Namespace) -> int:
    if args.json:
        print(json.dumps([{"name": s.name, "description": s.description} for s in SCENARIOS.values()], indent=2))
        return EXIT_OK
    width = max(len(name) for name in SCENARIOS)
    for name, scenario in SCENARIOS.items():
        print(f"{name:{width}s}  {scenario.description}")
    return EXIT_OK


def cmd_show(args: argparse.Namespace) -> int:
    from fosc_mj.study.scenario import to_toml

    print(to_toml(_scenario(args)), end="")
    return EXIT_OK


def cmd_demo(args: argparse.Namespace) -> int:
    from fosc_mj.study.demos import DEMOS, PassiveViewer, run_demo, summary_lines

    if args.list or not args.name:
        width = max(len(n) for n in DEMOS)
        for name, demo in DEMOS.items():
            print(f"{name:{width}s}  {demo.summary}")
        return EXIT_OK
    if args.name not in DEMOS:
        from fosc_mj.errors import unknown_name

        raise unknown_name("demo", args.name, DEMOS)
    out = outputs.folder(args.out, flag="--out")
    threads = set(threading.enumerate())
    viewer = _passive_viewer(PassiveViewer) if args.viewer else None
    try:
        output = run_demo(args.name, out_dir=out, duration_s=args.duration_s, progress=viewer)
    finally:
        if viewer is not None:  # closed here: a window still open at interpreter exit crashes GLFW
            _close_viewer(viewer, set(threading.enumerate()) - threads)
    if not args.quiet:
        print(f"demo {args.name}: {DEMOS[args.name].summary}")
        for line in summary_lines(output):
            print("  " + line)
        if outputs.written(output.recording):
            print(f"recording written to {output.recording} (open it with: rerun {output.recording})")
        _report_written((("figure", output.figure),))
    return EXIT_OK


def _passive_viewer(factory):
    """MuJoCo's passive viewer, or one line saying why it cannot open."""
    try:
        return factory()
    except FoscError:
        raise
    except Exception as exc:  # GLFW without a usable display or OpenGL
        reason = " ".join(str(exc).split()) or type(exc).__name__
        message = f"--viewer could not open MuJoCo's viewer ({reason}); allowed: a display with OpenGL"
        raise ConfigError(message) from None


def _close_viewer(viewer, threads: set) -> None:
    """Close MuJoCo's passive viewer and wait for its render thread to destroy its window: GLFW's
    atexit teardown while that thread still runs is a segmentation fault."""
    handle = getattr(viewer, "viewer", None)
    if handle is None:
        return
    try:
        handle.close()
    except Exception as exc:
        print(f"fosc-mj: warning: the viewer did not close cleanly ({type(exc).__name__})", file=sys.stderr)
    for thread in threads:
        thread.join(timeout=10.0)
        if thread.is_alive():
            print("fosc-mj: warning: the viewer's window did not close within 10 s", file=sys.stderr)


def cmd_plot(args: argparse.Namespace) -> int:
    import numpy as np

    from fosc_mj.viz import figures, readback

    recording = Path(args.recording)
    default = recording.with_suffix(".png").name
    out = args.out if args.out else str(recording.with_suffix(".png"))
    out = outputs.resolve(out, flag="--out", label="figure", default_name=default, suffixes=FIGURE_SUFFIXES)
    entities = ["/tracking/position", "/control/voltage", "/adaptation/theta_hat"]
    rec = readback.read(args.recording, entities)
    missing = [e for e in entities[:2] if e not in rec.series or not rec.series[e][0].size]
    if missing:
        raise ConfigError(
            f"recording {args.recording!r} holds no {' nor '.join(missing)}; allowed: a fosc-mj run recording"
        )
    # the times every series holds (a recording cut short may end one series before another)
    common = rec.series["/tracking/position"][0]
    for entity in entities:
        if entity in rec.series:
            common = np.intersect1d(common, rec.series[entity][0])

    def at(entity):
        t, values = rec.series[entity]
        return values[np.isin(t, common)]

    position, voltage = at("/tracking/position"), at("/control/voltage")
    theta = at("/adaptation/theta_hat") if "/adaptation/theta_hat" in rec.series else None
    title = f"{rec.properties.get('scenario:name', '')} / {rec.properties.get('scenario:controller', '')}"
    figures.plot(out, common, position[:, 0], position[:, 1], voltage[:, 0], theta, title=title)
    _report_written((("figure", out),))
    return EXIT_OK


def format_metrics(scenario: str, controller: str, m: dict) -> str:
    mm = 1e3
    return (
        f"{scenario} / {controller}: RMS e {m['e_rms_m'] * mm:.4f} mm, max e {m['e_max_m'] * mm:.4f} mm, "
        f"e_F (last {m['e_final_window_s']:g} s) {m['e_final_max_m'] * mm:.4f} mm, "
        f"RMS u {m['u_rms_v']:.3f} V, max u {m['u_max_v']:.3f} V, c_u {m['c_u']:.4f}, "
        f"saturated {100 * m['saturation_fraction']:.1f} %, theta_hat in bounds: {m['theta_hat_in_bounds']}, "
        f"{m['steps']} steps in {m['wall_time_s']:.3g} s"
    )


COMMANDS = {
    "run": cmd_run,
    "compare": cmd_compare,
    "list": cmd_list,
    "show": cmd_show,
    "demo": cmd_demo,
    "controllers": cmd_controllers,
    "effects": cmd_effects,
    "stress": cmd_stress,
    "plot": cmd_plot,
}


def _one_line_warning(message, category, filename, lineno, line=None) -> str:
    return f"fosc-mj: warning: {message}\n"


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:  # bare `fosc-mj`: show what there is to do
        parser.print_help()
        return EXIT_OK
    if argv is None:  # the console script: SIGTERM behaves like Ctrl-C
        signal.signal(signal.SIGTERM, _terminate)
    # rerun-sdk logs a severed viewer connection as multi-line errors; fosc-mj reports it in one line
    os.environ.setdefault("RUST_LOG", "off")
    warnings.formatwarning = _one_line_warning
    try:
        return COMMANDS[args.command](args)
    except FoscError as exc:
        print(f"fosc-mj: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("fosc-mj: interrupted", file=sys.stderr)
        return _INTERRUPT_EXIT.get(_received_signal[0], 130)


if __name__ == "__main__":
    sys.exit(main())
