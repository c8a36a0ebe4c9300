"""`demo robustness`: Coulomb friction x1 .. x3 on hard stiction; each statement of its note
asserted on its own runs (the paper's experiment, 20 s)."""

from __future__ import annotations

import numpy as np
import pytest

from fosc_mj.scenario.variants import with_stiction
from tests.demo_support import assert_docs_quote, assert_note_printed_and_written, assert_one_unit_per_axis, run


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    return run("robustness", tmp_path_factory)


def _e_final_mm(run):  # the largest |z1| over the final window, from the buffers
    r = run.result
    return 1e3 * np.max(np.abs(r.tracking_error_m[r.t_s >= r.t_s[-1] + r.control_period_s - 5.0 - 1e-9]))


def test_the_note_is_printed_and_written_and_the_panels_keep_one_unit_per_axis(demo):
    assert_note_printed_and_written(demo)
    assert_one_unit_per_axis(demo)


def test_the_friction_is_scaled_and_nothing_else(demo):
    nominal = demo.runs["friction_x1"].scenario
    for label, r in demo.runs.items():
        f = float(label.removeprefix("friction_x"))
        assert r.scenario.plant.coulomb_cart1_n == pytest.approx(f * nominal.plant.coulomb_cart1_n)
        assert r.scenario.plant.coulomb_cart2_n == pytest.approx(f * nominal.plant.coulomb_cart2_n)
        assert r.scenario.arc == nominal.arc and r.scenario.theta_bounds == nominal.theta_bounds
        assert with_stiction(nominal, "hard") == r.scenario.replace(plant=nominal.plant)  # hard stiction, once


def test_e_final_grows_with_the_factor_and_the_note_says_where_it_doubles(demo):
    factors = [float(label.removeprefix("friction_x")) for label in demo.runs]
    e_f = [_e_final_mm(run) for run in demo.runs.values()]
    assert e_f == pytest.approx([1e3 * run.metrics.e_final_max_m for run in demo.runs.values()], rel=1e-12)
    assert e_f[-1] > 2 * e_f[0]  # three times the friction costs ARC's final error
    grows = all(a < b for a, b in zip(e_f, e_f[1:], strict=False))
    assert ("e_F grows with the factor" in demo.note) == grows
    first = next(f for f, e in zip(factors, e_f, strict=True) if e >= 2 * e_f[0])
    assert f"first reaches twice its nominal value at {first:g}x" in demo.note
    for f, e in zip(factors, e_f, strict=True):
        assert f"| {f:g} | {e:.4f} | {e / e_f[0]:.1f} |" in demo.note


def test_every_run_still_tracks(demo):
    assert [run.metrics.outcome for run in demo.runs.values()] == ["tracking"] * 5


def test_the_docs_page_quotes_this_note(demo):
    assert_docs_quote(demo, "robustness")
