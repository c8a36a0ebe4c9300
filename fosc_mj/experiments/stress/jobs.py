"""A sweep's runs: every (point, controller) as one job on the parallel map, in a fixed order
whatever the worker count or backend; a run that diverges or raises is a row saying so."""

from __future__ import annotations

from fosc_mj.errors import ConfigError
from fosc_mj.experiments.parallel import collect
from fosc_mj.experiments.stress.axes import MAX_RUNS, Axis, check_points, plan, scenario_at
from fosc_mj.experiments.stress.table import FAILED_METRICS, Row
from fosc_mj.scenario import Scenario


def _one(job: tuple) -> Row:
    from fosc_mj.run.single import run_scalars

    index, base, point, controller = job
    metrics, error = run_scalars(lambda: scenario_at(base, point), controller)
    return Row(index, controller, dict(point), error, dict(FAILED_METRICS) if error else metrics)


def sweep(
    base: Scenario,
    axes: list[Axis],
    controllers: tuple[str, ...],
    *,
    samples: int,
    seed: int,
    workers: int | None = None,
    done: set[tuple[int, str]] = frozenset(),
    on_row=None,
    backend: str = "process",
    address: str | None = None,
    nodes: dict | None = None,
) -> list[Row]:
    """Run every (point, controller) not in `done`; rows in a fixed order whatever `workers` is.
    On Ray, `nodes` (if given) receives where the runs went."""
    points = plan(axes, samples, seed, controllers=len(controllers))
    check_points(base, points)
    jobs = [(i, base, p, c) for i, p in enumerate(points) for c in controllers if (i, c) not in done]
    return run_jobs(jobs, workers=workers, on_row=on_row, backend=backend, address=address, nodes=nodes)


def run_jobs(
    jobs: list[tuple], *, workers: int | None, on_row=None, backend: str = "process", address=None, nodes=None
) -> list[Row]:
    """`_one` over `jobs` (index, scenario, point, controller) on the parallel map; rows in job order."""
    if len(jobs) > MAX_RUNS:
        raise ConfigError(f"{len(jobs)} runs in one sweep; allowed: at most {MAX_RUNS}")
    return collect(_one, jobs, on_result=on_row, workers=workers, backend=backend, address=address, nodes=nodes)
