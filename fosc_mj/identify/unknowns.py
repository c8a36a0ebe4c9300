"""What a log of voltage and positions can fix, and what the user must give (`--known`).

The plant of eq. (1)-(2) is m1 y1'' = k (y2 - y1) - b1 y1' - F1 S(y1') and
m2 y2'' = a1 u - (b2 + a2) y2' - k (y2 - y1) - F2 S(y2'). Two facts follow:

- scaling every mass and force by one factor leaves the motion unchanged, so one of them must be
  known: a weighed mass or the motor's datasheet constant a1 (`ANCHORS`);
- b2 and a2 both multiply y2', so only their sum is identified (`SUM`); the twin splits it with a
  known b2 or a2, or else with the base scenario's a2.

The fit works on `QUANTITIES` (the sum instead of b2 and a2), each positive and fitted as its
logarithm, so a relative interval is symmetric.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from fosc_mj.errors import ConfigError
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
    split_with: tuple[str, float]  # the known b2 or a2 that splits the sum, and where it comes from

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
    return Unknowns(free, fixed, split)


def quantities_of(plant: PlantParams) -> dict[str, float]:
    values = {name: getattr(plant, name) for name in QUANTITIES if name != SUM}
    values[SUM] = plant.damping_cart2_n_s_per_m + plant.motor_back_emf_damping_n_s_per_m
    return values


def plant_of(values: Mapping[str, float], split: tuple[str, float], base: PlantParams) -> PlantParams:
    """The plant with the fitted `values`, the sum split by `split` (the other part is what is left,
    at least 0)."""
    fields = {k: v for k, v in values.items() if k != SUM}
    name, part = split
    other = next(n for n in SPLIT if n != name)
    fields[name] = part
    fields[other] = max(0.0, values[SUM] - part)
    return base.with_overrides(**fields)
