"""What ARC's cart-2 estimates do on the engine plant, at the hand-set gains (relays on their bounds)
and at the shipped ones (research.estimates_study, docs/estimates.md)."""

from __future__ import annotations

import numpy as np
import pytest

from research import estimates_study
from research.estimates_study import evidence


@pytest.fixture(scope="module")
def paper():
    """At the hand-set gains (cart-2 rates Gamma_i w4 = 1250 x (1, 300, 200))."""
    return {scale: evidence("paper", scale, gains="hand-set") for scale in (1.0, 1e-4)}


@pytest.fixture(scope="module")
def shipped():
    return {scale: evidence("paper", scale)[0] for scale in (1.0, 1e-4)}


def test_at_the_hand_set_gains_ff2_and_delta2n_are_relays(paper):
    """Gamma_i w4 |z4 phi4_i| carries Delta2n across [-2, 2] N in well under a millisecond, so it
    lives on a bound; with Gamma_4..6 cut 1e4 times it crosses in seconds and leaves the bounds."""
    fast, slow = paper[1.0][0], paper[1e-4][0]
    assert fast.on_bound["Delta2n"] > 0.95 and fast.on_bound["Ff2"] > 0.8
    assert fast.crossing_s["Delta2n"] < 1e-3 and fast.crossing_s["Ff2"] < 1e-3
    assert slow.on_bound["Delta2n"] < 0.2 and slow.on_bound["Ff2"] < 0.3
    assert slow.crossing_s["Delta2n"] > 1.0  # slower than one reference phase
    run = paper[1.0][1]  # the relay read off the trace itself: Delta2n is at -2 or +2 N
    delta2n = run.result.signals[:, -1]
    assert np.isin(delta2n, (-2.0, 2.0)).mean() == pytest.approx(fast.on_bound["Delta2n"])
    assert set(np.unique(np.sign(delta2n[np.abs(delta2n) == 2.0]))) == {-1.0, 1.0}  # both bounds


def test_at_the_hand_set_gains_the_cart2_estimates_buy_little_tracking(paper):
    fast, slow = paper[1.0][0], paper[1e-4][0]
    assert slow.e_rms_m == pytest.approx(fast.e_rms_m, rel=0.05)
    assert slow.e_final_max_m == pytest.approx(fast.e_final_max_m, rel=0.05)


def test_at_the_shipped_gains_delta2n_estimates_ff2_stays_a_relay_and_they_buy_tracking(shipped):
    """ARC's study moved Gamma_6 w4 from 2.5e5 to about 375: Delta2n now crosses its range in
    seconds and leaves the bounds, while Ff2 (Gamma_5 w4 about 8e4) still jumps in about 1 ms."""
    fast, slow = shipped[1.0], shipped[1e-4]
    assert fast.crossing_s["Delta2n"] > 1.0 and fast.on_bound["Delta2n"] < 0.2
    assert fast.crossing_s["Ff2"] < 0.01 and fast.on_bound["Ff2"] > 0.4
    assert slow.e_rms_m > 1.05 * fast.e_rms_m and slow.e_final_max_m > 1.2 * fast.e_final_max_m


def test_at_the_hand_set_gains_z4_stays_large_and_the_regressor_velocity_misses_cart2s_motion(paper):
    e, run = paper[1.0]
    assert e.z4_rms_m_per_s > 0.1  # above the largest desired cart-2 speed (about 0.07 m/s)
    v2 = estimates_study.desired_cart2_velocity(run)
    assert np.max(np.abs(v2)) < 0.1 and np.max(np.abs(run.result.x[:, 3])) > 0.12  # cart 2 jumps
    assert e.v2_correlation < 0.8  # x4 is not what phi4 assumes
    assert e.regressor_correlation > 0.85  # b2's and Ff2's regressors nearly collinear on this reference


@pytest.mark.slow
def test_on_the_exact_design_model_plant_the_disturbances_are_identified_and_the_b_are_not():
    estimate, truth = estimates_study.exact_plant_estimates()
    assert estimate["Delta1n"] == pytest.approx(truth["Delta1n"], abs=0.02)
    assert estimate["Delta2n"] == pytest.approx(truth["Delta2n"], abs=0.02)
    assert abs(estimate["b1"] - truth["b1"]) > 1.0 and abs(estimate["b2"] - truth["b2"]) > 1.0
