"""The tables of docs/sensing.md: `python -m fosc_mj.study.sensing_table` prints them as Markdown.

1. `testbed` (encoders, Kalman estimate) beside `paper` (exact sensing): every controller, soft and
   hard stiction: RMS z1, e_F, c_u, saturated share, the estimator's RMS velocity errors.
2. The estimators on `testbed` with ARC (hard stiction): the bare difference, difference + low-pass,
   the Kalman filter with friction as disturbance states and as a sign term, and exact velocities.
3. Encoder resolution against ARC's RMS and the estimator's error (hard stiction).
"""

from __future__ import annotations

import argparse
import dataclasses

from fosc_mj.plant.sensing import Sensing
from fosc_mj.study.runner import run_scenario
from fosc_mj.study.scenario import SCENARIOS, Scenario
from fosc_mj.study.testbed_search import plants

CONTROLLERS = ("arc", "drc", "pid", "lqr", "arc_paper")
HEADER = "| e_rms (mm) | e_F (mm) | c_u | saturated (%) | v_est rms 1 / 2 (mm/s) |"


def _row(m: dict) -> str:
    if m["diverged"]:
        return "| diverged | | | | |"
    return (
        f"| {m['e_rms_m'] * 1e3:.3f} | {m['e_final_max_m'] * 1e3:.3f} | {m['c_u']:.3f} | "
        f"{100 * m['saturation_fraction']:.2f} | {m['v_est_rms_cart1_m_per_s'] * 1e3:.3f} / "
        f"{m['v_est_rms_cart2_m_per_s'] * 1e3:.3f} |"
    )


def results_table(controllers=CONTROLLERS) -> str:
    lines = ["| scenario | stiction | controller " + HEADER, "|---|---|---" + "|---" * 5 + "|"]
    for name in ("paper", "testbed"):
        for stiction, scenario in plants(SCENARIOS[name]).items():
            for c in controllers:
                lines.append(f"| {name} | {stiction} | {c} " + _row(run_scenario(scenario, c).metrics))
    return "\n".join(lines)


ESTIMATORS = {
    "exact velocities (ideal)": dict(estimator="ideal"),
    "backward difference": dict(estimator="difference", filter_order=0),
    "difference + 2nd-order 50 Hz low-pass": dict(estimator="difference", filter_order=2, cutoff_hz=50.0),
    "Kalman, friction as disturbance states": dict(estimator="kalman", kalman_friction="disturbance"),
    "Kalman, friction as a sign term (testbed)": dict(estimator="kalman", kalman_friction="sign"),
}


def _hard(scenario: Scenario) -> Scenario:
    return plants(scenario)["hard"]


def estimator_table(controller: str = "arc") -> str:
    base = SCENARIOS["testbed"]
    lines = ["| estimator " + HEADER, "|---" + "|---" * 5 + "|"]
    for label, changes in ESTIMATORS.items():
        scenario = base.replace(sensing=dataclasses.replace(base.sensing, **changes))
        lines.append(f"| {label} " + _row(run_scenario(_hard(scenario), controller).metrics))
    return "\n".join(lines)


RESOLUTIONS_M = (5e-6, 22.75e-6, 45.5e-6, 91e-6, 182e-6)


def resolution_table(controller: str = "arc") -> str:
    base = SCENARIOS["testbed"]
    lines = ["| resolution (um) " + HEADER, "|---" + "|---" * 5 + "|"]
    for res in RESOLUTIONS_M:
        sensing: Sensing = dataclasses.replace(base.sensing, counts_per_m_cart1=1 / res, counts_per_m_cart2=1 / res)
        m = run_scenario(_hard(base.replace(sensing=sensing)), controller).metrics
        lines.append(f"| {res * 1e6:g} " + _row(m))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", choices=("results", "estimators", "resolution"), default=None)
    args = parser.parse_args(argv)
    tables = {"results": results_table, "estimators": estimator_table, "resolution": resolution_table}
    for name, make in tables.items():
        if args.only in (None, name):
            print(make(), end="\n\n", flush=True)


if __name__ == "__main__":
    main()
