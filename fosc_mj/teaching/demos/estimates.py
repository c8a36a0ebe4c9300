"""`fosc-mj demo estimates`: ARC's and DIARC's estimates of the plant's parameters beside their true
values and bounds."""

from __future__ import annotations

import numpy as np

from fosc_mj.run.single import run_scenario, theta_reference
from fosc_mj.teaching.demo import Built, Demo, register_demo
from fosc_mj.teaching.measures import (
    MM,
    errors_mm,
    paper_scenario,
    true_line,
)
from fosc_mj.theta import THETA_NAMES
from fosc_mj.viz.figures import THETA_COLORS, Line, Panel

ESTIMATORS = {"arc": "ARC", "diarc": "DIARC"}
ESTIMATE_STYLE = {"arc": "-", "diarc": "-."}  # the true value: dashed, in the estimate's colour
ESTIMATE_GROUPS = (
    ("viscous damping", "b [N s/m]", "N s/m", ("b1", "b2")),
    ("Coulomb friction", "Ff [N]", "N", ("Ff1", "Ff2")),
    ("constant disturbances", "Delta_n [N]", "N", ("Delta1n", "Delta2n")),
)


def _bound_lines(names, unit: str, lower: dict, upper: dict, t_s: np.ndarray) -> list[Line]:
    """One grey dotted line per distinct projection bound of `names`, naming the estimates it bounds."""
    by_value: dict[float, list[str]] = {}
    for n in names:
        for v in (lower[n], upper[n]):
            by_value.setdefault(float(v), []).append(n)
    style = {"color": "0.5", "ls": ":", "marker": ""}
    return [
        Line(f"bound of {', '.join(dict.fromkeys(ns))} = {v:g} {unit}", t_s[[0, -1]], np.array([v, v]), style)
        for v, ns in sorted(by_value.items())
    ]


def _estimates(duration_s, progress) -> Built:
    s = paper_scenario(duration_s)
    runs = {name: run_scenario(s, name, progress=progress) for name in ESTIMATORS}
    ref = theta_reference(s)
    true, lower, upper = (
        {n: float(v) for n, v in zip(THETA_NAMES, ref[k], strict=True)} for k in ("true", "lower", "upper")
    )
    facts = {"true": true, "lower": lower, "upper": upper, "window_s": runs["arc"].metrics.e_final_window_s}
    for name, run in runs.items():
        m = run.metrics
        end = dict(zip(THETA_NAMES, m.theta_hat_final, strict=True))
        on_bound = dict(zip(THETA_NAMES, m.theta_at_bound_fraction, strict=True))
        # a nonzero true value's miss in per cent of it, a zero one's in N
        miss_pct = {n: 100 * abs(end[n] - true[n]) / abs(true[n]) for n in THETA_NAMES if true[n] != 0}
        miss_n = {n: abs(end[n] - true[n]) for n in THETA_NAMES if true[n] == 0}
        worst_pct, worst_n = max(miss_pct, key=miss_pct.get), max(miss_n, key=miss_n.get)
        facts[name] = {
            "l2e_mm": MM * m.e_rms_m,
            "e_final_mm": MM * m.e_final_max_m,
            "end": end,
            "on_bound": on_bound,
            "worst_pct": (worst_pct, miss_pct[worst_pct]),
            "worst_n": (worst_n, miss_n[worst_n]),
            "bounded": sorted((n for n in THETA_NAMES if on_bound[n] > 0), key=lambda n: -on_bound[n]),
        }
    t = runs["arc"].result.t_s
    panels = [Panel("tracking error", "z1 = y1 - y_d [mm]", errors_mm(runs))]
    for what, ylabel, unit, names in ESTIMATE_GROUPS:
        lines = []
        for n in names:
            color = THETA_COLORS[THETA_NAMES.index(n)]
            for c, label in ESTIMATORS.items():
                r = runs[c].result
                lines.append(
                    Line(
                        f"{n} ({label}) [{unit}]",
                        r.t_s,
                        r.signal(f"theta_hat_{n}"),
                        {"color": color, "ls": ESTIMATE_STYLE[c]},
                    )
                )
            lines.append(true_line(n, unit, true[n], t, {"color": color, "ls": "--", "marker": ""}))
        lines += _bound_lines(names, unit, lower, upper, t)
        panels.append(Panel(f"estimates of the {what}", ylabel, lines, log_y=False))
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


DEMO = register_demo(
    Demo(
        "estimates",
        "ARC's and DIARC's estimates of the plant's parameters beside their true values and bounds",
        _estimates_note,
        _estimates,
    )
)
