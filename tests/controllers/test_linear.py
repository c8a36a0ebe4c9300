"""The linear baselines' anti-windup (conditional integration, controllers.formulas.integral_step)."""

from __future__ import annotations

import numpy as np
import pytest

from fosc_mj.controllers import formulas
from fosc_mj.controllers.base import DesignModel
from fosc_mj.controllers.feedforward import FlatFeedforward
from fosc_mj.controllers.linear import LqrController, LqrWeights, PidController, PidGains
from fosc_mj.errors import ConfigError
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import SCENARIOS, apply_settings


def _samples(n=500, seed=11):
    """States and references, one in ten far enough off to drive the command beyond 6 V."""
    rng = np.random.default_rng(seed)
    for k in range(n):
        scale = 30.0 if k % 10 == 0 else 1.0
        x = tuple(rng.normal(0, [0.01, 0.05, 0.01, 0.05]) * scale)
        yield x, tuple(rng.normal(0, [0.01, 0.05, 0.5, 5.0, 50.0]))


def _ff(model: DesignModel, b1: float, b2: float, ref) -> tuple[float, ...]:
    """The flat desired state and voltage, written out from the docstring of flat_feedforward."""
    m1, m2, k, a1, a2 = model.m1_kg, model.m2_kg, model.k_n_per_m, model.a1_n_per_v, model.a2_n_s_per_m
    r0, r1, r2, r3, r4 = ref
    y2 = r0 + (m1 * r2 + b1 * r1) / k
    y2d = r1 + (m1 * r3 + b1 * r2) / k
    y2dd = r2 + (m1 * r4 + b1 * r3) / k
    return r0, r1, y2, y2d, (m2 * y2dd + (a2 + b2) * y2d + k * (y2 - r0)) / a1


def test_pid_without_anti_windup_is_the_plain_law_exactly():
    model, g = DesignModel(), PidGains(anti_windup=False)
    ctrl = PidController(model, g)
    integral = 0.0
    for x, ref in _samples():
        u, sig = ctrl.sample(0.0, x, ref, 1e-3)
        e, e_dot = ref[0] - x[0], ref[1] - x[1]
        u_ff = _ff(model, 2.0, 3.0, ref)[4]
        assert u == u_ff + g.kp_v_per_m * e + g.ki_v_per_m_s * integral + g.kd_v_s_per_m * e_dot
        integral = integral + 1e-3 * e
        assert ctrl.integral == integral and sig == (e, sig[1], u_ff)


def test_lqr_without_anti_windup_is_the_plain_law_exactly():
    model = DesignModel()
    ctrl = LqrController(model, LqrWeights(anti_windup=False))
    K = ctrl.gain
    integral, saturated = 0.0, 0
    for x, ref in _samples():
        u, _ = ctrl.sample(0.0, x, ref, 1e-3)
        xd1, xd2, xd3, xd4, u_ff = _ff(model, 2.0, 3.0, ref)
        z1 = x[0] - xd1
        feedback = K[0] * z1 + K[1] * (x[1] - xd2) + K[2] * (x[2] - xd3) + K[3] * (x[3] - xd4) + K[4] * integral
        assert u == u_ff - feedback
        integral = integral + 1e-3 * z1
        assert ctrl.integral == integral
        saturated += abs(u) > model.voltage_limit_v
    assert saturated > 20  # the comparison covers saturated samples: no hidden clamp there


@pytest.mark.parametrize(
    ("u", "u_rate", "moves"),
    [
        (7.0, 1.0, False),  # beyond +6 V and the integral pushes further out: held
        (7.0, -1.0, True),  # beyond +6 V, the integral pulls back in: integrates
        (-7.0, -1.0, False),
        (-7.0, 1.0, True),
        (5.9, 1.0, True),  # inside the limit: always integrates
        (-5.9, -1.0, True),
    ],
)
def test_conditional_integration_holds_only_the_step_that_deepens_saturation(u, u_rate, moves):
    held = formulas.integral_step(0.5, 2.0, u_rate, u, 1e-3, 6.0, 1)
    assert held == (0.5 + 1e-3 * 2.0 if moves else 0.5)
    assert formulas.integral_step(0.5, 2.0, u_rate, u, 1e-3, 6.0, 0) == 0.5 + 1e-3 * 2.0  # off: plain


def test_the_anti_windup_reads_the_design_limit():
    """The same command (about 4 V, the integral pushing it up) is held against a 3 V design
    limit and integrates against 6 V."""
    ref = (0.0, 0.0, 0.0, 0.0, 0.0)
    for limit, moves in ((3.0, False), (6.0, True)):
        gains = PidGains(kp_v_per_m=1.0, ki_v_per_m_s=1.0, kd_v_s_per_m=1e-6)
        ctrl = PidController(DesignModel(voltage_limit_v=limit), gains)
        ctrl.integral = 4.0
        u, _ = ctrl.sample(0.0, (-0.01, 0.0, 0.0, 0.0), ref, 1e-3)  # e = +0.01 m
        assert 3.0 < u < 6.0
        assert (ctrl.integral != 4.0) == moves


@pytest.mark.parametrize(
    ("scenario", "controller", "integral_ratio", "error_ratio"),
    [("sinusoid", "lqr", 0.01, 0.2), ("p2p_fast", "pid", 0.5, 0.95)],
)
def test_on_a_saturating_run_the_integrator_stays_bounded_and_the_error_smaller(
    scenario, controller, integral_ratio, error_ratio
):
    runs = {}
    for aw in ("true", "false"):
        # the hand-set gains the tuning studies started from: they saturate there for long stretches
        base = SCENARIOS[scenario].replace(**{controller: {"lqr": LqrWeights(), "pid": PidGains()}[controller]})
        s = apply_settings(base, [f"{controller}.anti_windup={aw}", "duration_s=8.0"])
        r = run_scenario(s, controller).result
        assert not r.diverged
        runs[aw] = r
    on, off = runs["true"], runs["false"]
    assert np.mean(np.abs(off.u_command_v) > 6.0) > 0.4  # both runs spend long stretches saturated
    i = list(on.signal_names).index("e_integral")
    assert np.max(np.abs(on.signals[:, i])) < integral_ratio * np.max(np.abs(off.signals[:, i]))
    e_on, e_off = (np.max(np.abs(r.ref[:, 0] - r.x[:, 0])) for r in (on, off))
    assert e_on < error_ratio * e_off  # the overshoot the wound-up integrator adds is gone


@pytest.mark.parametrize("section", ["pid", "lqr"])
def test_anti_windup_takes_only_a_boolean(section):
    with pytest.raises(ConfigError, match=f"{section}.anti_windup"):
        apply_settings(SCENARIOS["paper"], [f"{section}.anti_windup=1"])


def test_flat_feedforward_in_these_tests_is_the_formula():
    model, ref = DesignModel(), (0.01, 0.02, 0.3, 4.0, 50.0)
    ff = FlatFeedforward(model, 2.0, 3.0)
    np.testing.assert_allclose(formulas.flat_feedforward(*ff.constants, *ref), _ff(model, 2.0, 3.0, ref), rtol=1e-14)
