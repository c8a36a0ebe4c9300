"""Held-out plants to validate the identification on: the testbed with its engine drawn within
+-30 % of the nominal, 22.75 um encoders, sensor noise and hard stiction (the testbed's)."""

from __future__ import annotations

import dataclasses

import numpy as np

from fosc_mj.identify.unknowns import SUM
from fosc_mj.plant.builder import engine_params
from fosc_mj.plant.params import PlantParams
from fosc_mj.scenario import SCENARIOS, Scenario
from fosc_mj.scenario.cases import MISMATCH

SEED = 20_261_222
SPREAD = 0.30  # each engine parameter uniform within +-30 % of the nominal
NOISE_M = 5e-6  # sensor noise on each cart: about a quarter of a count
PERTURBED = tuple(MISMATCH)  # the engine parameters a benchmark case varies, here each by +-SPREAD
TOLERANCE = {  # the share each estimate must be within, given the masses
    "spring_stiffness_n_per_m": 0.03,
    "motor_force_per_volt_n_per_v": 0.03,
    "damping_cart1_n_s_per_m": 0.10,
    SUM: 0.10,
    "coulomb_cart1_n": 0.10,
    "coulomb_cart2_n": 0.10,
}


def held_out(draw: int) -> tuple[Scenario, PlantParams]:
    """The rig of `draw` (the nominal testbed's model, a drawn engine) and its engine's plant."""
    rng = np.random.default_rng(SEED + draw)
    mismatch = {name: float(rng.uniform(1 - SPREAD, 1 + SPREAD)) for name in PERTURBED}
    base = SCENARIOS["testbed"]
    sensing = dataclasses.replace(base.sensing, noise_std_m_cart1=NOISE_M, noise_std_m_cart2=NOISE_M)
    scenario = base.replace(mismatch=mismatch, seed=draw, sensing=sensing)
    return scenario, engine_params(base.plant, mismatch, scenario.effects)


def known_masses(truth: PlantParams) -> str:
    """The `--known` a user with weighed carts gives."""
    return f"mass_cart1_kg={truth.mass_cart1_kg!r},mass_cart2_kg={truth.mass_cart2_kg!r}"
