"""Bin Yao's performance indices of a run, and the metrics JSON whose keys are a contract.

L2[e] = sqrt(mean(e^2)) (`e_rms_m`); e_M = max|e| (`e_max_m`); e_F = max|e| over the last
`e_final_window_s` seconds (`e_final_max_m`); L2[u] (`u_rms_v`); u_M (`u_max_v`); the control
variation c_u = L2[delta u] / L2[u] with delta u(j) = u(j) - u(j-1) (`c_u`). u is the applied
(saturated) voltage; `saturation_fraction` is the share of samples where the command exceeded it.
`v_est_rms_cart1_m_per_s`, `v_est_rms_cart2_m_per_s`: L2 of the velocity the controller received
minus the engine's (the state estimator's error; 0 with exact sensing).
`outcome` names how the run ended, computed from it by `outcome` below: `diverged` (the run stopped
on its divergence check), `limit_cycle` (in the final window more than half of the samples are
saturated and the saturated command changes sign at least `LIMIT_CYCLE_MIN_REVERSALS` times: the
control bangs between the limits), otherwise `tracking`.
`theta_hat_final`: the six estimates theta_hat = (b1, Ff1, Delta1n, b2, Ff2, Delta2n) at the last
sample (N s/m, N, N per cart); `theta_at_bound_fraction`: per parameter, the share of the final
window's samples where that estimate sits on a bound of Omega_theta (the projection clamps
exactly, so "on" means equal). Both are None for a controller that records no theta_hat (PID,
LQR-I); DRC records its held estimates, so it has both.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fosc_mj import outputs
from fosc_mj.machine import versions
from fosc_mj.sim.result import SimulationResult

METRIC_KEYS = (
    "e_rms_m",
    "e_max_m",
    "e_final_max_m",
    "e_final_window_s",
    "u_rms_v",
    "u_max_v",
    "c_u",
    "saturation_fraction",
    "v_est_rms_cart1_m_per_s",
    "v_est_rms_cart2_m_per_s",
    "theta_hat_in_bounds",
    "theta_hat_final",
    "theta_at_bound_fraction",
    "diverged",
    "outcome",
    "steps",
    "sim_time_s",
    "wall_time_s",
)

VECTOR_METRIC_KEYS = ("theta_hat_final", "theta_at_bound_fraction")  # lists of six numbers, or None
SCALAR_METRIC_KEYS = tuple(k for k in METRIC_KEYS if k not in VECTOR_METRIC_KEYS)  # a table's columns


def l2(signal: np.ndarray) -> float:
    """Root mean square, Yao's L2[.] over the run."""
    return float(np.sqrt(np.mean(np.square(signal)))) if signal.size else math.nan


def control_variation(u: np.ndarray) -> float:
    """c_u = L2[delta u] / L2[u]; 0 for a constant zero control."""
    if u.size < 2:
        return math.nan
    denominator = l2(u)
    return l2(np.diff(u)) / denominator if denominator > 0 else 0.0


def final_max(t_s: np.ndarray, e: np.ndarray, window_s: float) -> float:
    """max |e| over the samples with t > t_end - window_s."""
    if e.size == 0:
        return math.nan
    return float(np.max(np.abs(e[t_s > t_s[-1] - window_s])))


def theta_hat_in_bounds(result: SimulationResult, lower, upper) -> bool:
    cols = [i for i, n in enumerate(result.signal_names) if n.startswith("theta_hat_")]
    if not cols:
        return True
    theta = result.signals[:, cols]
    return bool(np.all(theta >= np.asarray(lower)) and np.all(theta <= np.asarray(upper)))


def _theta_columns(result: SimulationResult) -> list[int]:
    return [i for i, n in enumerate(result.signal_names) if n.startswith("theta_hat_")]


def theta_hat_final(result: SimulationResult) -> list[float] | None:
    """theta_hat at the last sample, in theta's order; None without theta_hat signals or samples."""
    cols = _theta_columns(result)
    if not cols or not result.samples:
        return None
    return [float(v) for v in result.signals[-1, cols]]


def theta_at_bound_fraction(result: SimulationResult, window_s: float, lower, upper) -> list[float] | None:
    """Per parameter, the share of the samples with t > t_end - window_s where theta_hat equals a
    bound; None without theta_hat signals, samples or bounds."""
    cols = _theta_columns(result)
    if not cols or not result.samples or lower is None:
        return None
    final = result.t_s > result.t_s[-1] - window_s
    theta = result.signals[final][:, cols]
    on = (theta <= np.asarray(lower, dtype=float)) | (theta >= np.asarray(upper, dtype=float))
    return [float(v) for v in np.mean(on, axis=0)]


OUTCOMES = ("tracking", "limit_cycle", "diverged")
LIMIT_CYCLE_MIN_REVERSALS = 2  # a bang-bang cycle reverses at least twice (there and back)


def outcome(result: SimulationResult, window_s: float) -> str:
    """`diverged`, `limit_cycle` or `tracking` (the rule in the module doc), over the samples with
    t > t_end - window_s (the whole run when it is shorter)."""
    if result.diverged:
        return "diverged"
    if not result.samples:
        return "tracking"
    final = result.t_s > result.t_s[-1] - window_s
    command = result.u_command_v[final]
    saturated = command[np.abs(command) > result.voltage_limit_v]
    reversals = int(np.count_nonzero(np.diff(np.sign(saturated))))
    if 2 * saturated.size > command.size and reversals >= LIMIT_CYCLE_MIN_REVERSALS:
        return "limit_cycle"
    return "tracking"


def velocity_error_rms(result: SimulationResult, cart: int) -> float:
    """L2 of the velocity of `cart` the controller received minus the engine's (0: it received x)."""
    if result.x_estimated is None:
        return 0.0 if result.samples else math.nan
    column = 1 if cart == 1 else 3
    return l2(result.x_estimated[:, column] - result.x[:, column])


def settling_time(t_s: np.ndarray, e: np.ndarray, band: float) -> float:
    """The first time after which |e| stays within `band` (nan if it never does)."""
    outside = np.flatnonzero(np.abs(e) > band)
    if outside.size == 0:
        return float(t_s[0]) if t_s.size else math.nan
    last = outside[-1]
    return float(t_s[last + 1]) if last + 1 < t_s.size else math.nan


@dataclass(frozen=True)
class Metrics:
    """Yao's indices of one run and how it ended (the module doc), each field named with its SI
    unit; the fields are the metrics JSON's keys (`to_dict`, `from_dict`), which are a contract.
    `settling_time_s` is None where no settling band was given (NaN: given, never settled);
    `error` says what a run that raised said (`failed`), else None, and is in no JSON."""

    e_rms_m: float
    e_max_m: float
    e_final_max_m: float
    e_final_window_s: float
    u_rms_v: float
    u_max_v: float
    c_u: float
    saturation_fraction: float
    v_est_rms_cart1_m_per_s: float
    v_est_rms_cart2_m_per_s: float
    theta_hat_in_bounds: bool
    theta_hat_final: list[float] | None
    theta_at_bound_fraction: list[float] | None
    diverged: bool
    outcome: str
    steps: int
    sim_time_s: float
    wall_time_s: float
    settling_time_s: float | None = None
    error: str | None = None

    def to_dict(self) -> dict[str, object]:
        """The metrics in `METRIC_KEYS` order, then `settling_time_s` where a band was given."""
        out = {key: getattr(self, key) for key in METRIC_KEYS}
        if self.settling_time_s is not None:
            out["settling_time_s"] = self.settling_time_s
        return out

    def scalars(self) -> dict[str, object]:
        """The metrics a table column holds, one value each (`SCALAR_METRIC_KEYS`, in order)."""
        return {key: getattr(self, key) for key in SCALAR_METRIC_KEYS}

    @classmethod
    def from_dict(cls, values: Mapping[str, object]) -> Metrics:
        """The metrics of a `to_dict` (or of a metrics JSON, whose nulls are NaN again)."""
        def number(key: str) -> object:
            value = values[key]
            return math.nan if value is None and key not in _NULLABLE else value

        fields = {key: number(key) for key in METRIC_KEYS}
        if "settling_time_s" in values:
            settling = values["settling_time_s"]
            fields["settling_time_s"] = math.nan if settling is None else settling
        return cls(**fields)

    @classmethod
    def failed(cls, error: str, *, final_window_s: float = math.nan) -> Metrics:
        """A run that raised `error` before it had metrics: diverged, every index NaN."""
        nan = math.nan
        return cls(nan, nan, nan, final_window_s, nan, nan, nan, nan, nan, nan, True, None, None, True, "diverged",
                   0, 0.0, nan, error=error)  # fmt: skip

    def without_wall_time(self) -> Metrics:
        """The same metrics with `wall_time_s` NaN: what measures the machine, not the run."""
        return dataclasses.replace(self, wall_time_s=math.nan)


_NULLABLE = ("theta_hat_final", "theta_at_bound_fraction")  # None, not a number, when there is none


def compute(
    result: SimulationResult,
    *,
    final_window_s: float = 5.0,
    theta_bounds: tuple | None = None,
    settling_band_m: float = 0.0,
) -> Metrics:
    """The run's metrics (`settling_time_s` only where a band is given)."""
    e, u = result.tracking_error_m, result.u_v
    in_bounds = theta_hat_in_bounds(result, *theta_bounds) if theta_bounds else True
    sim_time = float(result.t_s[-1] + result.control_period_s) if result.samples else 0.0
    saturated = np.abs(result.u_command_v) > result.voltage_limit_v
    values = {
        "e_rms_m": l2(e),
        "e_max_m": float(np.max(np.abs(e))) if e.size else math.nan,
        "e_final_max_m": final_max(result.t_s, e, final_window_s),
        "e_final_window_s": float(final_window_s),
        "u_rms_v": l2(u),
        "u_max_v": float(np.max(np.abs(u))) if u.size else math.nan,
        "c_u": control_variation(u),
        "saturation_fraction": float(np.mean(saturated)) if u.size else math.nan,
        "v_est_rms_cart1_m_per_s": velocity_error_rms(result, 1),
        "v_est_rms_cart2_m_per_s": velocity_error_rms(result, 2),
        "theta_hat_in_bounds": in_bounds,
        "theta_hat_final": theta_hat_final(result),
        "theta_at_bound_fraction": theta_at_bound_fraction(
            result, final_window_s, *(theta_bounds if theta_bounds else (None, None))
        ),
        "diverged": bool(result.diverged),
        "outcome": outcome(result, final_window_s),
        "steps": int(result.steps),
        "sim_time_s": sim_time,
        "wall_time_s": float(result.wall_time_s),
    }
    if settling_band_m > 0:
        values["settling_time_s"] = settling_time(result.t_s, e, settling_band_m)
    return Metrics(**values)


def write_json(metrics: Metrics, path: str | Path) -> Path:
    """Write the metrics JSON whole (a temporary file moved into place), or a one-line error."""
    return outputs.write_text(path, json.dumps(document(metrics), indent=2) + "\n", label="metrics")


def document(metrics: Metrics) -> dict:
    """The metrics JSON: the metrics (`Metrics.to_dict`, `jsonable`), then `versions`, the libraries
    and BLAS kernels of the process that computed them (`fosc_mj.machine.versions`)."""
    return {**jsonable(metrics.to_dict()), "versions": versions()}


def jsonable(metrics: dict) -> dict:
    # JSON has no NaN: a quantity that does not exist (e.g. no samples) is written as null.
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in metrics.items()}
