"""`fosc-mj demo why_adapt`: ARC against DRC (the same controller, not adapting) on the paper's experiment."""

from __future__ import annotations

import numpy as np

from fosc_mj.run.single import run_scenario, theta_reference
from fosc_mj.teaching.demo import Built, Demo, register_demo
from fosc_mj.teaching.measures import (
    MM,
    above,
    below,
    errors_mm,
    move_period_s,
    paper_scenario,
    rms,
    true_line,
    windows,
)
from fosc_mj.theta import THETA_NAMES
from fosc_mj.viz.figures import Line, Panel


def _why_adapt(duration_s, progress) -> Built:
    s = paper_scenario(duration_s)
    runs = {name: run_scenario(s, name, progress=progress) for name in ("arc", "drc")}
    arc, drc = runs["arc"].result, runs["drc"].result
    t = arc.t_s
    ref = theta_reference(s)
    theta = {n: arc.signal(f"theta_hat_{n}") for n in THETA_NAMES}
    true = dict(zip(THETA_NAMES, ref["true"], strict=True))
    lower = dict(zip(THETA_NAMES, ref["lower"], strict=True))
    upper = dict(zip(THETA_NAMES, ref["upper"], strict=True))
    parts = windows(t, move_period_s(s))
    arc_w = [MM * rms(arc.tracking_error_m[m]) for m in parts]
    drc_w = [MM * rms(drc.tracking_error_m[m]) for m in parts]
    on_bound = {n: float(np.mean((theta[n] <= lower[n]) | (theta[n] >= upper[n]))) for n in THETA_NAMES}
    facts = {
        "arc_rms_mm": MM * runs["arc"].metrics.e_rms_m,
        "drc_rms_mm": MM * runs["drc"].metrics.e_rms_m,
        "period_s": move_period_s(s),
        "arc_window_rms_mm": arc_w,
        "drc_window_rms_mm": drc_w,
        "end": {n: float(theta[n][-1]) for n in THETA_NAMES},
        "max": {n: float(np.max(theta[n])) for n in THETA_NAMES},
        "true": true,
        "upper": upper,
        "at_upper": {n: float(np.mean(theta[n] >= upper[n])) for n in THETA_NAMES},
        "on_bound": on_bound,
    }
    facts["ratio"] = facts["drc_rms_mm"] / facts["arc_rms_mm"]
    # the first window whose RMS is within 10 % of the last one's: where the shrinking stops
    facts["settled_window"] = next(i for i, e in enumerate(arc_w) if abs(e / arc_w[-1] - 1) <= 0.1)
    facts["ff1_error_pct"] = 100 * abs(facts["end"]["Ff1"] - true["Ff1"]) / true["Ff1"]

    def estimates(names, unit):
        lines = [Line(f"{n} (ARC) [{unit}]", t, theta[n]) for n in names]
        return lines + [true_line(n, unit, true[n], t) for n in names]

    panels = [
        Panel("tracking error", "z1 = y1 - y_d [mm]", errors_mm(runs)),
        Panel("ARC's viscous-damping estimates (DRC keeps them at 0)", "b [N s/m]", estimates(("b1", "b2"), "N s/m")),
        Panel("ARC's Coulomb-friction estimates", "Ff [N]", estimates(("Ff1", "Ff2"), "N")),
        Panel("ARC's estimates of the constant disturbances", "Delta_n [N]", estimates(("Delta1n", "Delta2n"), "N")),
    ]
    return Built(runs, panels, facts)


def _why_adapt_note(f: dict) -> str:
    e, tr = f["end"], f["true"]
    at_upper = f["at_upper"]["b2"]
    b2_bound = (
        f" and sits on its {f['upper']['b2']:g} N s/m bound {100 * at_upper:.0f} % of the time"
        if round(100 * at_upper)
        else f", below its {f['upper']['b2']:g} N s/m bound"
    )
    return (
        "# Why adapt?\n\n"
        "Both runs use the same backstepping controller; DRC keeps theta_hat at its initial zeros, "
        "ARC adapts it.\n\n"
        f"- ARC's RMS z1 is {f['arc_rms_mm']:.3f} mm, DRC's {f['drc_rms_mm']:.3f} mm: {f['ratio']:.1f} times smaller.\n"
        f"- ARC's error shrinks from move to move, then repeats: its RMS z1 over the first {f['period_s']:g} s "
        f"(a move and its hold) is {f['arc_window_rms_mm'][0]:.3f} mm, and from t = "
        f"{f['settled_window'] * f['period_s']:g} s on within 10 % of the last {f['period_s']:g} s's "
        f"{f['arc_window_rms_mm'][-1]:.3f} mm; "
        f"DRC's stays between {above(min(f['drc_window_rms_mm']), 3)} and {below(max(f['drc_window_rms_mm']), 3)} mm "
        "in every one.\n"
        f"- Ff1 ends at {e['Ff1']:.3f} N, within {f['ff1_error_pct']:.0f} % of the true {tr['Ff1']:.3f} N.\n"
        "- The other estimates do not find the plant's values, and tracking does not need them to "
        "(Theorem 1 bounds the tracking error, not the estimation error): "
        f"b1 stays below {below(f['max']['b1'], 3)} N s/m (true {tr['b1']:g}); "
        f"b2 ends at {e['b2']:.2f} N s/m (true {tr['b2']:g}){b2_bound}; Ff2 ends at {e['Ff2']:.2f} N "
        f"(true {tr['Ff2']:.2f} N); Delta2n (true {tr['Delta2n']:g} N) sits on one of its "
        f"+-{f['upper']['Delta2n']:g} N bounds {100 * f['on_bound']['Delta2n']:.0f} % of the time.\n"
    )


DEMO = register_demo(
    Demo(
        "why_adapt",
        "ARC against DRC (the same controller, not adapting) on the paper's experiment",
        _why_adapt_note,
        _why_adapt,
    )
)
