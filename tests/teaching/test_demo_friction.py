"""`demo friction`: each statement of its note asserted on its own runs (soft frictionloss and
hard stiction, the paper's experiment, 20 s)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.demo_support import assert_docs_quote, assert_note_printed_and_written, assert_one_unit_per_axis, rms, run


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    return run("friction", tmp_path_factory)


def test_the_note_is_printed_and_written_and_the_panels_keep_one_unit_per_axis(demo):
    assert_note_printed_and_written(demo)
    assert_one_unit_per_axis(demo)


def test_the_smooth_sign_panel_is_tanh_of_v_over_the_width(demo):
    smooth, sign_line = demo.panels[0].lines
    v_mm_s, sf, sign = smooth.x, smooth.y, sign_line.y
    width = demo.runs["soft"].scenario.arc.friction_sign_width_m_per_s
    assert np.allclose(sf, np.tanh(v_mm_s * 1e-3 / width)) and np.array_equal(sign, np.sign(v_mm_s))


def test_hard_stiction_errs_a_little_more(demo):
    soft, hard = (demo.runs[n].result.tracking_error_m for n in ("soft", "hard"))
    increase = rms(hard) / rms(soft) - 1
    assert 0 < increase < 0.2
    assert np.max(np.abs(hard)) >= np.max(np.abs(soft))
    assert f"{100 * increase:.0f} % above soft's" in demo.note


def test_hard_stiction_peaks_higher_in_most_moves(demo):
    t = demo.runs["soft"].result.t_s
    peaks = {
        n: [np.max(np.abs(demo.runs[n].result.tracking_error_m[(t >= 2 * i) & (t < 2 * i + 2)])) for i in range(10)]
        for n in ("soft", "hard")
    }
    higher = sum(h > s for h, s in zip(peaks["hard"], peaks["soft"], strict=True))
    assert higher > 10 / 2
    assert f"higher in {higher} of the 10 moves" in demo.note


def test_in_the_holds_cart1_sticks_on_the_hard_plant_and_creeps_on_the_soft_one(demo):
    def drift_m(run):  # largest change of z1 over the second half of a hold (holds: [2i + 1, 2i + 2) s)
        r = run.result
        return max(np.ptp(r.tracking_error_m[(r.t_s >= 2 * i + 1.5) & (r.t_s < 2 * i + 2)]) for i in range(10))

    hard, soft = drift_m(demo.runs["hard"]), drift_m(demo.runs["soft"])
    assert hard < 1e-7 and soft > 100 * max(hard, 1e-10)
    assert f"against up to {1e6 * soft:.1f} um (soft)" in demo.note


def test_neither_falls_into_a_limit_cycle(demo):
    for r in demo.runs.values():
        assert r.metrics.outcome == "tracking"
        assert r.metrics.saturation_fraction < 0.05
    assert "outcome: soft tracking, hard tracking" in demo.note


def test_the_docs_page_quotes_this_note(demo):
    assert_docs_quote(demo, "friction")
