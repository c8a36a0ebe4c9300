"""`fosc-mj excite`: an identification experiment to play on a rig, or on a scenario's engine plant."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fosc_mj import outputs
from fosc_mj.cli.common import (
    AUTO,
    EXIT_DIVERGED,
    EXIT_OK,
    INTERRUPT_EXIT,
    output_path,
    received_signal,
    report_written,
)

EXCITATION_SUFFIXES = (".csv", ".mat")
LOG_SUFFIXES = (".csv", ".mat", ".parquet")


def add_parser(sub: argparse._SubParsersAction, raw: type[argparse.HelpFormatter]) -> None:
    from fosc_mj.identify.excitation import SIGNALS

    p = sub.add_parser(
        "excite",
        help="write an excitation to identify a rig with, or play it open loop on a scenario",
        description=(
            "Designs an open-loop voltage (a hold, voltage steps at two levels, a multisine or chirp around the spring "
            "mode, a final hold) within the voltage limit and the rail travel, and says which parameters each part "
            "makes identifiable. --out writes it for a rig; --play plays it on a scenario's engine plant, through its "
            "sensing and effects, and --log writes what the rig would log (`fosc-mj identify` reads it)."
        ),
        epilog=(
            "examples:\n  fosc-mj excite --out excitation.csv\n"
            "  fosc-mj excite --play testbed --log runs/testbed_log.csv\n"
            "  fosc-mj excite --play testbed --set mismatch.spring_stiffness_n_per_m=1.2 --log rig.mat\n"
        ),
        formatter_class=raw,
    )
    p.add_argument("--out", nargs="?", const=AUTO, metavar="PATH.csv", help="write the excitation (.csv or .mat)")
    p.add_argument(
        "--play", metavar="SCENARIO", help="play it open loop on this scenario's engine plant (name or .toml)"
    )
    p.add_argument(
        "--log", nargs="?", const=AUTO, metavar="PATH.csv", help="with --play: the rig's log (.csv, .mat, .parquet)"
    )
    p.add_argument("--signal", choices=SIGNALS, default="multisine", help="the rich part (default multisine)")
    p.add_argument("--duration-s", type=float, default=60.0, help="length (s, default 60)")
    p.add_argument("--hold-s", type=float, default=1.0, help="the holds at 0 V at both ends (s, default 1)")
    p.add_argument("--travel-m", type=float, default=0.3, help="how far the nominal carts may move (m, default 0.3)")
    p.add_argument(
        "--set", action="append", default=[], metavar="SECTION.KEY=VALUE", help="with --play: override a field"
    )
    p.add_argument(
        "--effect", action="append", default=[], metavar="NAME[:KEY=VALUE,...]", help="with --play: add an effect"
    )
    p.add_argument("--seed", type=int, default=0, help="the multisine's phase and the sensing's noise seed (default 0)")
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")


def execute(args: argparse.Namespace) -> int:
    from fosc_mj.errors import ConfigError, require
    from fosc_mj.identify import excitation, playback, rig_log
    from fosc_mj.scenario import resolve

    if args.play is None and (args.set or args.effect or args.log):
        raise ConfigError("--set, --effect and --log act on the played scenario; allowed: them with --play SCENARIO")
    if args.play is None and args.out is None:
        raise ConfigError(
            "nothing to do; allowed: --out PATH.csv (write the excitation) and/or --play SCENARIO --log PATH"
        )
    require(args.seed >= 0, "--seed", args.seed, "an integer >= 0")
    scenario = resolve("paper") if args.play is None else _played(args)
    out = output_path(args.out, "--out", "excitation", "excitation", EXCITATION_SUFFIXES)
    log_path = output_path(
        args.log or (AUTO if args.play else None), "--log", "log", f"{scenario.name}_log", LOG_SUFFIXES
    )
    with playback.engine_warnings("while designing the excitation"):
        design = excitation.design(
            scenario.plant,
            duration_s=args.duration_s,
            period_s=scenario.control_period_s,
            signal=args.signal,
            hold_s=args.hold_s,
            travel_m=args.travel_m,
            seed=args.seed,
        )
    if out:
        excitation.write(out, design)
    if args.play is None:
        if not args.quiet:
            _describe(design, (("excitation", out),))
        return EXIT_OK
    with playback.engine_warnings(f"while playing it on {scenario.name}"):
        log, result = playback.play(scenario, design)
    # the outputs are written whole: a signal now is acted on once they are (the exit code says it)
    with outputs.signals_deferred(redeliver=False) as caught:
        if log is not None:
            rig_log.write(log_path, log)
    if log is None:  # said even with --quiet: the file asked for does not exist
        print(
            f"fosc-mj: warning: no log was written ({log_path}): the play stopped before "
            f"{rig_log.MIN_SAMPLES} samples ({result.stop_reason})",
            file=sys.stderr,
        )
    if not args.quiet:
        _describe(design, (("excitation", out),))
        _report_play(result, log, log_path, design)
    if caught:
        received_signal[0] = caught[-1]
    if result.interrupted or caught:
        return INTERRUPT_EXIT.get(received_signal[0], 130)
    return EXIT_DIVERGED if result.diverged else EXIT_OK


def _played(args: argparse.Namespace):
    """The scenario --play names, built as every command builds one (--set, --effect, --seed);
    a plant value the plausibility checks call a likely slip of unit is refused, not warned of:
    the excitation's level is designed on that plant."""
    import warnings

    from fosc_mj.cli.common import scenario_from_args
    from fosc_mj.errors import ConfigError
    from fosc_mj.scenario.plausibility import PLANT_FACTOR

    played = argparse.Namespace(scenario=args.play, set=args.set, effect=args.effect, duration_s=None, seed=args.seed)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        scenario = scenario_from_args(played)
    lines = [str(w.message) for w in caught]
    slips = [line for line in lines if line.startswith("plant.")]
    if slips:
        raise ConfigError(
            f"{slips[0]}; allowed: plant values within {PLANT_FACTOR:g}x of the testbed's, which the excitation's "
            "level is designed on"
        )
    for line in lines:  # the others (the reference's) as every command says them
        warnings.warn(line, stacklevel=2)
    return scenario


def _describe(design, written) -> None:
    for line in design.describe():
        print(line)
    report_written(written)


def _report_play(result, log, log_path: str, design) -> None:
    """Where the play stopped, and what the log holds: the whole excitation, or a partial log."""
    if result.stop_reason:
        print(f"stopped: {result.stop_reason}")
    if log is None:
        return
    whole = float(design.t_s[-1] + design.t_s[1] - design.t_s[0])
    if log.samples < len(design.t_s):
        span = f"its first {log.duration_s:g} s of {whole:g} s"
        report_written(((f"partial log ({span}; not a whole experiment)", log_path),))
        return
    report_written((("log", log_path),))
    print(f"identify it: fosc-mj identify {Path(log_path)} --known mass_cart1_kg=...,mass_cart2_kg=...")
