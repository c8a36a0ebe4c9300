"""The `testbed` scenario (encoders of 22.75 um, the Kalman estimate, 6 V, 1 kHz): ARC meets its
targets under soft and hard stiction and leads DRC, PID and LQR-I with the same sensing."""

from __future__ import annotations

import dataclasses

import pytest

from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import SCENARIOS
from fosc_mj.scenario.variants import TESTBED_TARGETS as TARGETS
from fosc_mj.scenario.variants import stiction_variants as plants
from fosc_mj.sim.metrics import Metrics
from research.testbed_search import evaluate, point_of, scenario_with_gains

TESTBED = SCENARIOS["testbed"]


@pytest.fixture(scope="module")
def metrics() -> dict[str, dict[str, Metrics]]:
    return {
        p: {c: run_scenario(s, c).metrics for c in ("arc", "drc", "pid", "lqr")} for p, s in plants(TESTBED).items()
    }


def test_testbed_is_the_paper_experiment_as_built():
    s = TESTBED.sensing
    assert (s.sensor_cart1, s.sensor_cart2, s.estimator) == ("encoder", "encoder", "kalman")
    assert s.resolution_m(1) == pytest.approx(22.75e-6, rel=1e-12) and s.resolution_m(2) == s.resolution_m(1)
    assert "hard_stiction" in TESTBED.effects and TESTBED.control_period_s == 1e-3
    assert TESTBED.plant.voltage_limit_v == 6.0 and TESTBED.reference == SCENARIOS["paper"].reference


@pytest.mark.parametrize("plant", ["soft", "hard"])
def test_arc_meets_every_target_on_both_plants(metrics, plant):
    m = metrics[plant]["arc"]
    assert not m.diverged
    for key, limit in TARGETS.items():
        assert getattr(m, key) <= limit, (key, getattr(m, key))
    # the estimate the controller runs on is sub-count in velocity (one count per period is 22.75 mm/s)
    assert m.v_est_rms_cart1_m_per_s < 1e-3 and m.v_est_rms_cart2_m_per_s < 2e-3


@pytest.mark.parametrize("plant", ["soft", "hard"])
def test_arc_tracks_on_both_plants_without_a_limit_cycle(metrics, plant):
    # the outcome rule (fosc_mj.sim.metrics) on the final window: neither diverged nor banging between the limits
    assert metrics[plant]["arc"].outcome == "tracking"


@pytest.mark.parametrize("plant", ["soft", "hard"])
@pytest.mark.parametrize("other", ["drc", "pid", "lqr"])
def test_arc_leads_the_other_controllers_with_the_same_sensing(metrics, plant, other):
    arc, m = metrics[plant]["arc"], metrics[plant][other]
    assert m.diverged or (arc.e_rms_m < m.e_rms_m and arc.e_final_max_m < m.e_final_max_m)


def test_twice_the_encoder_count_at_most_doubles_arcs_final_error(metrics):
    coarse = dataclasses.replace(TESTBED.sensing, counts_per_m_cart1=1 / 45.5e-6, counts_per_m_cart2=1 / 45.5e-6)
    for plant, s in plants(TESTBED.replace(sensing=coarse)).items():
        m = run_scenario(s, "arc").metrics
        assert m.e_final_max_m <= 2 * metrics[plant]["arc"].e_final_max_m


def test_one_and_a_half_times_the_coulomb_friction_at_most_doubles_arcs_final_error(metrics):
    # the engine's friction grows; the controllers and the Kalman filter keep the nominal levels
    rough = {"coulomb_cart1_n": 1.5, "coulomb_cart2_n": 1.5}
    for plant, s in plants(TESTBED.replace(mismatch=rough)).items():
        m = run_scenario(s, "arc").metrics
        assert m.outcome == "tracking"
        assert m.e_final_max_m <= 2 * metrics[plant]["arc"].e_final_max_m, (plant, m.e_final_max_m)


def test_the_search_reads_back_the_preset_and_scores_it_below_one_with_every_target():
    point = point_of(TESTBED)
    back = scenario_with_gains(TESTBED, point)
    # every searched quantity, the adaptation rates and S_f's width included; eps_i are recomputed
    # from the small-signal gain, so they come back to rounding
    eps = ("eps2", "eps3", "eps4")
    assert back.replace(arc=dataclasses.replace(back.arc, **{e: getattr(TESTBED.arc, e) for e in eps})) == TESTBED
    for e in eps:
        assert getattr(back.arc, e) == pytest.approx(getattr(TESTBED.arc, e), rel=1e-12)
    score, _ = evaluate(TESTBED, robust=True, coarse=True)  # as the search ran: 20 s, all six targets
    assert score < 1.0
    one_off = scenario_with_gains(TESTBED, {**point, "gamma_Delta1n": 2 * point["gamma_Delta1n"]})
    assert one_off.arc.gamma[2] == 2 * TESTBED.arc.gamma[2] and one_off.arc.gamma[1] == TESTBED.arc.gamma[1]


def test_the_sensing_table_round_trips_through_the_scenario_document():
    import tomllib

    from fosc_mj.scenario import from_dict, to_dict, to_toml

    assert from_dict(to_dict(TESTBED)) == TESTBED
    assert from_dict(tomllib.loads(to_toml(TESTBED))).sensing == TESTBED.sensing
