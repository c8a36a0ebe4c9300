"""`fosc-mj demo sensing`: the testbed with exact sensing, encoders + backward difference, encoders + Kalman filter."""

from __future__ import annotations

import dataclasses

import numpy as np

from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import SCENARIOS, Scenario
from fosc_mj.teaching.demo import Built, Demo, register_demo
from fosc_mj.teaching.measures import (
    MM,
    errors_mm,
    rms,
)
from fosc_mj.viz.figures import Line, Panel


def sensing_variants(s: Scenario) -> dict[str, Scenario]:
    """The testbed with exact sensing, encoders + backward difference (no low-pass), and encoders +
    its Kalman estimator."""
    exact = dataclasses.replace(s.sensing, sensor_cart1="exact", sensor_cart2="exact", estimator="ideal")
    difference = dataclasses.replace(s.sensing, estimator="difference", filter_order=0)
    return {
        "encoder_difference": s.replace(sensing=difference),
        "encoder_kalman": s.replace(sensing=s.sensing),
        "exact": s.replace(sensing=exact),  # last: drawn over the others
    }


def _sensing(duration_s, progress) -> Built:
    s = SCENARIOS["testbed"]
    s = s.replace(duration_s=duration_s) if duration_s else s
    runs = {label: run_scenario(v, "arc", progress=progress) for label, v in sensing_variants(s).items()}
    facts = {
        "resolution_um": 1e6 / s.sensing.counts_per_m_cart1,
        **{
            label: {
                "e_rms_mm": MM * r.metrics.e_rms_m,
                "e_final_mm": MM * r.metrics.e_final_max_m,
                "u_rms_v": r.metrics.u_rms_v,
                "saturated": r.metrics.saturation_fraction,
                "outcome": r.metrics.outcome,
                "v1_mm_s": MM * r.metrics.v_est_rms_cart1_m_per_s,
                "v2_mm_s": MM * r.metrics.v_est_rms_cart2_m_per_s,
                "u_step_rms_v": rms(np.diff(r.result.u_v)),  # sample-to-sample change: chatter
            }
            for label, r in runs.items()
        },
    }
    facts["kalman_rms_pct"] = 100 * abs(facts["encoder_kalman"]["e_rms_mm"] / facts["exact"]["e_rms_mm"] - 1)
    # the backward difference's errors and voltage are ten times the others': each gets panels of
    # its own, so that it hides neither the exact run nor the Kalman filter's
    rough = {k: r for k, r in runs.items() if k == "encoder_difference"}
    smooth = {k: r for k, r in runs.items() if k != "encoder_difference"}

    def velocity_errors(run):
        r = run.result
        return [
            Line(f"cart {cart} ({what}) [mm/s]", r.t_s, MM * (r.x_estimated[:, column] - r.x[:, column]))
            for cart, column, what in ((1, 1, "free"), (2, 3, "motor's"))
        ]

    def voltages(chosen):
        return [Line(label, r.result.t_s, r.result.u_v) for label, r in chosen.items()]

    z1, dv, u = "z1 = y1 - y_d [mm]", "velocity estimate - true [mm/s]", "u [V]"
    panels = [
        Panel("tracking error: exact state and Kalman filter", z1, errors_mm(smooth)),
        Panel("tracking error: backward difference", z1, errors_mm(rough)),
        Panel("velocity estimate error: Kalman filter", dv, velocity_errors(runs["encoder_kalman"])),
        Panel("velocity estimate error: backward difference", dv, velocity_errors(runs["encoder_difference"])),
        Panel("control voltage: exact state and Kalman filter", u, voltages(smooth)),
        Panel("control voltage: backward difference", u, voltages(rough)),
    ]
    return Built(runs, panels, facts)


def _sensing_note(f: dict) -> str:
    ex, di, ka = f["exact"], f["encoder_difference"], f["encoder_kalman"]
    return (
        "# Sensing\n\n"
        f"ARC with the testbed's gains on the testbed (hard stiction, 6 V) three times: with the engine's "
        f"exact state, and with {f['resolution_um']:g} um encoders on both carts whose velocities come "
        "from a backward difference of the counts (no low-pass) or from the testbed's Kalman filter "
        "(docs/sensing.md).\n\n"
        f"- The backward difference's velocity error has an RMS of {di['v1_mm_s']:.2f} mm/s (cart 1) and "
        f"{di['v2_mm_s']:.2f} mm/s (cart 2); the Kalman filter's {ka['v1_mm_s']:.2f} and "
        f"{ka['v2_mm_s']:.2f} mm/s.\n"
        f"- On the difference ARC's RMS voltage is {di['u_rms_v']:.2f} V against {ex['u_rms_v']:.2f} V with "
        f"exact sensing, saturated {100 * di['saturated']:.0f} % of the time; its outcome is "
        f"'{di['outcome']}', RMS z1 {di['e_rms_mm']:.3f} mm and e_F {di['e_final_mm']:.3f} mm.\n"
        f"- With the Kalman filter ARC's RMS z1 is within {f['kalman_rms_pct']:.0f} % of exact sensing's "
        f"({ka['e_rms_mm']:.4f} against {ex['e_rms_mm']:.4f} mm); its e_F is {ka['e_final_mm']:.4f} against "
        f"{ex['e_final_mm']:.4f} mm, its RMS voltage {ka['u_rms_v']:.2f} V; outcome '{ka['outcome']}'.\n"
        f"- The Kalman filter's voltage chatters more: its sample-to-sample change has an RMS of "
        f"{ka['u_step_rms_v']:.3f} V against {ex['u_step_rms_v']:.3f} V with exact sensing "
        f"({di['u_step_rms_v']:.2f} V on the difference).\n"
    )


DEMO = register_demo(
    Demo(
        "sensing",
        "the testbed with exact sensing, encoders + backward difference, encoders + Kalman filter",
        _sensing_note,
        _sensing,
    )
)
