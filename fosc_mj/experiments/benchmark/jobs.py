"""The benchmark's runs: every (case, stiction, controller) as one job on the parallel map, in a
fixed order whatever the worker count or backend; a run that raises is a result saying so."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

from fosc_mj.experiments.parallel import collect
from fosc_mj.scenario import Scenario
from fosc_mj.scenario import cases as case_sets
from fosc_mj.scenario.variants import STICTIONS, with_stiction

DEFAULT_CONTROLLERS = ("arc", "drc", "diarc", "arc_paper", "pid", "lqr", "adrc")


@dataclass(frozen=True)
class Result:
    """One run: which case, stiction and controller, and its one-value metrics (empty, with
    `error`, for a run that raised)."""

    case: str
    stiction: str
    controller: str
    error: str = ""
    metrics: dict = field(default_factory=dict)

    @property
    def key(self) -> tuple[str, str, str]:
        return (self.case, self.stiction, self.controller)

    @property
    def tracking(self) -> bool:
        return not self.error and self.metrics.get("outcome") == "tracking"


def cases_of(base: Scenario, count: int, seed: int) -> list[case_sets.Case]:
    """The held-out set: `count` drawn cases, then the named stress cases."""
    return [*case_sets.drawn(base, count, seed), *case_sets.named(base)]


def jobs_of(cases: list[case_sets.Case], controllers: tuple[str, ...], done: set = frozenset()) -> list[tuple]:
    """(case label, scenario, stiction, controller) for every run not in `done`, in a fixed order."""
    return [
        (c.label, with_stiction(c.scenario, s), s, name)
        for c in cases
        for s in STICTIONS
        for name in controllers
        if (c.label, s, name) not in done
    ]


def _one(job: tuple) -> Result:
    from fosc_mj.run.single import run_scalars

    label, scenario, stiction, controller = job
    metrics, error = run_scalars(lambda: scenario, controller)
    return Result(label, stiction, controller, error, metrics)


def run(
    jobs: list[tuple],
    *,
    workers: int | None,
    on_result: Callable[[Result, int, int], None] | None = None,
    backend: str = "process",
    address: str | None = None,
    nodes: dict | None = None,
) -> list[Result]:
    """`_one` over `jobs` on the parallel map; results in job order (on Ray, `nodes` receives
    where they ran)."""
    return collect(_one, jobs, on_result=on_result, workers=workers, backend=backend, address=address, nodes=nodes)
