"""`fosc-mj benchmark`: every controller on held-out cases around a scenario, judged alike."""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures.process import BrokenProcessPool

from fosc_mj import outputs
from fosc_mj.cli.common import EXIT_OK, INTERRUPT_EXIT, add_scenario_arguments, received_signal, scenario_from_args
from fosc_mj.errors import ConfigError
from fosc_mj.experiments.ray_nodes import placement_line, write_placement

DEFAULT_CASES = 40


def add_parser(sub: argparse._SubParsersAction, raw: type[argparse.HelpFormatter]) -> None:
    from fosc_mj.experiments.benchmark import DEFAULT_CONTROLLERS
    from fosc_mj.scenario.cases import TEST_SEED

    p = sub.add_parser(
        "benchmark",
        help="every controller on held-out cases around a scenario, under soft and hard stiction",
        description=(
            "Draws --cases cases around the scenario (engine-side mismatch of masses, spring, damping, Coulomb "
            "friction and motor; the move's distance, time and hold; the encoder's phase) with a seed tuning never "
            "uses, adds named stress cases, runs every controller on each under soft and hard stiction, and "
            "reports per controller the tracking share, median / 90th percentile / worst RMS z1 and e_F, "
            "saturation, c_u and pairwise wins with bootstrap intervals (docs/benchmark.md)."
        ),
        epilog=(
            "examples:\n  fosc-mj benchmark testbed\n  fosc-mj benchmark paper --cases 80 --workers 2\n"
            "  fosc-mj benchmark testbed --controllers arc,lqr,adrc --out runs/bench-testbed --resume\n"
        ),
        formatter_class=raw,
    )
    add_scenario_arguments(p)
    p.add_argument("--cases", type=int, default=DEFAULT_CASES, help=f"drawn cases (default {DEFAULT_CASES})")
    p.add_argument(
        "--case-seed", type=int, default=TEST_SEED, help=f"the held-out cases' seed (default {TEST_SEED})"
    )
    p.add_argument(
        "--controllers", default=",".join(DEFAULT_CONTROLLERS), help="comma list (default: every built-in one)"
    )
    p.add_argument("--workers", type=int, help="processes, or Ray CPUs of a local cluster (default: all cores)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: runs/benchmark_<scenario>)")
    p.add_argument("--resume", action="store_true", help="keep the runs of an earlier benchmark in DIR, run the rest")
    p.add_argument("--backend", choices=("process", "ray"), default="process", help="process pool here, or Ray")
    p.add_argument("--address", metavar="HOST:PORT", help="a running Ray cluster (default: start a local one)")


def execute(args: argparse.Namespace) -> int:
    from fosc_mj.experiments import benchmark
    from fosc_mj.experiments.benchmark.figure import quantile_figure
    from fosc_mj.experiments.benchmark.summary import markdown
    from fosc_mj.experiments.parallel import check_workers
    from fosc_mj.run import compare
    from fosc_mj.scenario.cases import TRAINING_SEED

    scenario = scenario_from_args(args)
    controllers = compare.parse_controllers(args.controllers)
    check_workers(args.workers)
    if args.address is not None and args.backend != "ray":
        raise ConfigError(f"--address {args.address!r} needs --backend ray; allowed: --backend ray --address HOST:PORT")
    if args.case_seed == TRAINING_SEED:
        raise ConfigError(f"--case-seed {args.case_seed} is the training set's; allowed: any other seed")
    cases = benchmark.cases_of(scenario, args.cases, args.case_seed)
    out = outputs.folder(args.out or f"runs/benchmark_{scenario.name}", flag="--out")
    table = out / "benchmark_results.csv"
    all_jobs = benchmark.jobs_of(cases, controllers)
    order = {(label, stiction, c): i for i, (label, _, stiction, c) in enumerate(all_jobs)}
    expected = set(order)
    setup = _setup(scenario, args.case_seed, len(cases), controllers)
    setup_file = out / "benchmark_setup.json"
    if args.resume and table.is_file() and _stored_setup(setup_file) != setup:
        raise ConfigError(
            f"--resume: {str(out)!r} holds a benchmark of another setup (scenario, --set, --effect, --duration-s, "
            "--seed, --cases, --case-seed or --controllers); allowed: the same command, or another --out"
        )
    sealed_setup = json.dumps(setup, sort_keys=True)  # the rows' seals bind them to it
    previous = benchmark.read_results(table, expected, setup=sealed_setup) if args.resume else []
    with outputs.atomic(setup_file, label="setup") as tmp:
        tmp.write_text(json.dumps(setup, indent=1, sort_keys=True) + "\n")
    jobs = benchmark.jobs_of(cases, controllers, done={r.key for r in previous})
    results = list(previous)
    state = {"written": 0.0}
    start = time.perf_counter()

    def on_result(result, n, total):
        results.append(result)
        now = time.monotonic()
        if now - state["written"] > 2.0:  # rewritten as runs finish: a kill keeps them
            benchmark.write_results(results, table, setup=sealed_setup)
            state["written"] = time.monotonic()
        if sys.stderr.isatty() and not args.quiet:
            eta = (time.perf_counter() - start) / n * (total - n)
            sys.stderr.write(f"\rbenchmark [{'#' * int(30 * n / total):30s}] {n}/{total} runs  eta {eta:5.1f} s")
            sys.stderr.flush()

    interrupted = False
    nodes: dict = {}
    try:
        benchmark.run(
            jobs, workers=args.workers, on_result=on_result, backend=args.backend, address=args.address, nodes=nodes
        )
    except KeyboardInterrupt:
        interrupted = True
    except BrokenProcessPool:  # a worker killed outright (out of memory, a signal)
        raise ConfigError(
            f"a benchmark worker stopped; {table} keeps the {len(results)} finished runs; allowed: rerun with --resume"
        ) from None
    finally:  # whatever ends the runs, the finished ones are in the table, in the jobs' order
        results.sort(key=lambda r: order[r.key])
        benchmark.write_results(results, table, setup=sealed_setup)
        if nodes:
            placement = write_placement(out, args.address, nodes)
    elapsed = time.perf_counter() - start
    if sys.stderr.isatty() and not args.quiet:
        sys.stderr.write("\r" + " " * 78 + "\r")
    if interrupted:
        print(f"stopped: interrupted after {len(results) - len(previous)} runs; {table} holds {len(results)} "
              "(use --resume)")  # fmt: skip
        return INTERRUPT_EXIT.get(received_signal[0], 130)
    summary = benchmark.summarize(results, controllers)
    title = (f"fosc-mj benchmark {scenario.name}: {len(cases)} held-out cases (seed {args.case_seed}) "
             "x soft, hard stiction")  # fmt: skip
    report = out / "benchmark_summary.json"
    with outputs.atomic(report, label="summary") as tmp:
        tmp.write_text(json.dumps({"scenario": scenario.name, "case_seed": args.case_seed, "cases": len(cases),
                                   **summary.to_json()}, indent=2) + "\n")  # fmt: skip
    figure = quantile_figure(results, controllers, out / "benchmark_e_F.png", title)
    text = markdown(summary)
    with outputs.atomic(out / "benchmark_summary.md", label="summary") as tmp:
        tmp.write_text(f"{title}\n\n{text}\n", encoding="utf-8")
    if not args.quiet:
        print(f"{len(jobs)} runs in {elapsed:.1f} s ({len(jobs) / max(elapsed, 1e-9):.2f} runs/s); table: {table}")
        print(f"\n{title}\n\n{text}\n")
        if nodes:
            print(f"{placement_line(nodes)}; written: {placement}")
        for path in (report, figure, out / "benchmark_summary.md"):
            print(f"written: {path}")
    return EXIT_OK



def _setup(scenario, case_seed: int, cases: int, controllers: tuple[str, ...]) -> dict:
    """What a benchmark's runs depend on, as --resume compares it: the scenario with every change
    the command line made, the case seed and count, the controllers."""
    import hashlib

    from fosc_mj.scenario import to_dict

    text = json.dumps(to_dict(scenario), sort_keys=True, default=repr)
    digest = hashlib.sha256(text.encode()).hexdigest()
    return {"scenario": digest, "case_seed": case_seed, "cases": cases, "controllers": list(controllers)}


def _stored_setup(path) -> dict | None:
    try:
        return json.loads(path.read_text(encoding="utf-8")) if path.stat().st_size < 1 << 16 else None
    except (OSError, ValueError):
        return None
