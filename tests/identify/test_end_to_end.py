"""The loop a user runs: a hidden rig's log, its twin, gains tuned on the twin, judged on the rig.

At a reduced size (a 20 s log, 12 trials on the nominal case and 2 training cases, 3 held-out
moves, LQR-I); docs/identify.md measures ARC and LQR-I with the protocol's budget (`make bench-twin`)."""

from __future__ import annotations

import pytest

from benchmarks.twin import measure


@pytest.mark.slow
def test_gains_tuned_on_the_twin_do_on_the_hidden_rig_what_gains_tuned_on_it_do():
    figures = measure(12, 20.0, 3, controllers=("lqr",), training=("--training", "2"))
    assert max(abs(error) for error in figures["errors"].values()) < 0.01  # the twin: within 1 % everywhere
    rows = figures["controllers"]["lqr"]
    assert rows["within_10_percent_of_hidden"], rows  # within 10 % (median RMS z1) of the hidden-tuned gains
    assert rows["better_than_nominal"], rows  # and better than the gains tuned on the nominal plant
