"""Reference trajectories are smooth to 4th order: each derivative is the derivative of the one before."""

from __future__ import annotations

import numpy as np
import pytest

from fosc_mj.controllers.reference import FilteredStep, MultiSine, PointToPoint, Setpoint, Sinusoid, reference_table
from fosc_mj.errors import ConfigError

REFERENCES = [
    Sinusoid(),
    MultiSine(),
    PointToPoint(),
    FilteredStep(),
    FilteredStep(order=7, cutoff_rad_per_s=3.0),
    Sinusoid(ramp_s=1.5),
    MultiSine(ramp_s=1.0),
]


@pytest.mark.parametrize("reference", REFERENCES, ids=lambda r: type(r).__name__)
def test_each_derivative_is_the_numerical_derivative_of_the_previous(reference):
    h = 1e-5
    for t in np.random.default_rng(1).uniform(0.0, 12.0, 40):
        lo, hi, mid = reference(t - h), reference(t + h), reference(t)
        for order in range(4):
            numeric = (hi[order] - lo[order]) / (2 * h)
            scale = max(1.0, abs(mid[order + 1])) if order < 3 else max(10.0, abs(mid[4]))
            assert abs(numeric - mid[order + 1]) < 1e-5 * scale, (t, order)


@pytest.mark.parametrize("reference", REFERENCES, ids=lambda r: type(r).__name__)
def test_derivatives_up_to_fourth_order_are_continuous(reference):
    t = np.linspace(0.0, 12.0, 120001)
    values = np.array([reference(s) for s in t])
    jumps = np.max(np.abs(np.diff(values, axis=0)), axis=0)
    spans = np.ptp(values, axis=0) + 1e-12
    assert np.all(jumps < 2e-2 * spans), jumps / spans


def test_point_to_point_holds_and_returns():
    p = PointToPoint(distance_m=0.04, move_s=1.0, hold_s=1.0)
    assert p(1.5) == (0.04, 0.0, 0.0, 0.0, 0.0)
    assert p(3.5) == (0.0, 0.0, 0.0, 0.0, 0.0)
    assert p(0.5)[0] == pytest.approx(0.02)


def test_filtered_step_starts_at_rest_and_settles_at_the_amplitude():
    f = FilteredStep(amplitude_m=0.02, step_time_s=0.5)
    assert f(0.0) == (0.0, 0.0, 0.0, 0.0, 0.0)
    assert f(30.0)[0] == pytest.approx(0.02, rel=1e-9)


@pytest.mark.parametrize(
    ("factory", "message"),
    [
        (lambda: FilteredStep(order=3), "reference.order = 3 is invalid"),
        (lambda: PointToPoint(polynomial_order=5), "not smooth to 4th order"),
        (lambda: PointToPoint(move_s=0.0), "reference.move_s = 0.0"),
        (lambda: Sinusoid(frequency_hz=-1.0), "reference.frequency_hz"),
        (lambda: MultiSine(amplitudes_m=(0.01,), frequencies_hz=(1.0, 2.0), phases_rad=(0.0,)), "same non-zero length"),
    ],
)
def test_references_not_smooth_to_4th_order_or_malformed_are_rejected(factory, message):
    with pytest.raises(ConfigError, match=message):
        factory()


def test_a_ramped_sinusoid_starts_at_rest_and_joins_the_plain_one():
    ref = Sinusoid(phase_rad=0.3, ramp_s=1.0)
    assert ref(0.0) == (0.0, 0.0, 0.0, 0.0, 0.0)
    assert ref(2.5) == Sinusoid(phase_rad=0.3)(2.5)


@pytest.mark.parametrize(
    "reference", [*REFERENCES, Setpoint(0.3), PointToPoint(0.04, 0.5, 0.5)], ids=lambda r: type(r).__name__
)
def test_the_table_the_compiled_loop_reads_equals_the_reference_bit_for_bit(reference):
    """reference_table (vectorised, evaluated before a native run) against each scalar call: the
    same bits, except that numpy's sin/cos may differ from libm's by an ulp on some CPUs."""
    times = np.add.accumulate(np.concatenate([[0.0], np.full(13000, 1e-3)]))  # MuJoCo's clock
    table = reference_table(reference, times)
    scalar = np.array([reference(t) for t in times])
    if isinstance(reference, (Sinusoid, MultiSine)):
        ulps = np.abs(table - scalar) / (np.spacing(np.abs(scalar).max(axis=0)))  # per column's scale
        assert ulps.max() <= 16
    else:
        np.testing.assert_array_equal(table, scalar)
