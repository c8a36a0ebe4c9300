"""The table of docs/diarc.md (`TABLES`): ARC's and DIARC's final estimates against the engine's values, and
their tracking, on `paper` (soft and hard stiction) and `testbed` (`fosc-mj report diarc`).
"""

from __future__ import annotations

from fosc_mj.experiments.report.table import Table
from fosc_mj.run.single import true_theta
from fosc_mj.scenario import SCENARIOS, Scenario
from fosc_mj.scenario.variants import with_stiction
from fosc_mj.sim.metrics import Metrics
from fosc_mj.theta import THETA_NAMES

THETA = THETA_NAMES
CONTROLLERS = ("arc", "diarc")


def cases() -> dict[str, Scenario]:
    paper = SCENARIOS["paper"]
    return {
        "paper, soft stiction": paper,
        "paper, hard stiction": with_stiction(paper, "hard"),
        "testbed": SCENARIOS["testbed"],
    }


def runs() -> dict[tuple[str, str], tuple[Scenario, str]]:
    """(case, controller) -> the scenario and the controller to run on it."""
    return {(case, c): (s, c) for case, s in cases().items() for c in CONTROLLERS}


def markdown(metrics: dict[tuple[str, str], Metrics]) -> str:
    """The table from the metrics of `runs()`, key for key."""
    head = "| case | controller | " + " | ".join(THETA) + " | max on-bound share | e_rms (um) | e_F (um) |"
    lines = [head, "|" + "---|" * (len(THETA) + 5)]
    for case, scenario in cases().items():
        lines.append(f"| {case} | engine | " + " | ".join(f"{v:.3f}" for v in true_theta(scenario)) + " | | | |")
        for controller in CONTROLLERS:
            m = metrics[case, controller]
            theta = " | ".join(f"{v:.3f}" for v in m.theta_hat_final)
            lines.append(
                f"| {case} | {controller} | {theta} | {max(m.theta_at_bound_fraction):.2f} "
                f"| {m.e_rms_m * 1e6:.1f} | {m.e_final_max_m * 1e6:.1f} |"
            )
    return "\n".join(lines)


TABLES = (
    Table(
        "diarc",
        "ARC's and DIARC's final estimates against the engine's, and their tracking",
        runs,
        markdown,
    ),
)
