"""`demo unmatched`: a 0.5 N force on cart 1; each statement of its note asserted on its own runs
(ARC, DRC, LQR on the paper's experiment, 20 s)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.demo_support import (
    assert_docs_quote,
    assert_note_printed_and_written,
    assert_one_unit_per_axis,
    rms,
    run,
    true_lines,
)


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    return run("unmatched", tmp_path_factory)


def test_the_note_is_printed_and_written_and_the_true_value_is_drawn(demo):
    assert_note_printed_and_written(demo)
    assert_one_unit_per_axis(demo)
    true = demo.runs["arc"].scenario.engine_plant.disturbance_cart1_n
    assert true == 0.5
    assert true_lines(demo) == {"true Delta1n = 0.5 N": 0.5}


def test_delta1n_moves_with_each_move_around_the_true_value_without_settling(demo):
    r = demo.runs["arc"].result
    d = r.signal("theta_hat_Delta1n")
    after = d[r.t_s >= 2.0]
    assert after.min() < 0.47 and after.max() > 0.53  # it does not settle on 0.5 N ...
    assert 0.4 < after.min() and after.max() < 0.6  # ... but stays within 0.1 N of it
    late = d[r.t_s >= 10.0]
    assert np.mean(late) == pytest.approx(0.5, abs=0.01)
    # one swing per move: the 4 s pattern (out and back) repeats
    period = int(round(4.0 / r.control_period_s))
    start = int(round(8.0 / r.control_period_s))
    assert np.allclose(d[start : start + period], d[start + period : start + 2 * period], atol=0.01)
    assert f"between {np.floor(100 * after.min()) / 100:.2f} and {np.ceil(100 * after.max()) / 100:.2f} N" in demo.note


def test_arc_tracks_best_then_lqr_then_drc(demo):
    e = {n: rms(run.result.tracking_error_m) for n, run in demo.runs.items()}
    assert e["arc"] < e["lqr"] < e["drc"]
    f = {n: run.metrics.e_final_max_m for n, run in demo.runs.items()}
    assert f["arc"] < f["lqr"] < f["drc"]
    assert f"RMS z1: ARC {1e3 * e['arc']:.3f} mm, LQR {1e3 * e['lqr']:.3f} mm, DRC {1e3 * e['drc']:.3f} mm" in demo.note


def test_the_docs_page_quotes_this_note(demo):
    assert_docs_quote(demo, "unmatched")
