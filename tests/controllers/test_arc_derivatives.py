"""Every backstepping partial derivative the generated kernel uses equals a central finite difference."""

from __future__ import annotations

import numpy as np
import pytest

from fosc_mj.controllers.arc import ArcController, ArcGains, ThetaBounds
from fosc_mj.controllers.reference import MultiSine

REFERENCE = MultiSine()


def richardson(f, x0: float, h: float) -> float:
    """Central difference with one Richardson step: truncation error O(h^4)."""

    def central(step):
        return (f(x0 + step) - f(x0 - step)) / (2 * step)

    return (4 * central(h / 2) - central(h)) / 3


def random_points(rng, n):
    for _ in range(n):
        x = (rng.uniform(-0.02, 0.02), rng.uniform(-0.1, 0.1), rng.uniform(-0.02, 0.02), rng.uniform(-0.1, 0.1))
        theta = tuple(rng.uniform(lo, hi) for lo, hi in zip((0, 0, -1, 0, 0, -1), (5, 2, 1, 5, 2, 1), strict=True))
        yield x, theta, rng.uniform(0.0, 10.0)


def controller(robust: str) -> ArcController:
    gains = ArcGains(robust=robust, w3=125.0, w4=1250.0, c_phi2=1e-4, c_phi4=1e-3, friction_sign_width_m_per_s=0.02)
    return ArcController(gains=gains, bounds=ThetaBounds())


def assert_close(analytic: float, numeric: float, what: str, scale: float) -> None:
    # relative error < 1e-6, measured against the size of the quantity's typical partials
    assert abs(analytic - numeric) <= 1e-6 * max(abs(analytic), scale), f"{what}: {analytic!r} vs FD {numeric!r}"


def along_state(ctrl, x, ref, theta, alpha, i):
    def f(v):
        xs = list(x)
        xs[i] = v
        return ctrl.evaluate(tuple(xs), ref, theta)[alpha]

    return f


def along_theta(ctrl, x, ref, theta, alpha, j):
    def f(v):
        th = list(theta)
        th[j] = v
        return ctrl.evaluate(x, ref, tuple(th))[alpha]

    return f


def along_time(ctrl, x, theta, alpha):
    return lambda s: ctrl.evaluate(x, REFERENCE(s), theta)[alpha]


@pytest.mark.parametrize("robust", ["linear", "rigorous"])
@pytest.mark.parametrize("alpha", ["alpha2", "alpha3"])
def test_state_and_parameter_partials_match_finite_differences(robust, alpha):
    ctrl = controller(robust)
    rng = np.random.default_rng(11)
    order = "2" if alpha == "alpha2" else "3"
    states = ("x1", "x2") if alpha == "alpha2" else ("x1", "x2", "x3")
    for x, theta, t in random_points(rng, 8):
        ref = REFERENCE(t)
        out = ctrl.evaluate(x, ref, theta)
        scale = max(abs(out[f"da{order}_d{s}"]) for s in states)
        for i, name in enumerate(states):
            numeric = richardson(along_state(ctrl, x, ref, theta, alpha, i), x[i], 1e-5)
            assert_close(out[f"da{order}_d{name}"], numeric, f"d{alpha}/d{name}", scale)
        # alpha2 is the virtual control of x3 and alpha3 that of x4: neither depends on x4.
        bumped = (x[0], x[1], x[2], x[3] + 0.05)
        assert ctrl.evaluate(bumped, ref, theta)[alpha] == out[alpha]
        for j in range(6):
            numeric = richardson(along_theta(ctrl, x, ref, theta, alpha, j), theta[j], 1e-4)
            assert_close(out[f"da{order}_dth{j + 1}"], numeric, f"d{alpha}/dtheta{j + 1}", max(scale, 1e-3))


@pytest.mark.parametrize("robust", ["linear", "rigorous"])
@pytest.mark.parametrize("alpha", ["alpha2", "alpha3"])
def test_time_partials_match_finite_differences_along_the_reference(robust, alpha):
    ctrl = controller(robust)
    rng = np.random.default_rng(5)
    order = "2" if alpha == "alpha2" else "3"
    for x, theta, t in random_points(rng, 8):
        out = ctrl.evaluate(x, REFERENCE(t), theta)
        numeric = richardson(along_time(ctrl, x, theta, alpha), t, 1e-3)
        assert_close(out[f"da{order}_dt"], numeric, f"d{alpha}/dt", 1e-3)


def test_alpha2_depends_on_the_cart1_estimates_only():
    ctrl = controller("linear")
    out = ctrl.evaluate((0.01, 0.02, 0.0, 0.03), REFERENCE(1.0), (1, 1, 0.1, 2, 1, 0.2))
    assert out["da2_dth4"] == out["da2_dth5"] == out["da2_dth6"] == 0.0
