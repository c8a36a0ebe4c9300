"""The closed loop a user would otherwise write: eq. (1)-(2) as an ODE for `scipy.integrate.solve_ivp`.

The plant is the MJCF's physics with Coulomb friction smoothed to Ff tanh(v / width) (an ODE
solver cannot stick); the controller is the very ArcController of a scenario, evaluated
continuously in the right-hand side, with theta_hat (through the projection (5)) and the
anti-windup state xi integrated beside the plant. `benchmarks.bench` times it against `fosc-mj run`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fosc_mj.controllers.formulas import clamp, saturate
from fosc_mj.controllers.projection import proj
from fosc_mj.controllers.reference import reference_table
from fosc_mj.scenario import Scenario, build_controller


@dataclass
class PeerResult:
    t_s: np.ndarray  # (n,) the output instants (the control periods of the scenario)
    x: np.ndarray  # (n, 4)
    tracking_error_m: np.ndarray
    rhs_evaluations: int
    success: bool


def simulate(
    scenario: Scenario,
    *,
    method: str = "RK45",
    rtol: float = 1e-6,
    atol: float = 1e-9,
    friction_width_m_per_s: float = 1e-3,
) -> PeerResult:
    """ARC on the ODE plant over the scenario's duration, output at every control period."""
    from scipy.integrate import solve_ivp

    ctrl = build_controller(scenario, "arc")
    p = scenario.engine_plant
    m1, m2, k = p.mass_cart1_kg, p.mass_cart2_kg, p.spring_stiffness_n_per_m
    b1, b2 = p.damping_cart1_n_s_per_m, p.damping_cart2_n_s_per_m
    f1, f2 = p.coulomb_cart1_n, p.coulomb_cart2_n
    d1, d2 = p.disturbance_cart1_n, p.disturbance_cart2_n
    a1, a2, limit = p.motor_force_per_volt_n_per_v, p.motor_back_emf_damping_n_s_per_m, p.voltage_limit_v
    lo, hi = ctrl.bounds.lower, ctrl.bounds.upper
    reference, width = scenario.reference, friction_width_m_per_s

    def rhs(t: float, y: np.ndarray) -> list[float]:
        x = (y[0], y[1], y[2], y[3])
        theta = [clamp(th, lo_i, h) for th, lo_i, h in zip(y[4:10], lo, hi, strict=True)]
        u, _, rate, xi_rate = ctrl.rates(x, reference(t), theta, y[10])
        v = saturate(u, limit)
        spring = k * (x[2] - x[0])
        acc1 = (spring - b1 * x[1] - f1 * np.tanh(x[1] / width) - d1) / m1
        acc2 = (a1 * v - a2 * x[3] - spring - b2 * x[3] - f2 * np.tanh(x[3] / width) - d2) / m2
        theta_dot = proj(theta, rate or (0.0,) * 6, lo, hi)  # eq. (5), as the sampled controller's
        return [x[1], acc1, x[3], acc2, *theta_dot, xi_rate]

    n = max(1, round(scenario.duration_s / scenario.control_period_s))
    t_eval = np.arange(n) * scenario.control_period_s
    y0 = [*scenario.initial_state, *ctrl.bounds.initial, 0.0]
    sol = solve_ivp(rhs, (0.0, t_eval[-1]), y0, method=method, t_eval=t_eval, rtol=rtol, atol=atol)
    x = sol.y[:4].T
    error = x[:, 0] - reference_table(reference, sol.t)[:, 0]
    return PeerResult(sol.t, x, error, int(sol.nfev), bool(sol.success))
