"""What a trial scores, and when it is infeasible, from the metrics of its runs (no Optuna here).

A trial runs the controller with its gains on every case: each given scenario under soft
stiction (MuJoCo's frictionloss) and hard stiction (the `hard_stiction` effect). Its objective is
a statistic of the cases' tracking errors (`OBJECTIVES`; default `worst`: the largest, over the
cases, of RMS z1 + e_F, in metres). A case is feasible when its outcome is `tracking` (not
`limit_cycle`, not `diverged`), its saturation fraction is at most `max_saturation` and its
control variation c_u (the noise margin: a chattering command amplifies sensor noise) is at
most `max_c_u`.

Trials rank by `score`: an infeasible trial scores `PENALTY_M` plus its violation (`violation`).
`PENALTY_M` exceeds any feasible score (a run stops as diverged beyond `divergence_limit_m`, 1 m
on every registered scenario), so a feasible trial always ranks above every infeasible one; the
violation, graded by how far each limit is exceeded, still steers the sampler towards the
feasible region while none is found. What the storage keeps as a trial's value depends on the
sampler (`study.stored_value`): TPE gets the same ranking from Optuna's constraints, so an
infeasible trial keeps its own objective (`measured`) there; CMA-ES ignores constraints and keeps
the penalty.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from fosc_mj.errors import ConfigError, unknown_name
from fosc_mj.sim.metrics import Metrics

PENALTY_M = 1000.0  # score of an infeasible trial, plus its violation (m; any feasible score is far below)
FAILED_CASE_VIOLATION = 10.0  # a case whose controller could not run at all (e.g. an unstable Riccati design)
UNMEASURED_M = 1.0  # an infeasible trial's measured objective at most: the error at which a run stops as diverged


def _tracking_error(m: Metrics) -> float:
    return float(m.e_rms_m) + float(m.e_final_max_m)


OBJECTIVES: dict[str, tuple[str, Callable[[Sequence[Metrics]], float]]] = {
    "worst": ("the largest, over the cases, of RMS z1 + e_F (m)", lambda ms: max(map(_tracking_error, ms))),
    "mean": ("the mean, over the cases, of RMS z1 + e_F (m)", lambda ms: sum(map(_tracking_error, ms)) / len(ms)),
    "worst_rms": ("the largest RMS z1 over the cases (m)", lambda ms: max(float(m.e_rms_m) for m in ms)),
    "worst_final": ("the largest e_F over the cases (m)", lambda ms: max(float(m.e_final_max_m) for m in ms)),
}
DEFAULT_MAX_SATURATION = 0.10  # the shipped ARC runs 1.4-1.9 % saturated on `paper`; a limit cycle about 90 %
DEFAULT_MAX_C_U = 0.30  # the shipped ARC reaches 0.26 on `testbed` (sensor noise); limit cycles sit near 0.13


@dataclass(frozen=True)
class Objective:
    name: str = "worst"
    max_saturation: float = DEFAULT_MAX_SATURATION
    max_c_u: float = DEFAULT_MAX_C_U

    def __post_init__(self) -> None:
        if self.name not in OBJECTIVES:
            raise unknown_name("objective", self.name, OBJECTIVES)
        for flag, value in (("--max-saturation", self.max_saturation), ("--max-cu", self.max_c_u)):
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"{flag} {value!r} is invalid; allowed: a finite number > 0")

    @property
    def description(self) -> str:
        return (
            f"{self.name}: {OBJECTIVES[self.name][0]}; feasible: outcome tracking, saturation <= "
            f"{self.max_saturation:g}, c_u <= {self.max_c_u:g} in every case; infeasible: {PENALTY_M:g} + violation"
        )

    def violation(self, cases: Sequence[Metrics | None]) -> float:
        """0 for a feasible trial; otherwise the sum over the cases of 1 per outcome other than
        `tracking`, the relative excess of saturation and of c_u over their limits, and
        `FAILED_CASE_VIOLATION` for a case that could not run (None)."""
        total = 0.0
        for m in cases:
            if m is None:
                total += FAILED_CASE_VIOLATION
                continue
            total += 0.0 if m.outcome == "tracking" else 1.0
            total += max(0.0, float(m.saturation_fraction) - self.max_saturation) / self.max_saturation
            c_u = float(m.c_u)
            total += max(0.0, c_u - self.max_c_u) / self.max_c_u if math.isfinite(c_u) else 1.0
        return total

    def measured(self, cases: Sequence[Metrics | None]) -> float:
        """The objective's statistic over the cases that ran to finite errors, whether or not they
        are feasible, at most `UNMEASURED_M` (also where no case ran): the value an infeasible
        trial shows beside the feasible ones (m)."""
        ran = [m for m in cases if m is not None and math.isfinite(_tracking_error(m))]
        value = OBJECTIVES[self.name][1](ran) if ran else UNMEASURED_M
        return min(value, UNMEASURED_M) if math.isfinite(value) else UNMEASURED_M

    def score(self, cases: Sequence[Metrics | None]) -> tuple[float, float]:
        """(value, violation): the objective of a feasible trial, PENALTY_M + violation otherwise."""
        violation = self.violation(cases)
        if violation > 0:
            return PENALTY_M + violation, violation
        value = OBJECTIVES[self.name][1](cases)
        return (value, 0.0) if math.isfinite(value) else (PENALTY_M + 1.0, 1.0)
