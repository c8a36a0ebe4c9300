"""Reference trajectories smooth to 4th order (Remark 1): each gives y_d and 4 derivatives (SI)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fosc_mj.errors import is_finite_number as _finite
from fosc_mj.errors import require

from .base import Reference

# The most components a MultiSine may have: each is a sinusoid evaluated at every sample, so a
# list of thousands (from a scenario file or a --set) would hold a run for minutes.
MULTISINE_MAX_COMPONENTS = 64

# The ranges a reference's numbers must lie in: wide enough for any experiment on this plant,
# narrow enough that y_d and its four derivatives stay finite (a derivative of order i of a move
# or ramp of duration T scales as 1/T^i, of a sinusoid of frequency f as f^i).
MAX_POSITION_M = 10.0  # ten times the rail; a larger y_d is no experiment
MAX_TIME_S = 1e6  # 11.6 days
MIN_SHAPE_S = 1e-3  # the shortest move or ramp: one control period at 1 kHz
MAX_FREQUENCY_HZ = 1e3  # twice the Nyquist frequency of the 1 kHz loop
MAX_CUTOFF_RAD_PER_S = 1e4
MAX_PHASE_RAD = 1e6


def _in(value: object, lower: float, upper: float) -> bool:
    return _finite(value) and lower <= value <= upper


def _require_position(name: str, value: object) -> None:
    require(
        _in(value, -MAX_POSITION_M, MAX_POSITION_M),
        f"reference.{name}",
        value,
        f"a number in [-{MAX_POSITION_M:g}, {MAX_POSITION_M:g}] m",
    )


def _require_ramp(value: object) -> None:
    require(
        value == 0 or _in(value, MIN_SHAPE_S, MAX_TIME_S),
        "reference.ramp_s",
        value,
        f"0 (no ramp) or a number in [{MIN_SHAPE_S:g}, {MAX_TIME_S:g}] s",
    )


# 9th-order rest-to-rest polynomial: s(0) = 0, s(1) = 1, derivatives 1..4 zero at both ends.
_P9 = (0, 0, 0, 0, 0, 126, -420, 540, -315, 70)


def _poly_derivs(coeffs: tuple[int, ...], s):
    """Value and derivatives 1..4 of sum c_i s^i at s (a float or an array), by Horner's rule:
    only + and *, so a float and an array element give the same bits."""
    out = []
    c = list(map(float, coeffs))
    for _ in range(5):
        value = c[-1]
        for ci in reversed(c[:-1]):
            value = value * s + ci
        out.append(value)
        c = [i * ci for i, ci in enumerate(c)][1:]
    return tuple(out)


def reference_table(reference, times_s: np.ndarray) -> np.ndarray:
    """(n, 5): y_d and its derivatives 1..4 at each time, vectorised where the reference can."""
    times_s = np.asarray(times_s, dtype=float)
    table = getattr(reference, "table", None)
    if table is not None:
        return table(times_s)
    return np.array([reference(t) for t in times_s], dtype=float).reshape(-1, 5)


@dataclass(frozen=True)
class Sinusoid:
    """y_d = offset + amplitude sin(2 pi f t + phase), faded in over `ramp_s` (0: no ramp) by a
    9th-order rest-to-rest ramp, so that with a ramp it starts at rest and V4(0) = 0 (Remark 2)."""

    amplitude_m: float = 0.02
    frequency_hz: float = 0.5
    phase_rad: float = 0.0
    offset_m: float = 0.0
    ramp_s: float = 0.0

    def __post_init__(self) -> None:
        _require_position("amplitude_m", self.amplitude_m)
        require(
            _in(self.frequency_hz, 0, MAX_FREQUENCY_HZ) and self.frequency_hz > 0,
            "reference.frequency_hz",
            self.frequency_hz,
            f"a number in (0, {MAX_FREQUENCY_HZ:g}] Hz",
        )
        phase = self.phase_rad
        require(
            _in(phase, -MAX_PHASE_RAD, MAX_PHASE_RAD),
            "reference.phase_rad",
            phase,
            f"a number within +-{MAX_PHASE_RAD:g} rad",
        )
        _require_position("offset_m", self.offset_m)
        _require_ramp(self.ramp_s)

    def __call__(self, t: float) -> Reference:
        w = 2 * math.pi * self.frequency_hz
        a, ph = self.amplitude_m, w * t + self.phase_rad
        s, c = math.sin(ph), math.cos(ph)
        r = (self.offset_m + a * s, a * w * c, -a * w**2 * s, -a * w**3 * c, a * w**4 * s)
        return _ramped(r, t, self.ramp_s)

    def table(self, t: np.ndarray) -> np.ndarray:
        """`reference_table`: the same expressions on an array of times."""
        w = 2 * math.pi * self.frequency_hz
        a, ph = self.amplitude_m, w * t + self.phase_rad
        s, c = np.sin(ph), np.cos(ph)
        r = np.stack([self.offset_m + a * s, a * w * c, -a * w**2 * s, -a * w**3 * c, a * w**4 * s], axis=1)
        return _ramped_table(r, t, self.ramp_s)


@dataclass(frozen=True)
class MultiSine:
    """A sum of sinusoids (amplitudes in m, frequencies in Hz, phases in rad), faded in over ramp_s."""

    amplitudes_m: tuple[float, ...] = (0.015, 0.006, 0.002)
    frequencies_hz: tuple[float, ...] = (0.25, 0.7, 1.6)
    phases_rad: tuple[float, ...] = (0.0, 0.5, 1.0)
    ramp_s: float = 0.0

    def __post_init__(self) -> None:
        n = len(self.amplitudes_m)
        require(
            0 < n <= MULTISINE_MAX_COMPONENTS and len(self.frequencies_hz) == n and len(self.phases_rad) == n,
            "reference.amplitudes_m/frequencies_hz/phases_rad",
            (len(self.amplitudes_m), len(self.frequencies_hz), len(self.phases_rad)),
            f"three lists of the same non-zero length, at most {MULTISINE_MAX_COMPONENTS}",
        )
        _ = self.parts  # validates each component
        _require_ramp(self.ramp_s)

    @property
    def parts(self) -> tuple[Sinusoid, ...]:
        return tuple(
            Sinusoid(a, f, p) for a, f, p in zip(self.amplitudes_m, self.frequencies_hz, self.phases_rad, strict=True)
        )

    def __call__(self, t: float) -> Reference:
        total = [0.0] * 5
        for part in self.parts:
            for i, v in enumerate(part(t)):
                total[i] += v
        return _ramped(tuple(total), t, self.ramp_s)  # type: ignore[arg-type]

    def table(self, t: np.ndarray) -> np.ndarray:
        total = np.zeros((t.shape[0], 5))
        for part in self.parts:
            total += part.table(t)
        return _ramped_table(total, t, self.ramp_s)


@dataclass(frozen=True)
class PointToPoint:
    """Periodic move 0 -> distance -> 0 with holds: each move a 9th-order rest-to-rest polynomial,
    so y_d is smooth to 4th order (its 5th derivative jumps where a move starts)."""

    distance_m: float = 0.04
    move_s: float = 1.0
    hold_s: float = 1.0
    polynomial_order: int = 9

    def __post_init__(self) -> None:
        _require_position("distance_m", self.distance_m)
        move, hold = self.move_s, self.hold_s
        require(
            _in(move, MIN_SHAPE_S, MAX_TIME_S),
            "reference.move_s",
            move,
            f"a number in [{MIN_SHAPE_S:g}, {MAX_TIME_S:g}] s",
        )
        require(_in(hold, 0, MAX_TIME_S) and hold > 0, "reference.hold_s", hold, f"a number in (0, {MAX_TIME_S:g}] s")
        require(
            self.polynomial_order == 9,
            "reference.polynomial_order",
            self.polynomial_order,
            "9 (lower orders are not smooth to 4th order, Remark 1)",
        )

    @property
    def period_s(self) -> float:
        return 2 * (self.move_s + self.hold_s)

    def __call__(self, t: float) -> Reference:
        T, H, D = self.move_s, self.hold_s, self.distance_m
        tau = t % self.period_s if t > 0 else 0.0
        if tau < T:
            sign, base, s = 1.0, 0.0, tau / T
        elif tau < T + H:
            return (D, 0.0, 0.0, 0.0, 0.0)
        elif tau < 2 * T + H:
            sign, base, s = -1.0, D, (tau - T - H) / T
        else:
            return (0.0, 0.0, 0.0, 0.0, 0.0)
        p = _poly_derivs(_P9, s)
        return tuple(base * 1.0 + sign * D * p[0] if i == 0 else sign * D * p[i] / T**i for i in range(5))  # type: ignore[return-value]

    def table(self, t: np.ndarray) -> np.ndarray:
        T, H, D = self.move_s, self.hold_s, self.distance_m
        tau = np.where(t > 0, np.mod(t, self.period_s), 0.0)
        out = np.zeros((t.shape[0], 5))
        out[(tau >= T) & (tau < T + H), 0] = D
        for sign, base, start, mask in (
            (1.0, 0.0, 0.0, tau < T),
            (-1.0, D, T + H, (tau >= T + H) & (tau < 2 * T + H)),
        ):
            p = _poly_derivs(_P9, (tau[mask] - start) / T)
            out[mask, 0] = base * 1.0 + sign * D * p[0]
            for i in range(1, 5):
                out[mask, i] = sign * D * p[i] / T**i
        return out


@dataclass(frozen=True)
class FilteredStep:
    """A step of `amplitude_m` at `step_time_s` through the low-pass 1/(s/w + 1)^order (Remark 2).

    The filter starts at rest at 0, which is also where the plant starts: then V4(0) = 0. With
    order >= 5 the output is smooth to 4th order (order n gives n-1 continuous derivatives).
    """

    amplitude_m: float = 0.02
    step_time_s: float = 0.5
    cutoff_rad_per_s: float = 8.0
    order: int = 5

    def __post_init__(self) -> None:
        _require_position("amplitude_m", self.amplitude_m)
        step = self.step_time_s
        require(_in(step, 0, MAX_TIME_S), "reference.step_time_s", step, f"a number in [0, {MAX_TIME_S:g}] s")
        require(
            _in(self.cutoff_rad_per_s, 0, MAX_CUTOFF_RAD_PER_S) and self.cutoff_rad_per_s > 0,
            "reference.cutoff_rad_per_s",
            self.cutoff_rad_per_s,
            f"a number in (0, {MAX_CUTOFF_RAD_PER_S:g}] rad/s",
        )
        require(
            isinstance(self.order, int) and not isinstance(self.order, bool) and 5 <= self.order <= 12,
            "reference.order",
            self.order,
            "an integer in [5, 12] (a filter of order < 5 is not smooth to 4th order, Remark 1)",
        )

    def __call__(self, t: float) -> Reference:
        tau = t - self.step_time_s
        if tau <= 0:
            return (0.0, 0.0, 0.0, 0.0, 0.0)
        w, n, A = self.cutoff_rad_per_s, self.order, self.amplitude_m
        e = math.exp(-w * tau)
        y = A * (1 - e * sum((w * tau) ** j / math.factorial(j) for j in range(n)))
        # y' = A w^n tau^(n-1) e^(-w tau) / (n-1)!, and Leibniz's rule for the higher derivatives.
        scale = A * w**n / math.factorial(n - 1)
        derivs = []
        for order in range(4):  # d^order/dtau^order of tau^(n-1) e^(-w tau)
            total = 0.0
            for j in range(min(order, n - 1) + 1):
                power = n - 1 - j
                falling = math.factorial(n - 1) / math.factorial(power)
                total += math.comb(order, j) * falling * tau**power * (-w) ** (order - j)
            derivs.append(scale * total * e)
        return (y, *derivs)  # type: ignore[return-value]

    def table(self, t: np.ndarray) -> np.ndarray:
        out = np.zeros((t.shape[0], 5))
        live = t - self.step_time_s > 0
        out[live] = np.array([self(s) for s in t[live]], dtype=float).reshape(-1, 5)
        return out


def _ramped_table(r: np.ndarray, t: np.ndarray, ramp_s: float) -> np.ndarray:
    """`_ramped` on an (n, 5) table: only the rows before ramp_s change."""
    if ramp_s <= 0:
        return r
    rows = t < ramp_s
    if rows.any():
        part = r[rows]
        p = _poly_derivs(_P9, np.maximum(t[rows], 0.0) / ramp_s)
        ramp = [p[i] / ramp_s**i for i in range(5)]
        for n in range(4, -1, -1):  # from the top: each order reads only lower, not yet replaced orders
            part[:, n] = sum(math.comb(n, k) * ramp[k] * part[:, n - k] for k in range(n + 1))
        r[rows] = part
    return r


def _ramped(r: Reference, t: float, ramp_s: float) -> Reference:
    """r multiplied by a 9th-order rest-to-rest ramp from 0 to 1 over ramp_s (Leibniz's rule)."""
    if ramp_s <= 0 or t >= ramp_s:
        return r
    p = _poly_derivs(_P9, max(t, 0.0) / ramp_s)
    ramp = [p[i] / ramp_s**i for i in range(5)]
    return tuple(sum(math.comb(n, k) * ramp[k] * r[n - k] for k in range(n + 1)) for n in range(5))  # type: ignore[return-value]


@dataclass(frozen=True)
class Setpoint:
    """A constant y_d (regulation, e.g. the Wie-Bernstein benchmark): all derivatives are zero."""

    position_m: float = 0.0

    def __post_init__(self) -> None:
        _require_position("position_m", self.position_m)

    def __call__(self, t: float) -> Reference:
        return (self.position_m, 0.0, 0.0, 0.0, 0.0)

    def table(self, t: np.ndarray) -> np.ndarray:
        out = np.zeros((t.shape[0], 5))
        out[:, 0] = self.position_m
        return out
