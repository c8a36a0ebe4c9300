"""Teaching demos: `fosc-mj demo NAME` runs headless and writes runs/demo_NAME.rrd (its note as
the recording's first panel), runs/demo_NAME.png and runs/demo_NAME.md (the note as Markdown).
`fosc-mj demo --list` lists them.

Every number a note states is computed from the demo's runs (`facts`, formatted into the note's
text), and every qualitative claim is asserted on the demo's own run by tests/test_demo_NAME.py."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fosc_mj import outputs
from fosc_mj.controllers.arc_derivation import KAPPA  # of the tanh robust terms
from fosc_mj.errors import unknown_name
from fosc_mj.plant.builder import build_plant
from fosc_mj.run import compare
from fosc_mj.run.single import Run, run_scenario, theta_reference
from fosc_mj.scenario import SCENARIOS, Scenario
from fosc_mj.scenario.variants import with_stiction
from fosc_mj.viz.figures import THETA_COLORS

MM = 1e3
THETA_NAMES = ("b1", "Ff1", "Delta1n", "b2", "Ff2", "Delta2n")


@dataclass(frozen=True)
class Built:
    """What a demo's builder returns: its runs, the figure's panels (viz.figures.plot_panels) and
    the numbers its note states."""

    runs: dict[str, Run]
    panels: list
    facts: dict


@dataclass(frozen=True)
class Demo:
    name: str
    summary: str
    note: str  # Markdown, formatted with the Built's facts
    build: Callable[[float | None, Callable | None], Built]


@dataclass(frozen=True)
class DemoOutput:
    recording: Path
    figure: Path
    note_file: Path
    note: str
    facts: dict
    runs: dict[str, Run]
    panels: list


def _paper(duration_s: float | None) -> Scenario:
    s = SCENARIOS["paper"]
    return s.replace(duration_s=duration_s) if duration_s else s


def rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(a)))) if len(a) else float("nan")


def below(value: float, decimals: int) -> str:
    """`value` rounded up to `decimals` places: a bound a note may state ("stays below ...")."""
    return f"{np.ceil(value * 10**decimals) / 10**decimals:.{decimals}f}"


def above(value: float, decimals: int) -> str:
    """`value` rounded down to `decimals` places (the lower end of a stated range)."""
    return f"{np.floor(value * 10**decimals) / 10**decimals:.{decimals}f}"


def windows(t_s: np.ndarray, period_s: float) -> list[np.ndarray]:
    """Masks of consecutive windows of `period_s` (one move and its hold), the last one whole."""
    n = max(1, int(np.floor((t_s[-1] + (t_s[1] - t_s[0])) / period_s + 1e-9)))
    return [(t_s >= i * period_s) & (t_s < (i + 1) * period_s) for i in range(n)]


def _move_period_s(s: Scenario) -> float:
    return s.reference.move_s + s.reference.hold_s


def _true_line(label: str, unit: str, value: float, t_s: np.ndarray) -> tuple:
    """A flat line at a true value, labelled with it (drawn beside its estimate)."""
    return (f"true {label} = {value:.3g} {unit}", t_s[[0, -1]], np.array([value, value]))


def _errors_mm(runs: dict[str, Run]) -> list:
    return [(n, r.result.t_s, MM * r.result.tracking_error_m) for n, r in runs.items()]


# --- why_adapt ------------------------------------------------------------------------------------


def _why_adapt(duration_s, progress) -> Built:
    s = _paper(duration_s)
    runs = {name: run_scenario(s, name, progress=progress) for name in ("arc", "drc")}
    arc, drc = runs["arc"].result, runs["drc"].result
    t = arc.t_s
    ref = theta_reference(s)
    theta = {n: arc.signal(f"theta_hat_{n}") for n in THETA_NAMES}
    true = dict(zip(THETA_NAMES, ref["true"], strict=True))
    lower = dict(zip(THETA_NAMES, ref["lower"], strict=True))
    upper = dict(zip(THETA_NAMES, ref["upper"], strict=True))
    parts = windows(t, _move_period_s(s))
    arc_w = [MM * rms(arc.tracking_error_m[m]) for m in parts]
    drc_w = [MM * rms(drc.tracking_error_m[m]) for m in parts]
    on_bound = {n: float(np.mean((theta[n] <= lower[n]) | (theta[n] >= upper[n]))) for n in THETA_NAMES}
    facts = {
        "arc_rms_mm": MM * runs["arc"].metrics["e_rms_m"],
        "drc_rms_mm": MM * runs["drc"].metrics["e_rms_m"],
        "period_s": _move_period_s(s),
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
        lines = [(f"{n} (ARC) [{unit}]", t, theta[n]) for n in names]
        return lines + [_true_line(n, unit, true[n], t) for n in names]

    panels = [
        ("tracking error", "z1 = y1 - y_d [mm]", _errors_mm(runs)),
        ("ARC's viscous-damping estimates (DRC keeps them at 0)", "b [N s/m]", estimates(("b1", "b2"), "N s/m")),
        ("ARC's Coulomb-friction estimates", "Ff [N]", estimates(("Ff1", "Ff2"), "N")),
        ("ARC's estimates of the constant disturbances", "Delta_n [N]", estimates(("Delta1n", "Delta2n"), "N")),
    ]
    return Built(runs, panels, facts)


def _why_adapt_note(f: dict) -> str:
    e, tr = f["end"], f["true"]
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
        f"b2 ends at {e['b2']:.2f} N s/m (true {tr['b2']:g}) and sits on its {f['upper']['b2']:g} N s/m "
        f"bound {100 * f['at_upper']['b2']:.0f} % of the time; Ff2 ends at {e['Ff2']:.2f} N "
        f"(true {tr['Ff2']:.2f} N); Delta2n (true {tr['Delta2n']:g} N) sits on one of its "
        f"+-{f['upper']['Delta2n']:g} N bounds {100 * f['on_bound']['Delta2n']:.0f} % of the time.\n"
    )


# --- estimates ------------------------------------------------------------------------------------

ESTIMATORS = {"arc": "ARC", "diarc": "DIARC"}
ESTIMATE_STYLE = {"arc": "-", "diarc": "-."}  # the true value: dashed, in the estimate's colour
ESTIMATE_GROUPS = (
    ("viscous damping", "b [N s/m]", "N s/m", ("b1", "b2")),
    ("Coulomb friction", "Ff [N]", "N", ("Ff1", "Ff2")),
    ("constant disturbances", "Delta_n [N]", "N", ("Delta1n", "Delta2n")),
)


def _bound_lines(names, unit: str, lower: dict, upper: dict, t_s: np.ndarray) -> list:
    """One grey dotted line per distinct projection bound of `names`, naming the estimates it bounds."""
    by_value: dict[float, list[str]] = {}
    for n in names:
        for v in (lower[n], upper[n]):
            by_value.setdefault(float(v), []).append(n)
    style = {"color": "0.5", "ls": ":", "marker": ""}
    return [
        (f"bound of {', '.join(dict.fromkeys(ns))} = {v:g} {unit}", t_s[[0, -1]], np.array([v, v]), style)
        for v, ns in sorted(by_value.items())
    ]


def _estimates(duration_s, progress) -> Built:
    s = _paper(duration_s)
    runs = {name: run_scenario(s, name, progress=progress) for name in ESTIMATORS}
    ref = theta_reference(s)
    true, lower, upper = (
        {n: float(v) for n, v in zip(THETA_NAMES, ref[k], strict=True)} for k in ("true", "lower", "upper")
    )
    facts = {"true": true, "lower": lower, "upper": upper, "window_s": runs["arc"].metrics["e_final_window_s"]}
    for name, run in runs.items():
        m = run.metrics
        end = dict(zip(THETA_NAMES, m["theta_hat_final"], strict=True))
        on_bound = dict(zip(THETA_NAMES, m["theta_at_bound_fraction"], strict=True))
        # a nonzero true value's miss in per cent of it, a zero one's in N
        miss_pct = {n: 100 * abs(end[n] - true[n]) / abs(true[n]) for n in THETA_NAMES if true[n] != 0}
        miss_n = {n: abs(end[n] - true[n]) for n in THETA_NAMES if true[n] == 0}
        worst_pct, worst_n = max(miss_pct, key=miss_pct.get), max(miss_n, key=miss_n.get)
        facts[name] = {
            "l2e_mm": MM * m["e_rms_m"],
            "e_final_mm": MM * m["e_final_max_m"],
            "end": end,
            "on_bound": on_bound,
            "worst_pct": (worst_pct, miss_pct[worst_pct]),
            "worst_n": (worst_n, miss_n[worst_n]),
            "bounded": sorted((n for n in THETA_NAMES if on_bound[n] > 0), key=lambda n: -on_bound[n]),
        }
    t = runs["arc"].result.t_s
    panels = [("tracking error", "z1 = y1 - y_d [mm]", _errors_mm(runs))]
    for what, ylabel, unit, names in ESTIMATE_GROUPS:
        lines = []
        for n in names:
            color = THETA_COLORS[THETA_NAMES.index(n)]
            for c, label in ESTIMATORS.items():
                r = runs[c].result
                lines.append(
                    (
                        f"{n} ({label}) [{unit}]",
                        r.t_s,
                        r.signal(f"theta_hat_{n}"),
                        {"color": color, "ls": ESTIMATE_STYLE[c]},
                    )
                )
            lines.append((*_true_line(n, unit, true[n], t), {"color": color, "ls": "--", "marker": ""}))
        lines += _bound_lines(names, unit, lower, upper, t)
        panels.append((f"estimates of the {what}", ylabel, lines, {"log_y": False}))
    return Built(runs, panels, facts)


def _bounded_text(f: dict) -> str:
    shares = [f"{n} {100 * f['on_bound'][n]:.0f} %" for n in f["bounded"]]
    return ", ".join(shares) if shares else "none of them"


def _fixed(value: float, decimals: int = 3) -> str:
    """`value` to `decimals` places, never "-0.000"."""
    return f"{round(value, decimals) + 0.0:.{decimals}f}"


def _estimates_note(f: dict) -> str:
    arc, di, tr = f["arc"], f["diarc"], f["true"]
    units = {n: unit for _w, _y, unit, names in ESTIMATE_GROUPS for n in names}
    rows = "\n".join(
        f"| {n} [{units[n]}] | {_fixed(tr[n])} | {_fixed(arc['end'][n])} | {100 * arc['on_bound'][n]:.0f} | "
        f"{_fixed(di['end'][n])} | {100 * di['on_bound'][n]:.0f} |"
        for n in THETA_NAMES
    )
    w = f["window_s"]
    return (
        "# Estimates: ARC against DIARC\n\n"
        "Both runs apply ARC's control law with the same gains on the paper's experiment. ARC adapts "
        "theta_hat from the tracking errors (30); DIARC takes it from an indirect estimator of each "
        "cart's dynamics and adds a bounded compensation d_c (docs/diarc.md). Both project theta_hat "
        "onto the same bounds.\n\n"
        f"- L2[e]: ARC {arc['l2e_mm']:.4f} mm, DIARC {di['l2e_mm']:.4f} mm; e_F (the largest |z1| over the "
        f"last {w:g} s): ARC {arc['e_final_mm']:.4f} mm, DIARC {di['e_final_mm']:.4f} mm.\n"
        f"- Of the estimates whose true value is not zero, DIARC's farthest from it at the end is "
        f"{di['worst_pct'][0]} ({di['worst_pct'][1]:.0f} % off), ARC's {arc['worst_pct'][0]} "
        f"({arc['worst_pct'][1]:.0f} % off). Of those whose true value is zero, DIARC's "
        f"{di['worst_n'][0]} ends {di['worst_n'][1]:.3f} N from it, ARC's {arc['worst_n'][0]} "
        f"{arc['worst_n'][1]:.3f} N.\n"
        f"- Share of the last {w:g} s on a projection bound: ARC {_bounded_text(arc)}; DIARC "
        f"{_bounded_text(di)}.\n\n"
        f"| theta | true | ARC at the end | ARC on a bound [%] | DIARC at the end | DIARC on a bound [%] |\n"
        f"|---|---|---|---|---|---|\n{rows}\n"
    )


# --- backstepping ---------------------------------------------------------------------------------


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
    s = _paper(duration_s)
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
        (
            f"output error, the tuned ARC (k3 = {s.arc.k3:g}) and k3 / 4",
            "z1 = y1 - y_d [mm]",
            [(n, run.result.t_s, MM * run.result.signal("z1")) for n, run in runs.items()],
        ),
        (
            "step 1: x3 follows alpha2 (z3 = x3 - alpha2)",
            "position [mm]",
            [
                ("alpha2 [mm]", t, MM * r.signal("alpha2")),
                ("x3 = y2 [mm]", t, MM * r.x[:, 2]),
                ("z3 [mm]", t, MM * r.signal("z3")),
            ],
        ),
        (
            "step 2: x4 follows d(alpha2)/dt, not alpha3",
            "velocity [m/s]",
            [
                ("alpha3 [m/s]", t, r.signal("alpha3")),
                ("d(alpha2)/dt [m/s]", t, np.gradient(r.signal("alpha2"), t)),
                ("x4 = y2' [m/s]", t, r.x[:, 3]),
            ],
        ),
        (
            "z4 = x4 - alpha3 is step 2's feedback on z3, turned around",
            "velocity [m/s]",
            [
                ("z4 [m/s]", t, r.signal("z4")),
                ("k3 z3 - alpha3s2 [m/s]", t, -_step2_feedback(s, r.signal("z3"))),
                (f"z4, {label} [m/s]", t, runs[label].result.signal("z4")),
            ],
        ),
    ]
    return Built(runs, panels, facts)


def _backstepping_note(f: dict) -> str:
    low = f["low"]
    return (
        "# Backstepping, step by step\n\n"
        "Step 1 treats the forced cart's position x3 as a control and designs alpha2 for it; step 2 "
        "treats x4 as a control for z3 = x3 - alpha2 and designs alpha3 = alpha2c_dot - k/(m1 w3) z2 "
        "- k3 z3 + alpha3s2; step 3 designs the voltage u for z4 = x4 - alpha3 (eqs. 9-26). The "
        f"recorded z3 is x3 - alpha2 (largest difference {f['z3_definition_error']:.1g} m); the recorded "
        "z4 is x4 - xi - alpha3, xi the anti-windup state (largest difference from x4 - alpha3 "
        f"{f['z4_definition_error']:.3f} m/s). After t = {f['settle_s']:g} s:\n\n"
        f"- x3 follows alpha2: RMS z3 is {f['z3_rms_mm']:.2f} mm, {f['z3_pct_of_alpha2']:.1f} % of "
        f"alpha2's RMS ({f['alpha2_rms_mm']:.1f} mm).\n"
        f"- x4 does not follow alpha3: |alpha3| reaches {f['alpha3_max']:.3f} m/s while |x4| stays below "
        f"{below(f['x4_max'], 3)} m/s; RMS z4 is {f['z4_rms']:.3f} m/s, {f['z4_over_x4']:.1f} times x4's own RMS "
        f"({f['x4_rms']:.3f} m/s).\n"
        f"- x4 follows the time derivative of alpha2 instead: RMS(x4 - d(alpha2)/dt) is "
        f"{f['x4_minus_alpha2_rate_rms']:.3f} m/s.\n"
        "- What alpha3 asks beyond that is step 2's feedback on z3, k3 z3 plus the tanh robust term "
        f"(together {f['feedback_gain_per_s']:.0f} 1/s near zero): its RMS is {f['feedback_rms']:.3f} m/s, "
        f"and z4 follows it turned around (correlation {f['z4_feedback_correlation']:.3f}). So z4 mirrors "
        "a small z3 amplified by that gain.\n"
        f"- With k3 = {low['k3']:g} instead of {f['k3']:g} (the second run), RMS z4 falls to "
        f"{low['z4_rms']:.3f} m/s while RMS z3 ({low['z3_rms_mm']:.2f} mm) and RMS z1 "
        f"({low['z1_rms_mm']:.4f} mm against {f['z1_rms_mm']:.4f} mm) change by "
        f"{100 * abs(low['z3_rms_mm'] / f['z3_rms_mm'] - 1):.0f} % and "
        f"{100 * abs(low['z1_rms_mm'] / f['z1_rms_mm'] - 1):.0f} %: the size of z4 is set by that gain, "
        "not by an error the output pays for.\n"
    )


# --- friction -------------------------------------------------------------------------------------


def _friction(duration_s, progress) -> Built:
    s = _paper(duration_s)
    runs = {
        "soft": run_scenario(s, "arc", progress=progress),
        "hard": run_scenario(with_stiction(s, "hard"), "arc", progress=progress),
    }
    width = s.arc.friction_sign_width_m_per_s
    v = np.linspace(-5 * width, 5 * width, 401)
    parts = windows(runs["soft"].result.t_s, _move_period_s(s))
    peaks = {n: [MM * float(np.max(np.abs(r.result.tracking_error_m[m]))) for m in parts] for n, r in runs.items()}
    facts = {
        "width_mm_per_s": MM * width,
        **{f"{n}_{k}": r.metrics[k] for n, r in runs.items() for k in ("e_rms_m", "e_max_m", "e_final_max_m")},
        **{f"{n}_saturated": r.metrics["saturation_fraction"] for n, r in runs.items()},
        **{f"{n}_outcome": r.metrics["outcome"] for n, r in runs.items()},
        "windows": len(parts),
        "hard_peak_higher": sum(h > s_ for h, s_ in zip(peaks["hard"], peaks["soft"], strict=True)),
        "hold_drift_mm": {n: MM * _hold_drift_m(r.result, s) for n, r in runs.items()},
    }
    facts["rms_increase_pct"] = 100 * (facts["hard_e_rms_m"] / facts["soft_e_rms_m"] - 1)
    panels = [
        (
            f"the controller's smooth sign S_f(v) = tanh(v / {MM * width:g} mm/s) against sign(v)",
            "friction / Ff [1]",
            [("S_f [1]", v * MM, np.tanh(v / width)), ("sign [1]", v * MM, np.sign(v))],
            "velocity [mm/s]",
        ),
        (
            "ARC's tracking error on MuJoCo's soft frictionloss and on hard stiction",
            "z1 = y1 - y_d [mm]",
            _errors_mm(runs),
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


# --- unmatched ------------------------------------------------------------------------------------


def _unmatched(duration_s, progress) -> Built:
    s = _paper(duration_s).replace(plant=SCENARIOS["paper"].plant.with_overrides(disturbance_cart1_n=0.5))
    runs = {name: run_scenario(s, name, progress=progress) for name in ("arc", "drc", "lqr")}
    arc = runs["arc"].result
    t = arc.t_s
    true = theta_reference(s)["true"][THETA_NAMES.index("Delta1n")]
    estimate = arc.signal("theta_hat_Delta1n")
    after_s = min(_move_period_s(s), s.duration_s / 2)  # after the first move and hold
    after, late = t >= after_s, t >= s.duration_s / 2
    facts = {
        "true_n": true,
        "after_s": after_s,
        "low_n": float(np.min(estimate[after])),
        "high_n": float(np.max(estimate[after])),
        "late_mean_n": float(np.mean(estimate[late])),
        "late_from_s": s.duration_s / 2,
        **{f"{n}_rms_mm": MM * r.metrics["e_rms_m"] for n, r in runs.items()},
        **{f"{n}_e_final_mm": MM * r.metrics["e_final_max_m"] for n, r in runs.items()},
    }
    panels = [
        (
            f"tracking error with a {true:g} N constant force on cart 1 (not in the input channel)",
            "z1 = y1 - y_d [mm]",
            _errors_mm(runs),
        ),
        (
            "ARC's estimate of Delta_1n beside its true value",
            "Delta_1n [N]",
            [("Delta1n (ARC) [N]", t, estimate), _true_line("Delta1n", "N", true, t)],
        ),
    ]
    return Built(runs, panels, facts)


def _unmatched_note(f: dict) -> str:
    return (
        "# Unmatched uncertainty\n\n"
        f"A constant {f['true_n']:g} N pushes the free cart; the motor acts on the other one, through the "
        "spring. ARC estimates it as Delta_1n (theta_hat_3) and compensates it in step 1; DRC keeps its "
        "estimate at zero and LQR has only its integrator.\n\n"
        f"- ARC's Delta_1n does not settle on {f['true_n']:g} N: after t = {f['after_s']:g} s it moves with "
        f"each move between {above(f['low_n'], 2)} and {below(f['high_n'], 2)} N; its mean from t = "
        f"{f['late_from_s']:g} s is {f['late_mean_n']:.3f} N.\n"
        f"- RMS z1: ARC {f['arc_rms_mm']:.3f} mm, LQR {f['lqr_rms_mm']:.3f} mm, DRC {f['drc_rms_mm']:.3f} mm; "
        f"e_F: ARC {f['arc_e_final_mm']:.3f} mm, LQR {f['lqr_e_final_mm']:.3f} mm, "
        f"DRC {f['drc_e_final_mm']:.3f} mm.\n"
    )


# --- robustness -----------------------------------------------------------------------------------

ROBUSTNESS_FACTORS = (1.0, 1.5, 2.0, 2.5, 3.0)


def _robustness(duration_s, progress) -> Built:
    s = with_stiction(_paper(duration_s), "hard")
    runs = {}
    for f in ROBUSTNESS_FACTORS:
        p = s.plant.with_overrides(
            coulomb_cart1_n=s.plant.coulomb_cart1_n * f, coulomb_cart2_n=s.plant.coulomb_cart2_n * f
        )
        runs[f"friction_x{f:g}"] = run_scenario(s.replace(plant=p), "arc", progress=progress)
    e_f = [MM * r.metrics["e_final_max_m"] for r in runs.values()]
    doubled = [f for f, e in zip(ROBUSTNESS_FACTORS, e_f, strict=True) if e >= 2 * e_f[0]]
    facts = {
        "factors": list(ROBUSTNESS_FACTORS),
        "e_final_mm": e_f,
        "final_window_s": s.final_window_s,
        "first_doubled": doubled[0] if doubled else None,
        "outcomes": [r.metrics["outcome"] for r in runs.values()],
        "saturated": [r.metrics["saturation_fraction"] for r in runs.values()],
    }
    panels = [
        (
            "ARC's tracking error as the Coulomb friction grows (hard stiction)",
            "z1 = y1 - y_d [mm]",
            _errors_mm(runs),
        ),
        (
            "final error e_F against the friction factor",
            "e_F [mm]",
            [
                ("e_F [mm]", np.array(ROBUSTNESS_FACTORS), np.array(e_f)),
                ("2 x e_F at factor 1 [mm]", np.array(ROBUSTNESS_FACTORS), np.full(len(e_f), 2 * e_f[0])),
            ],
            "Coulomb friction factor [1]",
        ),
    ]
    return Built(runs, panels, facts)


def _robustness_note(f: dict) -> str:
    rows = "\n".join(
        f"| {x:g} | {e:.4f} | {e / f['e_final_mm'][0]:.1f} | {100 * sat:.1f} | {o} |"
        for x, e, sat, o in zip(f["factors"], f["e_final_mm"], f["saturated"], f["outcomes"], strict=True)
    )
    doubled = (
        f"e_F grows with the factor and first reaches twice its nominal value at {f['first_doubled']:g}x."
        if f["first_doubled"] is not None
        else "e_F does not reach twice its nominal value."
    )
    return (
        "# Robustness\n\n"
        f"The Coulomb friction of both carts is multiplied by {', '.join(f'{x:g}' for x in f['factors'])} "
        "(hard stiction) while ARC's bounds and gains stay the same. "
        f"{doubled} e_F is the largest |z1| over the last {f['final_window_s']:g} s.\n\n"
        "| factor | e_F [mm] | e_F / e_F(1) | saturated [%] | outcome |\n|---|---|---|---|---|\n"
        f"{rows}\n"
    )


# --- sensing --------------------------------------------------------------------------------------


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
                "e_rms_mm": MM * r.metrics["e_rms_m"],
                "e_final_mm": MM * r.metrics["e_final_max_m"],
                "u_rms_v": r.metrics["u_rms_v"],
                "saturated": r.metrics["saturation_fraction"],
                "outcome": r.metrics["outcome"],
                "v1_mm_s": MM * r.metrics["v_est_rms_cart1_m_per_s"],
                "v2_mm_s": MM * r.metrics["v_est_rms_cart2_m_per_s"],
                "u_step_rms_v": rms(np.diff(r.result.u_v)),  # sample-to-sample change: chatter
            }
            for label, r in runs.items()
        },
    }
    facts["kalman_rms_pct"] = 100 * abs(facts["encoder_kalman"]["e_rms_mm"] / facts["exact"]["e_rms_mm"] - 1)
    estimated = {k: r for k, r in runs.items() if r.result.x_estimated is not None}

    def velocity_error(column):
        return [
            (label, r.result.t_s, MM * (r.result.x_estimated[:, column] - r.result.x[:, column]))
            for label, r in estimated.items()
        ]

    panels = [
        ("tracking error", "z1 = y1 - y_d [mm]", _errors_mm(runs)),
        ("velocity estimate error, cart 1 (the free cart)", "y1' estimate - y1' [mm/s]", velocity_error(1)),
        ("velocity estimate error, cart 2 (the motor's cart)", "y2' estimate - y2' [mm/s]", velocity_error(3)),
        ("control voltage", "u [V]", [(label, r.result.t_s, r.result.u_v) for label, r in runs.items()]),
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


DEMOS = {
    d.name: d
    for d in (
        Demo(
            "why_adapt",
            "ARC against DRC (the same controller, not adapting) on the paper's experiment",
            _why_adapt_note,
            _why_adapt,
        ),
        Demo(
            "estimates",
            "ARC's and DIARC's estimates of the plant's parameters beside their true values and bounds",
            _estimates_note,
            _estimates,
        ),
        Demo(
            "backstepping",
            "how well x3 follows alpha2 and x4 follows alpha3, and why z4 is large",
            _backstepping_note,
            _backstepping,
        ),
        Demo(
            "friction",
            "the smooth sign S_f against the engine's dry friction; soft against hard stiction",
            _friction_note,
            _friction,
        ),
        Demo(
            "unmatched",
            "a disturbance on cart 1, which the motor does not act on directly",
            _unmatched_note,
            _unmatched,
        ),
        Demo(
            "robustness",
            "Coulomb friction turned up (hard stiction) until ARC's final error doubles and more",
            _robustness_note,
            _robustness,
        ),
        Demo(
            "sensing",
            "the testbed with exact sensing, encoders + backward difference, encoders + Kalman filter",
            _sensing_note,
            _sensing,
        ),
    )
}


def run_demo(name: str, *, out_dir: str | Path = "runs", duration_s: float | None = None, progress=None) -> DemoOutput:
    if name not in DEMOS:
        raise unknown_name("demo", name, DEMOS)
    demo = DEMOS[name]
    built = demo.build(duration_s, progress)
    note = demo.note(built.facts)
    out = Path(out_dir)
    rrd = compare.save_recording(built.runs, out / f"demo_{name}.rrd", explanation=note)
    from fosc_mj.viz import figures

    png = figures.plot_panels(out / f"demo_{name}.png", built.panels, title=f"demo: {name}")
    md = outputs.write_text(out / f"demo_{name}.md", note, label="note")
    return DemoOutput(rrd, png, md, note, built.facts, built.runs, built.panels)


def summary_lines(output: DemoOutput) -> list[str]:
    """Each run's L2[e] (RMS of z1) and e_F, then the demo's note (what `fosc-mj demo` prints)."""
    lines = []
    for label, run in output.runs.items():
        m = run.metrics
        e_f = m["e_final_max_m"] * MM
        lines.append(
            f"{label:20s} L2[e] {m['e_rms_m'] * MM:.4f} mm, e_F {e_f:.4f} mm" + (" (diverged)" if m["diverged"] else "")
        )
    return [*lines, "", *output.note.rstrip("\n").splitlines()]


DOCS_PAGE_HEADER = """# Teaching demos

`fosc-mj demo NAME` runs one demo headless and writes `runs/demo_NAME.rrd` (the note below as its
first panel), `runs/demo_NAME.png` and `runs/demo_NAME.md` (the note); it prints the note too. The
[tutorial notebook](tutorial.ipynb) runs the same demos with their notes inline.

Each section is a demo's note for its default duration, every number in it computed from the
demo's runs; `tests/test_demo_NAME.py` asserts each claim on that run and that this page quotes
the note as the run computes it. Regenerate the page with
`.venv/bin/python -m fosc_mj.teaching.demos > docs/demos.md`.
"""


def docs_section(name: str, note: str) -> str:
    """A demo's section of docs/demos.md: its name, summary and command, then its note one heading level down."""
    body = "\n".join("##" + line if line.startswith("# ") else line for line in note.rstrip("\n").splitlines())
    return f"## {name}: {DEMOS[name].summary}\n\n`fosc-mj demo {name}`\n\n{body}\n"


def docs_page(out_dir: str | Path) -> str:
    """docs/demos.md: every demo run at its default duration (its files written into `out_dir`)."""
    sections = [docs_section(name, run_demo(name, out_dir=out_dir).note) for name in DEMOS]
    return DOCS_PAGE_HEADER + "\n" + "\n".join(sections)


class PassiveViewer:
    """MuJoCo's passive viewer replaying each run as it is computed (a display is needed).

    It shows its own copy of the scenario's model (built as `fosc-mj run` builds it, every model
    effect included; default: the paper's experiment, the demos' base), posed from the buffers
    every 0.1 s of simulated time and paced to real time; it never touches the simulated MjData."""

    def __init__(self, scenario: Scenario | None = None):
        import os

        from fosc_mj.errors import ConfigError

        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise ConfigError("--viewer needs a display (DISPLAY is not set); run the demo without it for headless use")
        import mujoco
        import mujoco.viewer

        self._mujoco = mujoco
        plant = build_plant(scenario or SCENARIOS["paper"])
        self.model, self.data = plant.model, plant.data
        self._q1, _, self._q2, _ = plant.state_index
        self.viewer = mujoco.viewer.launch_passive(self.model, self.data)
        self._wall0 = None

    def __call__(self, result, rows: int) -> None:
        import time

        if self._wall0 is None or rows <= 100:
            self._wall0 = time.perf_counter() - rows * result.control_period_s
        self.data.qpos[self._q1] = result.x[rows - 1, 0]
        self.data.qpos[self._q2] = result.x[rows - 1, 2]
        self._mujoco.mj_kinematics(self.model, self.data)
        self.viewer.sync()
        lag = rows * result.control_period_s - (time.perf_counter() - self._wall0)
        if lag > 0:
            time.sleep(lag)


if __name__ == "__main__":  # python -m fosc_mj.teaching.demos > docs/demos.md
    import tempfile

    with tempfile.TemporaryDirectory() as folder:
        print(docs_page(folder), end="")
