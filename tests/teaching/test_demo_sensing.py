"""`demo sensing`: ARC on the testbed with exact sensing, encoders + backward difference and
encoders + the Kalman filter; each statement of its note asserted on its own runs (20 s)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.demo_support import assert_docs_quote, assert_note_printed_and_written, assert_one_unit_per_axis, rms, run


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    return run("sensing", tmp_path_factory)


def _velocity_error_rms(run, column):
    r = run.result
    return rms(r.x_estimated[:, column] - r.x[:, column])


def test_the_note_is_printed_and_written_and_the_panels_keep_one_unit_per_axis(demo):
    assert_note_printed_and_written(demo)
    assert_one_unit_per_axis(demo)
    z1, dv, u = "z1 = y1 - y_d [mm]", "velocity estimate - true [mm/s]", "u [V]"
    assert [p.ylabel for p in demo.panels] == [z1, z1, dv, dv, u, u]
    # the backward difference, ten times the others, has panels of its own: it hides no other run
    assert [sorted(line.label for line in p.lines) for p in demo.panels[::2]] == [
        ["encoder_kalman", "exact"],
        ["cart 1 (free) [mm/s]", "cart 2 (motor's) [mm/s]"],
        ["encoder_kalman", "exact"],
    ]
    assert all(line.label == "encoder_difference" for p in (demo.panels[1], demo.panels[5]) for line in p.lines)


def test_the_three_runs_differ_only_in_how_the_velocities_are_estimated(demo):
    exact, diff, kalman = (demo.runs[n].scenario for n in ("exact", "encoder_difference", "encoder_kalman"))
    assert exact.sensing.exact and exact.effects == kalman.effects == {"hard_stiction": {"noslip_iterations": 1}}
    assert (diff.sensing.sensor_cart1, diff.sensing.sensor_cart2) == ("encoder", "encoder")
    assert (diff.sensing.estimator, diff.sensing.filter_order) == ("difference", 0)
    assert kalman.sensing.estimator == "kalman" and kalman.arc == diff.arc == exact.arc
    assert demo.runs["exact"].result.x_estimated is None


def test_the_backward_difference_estimates_velocity_far_worse_than_the_kalman_filter(demo):
    diff, kalman = demo.runs["encoder_difference"], demo.runs["encoder_kalman"]
    for column, cart in ((1, 1), (3, 2)):
        d, k = _velocity_error_rms(diff, column), _velocity_error_rms(kalman, column)
        assert d > 5 * k
        assert d == pytest.approx(getattr(diff.metrics, f"v_est_rms_cart{cart}_m_per_s"), rel=1e-12)
    # one count per period is 22.75 mm/s: the difference's error is of that size
    resolution_mm_s = 1e3 / diff.scenario.sensing.counts_per_m_cart1 / diff.scenario.control_period_s
    err = 1e3 * np.abs(diff.result.x_estimated[:, 3] - diff.result.x[:, 3])
    assert 0.5 * resolution_mm_s < err.max() < 1.5 * resolution_mm_s


def test_on_the_difference_arc_saturates_and_tracks_far_worse(demo):
    diff, exact = demo.runs["encoder_difference"], demo.runs["exact"]
    assert exact.metrics.outcome == "tracking"
    assert f"its outcome is '{diff.metrics.outcome}'" in demo.note  # the label the run computed
    assert diff.metrics.saturation_fraction > max(0.3, 10 * exact.metrics.saturation_fraction)
    assert rms(diff.result.u_v) > 2 * rms(exact.result.u_v)
    assert rms(diff.result.tracking_error_m) > 10 * rms(exact.result.tracking_error_m)
    assert f"saturated {100 * diff.metrics.saturation_fraction:.0f} % of the time" in demo.note


def test_with_the_kalman_filter_arc_tracks_within_fifteen_percent_of_exact_sensing(demo):
    kalman, exact = demo.runs["encoder_kalman"], demo.runs["exact"]
    ratio = rms(kalman.result.tracking_error_m) / rms(exact.result.tracking_error_m)
    assert abs(ratio - 1) < 0.15 and kalman.metrics.outcome == "tracking"
    assert f"within {100 * abs(ratio - 1):.0f} % of exact sensing's" in demo.note


def test_the_kalman_filters_voltage_chatters_more_than_with_exact_sensing(demo):
    step = {n: rms(np.diff(r.result.u_v)) for n, r in demo.runs.items()}
    assert step["encoder_kalman"] > 2 * step["exact"] and step["encoder_difference"] > 5 * step["encoder_kalman"]
    assert f"RMS of {step['encoder_kalman']:.3f} V against {step['exact']:.3f} V" in demo.note


def test_the_docs_page_quotes_this_note(demo):
    assert_docs_quote(demo, "sensing")
