"""What the demos compute from their runs and draw beside them: windows of one move, RMS values,
bounds a note may state, and lines of the figures' panels."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from fosc_mj.run.single import Run
from fosc_mj.scenario import SCENARIOS, Scenario
from fosc_mj.viz.figures import Line

MM = 1e3  # mm per m: the demos state and draw lengths in mm


def paper_scenario(duration_s: float | None) -> Scenario:
    """The paper's experiment, the demos' base, for `duration_s` (None: its own 20 s)."""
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


def move_period_s(s: Scenario) -> float:
    """One move and its hold, in seconds."""
    return s.reference.move_s + s.reference.hold_s


def true_line(label: str, unit: str, value: float, t_s: np.ndarray, style: Mapping | None = None) -> Line:
    """A flat line at a true value, labelled with it (drawn beside its estimate)."""
    return Line(f"true {label} = {value:.3g} {unit}", t_s[[0, -1]], np.array([value, value]), style or {})


def errors_mm(runs: dict[str, Run]) -> list[Line]:
    """Each run's tracking error z1 in mm against time, one line per run."""
    return [Line(n, r.result.t_s, MM * r.result.tracking_error_m) for n, r in runs.items()]


