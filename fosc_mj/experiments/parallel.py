"""The one parallel map of the experiments (stress, report, tune): a function over jobs on this
machine's cores (a process pool) or on a Ray cluster, results in job order whatever the worker
count, so that a table never depends on how it was computed.

Workers start by fork while that is safe, else by spawn (`pool_context`), and exit with their
parent (`fosc_mj.orphans`).

Interrupts follow one rule: the caller acts on them, its workers do not. Ctrl-C reaches every
process of the terminal's group, and a pool worker ignores it (`_start_worker`), so that none dies
with a traceback between two jobs or half-way through a trial's writes. Leaving the map early (a
Ctrl-C or SIGTERM in the caller, an exception, a consumer that stops iterating) cancels the jobs
not yet started, lets the running ones end (one run, or one tuning trial, each) and shuts the pool
or the local cluster down: the results already yielded are the caller's to keep (a sweep's
`--resume` table, a study's stored trials). With one worker the jobs run in the caller, where a
signal stops the running simulation short (`Simulation.run`).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from fosc_mj.errors import ConfigError, unknown_name
from fosc_mj.orphans import exit_with_parent

BACKENDS = ("process", "ray")
MAX_WORKERS = 1024  # processes of the pool, or CPUs of a local Ray cluster


def pool_context():
    """How the worker processes start. A fork is fast (no imports) and needs no `if __name__ ==
    "__main__":` guard in a calling script, but it copies this process's threads' state: once
    rerun-sdk or Ray run their threads here (a recording written earlier in a notebook or a test
    session), a forked worker can die at start and break the pool. So: fork while neither is loaded
    and Python runs one thread, else a fresh interpreter (spawn; a script then needs the guard)."""
    threads = threading.active_count() > 1 or any(name in sys.modules for name in ("rerun", "ray"))
    method = "fork" if not threads and "fork" in multiprocessing.get_all_start_methods() else "spawn"
    return multiprocessing.get_context(method)


def _start_worker(parent_pid: int) -> None:
    """A pool worker: ends with its parent, and leaves Ctrl-C to it (the module's rule)."""
    exit_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def check_workers(workers: object, *, required: bool = False) -> int | None:
    """`workers` if it is None (every core; refused where `required`) or an integer in
    [1, MAX_WORKERS], else a one-line error."""
    if workers is None and not required:
        return None
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= MAX_WORKERS:
        raise ConfigError(f"--workers {workers!r} is invalid; allowed: an integer in [1, {MAX_WORKERS}]")
    return workers


def parallel_map(
    function: Callable[[Any], Any],
    jobs: Sequence,
    *,
    workers: int | None = None,
    backend: str = "process",
    address: str | None = None,
    nodes: dict | None = None,
) -> Iterator:
    """`function(job)` for every job, yielded in job order. `workers`: processes (or a local Ray
    cluster's CPUs), None for every core; one worker runs the jobs here, in this process.
    `function` and the jobs must pickle (a module-level function) for more than one worker. On
    Ray, `nodes` (if given) is filled with the nodes the jobs ran on (`ray_cluster.ray_map`)."""
    if backend not in BACKENDS:
        raise unknown_name("backend", backend, BACKENDS)
    count = check_workers(workers) or os.cpu_count() or 1
    with contextlib.ExitStack() as stack:
        if backend == "ray":
            from fosc_mj.experiments.ray_cluster import ray_map

            results = ray_map(function, jobs, address, count, nodes)
            stack.callback(results.close)  # shuts a local cluster down even if the caller stops early
        elif count == 1 or len(jobs) < 2:
            results = map(function, jobs)
        else:
            pool = ProcessPoolExecutor(
                max_workers=count, mp_context=pool_context(), initializer=_start_worker, initargs=(os.getpid(),)
            )
            stack.callback(pool.shutdown, cancel_futures=True)
            results = pool.map(function, jobs, chunksize=1)
        yield from results


def collect(
    function: Callable[[Any], Any],
    jobs: Sequence,
    *,
    on_result: Callable[[Any, int, int], None] | None = None,
    **map_options,
) -> list:
    """`parallel_map` gathered into a list in job order, `on_result(result, done, total)` after
    each; the map is closed however the loop ends (its pool or cluster shut down)."""
    results: list = []
    with contextlib.closing(parallel_map(function, jobs, **map_options)) as mapped:
        for result in mapped:
            results.append(result)
            if on_result:
                on_result(result, len(results), len(jobs))
    return results
