"""The engine settings that make a step cheaper leave the dynamics as they were (< 1e-8 m)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from fosc_mj.errors import ConfigError
from fosc_mj.plant.engine import Plant
from fosc_mj.plant.model import EngineOptions
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import SCENARIOS

MUJOCO_DEFAULTS = dict(islands=True, solver_tolerance=1e-8)


def positions(scenario, **engine):
    options = EngineOptions(**{**vars(scenario.engine), **engine})
    result = run_scenario(scenario.replace(engine=options), "arc").result
    return result.x[:, [0, 2]]


@pytest.mark.parametrize(
    ("name", "noslip"), [("paper", 0), ("paper", 1), ("p2p_fast", 0), ("sinusoid", 0)], ids=lambda v: str(v)
)
def test_each_setting_and_both_together_move_the_carts_by_less_than_1e_8_m(name, noslip):
    scenario = SCENARIOS[name].replace(duration_s=10.0)
    scenario = scenario.replace(engine=EngineOptions(noslip_iterations=noslip))
    reference = positions(scenario, **MUJOCO_DEFAULTS)
    tolerance_only = positions(scenario, islands=True)
    ours = positions(scenario)
    assert np.max(np.abs(tolerance_only - reference)) < 1e-8
    assert np.max(np.abs(ours - tolerance_only)) < 1e-8
    assert np.max(np.abs(ours - reference)) < 1e-8
    assert np.ptp(ours[:, 0]) > 0.01  # the carts moved: the comparison means something


def test_islands_off_at_mujocos_tolerance_would_not_pass_so_the_tolerance_is_needed():
    scenario = SCENARIOS["paper"].replace(duration_s=10.0)
    early_stop = positions(scenario, islands=False, solver_tolerance=1e-8)
    reference = positions(scenario, **MUJOCO_DEFAULTS)
    assert np.max(np.abs(early_stop - reference)) > 1e-8  # why solver_tolerance defaults to 1e-12


def test_the_defaults_reach_the_compiled_model():
    model = Plant().model
    assert model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_ISLAND
    assert model.opt.tolerance == 1e-12
    assert not Plant(engine=EngineOptions(islands=True)).model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_ISLAND


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(islands="no"), "islands = 'no'"),
        (dict(solver_tolerance=-1.0), "solver_tolerance = -1.0"),
        (dict(timestep_s=True), "timestep_s = True"),
    ],
)
def test_bad_engine_settings_are_one_line_errors(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        EngineOptions(**kwargs)
