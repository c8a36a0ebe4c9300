"""How a report's cells write numbers and outcomes (one place, so every table reads alike)."""

from __future__ import annotations

import math

from fosc_mj.sim.metrics import Metrics

OUTCOME_LABELS = {"tracking": "", "limit_cycle": "limit cycle", "diverged": "diverged"}
NOTED_SATURATION = 0.10  # a tracking run saturated this often says so in its cell


def num(value: float) -> str:
    """Three significant digits, at most three decimals, no exponent: 0.090, 0.107, 1.01, 48.7, 1040."""
    if value is None or not math.isfinite(value):
        return "n/a"
    if value == 0:
        return "0"
    decimals = min(3, max(0, 2 - math.floor(math.log10(abs(value)))))
    return f"{value:.{decimals}f}"


def mm(value_m: float) -> str:
    return num(value_m * 1e3)


def pct(fraction: float) -> str:
    return f"{100 * fraction:.1f}"


def diverged(m: Metrics) -> bool:
    return m.outcome == "diverged"


def stopped(m: Metrics) -> str:
    """Where a diverged run stopped: `diverged at 14.5 s` (or what it raised)."""
    if m.error is not None:
        return "failed: " + m.error
    return f"diverged at {m.sim_time_s:.3g} s"


def note(m: Metrics) -> str:
    """` (limit cycle)`, or ` (81 % saturated)` for a tracking run saturated often, else ''."""
    label = OUTCOME_LABELS[m.outcome]
    if label:
        return f" ({label})"
    if m.saturation_fraction >= NOTED_SATURATION:
        return f" ({100 * m.saturation_fraction:.0f} % saturated)"
    return ""


def rms_ef(m: Metrics) -> str:
    """`RMS / e_F` in mm with the outcome's note; a diverged run says where it stopped."""
    if diverged(m):
        return stopped(m)
    return f"{mm(m.e_rms_m)} / {mm(m.e_final_max_m)}{note(m)}"


def ef(m: Metrics) -> str:
    """`e_F mm` with the outcome's note."""
    if diverged(m):
        return stopped(m)
    return f"{mm(m.e_final_max_m)} mm{note(m)}"


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)
