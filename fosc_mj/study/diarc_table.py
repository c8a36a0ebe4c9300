"""The table of docs/diarc.md: ARC's and DIARC's final estimates against the engine's values, and
their tracking, on `paper` (soft and hard stiction) and `testbed`.

    .venv/bin/python -m fosc_mj.study.diarc_table
"""

from __future__ import annotations

from fosc_mj.study.runner import run_scenario, true_theta
from fosc_mj.study.scenario import SCENARIOS

THETA = ("b1", "Ff1", "Delta1n", "b2", "Ff2", "Delta2n")


def cases() -> dict:
    paper = SCENARIOS["paper"]
    return {
        "paper, soft stiction": paper,
        "paper, hard stiction": paper.replace(effects={"hard_stiction": {}}),
        "testbed": SCENARIOS["testbed"],
    }


def markdown() -> str:
    head = "| case | controller | " + " | ".join(THETA) + " | max on-bound share | e_rms (um) | e_F (um) |"
    lines = [head, "|" + "---|" * (len(THETA) + 5)]
    for case, scenario in cases().items():
        lines.append(f"| {case} | engine | " + " | ".join(f"{v:.3f}" for v in true_theta(scenario)) + " | | | |")
        for controller in ("arc", "diarc"):
            m = run_scenario(scenario, controller).metrics
            theta = " | ".join(f"{v:.3f}" for v in m["theta_hat_final"])
            lines.append(
                f"| {case} | {controller} | {theta} | {max(m['theta_at_bound_fraction']):.2f} "
                f"| {m['e_rms_m'] * 1e6:.1f} | {m['e_final_max_m'] * 1e6:.1f} |"
            )
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown())
