"""`demo why_adapt`: every statement of its note, asserted on its own run (the paper's experiment, 20 s)."""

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
    return run("why_adapt", tmp_path_factory)


def _window_rms_mm(run, period_s=2.0):
    r = run.result
    n = int(round(r.t_s[-1] + r.control_period_s) / period_s)
    return [1e3 * rms(r.tracking_error_m[(r.t_s >= i * period_s) & (r.t_s < (i + 1) * period_s)]) for i in range(n)]


def test_the_note_is_printed_and_written_beside_the_figure(demo):
    assert_note_printed_and_written(demo)


def test_arc_tracks_about_ten_times_better_than_drc(demo):
    arc, drc = (1e3 * rms(demo.runs[n].result.tracking_error_m) for n in ("arc", "drc"))
    assert drc / arc > 5
    assert f"{drc / arc:.1f} times smaller" in demo.note


def test_arc_error_shrinks_from_move_to_move_then_repeats_while_drc_stays(demo):
    arc, drc = _window_rms_mm(demo.runs["arc"]), _window_rms_mm(demo.runs["drc"])
    settled = demo.facts["settled_window"]
    assert 1 <= settled < len(arc) // 2
    assert all(a > b for a, b in zip(arc[: settled + 1], arc[1 : settled + 1], strict=False))
    assert all(abs(e / arc[-1] - 1) <= 0.1 for e in arc[settled:])
    assert arc[0] > 3 * arc[-1]
    assert max(drc) / min(drc) < 1.05  # DRC neither learns nor drifts: the same error in every window
    assert f"{arc[0]:.3f} mm" in demo.note and f"{arc[-1]:.3f} mm" in demo.note


def test_ff1_ends_near_its_true_value(demo):
    run = demo.runs["arc"]
    true = run.scenario.engine_plant.coulomb_cart1_n
    end = run.result.signal("theta_hat_Ff1")[-1]
    assert abs(end - true) / true < 0.1
    assert f"Ff1 ends at {end:.3f} N" in demo.note


def test_the_other_estimates_do_not_find_the_plant_values(demo):
    run = demo.runs["arc"]
    p, bounds = run.scenario.engine_plant, run.scenario.theta_bounds
    r = run.result
    b1, b2, ff2, d2 = (r.signal(f"theta_hat_{n}") for n in ("b1", "b2", "Ff2", "Delta2n"))
    assert b1.max() < 0.1 * p.damping_cart1_n_s_per_m
    at_upper = np.mean(b2 >= bounds.upper[3])
    assert abs(b2[-1] - p.damping_cart2_n_s_per_m) > 1.0
    assert abs(ff2[-1] - p.coulomb_cart2_n) > 0.5 * p.coulomb_cart2_n
    on_bound = np.mean((d2 <= bounds.lower[5]) | (d2 >= bounds.upper[5]))
    assert on_bound > 0.05 and p.disturbance_cart2_n == 0.0  # Delta2n leaves its true 0 for a bound
    if round(100 * at_upper):
        assert f"bound {100 * at_upper:.0f} % of the time" in demo.note
    else:
        assert f"(true 3), below its {bounds.upper[3]:g} N s/m bound;" in demo.note
    assert f"bounds {100 * on_bound:.0f} % of the time" in demo.note


def test_drc_keeps_its_estimates_at_zero(demo):
    assert not np.any(demo.runs["drc"].result.signals[:, -6:])


def test_the_figure_draws_the_true_values_beside_the_estimates_one_unit_per_axis(demo):
    assert_one_unit_per_axis(demo)
    p = demo.runs["arc"].scenario.engine_plant
    true = true_lines(demo)
    assert true == {
        f"true b1 = {p.damping_cart1_n_s_per_m:.3g} N s/m": p.damping_cart1_n_s_per_m,
        f"true b2 = {p.damping_cart2_n_s_per_m:.3g} N s/m": p.damping_cart2_n_s_per_m,
        f"true Ff1 = {p.coulomb_cart1_n:.3g} N": p.coulomb_cart1_n,
        f"true Ff2 = {p.coulomb_cart2_n:.3g} N": p.coulomb_cart2_n,
        f"true Delta1n = {p.disturbance_cart1_n:.3g} N": p.disturbance_cart1_n,
        f"true Delta2n = {p.disturbance_cart2_n:.3g} N": p.disturbance_cart2_n,
    }


def test_the_docs_page_quotes_this_note(demo):
    assert_docs_quote(demo, "why_adapt")
