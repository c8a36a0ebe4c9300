"""`make bench-scale`: what more workers buy, measured side by side in one run on this machine.

    python -m benchmarks.scale [--smoke] [--json PATH] [--docs PAGE.md]

- one sweep (`fosc-mj stress`'s runs) on the process pool with 1 and 2 workers, and on a two-node
  Ray cluster started here (`ray.cluster_utils.Cluster`, one CPU per node, on loopback, token
  authentication), joined by its address as `--address` joins one; the join (connection, every
  node's identity check, its workers' imports) is measured apart, as a 2-run sweep;
- one Optuna study on SQLite shared by 1, 2 and 4 `fosc-mj tune ... --resume` processes started at
  once, each running its share of the same number of trials.

--smoke runs tiny sizes (the test suite uses it so the script cannot rot); its numbers mean nothing.
--docs rewrites the figures block of PAGE.md (docs/scale.md: between `<!-- make bench: scale -->`
and `<!-- end -->`) from this run.
"""

from __future__ import annotations

import argparse
import os
import secrets
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmarks.bench import replace_block, write_figures


def _sweep_rate(runs: int, duration_s: float, **backend) -> tuple[float, float]:
    """(runs per second once running, seconds before the first row) of one stress sweep of `runs`
    runs of `duration_s`: the rate from the rows' arrival times, so that a start (a pool's
    processes, a cluster's join and its workers' imports) is told apart from the runs."""
    from fosc_mj.experiments import stress
    from fosc_mj.scenario import SCENARIOS

    base = SCENARIOS["paper"].replace(duration_s=duration_s)
    axes = [stress.parse_axis("mismatch.coulomb_cart1_n=0.8:1.2")]
    arrived: list[float] = []
    start = time.perf_counter()
    on_row = lambda *_: arrived.append(time.perf_counter())  # noqa: E731
    rows = stress.sweep(base, axes, ("arc",), samples=runs, seed=1, on_row=on_row, **backend)
    assert len(rows) == runs and not any(r.error for r in rows), [r.error for r in rows if r.error]
    # the second half of the rows: every worker busy, none starting
    half = len(arrived) // 2
    rate = (len(arrived) - 1 - half) / max(arrived[-1] - arrived[half], 1e-9)
    return rate, arrived[0] - start


def _two_node_cluster(folder: Path):
    """Two one-CPU Ray nodes on 127.0.0.1 with a token file of their own (as a user's cluster)."""
    import ray
    from ray.cluster_utils import Cluster

    ray._private.utils.write_ray_address = lambda *args, **kwargs: None  # not the machine's current cluster
    node = {"num_cpus": 1, "node_ip_address": "127.0.0.1", "temp_dir": str(folder / "r")}
    cluster = Cluster()
    cluster.add_node(**node, include_dashboard=False)
    cluster.add_node(**node)
    cluster.wait_for_nodes()
    return cluster


def _study_rate(processes: int, trials: int, duration_s: float, folder: Path) -> float:
    """Trials per second of one SQLite study when `processes` tune processes share `trials`."""
    storage = f"sqlite:///{folder / f'study_{processes}.db'}"
    common = ["pid", "paper", "--storage", storage, "--study", "shared", "--duration-s", str(duration_s),
              "--workers", "1", "--output", str(folder / f"best_{processes}.toml")]  # fmt: skip
    run = [sys.executable, "-m", "fosc_mj", "tune"]
    # in `folder`: a study also writes its history figure (runs/) where it runs
    subprocess.run([*run, *common, "--trials", "1"], check=True, capture_output=True, cwd=folder)  # the study
    share = max(1, (trials - 1) // processes)
    start = time.perf_counter()
    started = [subprocess.Popen([*run, *common, "--trials", str(share), "--resume"], stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE, cwd=folder) for _ in range(processes)]  # fmt: skip
    for process in started:
        _, err = process.communicate()
        assert process.returncode == 0, err.decode()[-500:]
    return share * processes / (time.perf_counter() - start)


def measure(runs: int, duration_s: float, trials: int, trial_duration_s: float) -> dict[str, object]:
    folder = Path(tempfile.mkdtemp(prefix="fmscale", dir="/tmp"))  # short: Ray's socket paths
    token = folder / "token"
    token.write_text(secrets.token_hex(32))
    os.environ.update(RAY_AUTH_MODE="token", RAY_AUTH_TOKEN_PATH=str(token))  # before Ray reads a token
    try:
        figures: dict[str, object] = {"cpus": os.cpu_count(), "load_1min_start": os.getloadavg()[0]}
        _sweep_rate(2, duration_s, workers=1)  # warm-up: the compiled loop in the cache
        sweep = {"runs": runs, "run_s": duration_s}
        for workers in (1, 2):
            sweep[f"pool_{workers}_runs_per_s"], sweep[f"pool_{workers}_start_s"] = _sweep_rate(
                runs, duration_s, workers=workers
            )
        cluster = _two_node_cluster(folder)
        try:
            ray_options = {"backend": "ray", "address": cluster.address}
            sweep["ray_2_nodes_runs_per_s"], sweep["ray_join_s"] = _sweep_rate(runs, duration_s, **ray_options)
        finally:
            cluster.shutdown()
        figures["sweep"] = sweep
        study = {"trials": trials, "run_s": trial_duration_s}
        for processes in (1, 2, 4):
            study[f"{processes}_processes_trials_per_s"] = _study_rate(processes, trials, trial_duration_s, folder)
        figures["study"] = study
        figures["load_1min_end"] = os.getloadavg()[0]
        return figures
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def docs_table(f: dict) -> str:
    s, t = f["sweep"], f["study"]
    one = s["pool_1_runs_per_s"]
    rows = [
        ("process pool, 1 worker", f"{one:.1f} runs/s", "1.00", f"{s['pool_1_start_s']:.1f} s"),
        ("process pool, 2 workers", f"{s['pool_2_runs_per_s']:.1f} runs/s", f"{s['pool_2_runs_per_s'] / one:.2f}",
         f"{s['pool_2_start_s']:.1f} s"),
        ("Ray, two one-CPU nodes on loopback", f"{s['ray_2_nodes_runs_per_s']:.1f} runs/s",
         f"{s['ray_2_nodes_runs_per_s'] / one:.2f}", f"{s['ray_join_s']:.1f} s (join, node check, imports)"),
        *((f"one SQLite study, {n} tune process(es)", f"{t[f'{n}_processes_trials_per_s']:.2f} trials/s",
           f"{t[f'{n}_processes_trials_per_s'] / t['1_processes_trials_per_s']:.2f}",
           "in the rate (each process starts, loads the study)") for n in (1, 2, 4)),
    ]  # fmt: skip
    lines = [
        f"Measured by `python -m benchmarks.scale --docs docs/scale.md` on {f['cpus']} CPUs (1-minute load "
        f"{f['load_1min_start']:.2f} at the start, {f['load_1min_end']:.2f} at the end). Sweep: {s['runs']} runs "
        f"of {s['run_s']:g} s (the paper's scenario, ARC), the rate over its second half of rows, the fixed cost the "
        f"time to its first row; study: {t['trials']} PID trials, each 18 runs of {t['run_s']:g} s (the paper's "
        "case and 8 training cases, soft and hard stiction).",
        "",
        "| what | rate once running | x one worker | fixed cost per command |",
        "|---|---|---|---|",
        *(f"| {a} | {b} | {c} | {d} |" for a, b, c, d in rows),
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.scale", description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="tiny sizes, to check the script runs")
    parser.add_argument("--json", metavar="PATH", default="runs/scale.json", help="where to write the figures")
    parser.add_argument("--docs", metavar="PAGE.md", help="also rewrite the figures block of this page")
    args = parser.parse_args(argv)
    page = Path(args.docs) if args.docs else None
    if page is not None:  # refused before anything runs: a page without the block
        replace_block(page.read_text(encoding="utf-8"), "", str(page), "scale")
    figures = measure(4, 0.2, 4, 0.1) if args.smoke else measure(320, 10.0, 24, 10.0)
    write_figures(figures, docs_table(figures), args.json, page, "scale")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
