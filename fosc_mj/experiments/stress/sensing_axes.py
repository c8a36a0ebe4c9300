"""Sweep axes over a scenario's `[sensing]` table (`fosc-mj stress testbed --effect sensing.KEY=RANGE`).

KEY is a numeric field of `fosc_mj.plant.sensing.Sensing` (`counts_per_m_cart1`, `noise_std_m_cart2`,
`delay_periods_cart1`, `filter_order`, `cutoff_hz`, `kalman_accel_std_m_per_s2`, ...), within that
field's range; a name field (`sensor_cart1`, `sensor_cart2`, `estimator`, `kalman_friction`) as a grid
of names; or one of the shorthands below. `resolution_m` is metres per count, the inverse of
`counts_per_m`; a key without `_cartN` sets both carts. Integer fields take the nearest integer
of a Monte-Carlo draw.

A key that would change nothing on the swept scenario (an encoder resolution where that cart's
sensor is exact, a cutoff where the estimator is not `difference`, a Kalman setting without the
Kalman filter) is a one-line error before anything runs, not a flat sweep.
"""

from __future__ import annotations

import dataclasses

from fosc_mj.errors import ConfigError, unknown_name
from fosc_mj.plant.sensing import ESTIMATORS, FRICTION_MODES, PARAMETERS, SENSORS, Sensing

NAMES = {"sensor_cart1": SENSORS, "sensor_cart2": SENSORS, "estimator": ESTIMATORS, "kalman_friction": FRICTION_MODES}
# shorthand -> the Sensing fields it sets; resolution_* keys set counts_per_m_* to 1 / value
SHORTHANDS = {
    "resolution_m": ("counts_per_m_cart1", "counts_per_m_cart2"),
    "resolution_m_cart1": ("counts_per_m_cart1",),
    "resolution_m_cart2": ("counts_per_m_cart2",),
    "counts_per_m": ("counts_per_m_cart1", "counts_per_m_cart2"),
    "noise_std_m": ("noise_std_m_cart1", "noise_std_m_cart2"),
    "delay_periods": ("delay_periods_cart1", "delay_periods_cart2"),
}
# field -> (setting, value) it needs to act: otherwise sweeping it changes nothing
NEEDS = {
    "counts_per_m_cart1": ("sensor_cart1", "encoder"),
    "counts_per_m_cart2": ("sensor_cart2", "encoder"),
    "filter_order": ("estimator", "difference"),
    "cutoff_hz": ("estimator", "difference"),
    "kalman_accel_std_m_per_s2": ("estimator", "kalman"),
    "kalman_force_std_n_per_sqrt_s": ("estimator", "kalman"),
    "kalman_sign_width_m_per_s": ("estimator", "kalman"),
    "kalman_friction": ("estimator", "kalman"),
}


def keys() -> list[str]:
    return [*PARAMETERS, *NAMES, *SHORTHANDS]


def allowed(key: str) -> tuple:
    """(low, high) of a numeric key (m per count for `resolution_*`), or the names a name key takes."""
    if key in NAMES:
        return tuple(NAMES[key])
    if key in SHORTHANDS:
        p = PARAMETERS[SHORTHANDS[key][0]]
        return (1.0 / p.high, 1.0 / p.low) if key.startswith("resolution") else (p.low, p.high)
    if key in PARAMETERS:
        return (PARAMETERS[key].low, PARAMETERS[key].high)
    raise unknown_name("sensing setting", key, keys())


def fields(key: str, value) -> dict:
    """The Sensing fields one axis value sets."""
    if key in NAMES:
        return {key: value}
    targets = SHORTHANDS.get(key, (key,))
    number = 1.0 / value if key.startswith("resolution") else value
    return {t: round(number) if PARAMETERS[t].integer else number for t in targets}


def apply(sensing: Sensing, point: dict[str, object]) -> Sensing:
    """`sensing` with every `KEY: value` of `point` (keys without the `sensing.` prefix) applied."""
    changes: dict = {}
    for key, value in point.items():
        changes.update(fields(key, value))
    return dataclasses.replace(sensing, **changes) if changes else sensing


def check_effective(sensing: Sensing, point: dict[str, object], scenario: str) -> None:
    """One line where a key of `point` cannot act on the resulting `sensing` (module doc)."""
    for key in point:
        for target in fields(key, point[key]):
            need = NEEDS.get(target)
            if need and getattr(sensing, need[0]) != need[1]:
                raise ConfigError(
                    f"--effect sensing.{key} changes nothing on scenario {scenario} (its sensing.{need[0]} is "
                    f"{getattr(sensing, need[0])!r}); allowed: a scenario whose sensing.{need[0]} is {need[1]!r}, "
                    f"or add --set sensing.{need[0]}={need[1]}"
                )
