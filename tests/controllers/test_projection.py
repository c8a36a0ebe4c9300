"""P1: the discontinuous projection (5) keeps every estimate in Omega_theta, whatever tau is."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from fosc_mj.controllers.formulas import clamp
from fosc_mj.controllers.projection import proj, projected_step

finite = st.floats(-1e6, 1e6, allow_nan=False)


@st.composite
def bounded_estimates(draw):
    lo = [draw(st.floats(-10, 10)) for _ in range(6)]
    hi = [a + draw(st.floats(0, 10)) for a in lo]
    theta = [draw(st.floats(a, b)) for a, b in zip(lo, hi, strict=True)]
    return theta, lo, hi


@settings(max_examples=300, deadline=None)
@given(bounded_estimates(), st.lists(finite, min_size=6, max_size=6), st.floats(1e-5, 1.0))
def test_projected_step_never_leaves_the_bounds(estimate, rate, dt):
    theta, lo, hi = estimate
    for _ in range(5):
        theta = projected_step(theta, rate, dt, lo, hi)
        assert all(a <= th <= b for a, th, b in zip(lo, theta, hi, strict=True))


@settings(max_examples=300, deadline=None)
@given(bounded_estimates(), st.lists(finite, min_size=6, max_size=6))
def test_proj_zeroes_only_rates_that_push_out_through_an_active_bound(estimate, rate):
    theta, lo, hi = estimate
    theta = [lo[0], hi[1], *theta[2:]]  # put two estimates on a bound
    out = proj(theta, rate, lo, hi)
    for th, r, o, a, b in zip(theta, rate, out, lo, hi, strict=True):
        pushes_out = (th >= b and r > 0) or (th <= a and r < 0)
        assert o == (0.0 if pushes_out else r)


def test_p2_the_projection_never_adds_energy():
    """P2: theta_tilde' (Gamma^-1 Proj(Gamma tau) - tau) <= 0 for theta in Omega_theta."""
    lo, hi = [0.0] * 6, [1.0] * 6
    theta_hat = [0.0, 1.0, 0.5, 0.0, 1.0, 0.2]
    gamma = [2.0, 3.0, 1.0, 5.0, 1.0, 4.0]
    for theta in ([0.3] * 6, [0.0] * 6, [1.0] * 6):
        for tau in ([-1.0, 1.0, 2.0, 3.0, -4.0, 0.5], [1.0, -1.0, -2.0, -3.0, 4.0, -0.5]):
            projected = proj(theta_hat, [g * t for g, t in zip(gamma, tau, strict=True)], lo, hi)
            value = sum(
                (th_hat - th) * (p / g - t)
                for th_hat, th, p, g, t in zip(theta_hat, theta, projected, gamma, tau, strict=True)
            )
            assert value <= 0.0


def test_a_nan_rate_leaves_a_nan_estimate_the_bounds_never_hide_it():
    """The clamp is written as the C loop's (ternaries, not min/max): a NaN stays visible on both paths."""
    stepped = projected_step([0.5, 0.0], [math.nan, 1.0], 1e-3, [0.0, 0.0], [1.0, 1.0])
    assert math.isnan(stepped[0]) and stepped[1] == 1e-3
    assert clamp(-0.0, 0.0, 1.0) == 0.0 and clamp(2.0, 0.0, 1.0) == 1.0 and clamp(-2.0, 0.0, 1.0) == 0.0
