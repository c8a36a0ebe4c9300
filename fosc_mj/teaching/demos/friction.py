"""`fosc-mj demo friction`: the smooth sign S_f against the engine's dry friction; soft against hard stiction."""

from __future__ import annotations

import numpy as np

from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import Scenario
from fosc_mj.scenario.variants import with_stiction
from fosc_mj.teaching.demo import Built, Demo, register_demo
from fosc_mj.teaching.measures import (
    MM,
    below,
    errors_mm,
    move_period_s,
    paper_scenario,
    windows,
)
from fosc_mj.viz.figures import Line, Panel


def _friction(duration_s, progress) -> Built:
    s = paper_scenario(duration_s)
    runs = {
        "soft": run_scenario(s, "arc", progress=progress),
        "hard": run_scenario(with_stiction(s, "hard"), "arc", progress=progress),
    }
    width = s.arc.friction_sign_width_m_per_s
    v = np.linspace(-5 * width, 5 * width, 401)
    parts = windows(runs["soft"].result.t_s, move_period_s(s))
    peaks = {n: [MM * float(np.max(np.abs(r.result.tracking_error_m[m]))) for m in parts] for n, r in runs.items()}
    facts = {
        "width_mm_per_s": MM * width,
        **{f"{n}_{k}": getattr(r.metrics, k) for n, r in runs.items() for k in ("e_rms_m", "e_max_m", "e_final_max_m")},
        **{f"{n}_saturated": r.metrics.saturation_fraction for n, r in runs.items()},
        **{f"{n}_outcome": r.metrics.outcome for n, r in runs.items()},
        "windows": len(parts),
        "hard_peak_higher": sum(h > s_ for h, s_ in zip(peaks["hard"], peaks["soft"], strict=True)),
        "hold_drift_mm": {n: MM * _hold_drift_m(r.result, s) for n, r in runs.items()},
    }
    facts["rms_increase_pct"] = 100 * (facts["hard_e_rms_m"] / facts["soft_e_rms_m"] - 1)
    panels = [
        Panel(
            f"the controller's smooth sign S_f(v) = tanh(v / {MM * width:g} mm/s) against sign(v)",
            "friction / Ff [1]",
            [Line("S_f [1]", v * MM, np.tanh(v / width)), Line("sign [1]", v * MM, np.sign(v))],
            "velocity [mm/s]",
        ),
        Panel(
            "ARC's tracking error on MuJoCo's soft frictionloss and on hard stiction",
            "z1 = y1 - y_d [mm]",
            errors_mm(runs),
        ),
    ]
    return Built(runs, panels, facts)


def _hold_drift_m(result, s: Scenario) -> float:
    """The largest change of z1 over the second half of a hold (m): 0 for a cart that stays stuck."""
    ref, t, e = s.reference, result.t_s, result.tracking_error_m
    drift = [0.0]
    for start in np.arange(ref.move_s, t[-1], ref.move_s + ref.hold_s):
        m = (t >= start + ref.hold_s / 2) & (t < start + ref.hold_s)
        if m.any():
            drift.append(float(np.ptp(e[m])))
    return max(drift)


def _friction_note(f: dict) -> str:
    return (
        "# Friction\n\n"
        f"The design model replaces sign(v) by a smooth S_f(v) = tanh(v / {f['width_mm_per_s']:g} mm/s) "
        "(the figure's top panel). MuJoCo's frictionloss is a constraint: a stuck cart either creeps "
        "(soft, the default) or truly sticks (noslip_iterations >= 1, hard). Measured on the two runs:\n\n"
        f"- Hard stiction's RMS z1 is {f['rms_increase_pct']:.0f} % above soft's "
        f"({MM * f['hard_e_rms_m']:.4f} against {MM * f['soft_e_rms_m']:.4f} mm); its largest |z1| "
        f"{MM * f['hard_e_max_m']:.4f} against {MM * f['soft_e_max_m']:.4f} mm, its e_F "
        f"{MM * f['hard_e_final_max_m']:.4f} against {MM * f['soft_e_final_max_m']:.4f} mm.\n"
        f"- Hard stiction's peak |z1| is higher in {f['hard_peak_higher']} of the {f['windows']} moves.\n"
        "- In the holds cart 1 stays stuck on the hard plant and creeps on the soft one: over the second "
        f"half of any hold z1 changes by at most {below(1e3 * f['hold_drift_mm']['hard'], 2)} um (hard), "
        f"against up to {1e3 * f['hold_drift_mm']['soft']:.1f} um (soft).\n"
        "- Neither falls into a saturation limit cycle (outcome: soft "
        f"{f['soft_outcome']}, hard {f['hard_outcome']}); the voltage is saturated "
        f"{100 * f['soft_saturated']:.1f} % (soft) and {100 * f['hard_saturated']:.1f} % (hard) of the time.\n"
    )


DEMO = register_demo(
    Demo(
        "friction",
        "the smooth sign S_f against the engine's dry friction; soft against hard stiction",
        _friction_note,
        _friction,
    )
)
