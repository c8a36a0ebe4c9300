"""`fosc-mj compare`: several controllers on one scenario, tabulated."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from fosc_mj import outputs
from fosc_mj.cli.common import (
    AUTO,
    EXIT_DIVERGED,
    EXIT_OK,
    FIGURE_SUFFIXES,
    GLOSSARY,
    INTERRUPT_EXIT,
    RECORDING_BYTES_PER_SAMPLE,
    TABLE_SUFFIXES,
    ProgressBar,
    add_scenario_arguments,
    output_path,
    received_signal,
    report_written,
    scenario_from_args,
)
from fosc_mj.sim import metrics


def add_parser(sub: argparse._SubParsersAction, raw: type[argparse.HelpFormatter]) -> None:
    compare = sub.add_parser(
        "compare",
        help="run several controllers on one scenario and tabulate Yao's indices",
        description=(
            "Run controllers on the same scenario; print L2[e], e_M, e_F, L2[u], u_M, c_u, saturation and wall time."
        ),
        epilog=(
            "examples:\n  fosc-mj compare\n  fosc-mj compare p2p_fast --controllers arc,lqr --table runs/fast.csv\n"
            "  fosc-mj compare --json > table.json\n  fosc-mj compare --save runs/all.rrd --plot runs/all.png\n\n"
            + GLOSSARY
        ),
        formatter_class=raw,
    )
    add_scenario_arguments(compare)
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


def execute(args: argparse.Namespace) -> int:
    from fosc_mj.run import compare

    scenario = scenario_from_args(args)
    names = compare.parse_controllers(args.controllers)
    stem = f"{scenario.name}_compare"
    args.table = output_path(args.table, "--table", "table", stem, TABLE_SUFFIXES)
    args.save = output_path(args.save, "--save", "recording", stem, (".rrd",))
    args.plot = output_path(args.plot, "--plot", "figure", stem, FIGURE_SUFFIXES)
    if args.save:
        samples = len(names) * scenario.duration_s / scenario.control_period_s
        outputs.require_space(
            Path(args.save), samples * RECORDING_BYTES_PER_SAMPLE, flag="--save", what="the recording"
        )
    runs = {}
    for name in names:
        bar = None if args.quiet or args.json else ProgressBar(name, scenario.duration_s)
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
        report_written((("table", args.table), ("recording", args.save), ("figure", args.plot)))
    if any(run.result.interrupted for run in runs.values()):
        return INTERRUPT_EXIT.get(received_signal[0], 130)
    return EXIT_DIVERGED if any(run.result.diverged for run in runs.values()) else EXIT_OK
