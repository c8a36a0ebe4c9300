"""`fosc-mj demo unmatched`: a disturbance on cart 1, which the motor does not act on directly."""

from __future__ import annotations

import numpy as np

from fosc_mj.run.single import run_scenario, theta_reference
from fosc_mj.scenario import SCENARIOS
from fosc_mj.teaching.demo import Built, Demo, register_demo
from fosc_mj.teaching.measures import (
    MM,
    above,
    below,
    errors_mm,
    move_period_s,
    paper_scenario,
    true_line,
)
from fosc_mj.theta import THETA_NAMES
from fosc_mj.viz.figures import Line, Panel

NAMES = {"arc": "ARC", "drc": "DRC", "lqr": "LQR"}  # the runs, as the note names them


def _unmatched(duration_s, progress) -> Built:
    s = paper_scenario(duration_s).replace(plant=SCENARIOS["paper"].plant.with_overrides(disturbance_cart1_n=0.5))
    runs = {name: run_scenario(s, name, progress=progress) for name in NAMES}
    arc = runs["arc"].result
    t = arc.t_s
    true = theta_reference(s)["true"][THETA_NAMES.index("Delta1n")]
    estimate = arc.signal("theta_hat_Delta1n")
    after_s = min(move_period_s(s), s.duration_s / 2)  # after the first move and hold
    after, late = t >= after_s, t >= s.duration_s / 2
    facts = {
        "true_n": true,
        "after_s": after_s,
        "low_n": float(np.min(estimate[after])),
        "high_n": float(np.max(estimate[after])),
        "late_mean_n": float(np.mean(estimate[late])),
        "late_from_s": s.duration_s / 2,
        **{f"{n}_rms_mm": MM * r.metrics.e_rms_m for n, r in runs.items()},
        **{f"{n}_e_final_mm": MM * r.metrics.e_final_max_m for n, r in runs.items()},
    }
    panels = [
        Panel(
            f"tracking error with a {true:g} N constant force on cart 1 (not in the input channel)",
            "z1 = y1 - y_d [mm]",
            errors_mm(runs),
        ),
        Panel(
            "ARC's estimate of Delta_1n beside its true value",
            "Delta_1n [N]",
            [Line("Delta1n (ARC) [N]", t, estimate), true_line("Delta1n", "N", true, t)],
        ),
    ]
    return Built(runs, panels, facts)


def _ranked(f: dict, key: str) -> str:
    """The runs' names, best first, by the fact `<name>_<key>`."""
    names = sorted(NAMES, key=lambda n: f[f"{n}_{key}"])
    return ", ".join(NAMES[n] for n in names)


def _unmatched_note(f: dict) -> str:
    off_pct = 100 * (f["late_mean_n"] / f["true_n"] - 1)
    return (
        "# Unmatched uncertainty\n\n"
        f"A constant {f['true_n']:g} N pushes the free cart; the motor acts on the other one, through the "
        "spring. ARC estimates it as Delta_1n (theta_hat_3) and compensates it in step 1; DRC keeps its "
        "estimate at zero and LQR has only its integrator.\n\n"
        f"- ARC's Delta_1n does not settle on {f['true_n']:g} N: after t = {f['after_s']:g} s it moves "
        f"between {above(f['low_n'], 2)} and {below(f['high_n'], 2)} N; its mean from t = "
        f"{f['late_from_s']:g} s is {f['late_mean_n']:.3f} N ({off_pct:+.0f} % of the true value).\n"
        f"- RMS z1: ARC {f['arc_rms_mm']:.3f} mm, LQR {f['lqr_rms_mm']:.3f} mm, DRC {f['drc_rms_mm']:.3f} mm; "
        f"e_F: ARC {f['arc_e_final_mm']:.3f} mm, LQR {f['lqr_e_final_mm']:.3f} mm, "
        f"DRC {f['drc_e_final_mm']:.3f} mm. Best first, by RMS z1: {_ranked(f, 'rms_mm')}; by e_F: "
        f"{_ranked(f, 'e_final_mm')}.\n"
    )


DEMO = register_demo(
    Demo(
        "unmatched",
        "a disturbance on cart 1, which the motor does not act on directly",
        _unmatched_note,
        _unmatched,
    )
)
