"""`demo backstepping`: how well x3 follows alpha2 and x4 follows alpha3 (eqs. 9-26), each
statement of its note asserted on its own run (the paper's experiment, 20 s, after t = 2.5 s)."""

from __future__ import annotations

import numpy as np
import pytest

from fosc_mj.catalog.controllers import build_controller
from fosc_mj.scenario import SCENARIOS
from fosc_mj.teaching.demos import backstepping
from tests.demo_support import assert_docs_quote, assert_note_printed_and_written, assert_one_unit_per_axis, rms, run

SETTLE_S = 2.5


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    return run("backstepping", tmp_path_factory)


def _after(run, name_or_array):
    r = run.result
    a = r.signal(name_or_array) if isinstance(name_or_array, str) else name_or_array
    return a[r.t_s >= SETTLE_S]


def test_the_note_is_printed_and_written_and_the_panels_keep_one_unit_per_axis(demo):
    assert_note_printed_and_written(demo)
    assert_one_unit_per_axis(demo)
    assert demo.facts["settle_s"] == SETTLE_S


def test_the_recorded_errors_are_the_papers_z3_and_z4(demo):
    r = demo.runs["arc"].result
    x3, x4 = r.x[:, 2], r.x[:, 3]
    assert np.array_equal(r.signal("z3"), x3 - r.signal("alpha2"))  # z3 = x3 - alpha2
    # z4 = x4 - alpha3 but for the anti-windup state xi the kernel subtracts from x4
    gap = np.abs(r.signal("z4") - (x4 - r.signal("alpha3")))
    assert gap.max() < 0.1 * rms(_after(demo.runs["arc"], "z4"))
    # xi winds only while the command is saturated
    assert (gap.max() > 0) == (demo.runs["arc"].metrics.saturation_fraction > 0)


def test_x3_follows_alpha2(demo):
    run = demo.runs["arc"]
    ratio = rms(_after(run, "z3")) / rms(_after(run, "alpha2"))
    assert ratio < backstepping.FOLLOWS_SHARE
    assert f"x3 follows alpha2: RMS z3 is {rms(_after(run, 'z3')) * 1e3:.2f} mm, {100 * ratio:.1f} % of" in demo.note


def test_x4_does_not_follow_alpha3(demo):
    run = demo.runs["arc"]
    r = run.result
    z4, x4 = rms(_after(run, "z4")), rms(_after(run, r.x[:, 3]))
    assert z4 > x4
    assert np.max(np.abs(r.signal("alpha3"))) > 5 * np.max(np.abs(r.x[:, 3]))
    assert f"{z4 / x4:.1f} times x4's own RMS" in demo.note and "- x4 does not follow alpha3:" in demo.note


def test_whether_x4_follows_the_time_derivative_of_alpha2_is_read_from_the_run(demo):
    run = demo.runs["arc"]
    r = run.result
    gap = rms(_after(run, r.x[:, 3] - np.gradient(r.signal("alpha2"), r.t_s)))
    share = gap / rms(_after(run, r.x[:, 3]))
    verb = "follows" if share < backstepping.FOLLOWS_SHARE else "does not follow"
    assert f"- x4 {verb} the time derivative of alpha2" in demo.note
    assert f"is {gap:.3f} m/s, {100 * share:.0f} % of x4's RMS" in demo.note


def test_the_step2_feedback_formula_is_the_kernels_alpha3s():
    s = SCENARIOS["paper"]
    ctrl = build_controller(s, "arc")
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = tuple(rng.uniform(-0.02, 0.02, 4))
        o = ctrl.evaluate(x, s.reference(rng.uniform(0, 4)), tuple(rng.uniform(0, 2, 6)))
        assert backstepping._step2_feedback(s, np.array(o["z3"])) == pytest.approx(o["alpha3s"], rel=1e-12, abs=1e-15)


def test_z4_is_step2s_feedback_on_z3_turned_around(demo):
    run = demo.runs["arc"]
    feedback = backstepping._step2_feedback(run.scenario, run.result.signal("z3"))
    corr = np.corrcoef(_after(run, "z4"), -_after(run, feedback))[0, 1]
    assert corr > 0.5
    assert rms(_after(run, feedback)) > rms(_after(run, run.result.x[:, 3]))
    assert f"correlation {corr:.3f}" in demo.note
    assert ("So z4 mirrors" in demo.note) == (corr > backstepping.MIRRORS_CORRELATION)


def test_what_a_smaller_k3_does_is_read_from_the_run(demo):
    tuned, low = demo.runs["arc"], demo.runs[demo.facts["low_label"]]
    assert low.scenario.arc.k3 == tuned.scenario.arc.k3 / 4
    change = {n: abs(rms(_after(low, n)) / rms(_after(tuned, n)) - 1) for n in ("z3", "z1")}
    z4_moves = "falls" if rms(_after(low, "z4")) < rms(_after(tuned, "z4")) else "rises"
    assert f"RMS z4 {z4_moves} to {rms(_after(low, 'z4')):.3f} m/s" in demo.note
    assert f"change by {100 * change['z3']:.0f} % and {100 * change['z1']:.0f} %" in demo.note
    barely = max(change.values()) < backstepping.BARELY_MOVES_SHARE
    worse = rms(_after(low, "z1")) > rms(_after(tuned, "z1"))
    assert ("not by an error the output pays for" in demo.note) == barely
    assert ("keeps z3, and with it z1, small" in demo.note) == (not barely and worse)
    assert ("the smaller gain tracks better" in demo.note) == (not barely and not worse)


def test_the_docs_page_quotes_this_note(demo):
    assert_docs_quote(demo, "backstepping")
