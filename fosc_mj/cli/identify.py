"""`fosc-mj identify`: fit the plant to a rig's logs and write its twin as a scenario TOML."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from fosc_mj.cli.common import AUTO, EXIT_OK, output_path, report_written

REFUSE_SHARE = 0.25  # a 95 % half-width beyond 25 % of the estimate: the logs do not identify it


def add_parser(sub: argparse._SubParsersAction, raw: type[argparse.HelpFormatter]) -> None:
    p = sub.add_parser(
        "identify",
        help="fit the plant to a rig's logs: a twin scenario for run, compare, tune and benchmark",
        description=(
            "Estimates m1, m2, k, b1, b2 + a2 (only their sum moves the carts), both Coulomb levels and a1 from logs "
            "of "
            "voltage and encoder counts (docs/identify.md), by multiple shooting over the project's MJCF. One mass or "
            "force the user knows (--known) fixes the scale the log cannot. Writes the twin (the base scenario with "
            "the estimates in [plant], their intervals and the logs' digests as provenance) and a figure of the fit."
        ),
        epilog=(
            "examples:\n  fosc-mj excite --play testbed --log runs/testbed_log.csv\n"
            "  fosc-mj identify runs/testbed_log.csv --known mass_cart1_kg=1.039,mass_cart2_kg=2.0911 --out twin.toml\n"
            "  fosc-mj identify rig.mat --columns t_s=time,u_v=volts,counts_cart1=enc1,counts_cart2=enc2 "
            "--counts-per-m 43956 --known motor_force_per_volt_n_per_v=1.72\n  fosc-mj run twin.toml"
        ),
        formatter_class=raw,
    )
    p.add_argument("logs", nargs="+", metavar="LOG", help="logs of one rig (.csv, .mat or .parquet)")
    p.add_argument(
        "--known", default="", metavar="NAME=VALUE,...", help="what the user knows (at least one mass or a1)"
    )
    p.add_argument(
        "--out",
        nargs="?",
        const=AUTO,
        default=AUTO,
        metavar="PATH.toml",
        help="the twin (default runs/<scenario>-twin.toml)",
    )
    p.add_argument(
        "--plot",
        nargs="?",
        const=AUTO,
        default=AUTO,
        metavar="PATH.png",
        help="the fit's figure (default beside the twin)",
    )
    p.add_argument(
        "--scenario", default="testbed", metavar="NAME", help="the base: sensing, controllers, start (default testbed)"
    )
    p.add_argument(
        "--stiction",
        choices=("soft", "hard", "auto"),
        default="auto",
        help="the twin's stiction (auto: the better fit)",
    )
    p.add_argument("--window-s", type=float, default=0.5, help="multiple shooting's window (s, default 0.5)")
    p.add_argument("--columns", default="", metavar="OURS=THEIRS,...", help="column names of another format")
    p.add_argument(
        "--counts-per-m",
        metavar="N[,N]",
        help="the encoders' counts per metre, where the log does not hold them (a value other than the log's own "
        "is refused)",
    )
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")


def _counts_per_m(text: str | None) -> tuple[float, float] | None:
    from fosc_mj.errors import ConfigError

    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) == 1:
        values *= 2
    if len(values) != 2 or not all(v > 0 and v < float("inf") for v in values):
        raise ConfigError(f"--counts-per-m {text!r} is invalid; allowed: one or two numbers > 0 (cart 1, cart 2)")
    return values[0], values[1]


class _Progress:
    def __init__(self, label: str, enabled: bool):
        self.label, self.enabled, self.start = label, enabled and sys.stderr.isatty(), time.perf_counter()

    def __call__(self, iteration: int, rms: float) -> None:
        if self.enabled:
            bar = "#" * min(30, iteration)
            elapsed = time.perf_counter() - self.start
            sys.stderr.write(
                f"\ridentify {self.label} [{bar:30s}] iteration {iteration}, residual {rms:.3g}, {elapsed:.0f} s "
            )
            sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\n")


def execute(args: argparse.Namespace) -> int:
    from fosc_mj import __version__, outputs
    from fosc_mj.errors import ConfigError, require
    from fosc_mj.identify import fit as fitting
    from fosc_mj.identify import playback, report, rig_log, unknowns
    from fosc_mj.scenario import resolve

    scenario = resolve(args.scenario)
    known = unknowns.parse_known(args.known)
    wanted = unknowns.unknowns(known, scenario.plant)
    require(0.01 <= args.window_s <= 10, "--window-s", args.window_s, "a number in [0.01, 10] s")
    columns = rig_log.parse_columns(args.columns)
    counts = _counts_per_m(args.counts_per_m)
    logs = [rig_log.read(path, columns=columns, counts_per_m=counts) for path in args.logs]
    # every output checked before minutes of fitting: a folder or a FIFO where a file goes is said now
    out = output_path(args.out, "--out", "twin", f"{scenario.name}-twin", (".toml",))
    if args.plot == AUTO:
        plot = _beside(out, "_fit.png", "--plot", "figure")
    else:
        plot = output_path(args.plot, "--plot", "figure", Path(out).stem + "_fit", (".png",))
    summary = _beside(out, "_fit.md", "--out", "fit report")
    fitting.require_within_limit(logs, scenario.plant.voltage_limit_v)
    unknowns.require_excited(logs)
    with playback.engine_warnings("while fitting"):
        fits = _fits(args, logs, scenario, wanted)
    fit = min(fits.values(), key=lambda f: f.rms_counts)
    loose = [n for n in wanted.free if fit.half_width(n) > REFUSE_SHARE]
    if loose:
        from fosc_mj.identify.unknowns import LABELS

        worst = max(loose, key=fit.half_width)
        raise ConfigError(
            f"the logs do not identify {', '.join(LABELS[n] for n in loose)} "
            f"(95 % interval +-{100 * fit.half_width(worst):.0f} % "
            "on the worst): the voltage does not move them apart from the rest, as in a closed-loop log, whose "
            "voltage follows its positions; allowed: a log of `fosc-mj excite`, or those values through --known"
        )
    split = unknowns.split_contradiction(wanted, fit.values[unknowns.SUM], fit.high[unknowns.SUM])
    doc = report.twin_document(scenario, fit, logs)
    with playback.engine_warnings("while running the twin"):
        alarms = _twin_runs(doc)  # said even with --quiet, as a --known the twin does not hold is
    if split and wanted.split_known:
        alarms.insert(0, split)
    notes = report.warnings_of(fit, wanted) + ([split] if split and not wanted.split_known else []) + alarms
    lines = report.provenance(fit, wanted, logs, f"fosc-mj {__version__}")
    if len(fits) > 1:
        lines["stiction"] += " (" + ", ".join(f"{k}: {report.residual(f, logs)}" for k, f in fits.items()) + ")"
    outputs.write_text(out, report.render_twin(doc, lines), label="twin")
    if plot:
        report.plot_fit(plot, fit, logs)
    outputs.write_text(summary, report.markdown(fit, wanted, lines, plot, notes), label="fit report")
    if args.quiet:
        for line in alarms:
            print(f"fosc-mj: warning: {line}", file=sys.stderr)
        return EXIT_OK
    print(f"{len(logs)} log(s), {fit.windows} windows, {fit.stiction} stiction, residual {report.residual(fit, logs)}")
    for row in report.table(fit, wanted):
        print(row)
    for line in notes:
        print(f"fosc-mj: warning: {line}", file=sys.stderr)
    report_written((("twin", out), ("figure", plot), ("fit report", summary)))
    print(f"run it: fosc-mj run {out}   tune on it: fosc-mj tune arc {out}")
    return EXIT_OK


def _beside(out: str, suffix: str, flag: str, label: str) -> str:
    """The output named after the twin (`<twin stem><suffix>` beside it), checked as every output is;
    a folder there is refused, not written into."""
    from fosc_mj import outputs
    from fosc_mj.errors import ConfigError

    path = Path(out).with_name(Path(out).stem + suffix)
    if path.is_dir():
        raise ConfigError(
            f"cannot write {label} {str(path)!r}: it is a folder; allowed: --out PATH.toml where no folder has that "
            f"name (the {label} goes beside the twin)"
        )
    return str(outputs.resolve(path, flag=flag, label=label, default_name=path.name, suffixes=(Path(suffix).suffix,)))


def _fits(args: argparse.Namespace, logs, scenario, wanted) -> dict:
    """The fit under each stiction asked for. auto: hard stiction first, then soft from hard's
    estimates and windows (a few iterations more)."""
    from fosc_mj.identify import fit as fitting

    fits: dict = {}
    for stiction in ("hard", "soft") if args.stiction == "auto" else (args.stiction,):
        bar = _Progress(stiction, not args.quiet)
        warm = next(iter(fits.values()), None)
        try:
            fits[stiction] = fitting.fit(
                logs,
                scenario,
                wanted,
                stiction=stiction,
                window_s=args.window_s,
                progress=bar,
                warm=warm,
                max_iterations=fitting.MAX_ITERATIONS if warm is None else fitting.WARM_ITERATIONS,
            )
        finally:
            bar.close()
    return fits


TWIN_CHECK_S = 2.0  # the twin's controller run this long: a twin that diverges (a stiff damping) does so in steps


def _twin_runs(doc: dict) -> list[str]:
    """A line where the twin diverges under its own controller (what `fosc-mj run` on it does first)."""
    from fosc_mj.run.single import run_scenario
    from fosc_mj.scenario import from_dict
    from fosc_mj.sim.simulation import ControllerFault

    twin = from_dict(doc)
    try:
        result = run_scenario(twin.replace(duration_s=min(TWIN_CHECK_S, twin.duration_s))).result
    except ControllerFault as exc:  # the twin is still written: what its controller did is the news
        return [f"{twin.controller} raised on the twin within {TWIN_CHECK_S:g} s ({exc})"]
    if not result.diverged:
        return []
    return [
        f"the twin diverges under {twin.controller} within {TWIN_CHECK_S:g} s ({result.stop_reason}): check "
        "the estimates and --known before running it"
    ]
