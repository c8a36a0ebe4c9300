"""`fosc-mj stress`: sweeps over effect magnitudes and plant perturbations."""

from __future__ import annotations

import argparse
import sys
import time

from fosc_mj import outputs
from fosc_mj.cli.common import (
    EXIT_OK,
    GLOSSARY,
    INTERRUPT_EXIT,
    add_scenario_arguments,
    received_signal,
    scenario_from_args,
)
from fosc_mj.errors import ConfigError
from fosc_mj.experiments.ray_nodes import placement_line, write_placement


def add_parser(sub: argparse._SubParsersAction, raw: type[argparse.HelpFormatter]) -> None:
    stress = sub.add_parser(
        "stress",
        help="sweep effect magnitudes and parameter perturbations for several controllers",
        description=(
            "Grids (A,B,C) or Monte-Carlo draws (LOW:HIGH) over effect parameters, plant mismatch, engine settings "
            "and the [sensing] table (encoder resolution, noise, delay, estimator); a results "
            "table, a figure per axis and the worst run's recording per controller. Without a scenario or an "
            "axis: the paper's experiment over +-20 %% masses, spring and friction."
        ),
        epilog=(
            "examples:\n  fosc-mj stress --samples 20\n"
            "  fosc-mj stress paper --effect motor_lag.time_constant_s=0.001,0.01,0.03 --controllers arc,lqr\n"
            "  fosc-mj stress --effect mismatch.coulomb_cart1_n=1:3 --samples 12 --out runs/friction --resume\n"
            "  fosc-mj stress testbed --effect sensing.resolution_m=11e-6,22.75e-6,45.5e-6,91e-6 --controllers arc\n"
            "  fosc-mj stress --samples 200 --backend ray --address 10.0.0.5:6379 --format parquet\n\n" + GLOSSARY
        ),
        formatter_class=raw,
    )
    add_scenario_arguments(stress, effects=False)
    stress.add_argument(
        "--effect", dest="axes", action="append", default=[], metavar="SECTION.KEY=RANGE", help="a sweep axis"
    )
    stress.add_argument("--samples", type=int, default=16, help="Monte-Carlo draws (default 16; grids use all points)")
    stress.add_argument("--controllers", default="arc,drc,lqr", help="comma list (default: arc,drc,lqr)")
    stress.add_argument("--workers", type=int, help="processes, or Ray CPUs of a local cluster (default: all cores)")
    stress.add_argument("--out", default="runs/stress", metavar="DIR", help="output folder (default: runs/stress)")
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


def execute(args: argparse.Namespace) -> int:
    from fosc_mj.experiments import stress
    from fosc_mj.run import compare

    scenario = scenario_from_args(args)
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
    nodes: dict = {}
    try:  # a Ctrl-C during the sweep or while its cluster shuts down: keep every finished row
        try:
            stress.sweep(
                scenario, axes, controllers, samples=args.samples, seed=scenario.seed, workers=args.workers,
                done=done, on_row=on_row, backend=args.backend, address=args.address, nodes=nodes,
            )  # fmt: skip
        finally:
            if nodes:
                placement = write_placement(out, args.address, nodes)
    except KeyboardInterrupt:  # --resume runs the rest
        interrupted = True
    elapsed = time.perf_counter() - start
    if sys.stderr.isatty() and not args.quiet:
        sys.stderr.write("\r" + " " * 70 + "\r")
    all_rows = previous + rows
    writer.write()
    if interrupted:
        print(f"stopped: interrupted after {len(rows)} runs; {table} holds {len(all_rows)} (use --resume)")
        return INTERRUPT_EXIT.get(received_signal[0], 130)
    figures = stress.summary_figures(all_rows, axes, out)
    worst = stress.worst_recordings(scenario, all_rows, out)
    if not args.quiet:
        print(f"{len(rows)} runs in {elapsed:.1f} s ({len(rows) / max(elapsed, 1e-9):.2f} runs/s); table: {table}")
        for line in stress.summary_lines(all_rows, controllers):
            print(line)
        if nodes:
            print(f"{placement_line(nodes)}; written: {placement}")
        for path in (*figures, *worst):
            if outputs.written(path):
                print(f"written: {path}")
    return EXIT_OK


def _stress_doubling(args: argparse.Namespace, scenario, controllers) -> int:
    from fosc_mj.experiments import stress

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
