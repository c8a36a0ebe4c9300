"""Variants of a scenario that several experiments compare, each defined here once: soft and hard
stiction, rougher friction, coarser encoders, and the testbed's targets.

Soft stiction is MuJoCo's frictionloss as the engine solves it (a stuck cart creeps under a force
below its Coulomb level); hard stiction adds the `hard_stiction` effect (noslip iterations: the
cart truly sticks). Rougher friction and coarser encoders change the engine's plant or the
sensing only: the controllers and the Kalman filter keep the nominal values.
"""

from __future__ import annotations

import dataclasses

from fosc_mj.scenario.definition import Scenario

STICTIONS = ("soft", "hard")
HARD_STICTION = "hard_stiction"  # the effect that makes stiction hard
FRICTION_FACTOR = 1.5  # `rougher`: Coulomb friction of both carts times this in the engine
COARSE_RESOLUTION_M = 45.5e-6  # `coarser`: metres per count, twice the testbed's encoder count
# the testbed's targets (docs/sensing.md): RMS tracking error, final error, control effort c_u
# and the share of periods at the voltage limit
TESTBED_TARGETS = {"e_rms_m": 0.25e-3, "e_final_max_m": 0.5e-3, "c_u": 0.5, "saturation_fraction": 0.03}


def with_stiction(scenario: Scenario, stiction: str) -> Scenario:
    """`scenario` under soft stiction (without the hard_stiction effect) or hard stiction (with it,
    at its default iterations); its other effects stay."""
    if stiction not in STICTIONS:
        raise ValueError(f"stiction {stiction!r}; allowed: {', '.join(STICTIONS)}")
    soft = {k: v for k, v in scenario.effects.items() if k != HARD_STICTION}
    return scenario.replace(effects=soft if stiction == "soft" else {**soft, HARD_STICTION: {}})


def stiction_variants(scenario: Scenario) -> dict[str, Scenario]:
    """{"soft": ..., "hard": ...}: `scenario` under each stiction (`with_stiction`)."""
    return {kind: with_stiction(scenario, kind) for kind in STICTIONS}


def rougher(scenario: Scenario, factor: float = FRICTION_FACTOR) -> Scenario:
    """`scenario` with both carts' Coulomb friction times `factor` in the engine; the controllers and
    the Kalman filter keep the nominal levels."""
    return scenario.replace(mismatch={**scenario.mismatch, "coulomb_cart1_n": factor, "coulomb_cart2_n": factor})


def coarser(scenario: Scenario, resolution_m: float = COARSE_RESOLUTION_M) -> Scenario:
    """`scenario` with both encoders at `resolution_m` per count."""
    counts_per_m = 1.0 / resolution_m
    sensing = dataclasses.replace(scenario.sensing, counts_per_m_cart1=counts_per_m, counts_per_m_cart2=counts_per_m)
    return scenario.replace(sensing=sensing)
