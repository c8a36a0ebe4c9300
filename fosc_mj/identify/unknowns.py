"""What a log of voltage and positions can fix, and what the user must give (`--known`).

The plant of eq. (1)-(2) is m1 y1'' = k (y2 - y1) - b1 y1' - F1 S(y1') and
m2 y2'' = a1 u - (b2 + a2) y2' - k (y2 - y1) - F2 S(y2'). Two facts follow:

- scaling every mass and force by one factor leaves the motion unchanged, so one of them must be
  known: a weighed mass or the motor's datasheet constant a1 (`ANCHORS`);
- b2 and a2 both multiply y2', so only their sum is identified (`SUM`); the twin splits it with a
  known b2 or a2, or else with the base scenario's a2.

The fit works on `QUANTITIES` (the sum instead of b2 and a2), each positive and fitted as its
logarithm, so a relative interval is symmetric. `require_excited` refuses, before a fit, logs that
cannot fix them: a constant voltage, carts that do not move, a voltage or an encoder of the
opposite sign (the power a positive voltage puts into the carts is positive).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from fosc_mj.errors import ConfigError
from fosc_mj.identify.rig_log import RigLog
from fosc_mj.plant.params import PlantParams

SUM = "damping_cart2_plus_back_emf_n_s_per_m"
QUANTITIES = (
    "mass_cart1_kg",
    "mass_cart2_kg",
    "spring_stiffness_n_per_m",
    "damping_cart1_n_s_per_m",
    SUM,
    "coulomb_cart1_n",
    "coulomb_cart2_n",
    "motor_force_per_volt_n_per_v",
)
ANCHORS = QUANTITIES  # any one known mass or force coefficient fixes the scale
SPLIT = ("damping_cart2_n_s_per_m", "motor_back_emf_damping_n_s_per_m")
KNOWABLE = (*QUANTITIES[:4], *SPLIT, *QUANTITIES[5:])
LABELS = {
    "mass_cart1_kg": "m1 (kg)",
    "mass_cart2_kg": "m2 (kg)",
    "spring_stiffness_n_per_m": "k (N/m)",
    "damping_cart1_n_s_per_m": "b1 (N s/m)",
    SUM: "b2 + a2 (N s/m)",
    "coulomb_cart1_n": "F1 (N)",
    "coulomb_cart2_n": "F2 (N)",
    "motor_force_per_volt_n_per_v": "a1 (N/V)",
}


def parse_known(text: str) -> dict[str, float]:
    """`mass_cart1_kg=1.039,mass_cart2_kg=2.0911` -> {name: value}; one line on a bad item."""
    known: dict[str, float] = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or name not in KNOWABLE:
            raise ConfigError(
                f"--known {item!r} is invalid; allowed: NAME=VALUE pairs, NAME one of {', '.join(KNOWABLE)}"
            )
        try:
            number = float(value)
        except ValueError:
            raise ConfigError(
                f"--known {name}={value.strip()!r} is not a number; allowed: a finite number > 0"
            ) from None
        if not (math.isfinite(number) and number > 0):
            raise ConfigError(f"--known {name}={value.strip()} is invalid; allowed: a finite number > 0")
        known[name] = number
    return known


@dataclass(frozen=True)
class Unknowns:
    """The quantities the fit estimates (`free`) and those held at known values (`fixed`)."""

    free: tuple[str, ...]
    fixed: dict[str, float]
    split_with: tuple[str, float]  # the b2 or a2 that splits the sum, and its value
    split_known: bool = False  # True where split_with comes from --known, False for the base scenario's a2

    @property
    def anchored_by(self) -> str:
        return ", ".join(f"{k} = {v:g}" for k, v in self.fixed.items())


def unknowns(known: Mapping[str, float], base: PlantParams) -> Unknowns:
    """The fit's unknowns, given what the user knows; refuses a fit the log cannot pin down."""
    fixed = {k: v for k, v in known.items() if k in QUANTITIES}
    b2, a2 = (known.get(name) for name in SPLIT)
    if b2 is not None and a2 is not None:
        fixed[SUM] = b2 + a2
    if not any(name in fixed for name in ANCHORS):
        raise ConfigError(
            "the log fixes the plant only up to one scale factor on every mass and force; allowed: --known with "
            "a weighed mass (mass_cart1_kg=..., mass_cart2_kg=...) or the motor's constant "
            "(motor_force_per_volt_n_per_v=...)"
        )
    if b2 is not None:
        split = ("damping_cart2_n_s_per_m", b2)
    elif a2 is not None:
        split = ("motor_back_emf_damping_n_s_per_m", a2)
    else:
        split = ("motor_back_emf_damping_n_s_per_m", base.motor_back_emf_damping_n_s_per_m)
    free = tuple(name for name in QUANTITIES if name not in fixed)
    return Unknowns(free, fixed, split, split_known=b2 is not None or a2 is not None)


def quantities_of(plant: PlantParams) -> dict[str, float]:
    values = {name: getattr(plant, name) for name in QUANTITIES if name != SUM}
    values[SUM] = plant.damping_cart2_n_s_per_m + plant.motor_back_emf_damping_n_s_per_m
    return values


def plant_of(values: Mapping[str, float], split: tuple[str, float], base: PlantParams) -> PlantParams:
    """The plant with the fitted `values`, the sum split by `split` (that part at most the sum, the
    other part what is left): the plant's b2 + a2 is the fitted one whatever the split. A value
    the fit drove out of the positive numbers is one line naming it."""
    for name, value in values.items():
        if not (math.isfinite(value) and value > 0):
            raise ConfigError(
                f"the fit drove {LABELS.get(name, name)} to {value:g}: the logs do not fix it; allowed: logs "
                "that excite it (fosc-mj excite), or its value through --known"
            )
    fields = {k: v for k, v in values.items() if k != SUM}
    name, part = split
    other = next(n for n in SPLIT if n != name)
    fields[name] = min(part, values[SUM])
    fields[other] = values[SUM] - fields[name]
    return base.with_overrides(**fields)


def split_contradiction(unknowns: Unknowns, fitted_sum: float, high: float) -> str | None:
    """Refuse a known b2 or a2 beyond the upper end (`high`) of the identified b2 + a2's 95 %
    interval: the other part would be negative damping. Within the interval but above the estimate,
    the line to warn with (the twin holds the fitted sum, the other part 0); None where it fits."""
    name, part = unknowns.split_with
    if part <= fitted_sum:
        return None
    other = next(n for n in SPLIT if n != name)
    said = f"--known {name}={part:g}"
    if unknowns.split_known and part > high:
        raise ConfigError(
            f"{said} exceeds the identified b2 + a2 = {fitted_sum:.4g} N s/m (95 % up to {high:.4g}): {other} would "
            f"be {fitted_sum - part:.4g}, a negative damping; allowed: a value up to {high:.4g}, or no --known {name}"
        )
    source = said if unknowns.split_known else f"the base scenario's {name} = {part:g}"
    return (
        f"{source} exceeds the identified b2 + a2 = {fitted_sum:.4g} N s/m: the twin holds {name} = "
        f"{fitted_sum:.4g} and {other} = 0"
    )


# --- what a log must show --------------------------------------------------------------------------

MIN_MOTION_M = 1e-3  # a cart moving less (44 counts of the testbed's encoder) shows no dynamics to fit
CONSTANT_V = 1e-6  # a voltage varying less is constant: it moves nothing apart


def require_excited(logs: Sequence[RigLog]) -> None:
    """Refuse, before a fit, logs that cannot fix the plant, naming what they lack: a voltage that
    varies (in some log), carts that move, and the signs of the voltage and both encoders."""
    first = logs[0]
    if all(np.ptp(log.u_v) <= CONSTANT_V for log in logs):
        raise ConfigError(
            f"the logs do not excite the plant: the voltage is constant ({first.u_v[0]:g} V throughout "
            f"{_name(first)}); allowed: a log whose voltage varies: steps and a multisine around the spring mode "
            "(fosc-mj excite --out)"
        )
    spans = [np.ptp(log.y_m, axis=0) for log in logs]
    seen = f"cart 1 spans {1e3 * spans[0][0]:.3g} mm in {_name(first)}, cart 2 {1e3 * spans[0][1]:.3g} mm"
    if all(span.max() < MIN_MOTION_M for span in spans):
        raise ConfigError(
            f"the logs do not identify the plant: neither cart moves {1e3 * MIN_MOTION_M:g} mm ({seen}), as in a log "
            "at rest or a closed-loop log holding its set point; allowed: a log in which the voltage moves both "
            "carts (fosc-mj excite)"
        )
    if all(span[0] < MIN_MOTION_M for span in spans):
        raise ConfigError(
            f"the logs do not excite the spring mode ({seen}); allowed: a log in which both carts move "
            f"{1e3 * MIN_MOTION_M:g} mm or more (a multisine around the spring mode, fosc-mj excite)"
        )
    for log in logs:
        _require_signs(log)


def _require_signs(log: RigLog) -> None:
    """The voltage's work on cart 2 (a1 times the sum of u dy2) is the energy the carts and the
    spring gain plus what friction dissipates; the spring's on cart 1 (k times the sum of
    (y2 - y1) dy1) is cart 1's. Both are positive over a log, negative where a sign is flipped."""
    y = log.y_m
    dy = np.diff(y, axis=0)
    if np.ptp(log.u_v) > CONSTANT_V and np.ptp(y[:, 1]) >= MIN_MOTION_M:
        work = float(np.sum(log.u_v[:-1] * dy[:, 1]))
        if work < 0:
            raise ConfigError(
                f"{_name(log)}: a positive voltage drives cart 2 backwards (sum u dy2 = {work:.3g} V m < 0: a "
                "flipped voltage or encoders); allowed: the rig's sign, a positive u_v pushing cart 2 towards +y "
                "(negate u_v, or both carts' readings)"
            )
    if np.ptp(y[:, 0]) >= MIN_MOTION_M:
        spring = float(np.sum((y[:-1, 1] - y[:-1, 0]) * dy[:, 0]))
        if spring < 0:
            raise ConfigError(
                f"{_name(log)}: cart 1 moves against the spring that drives it (sum (y2 - y1) dy1 = {spring:.3g} m^2 "
                "< 0: one encoder counting the other way); allowed: both carts' readings positive in one direction "
                "(negate cart 1's)"
            )


def _name(log: RigLog) -> str:
    return f"log {log.source!r}" if log.source else "the log"
