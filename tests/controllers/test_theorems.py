"""Theorems 1 and 2 of the paper, checked on plants where their assumptions hold.

The design model (4) is made exact in the engine: MuJoCo's frictionloss is off and the plant's
Coulomb friction is Ff S_f(v), applied as a joint force at every integrator stage; only the
parameters (b, Ff, Delta_n) are unknown. Theorem 1 adds a bounded time-varying Delta-tilde.

`python -m tests.controllers.test_theorems` prints the numbers docs/theorems.md quotes.
"""

from __future__ import annotations

import math

import numpy as np

from fosc_mj import EngineOptions, Plant
from fosc_mj.controllers.arc import ArcController, ArcGains, ThetaBounds
from fosc_mj.controllers.reference import PointToPoint
from fosc_mj.sim.simulation import Simulation
from research.estimates_study import DESIGN_EXACT_ARC, DESIGN_EXACT_BOUNDS, DESIGN_EXACT_WIDTH_M_PER_S

WIDTH = DESIGN_EXACT_WIDTH_M_PER_S  # m/s, the width of S_f in plant and controller alike
FF = 1.034126  # N, the default Coulomb level of both carts


def smooth_friction(extra=lambda t: (0.0, 0.0)):
    def forces(t, x):
        d1, d2 = extra(t)
        return (-FF * math.tanh(x[1] / WIDTH) - d1, -FF * math.tanh(x[3] / WIDTH) - d2)

    return forces


def design_model_plant(timestep_s=1e-3, **kw) -> Plant:
    return Plant(
        engine=EngineOptions(timestep_s=timestep_s),
        coulomb_cart1_n=0.0,
        coulomb_cart2_n=0.0,
        disturbance_cart1_n=0.3,
        disturbance_cart2_n=-0.4,
        **kw,
    )


def test_theorem2_parametric_uncertainty_only_gives_asymptotic_tracking():
    """The paper's structure (measured-state compensation) with bounded tanh robust terms."""
    gains, bounds = DESIGN_EXACT_ARC, DESIGN_EXACT_BOUNDS
    plant = design_model_plant(voltage_limit_v=100.0)
    result = Simulation(
        plant, ArcController(gains=gains, bounds=bounds), PointToPoint(), duration_s=20.0,
        plant_forces=smooth_friction(),
    ).run()  # fmt: skip
    e = np.abs(result.tracking_error_m)
    windows = [float(e[(result.t_s >= a) & (result.t_s < a + 5.0)].max()) for a in (0.0, 5.0, 10.0, 15.0)]
    assert all(later < earlier for earlier, later in zip(windows, windows[1:], strict=False)), windows
    assert windows[0] / windows[3] >= 5.0, windows


def test_theorem1_v4_stays_under_its_bound_with_rigorous_robust_terms():
    """V4(t) <= exp(-lambda t) V4(0) + eps_V / lambda (1 - exp(-lambda t)) (eq. 31, sign corrected).

    Rigorous robust terms (h from Omega_theta and delta_i) make the gains grow like 1/eps^5 through
    the three steps; with eps_i = 0.1 the loop needs a 0.2 ms control period (at 0.5 ms it diverges,
    docs/theorems.md). Delta-tilde: a time-varying force of 0.05 N on each cart.
    """
    m1, m2 = 1.039, 2.0911
    disturbance = 0.05
    width = 0.05
    gains = ArcGains(
        k1=10, k2=10, k3=10, k4=10, w3=125.0, w4=1.25, gamma=(0.1,) * 6, friction_sign_width_m_per_s=width,
        robust="rigorous", eps2=0.1, eps3=0.1, eps4=0.1, delta1=disturbance / m1, delta2=disturbance / m2,
    )  # fmt: skip
    truth = (2.0, FF, 0.0, 3.0, FF, 0.0)
    bounds = ThetaBounds(
        lower=tuple(v - 0.3 for v in truth),
        upper=tuple(v + 0.3 for v in truth),
        initial=(2.15, FF - 0.15, 0.0, 2.85, FF + 0.15, 0.0),
    )

    def forces(t, x):  # Coulomb friction as Ff S_f(v) plus the bounded Delta-tilde
        return (
            -FF * math.tanh(x[1] / width) - disturbance * math.sin(7 * t),
            -FF * math.tanh(x[3] / width) - disturbance * math.cos(5 * t),
        )

    period = 2e-4
    plant = Plant(
        engine=EngineOptions(timestep_s=period), coulomb_cart1_n=0.0, coulomb_cart2_n=0.0, voltage_limit_v=1e6
    )
    result = Simulation(
        plant, ArcController(gains=gains, bounds=bounds), PointToPoint(), duration_s=4.0, control_period_s=period,
        plant_forces=forces, initial_state=(0.0005, 0.0, 0.0, 0.0),
    ).run()  # fmt: skip
    assert not result.diverged
    v4 = result.signal("V4")
    lam, eps_v = gains.lambda_v, gains.epsilon_v
    bound = np.exp(-lam * result.t_s) * v4[0] + eps_v / lam * (1 - np.exp(-lam * result.t_s))
    assert v4[0] > 0
    assert np.all(v4 <= bound), float(np.max(v4 - bound))


# Theorem 1 where it bites: Omega_theta shrunk to +-1e-3 (SI units) around the truth, theta_hat(0) =
# theta, so the rigorous h_i are little more than the disturbance bounds delta_i, and the
# disturbance uses all of its bound. A disturbance of 0.5 N on each cart, eps2 tight: V4 comes within a factor 3 of
# the bound; twice the assumed delta breaks Assumption 1 and V4 leaves the bound, without diverging.
BITES_DELTA_N = 0.5  # N, the bound delta_i m_i the controller is told
BITES_TRANSIENT_S = 0.5  # s: from here on exp(-lambda t) V4(0) < 5e-5 of V4(0) (lambda = 20 /s)


def theorem1_ratio(disturbance_n: float, duration_s: float = 1.5) -> tuple[float, bool]:
    """max over t >= BITES_TRANSIENT_S of V4 / bound on the tight configuration, with a time-varying
    force of amplitude `disturbance_n` on each cart, and whether the run diverged."""
    m1, m2, width, period = 1.039, 2.0911, 0.05, 2e-4
    gains = ArcGains(
        k1=10, k2=10, k3=10, k4=10, w3=125.0, w4=1.25, gamma=(0.1,) * 6, friction_sign_width_m_per_s=width,
        robust="rigorous", eps2=0.02, eps3=0.1, eps4=0.1, delta1=BITES_DELTA_N / m1, delta2=BITES_DELTA_N / m2,
    )  # fmt: skip
    truth = (2.0, FF, 0.0, 3.0, FF, 0.0)
    bounds = ThetaBounds(lower=tuple(v - 1e-3 for v in truth), upper=tuple(v + 1e-3 for v in truth), initial=truth)

    def forces(t, x):
        return (
            -FF * math.tanh(x[1] / width) - disturbance_n * math.sin(7 * t),
            -FF * math.tanh(x[3] / width) - disturbance_n * math.cos(5 * t),
        )

    plant = Plant(
        engine=EngineOptions(timestep_s=period), coulomb_cart1_n=0.0, coulomb_cart2_n=0.0, voltage_limit_v=1e6
    )
    result = Simulation(
        plant, ArcController(gains=gains, bounds=bounds), PointToPoint(), duration_s=duration_s,
        control_period_s=period, plant_forces=forces, initial_state=(0.0005, 0.0, 0.0, 0.0),
    ).run()  # fmt: skip
    v4, t = result.signal("V4"), result.t_s
    lam, eps_v = gains.lambda_v, gains.epsilon_v
    bound = np.exp(-lam * t) * v4[0] + eps_v / lam * (1 - np.exp(-lam * t))
    late = t >= BITES_TRANSIENT_S
    assert late.sum() > 1000  # the window holds the run after its transient
    return float(np.max(v4[late] / bound[late])), result.diverged


def test_theorem1_bound_is_nearly_reached_when_the_disturbance_uses_its_bound():
    ratio, diverged = theorem1_ratio(BITES_DELTA_N)
    assert not diverged
    assert 1 / 3 < ratio <= 1.0, ratio  # within a factor 3 of the bound, and under it


def test_theorem1_bound_fails_when_the_disturbance_exceeds_the_assumed_delta():
    """The negative control: the same loop with a disturbance of twice delta (Assumption 1 broken)."""
    ratio, diverged = theorem1_ratio(2 * BITES_DELTA_N)
    assert not diverged  # a bounded run: the bound is violated, the loop is not lost
    assert ratio > 1.2, ratio


if __name__ == "__main__":
    for scale in (1.0, 2.0):
        ratio, diverged = theorem1_ratio(scale * BITES_DELTA_N)
        after = f"after {BITES_TRANSIENT_S} s"
        print(f"disturbance {scale:g} x delta: max V4/bound {after} = {ratio:.3f}, diverged {diverged}")
