"""The paper's experiment in the engine: ARC against the baselines, on soft and hard stiction, and the
precision of the hand-set gains its study started from."""

from __future__ import annotations

import numpy as np
import pytest

from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import Scenario
from fosc_mj.scenario.variants import with_stiction

MM = 1e-3


@pytest.fixture(scope="module")
def soft():
    scenario = Scenario()
    return {name: run_scenario(scenario, name).metrics for name in ("arc", "drc", "pid", "lqr", "arc_paper")}


@pytest.fixture(scope="module")
def hard():
    scenario = with_stiction(Scenario(), "hard")
    runs = {name: run_scenario(scenario, name) for name in ("arc", "lqr")}
    metrics = {name: run.metrics for name, run in runs.items()}
    u = runs["arc"].result.u_v
    saturated = np.abs(u) >= 6.0 - 1e-9
    edges = np.flatnonzero(np.diff(np.concatenate([[0], saturated.astype(int), [0]])))
    metrics["arc_longest_saturation_s"] = float(np.max(edges[1::2] - edges[::2], initial=0)) * 1e-3
    return metrics


def test_arc_tracks_the_default_experiment_within_its_bounds(soft):
    arc = soft["arc"]
    assert arc.outcome == "tracking" and arc.e_final_window_s == 5.0
    assert arc.u_max_v <= 6.0
    assert arc.theta_hat_in_bounds and not arc.diverged


@pytest.mark.parametrize("stiction", ["soft", "hard"])
def test_the_hand_set_gains_arcs_study_started_from_meet_the_precision_targets(stiction):
    """docs/tuning.md: on `paper` alone the hand-set start is about four times more precise than
    the shipped gains, which its study chose for the worst of the training cases instead."""
    from fosc_mj.scenario import PROJECT_ARC

    arc = run_scenario(with_stiction(Scenario().replace(arc=PROJECT_ARC), stiction), "arc").metrics
    assert arc.e_rms_m <= 0.12 * MM
    assert arc.e_final_max_m <= 0.3 * MM
    assert arc.e_max_m <= 1.0 * MM  # the whole run, the first move included (theta_hat from zero)
    assert arc.outcome == "tracking" and arc.theta_hat_in_bounds


@pytest.mark.parametrize("baseline", ["drc", "pid", "lqr"])
def test_arc_beats_every_baseline_on_rms_and_final_error(soft, baseline):
    assert soft["arc"].e_rms_m < soft[baseline].e_rms_m
    assert soft["arc"].e_final_max_m < soft[baseline].e_final_max_m


def test_arc_stays_precise_under_hard_stiction(soft, hard):
    arc = hard["arc"]
    # no +-6 V limit cycle (that saturates most of the time): the full 6 V only in bursts at reversals
    assert not arc.diverged and arc.saturation_fraction < 0.05
    assert hard["arc_longest_saturation_s"] < 0.1
    assert arc.e_final_max_m <= 1.2 * soft["arc"].e_final_max_m
    assert arc.e_rms_m <= 1.2 * soft["arc"].e_rms_m
    assert arc.e_final_max_m < hard["lqr"].e_final_max_m


def test_the_paper_arc_as_written_limit_cycles_untuned_and_tracks_with_its_studied_gains(soft):
    """The paper's structure (w3 = w4 = 1, state compensation, no anti-windup) with the untuned set
    its study started from falls into the +-6 V limit cycle; with its study's gains it tracks, but
    more than ten times less precisely than the project's ARC."""
    from fosc_mj.scenario.tuned import PAPER_ARC_UNTUNED

    untuned = run_scenario(Scenario().replace(arc_paper=PAPER_ARC_UNTUNED), "arc_paper").metrics
    assert untuned.outcome == "limit_cycle" and untuned.saturation_fraction > 0.5
    assert soft["arc_paper"].outcome == "tracking"
    assert soft["arc_paper"].e_rms_m > 10 * soft["arc"].e_rms_m
