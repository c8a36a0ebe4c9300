"""DIARC's estimates over held-out plants (research.diarc_estimates, docs/diarc.md): on `paper`
under hard stiction the point-to-point move leaves b2 unidentified and the multisine identifies it."""

from __future__ import annotations

import pytest

from fosc_mj.scenario import SCENARIOS
from research import diarc_estimates


@pytest.fixture(scope="module")
def paper():
    rows, nominal = diarc_estimates.measure(names=("paper",), count=8, workers=2)
    return {(r.stiction, r.reference): r for r in rows}, nominal


def test_the_b2_it_is_judged_against_carries_the_back_emf_mismatch():
    s = SCENARIOS["paper"].replace(mismatch={"motor_back_emf_damping_n_s_per_m": 1.2})
    truth = diarc_estimates._truth(s)
    a2 = s.plant.motor_back_emf_damping_n_s_per_m
    assert truth["b2"] == pytest.approx(s.engine_plant.damping_cart2_n_s_per_m + 0.2 * a2)
    assert truth["b1"] == s.engine_plant.damping_cart1_n_s_per_m


def test_under_hard_stiction_the_move_leaves_b2_unidentified_and_the_multisine_identifies_it(paper):
    rows, nominal = paper
    assert abs(nominal[("paper", "hard", "point_to_point")]["b2"]) > diarc_estimates.WITHIN
    assert abs(nominal[("paper", "hard", "multisine")]["b2"]) < diarc_estimates.WITHIN
    move, multisine = rows[("hard", "point_to_point")], rows[("hard", "multisine")]
    assert multisine.median_error["b2"] < move.median_error["b2"]
    assert multisine.within["b2"] > move.within["b2"]


def test_under_hard_stiction_b1_is_not_identified_on_any_reference(paper):
    rows, nominal = paper
    for reference in diarc_estimates.REFERENCES:
        assert abs(nominal[("paper", "hard", reference)]["b1"]) > diarc_estimates.WITHIN, reference
        assert rows[("hard", reference)].median_error["b1"] > diarc_estimates.WITHIN, reference


def test_the_coulomb_terms_are_identified_on_every_reference(paper):
    rows, _ = paper
    for row in rows.values():
        assert row.tracking == row.cases
        assert row.within["Ff1"] >= 0.5 and row.within["Ff2"] >= 0.5, row


def test_the_table_prints_every_row_with_its_nominal_error(paper):
    rows, nominal = paper
    text = diarc_estimates.table(list(rows.values()), nominal)
    assert text.count("\n") == 1 + len(rows)
    r = rows[("hard", "multisine")]
    assert f"| paper | hard | multisine | {r.tracking}/{r.cases} |" in text
    assert f"{100 * nominal[('paper', 'hard', 'multisine')]['b2']:+.0f}" in text
