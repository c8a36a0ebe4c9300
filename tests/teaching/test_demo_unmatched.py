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


def test_delta1n_moves_near_the_true_value_without_settling(demo):
    r = demo.runs["arc"].result
    d = r.signal("theta_hat_Delta1n")
    after = d[r.t_s >= 2.0]
    assert np.ptp(after) > 0.05  # it does not settle ...
    assert 0.5 - 0.3 < after.min() and after.max() < 0.5 + 0.3  # ... but stays near 0.5 N
    late = d[r.t_s >= 10.0]
    assert f"is {np.mean(late):.3f} N ({100 * (np.mean(late) / 0.5 - 1):+.0f} % of the true value)" in demo.note
    assert f"between {np.floor(100 * after.min()) / 100:.2f} and {np.ceil(100 * after.max()) / 100:.2f} N" in demo.note


def test_adapting_arc_and_integrating_lqr_track_far_better_than_drc_and_the_note_ranks_them(demo):
    e = {n: rms(run.result.tracking_error_m) for n, run in demo.runs.items()}
    f = {n: run.metrics.e_final_max_m for n, run in demo.runs.items()}
    for name in ("arc", "lqr"):  # DRC, with its Delta1n held at 0, pays for the unmatched force
        assert 5 * e[name] < e["drc"] and 5 * f[name] < f["drc"]
    assert f["arc"] < f["lqr"]
    assert f"RMS z1: ARC {1e3 * e['arc']:.3f} mm, LQR {1e3 * e['lqr']:.3f} mm, DRC {1e3 * e['drc']:.3f} mm" in demo.note
    names = {"arc": "ARC", "drc": "DRC", "lqr": "LQR"}
    by_rms, by_final = (", ".join(names[n] for n in sorted(x, key=x.get)) for x in (e, f))
    assert f"Best first, by RMS z1: {by_rms}; by e_F: {by_final}." in demo.note


def test_the_docs_page_quotes_this_note(demo):
    assert_docs_quote(demo, "unmatched")
