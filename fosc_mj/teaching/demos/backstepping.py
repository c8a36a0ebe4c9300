"""`fosc-mj demo backstepping`: how well x3 follows alpha2 and x4 follows alpha3, and what sets z4."""

from __future__ import annotations

import dataclasses

import numpy as np

from fosc_mj.controllers.arc_derivation import KAPPA
from fosc_mj.run.single import Run, run_scenario
from fosc_mj.scenario import Scenario
from fosc_mj.teaching.demo import Built, Demo, register_demo
from fosc_mj.teaching.measures import (
    MM,
    below,
    paper_scenario,
    rms,
)
from fosc_mj.viz.figures import Line, Panel


def _step2_feedback(s: Scenario, z3: np.ndarray) -> np.ndarray:
    """Step 2's feedback on z3 in alpha3, as m/s: -k3 z3 + alpha3s2 (the tanh robust term, eq. 18)."""
    g = s.arc
    return -g.k3 * z3 - g.h3 * np.tanh(KAPPA * g.h3 * g.w3 * z3 / g.eps3)


def _backstepping_facts(run: Run, settle_s: float) -> dict:
    r, s = run.result, run.scenario
    t = r.t_s
    m = t >= settle_s
    x3, x4 = r.x[:, 2], r.x[:, 3]
    z1, z3, z4 = r.signal("z1"), r.signal("z3"), r.signal("z4")
    alpha2, alpha3 = r.signal("alpha2"), r.signal("alpha3")
    alpha2_rate = np.gradient(alpha2, t)
    feedback = _step2_feedback(s, z3)
    g = s.arc
    return {
        "k3": g.k3,
        "z1_rms_mm": MM * rms(z1[m]),
        "z3_rms_mm": MM * rms(z3[m]),
        "alpha2_rms_mm": MM * rms(alpha2[m]),
        "z4_rms": rms(z4[m]),
        "x4_rms": rms(x4[m]),
        "alpha3_max": float(np.max(np.abs(alpha3))),
        "x4_max": float(np.max(np.abs(x4))),
        "x4_minus_alpha2_rate_rms": rms((x4 - alpha2_rate)[m]),
        "feedback_rms": rms(feedback[m]),
        "feedback_gain_per_s": g.k3 + KAPPA * g.h3**2 * g.w3 / g.eps3,
        "z4_feedback_correlation": float(np.corrcoef(z4[m], -feedback[m])[0, 1]),
        "z3_definition_error": float(np.max(np.abs(z3 - (x3 - alpha2)))),
        "z4_definition_error": float(np.max(np.abs(z4 - (x4 - alpha3)))),
    }


def _backstepping(duration_s, progress) -> Built:
    s = paper_scenario(duration_s)
    low = s.replace(arc=dataclasses.replace(s.arc, k3=s.arc.k3 / 4))
    label = f"arc_k3_{low.arc.k3:g}"
    runs = {"arc": run_scenario(s, "arc", progress=progress), label: run_scenario(low, "arc", progress=progress)}
    settle_s = min(2.5, s.duration_s / 2)  # after the first move's transient
    tuned = _backstepping_facts(runs["arc"], settle_s)
    lowered = _backstepping_facts(runs[label], settle_s)
    facts = {**tuned, "settle_s": settle_s, "low_label": label, "low": lowered}
    facts["z3_pct_of_alpha2"] = 100 * tuned["z3_rms_mm"] / tuned["alpha2_rms_mm"]
    facts["z4_over_x4"] = tuned["z4_rms"] / tuned["x4_rms"]
    r = runs["arc"].result
    t = r.t_s
    panels = [
        Panel(
            f"output error, the tuned ARC (k3 = {s.arc.k3:g}) and k3 / 4",
            "z1 = y1 - y_d [mm]",
            [Line(n, run.result.t_s, MM * run.result.signal("z1")) for n, run in runs.items()],
        ),
        Panel(
            "step 1: x3 follows alpha2 (z3 = x3 - alpha2)",
            "position [mm]",
            [
                Line("alpha2 [mm]", t, MM * r.signal("alpha2")),
                Line("x3 = y2 [mm]", t, MM * r.x[:, 2]),
                Line("z3 [mm]", t, MM * r.signal("z3")),
            ],
        ),
        Panel(
            "step 2: x4 beside alpha3 and d(alpha2)/dt",
            "velocity [m/s]",
            [
                Line("alpha3 [m/s]", t, r.signal("alpha3")),
                Line("d(alpha2)/dt [m/s]", t, np.gradient(r.signal("alpha2"), t)),
                Line("x4 = y2' [m/s]", t, r.x[:, 3]),
            ],
        ),
        Panel(
            "z4 = x4 - alpha3 beside step 2's feedback on z3, turned around",
            "velocity [m/s]",
            [
                Line("z4 [m/s]", t, r.signal("z4")),
                Line("k3 z3 - alpha3s2 [m/s]", t, -_step2_feedback(s, r.signal("z3"))),
                Line(f"z4, {label} [m/s]", t, runs[label].result.signal("z4")),
            ],
        ),
    ]
    return Built(runs, panels, facts)


# the note's verbs, computed from the run: a tracking error within these shares of its signal "follows"
FOLLOWS_SHARE = 0.2
MIRRORS_CORRELATION = 0.9
BARELY_MOVES_SHARE = 0.2


def _backstepping_note(f: dict) -> str:
    low = f["low"]
    rate_gap_share = f["x4_minus_alpha2_rate_rms"] / f["x4_rms"]
    follows_rate = rate_gap_share < FOLLOWS_SHARE
    mirrors = f["z4_feedback_correlation"] > MIRRORS_CORRELATION
    z3_change = abs(low["z3_rms_mm"] / f["z3_rms_mm"] - 1)
    z1_change = abs(low["z1_rms_mm"] / f["z1_rms_mm"] - 1)
    z4_moves = "falls" if low["z4_rms"] < f["z4_rms"] else "rises"
    follows_alpha3 = "does not follow" if f["z4_over_x4"] > 1 else "follows"
    mirror_sentence = " So z4 mirrors a small z3 amplified by that gain." if mirrors else ""
    if max(z3_change, z1_change) < BARELY_MOVES_SHARE:
        verdict = "the size of z4 is set by that gain, not by an error the output pays for"
    elif low["z1_rms_mm"] > f["z1_rms_mm"]:
        verdict = "step 2's feedback is what keeps z3, and with it z1, small at these gains"
    else:
        verdict = "the smaller gain tracks better: the tuned k3 costs the output"
    return (
        "# Backstepping, step by step\n\n"
        "Step 1 treats the forced cart's position x3 as a control and designs alpha2 for it; step 2 "
        "treats x4 as a control for z3 = x3 - alpha2 and designs alpha3 = alpha2c_dot - k/(m1 w3) z2 "
        "- k3 z3 + alpha3s2; step 3 designs the voltage u for z4 = x4 - alpha3 (eqs. 9-26). The "
        f"recorded z3 is x3 - alpha2 (largest difference {f['z3_definition_error']:.1g} m); the recorded "
        "z4 is x4 - xi - alpha3, xi the anti-windup state (largest difference from x4 - alpha3 "
        f"{f['z4_definition_error']:.3f} m/s). After t = {f['settle_s']:g} s:\n\n"
        f"- x3 {'follows' if f['z3_pct_of_alpha2'] < 100 * FOLLOWS_SHARE else 'lags'} alpha2: RMS z3 is "
        f"{f['z3_rms_mm']:.2f} mm, {f['z3_pct_of_alpha2']:.1f} % of alpha2's RMS ({f['alpha2_rms_mm']:.1f} mm).\n"
        f"- x4 {follows_alpha3} alpha3: |alpha3| reaches {f['alpha3_max']:.3f} m/s while |x4| stays below "
        f"{below(f['x4_max'], 3)} m/s; RMS z4 is {f['z4_rms']:.3f} m/s, {f['z4_over_x4']:.1f} times x4's own RMS "
        f"({f['x4_rms']:.3f} m/s).\n"
        f"- x4 {'follows' if follows_rate else 'does not follow'} the time derivative of alpha2 "
        f"{'instead' if follows_rate else 'either'}: RMS(x4 - d(alpha2)/dt) is "
        f"{f['x4_minus_alpha2_rate_rms']:.3f} m/s, {100 * rate_gap_share:.0f} % of x4's RMS.\n"
        "- What alpha3 asks beyond d(alpha2)/dt is step 2's feedback on z3, k3 z3 plus the tanh robust term "
        f"(together {f['feedback_gain_per_s']:.0f} 1/s near zero): its RMS is {f['feedback_rms']:.3f} m/s, "
        f"and z4 {'follows it' if mirrors else 'only partly follows it'} turned around (correlation "
        f"{f['z4_feedback_correlation']:.3f}).{mirror_sentence}\n"
        f"- With k3 = {low['k3']:g} instead of {f['k3']:g} (the second run), RMS z4 {z4_moves} to "
        f"{low['z4_rms']:.3f} m/s while RMS z3 ({low['z3_rms_mm']:.2f} mm) and RMS z1 "
        f"({low['z1_rms_mm']:.4f} mm against {f['z1_rms_mm']:.4f} mm) change by "
        f"{100 * z3_change:.0f} % and {100 * z1_change:.0f} %: {verdict}.\n"
    )


DEMO = register_demo(
    Demo(
        "backstepping",
        "how well x3 follows alpha2 and x4 follows alpha3, and what sets z4",
        _backstepping_note,
        _backstepping,
    )
)
