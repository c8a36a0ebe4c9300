"""The indirect parameter estimator of DIARC: each cart's dynamics (3), filtered so that no
acceleration is needed, identified by recursive least squares through a rate-limited projection.

theta = (b1, Ff1, Delta1n, b2, Ff2, Delta2n) in SI units (N s/m, N, N per cart). Every per-sample
computation is `formulas.diarc_known` / `formulas.diarc_cart` (the compiled loop's C is printed
from them); this class holds the state between samples and binds it. docs/diarc.md states the
equations.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from fosc_mj.errors import is_finite_number as _finite
from fosc_mj.errors import require

from .base import DesignModel, State
from .formulas import diarc_cart, diarc_known

FILTER_ORDERS = (1, 2)
CART_OUTPUTS = 20  # diarc_cart's outputs: 6 filter states, 6 of P, 3 of theta, sliding time, y, phi1, phi2, error


@dataclass(frozen=True)
class EstimatorGains:
    """Settings of the indirect estimator (the same for both carts, each cart its own P and filters).

    filter_time_constant_s: tau of H(s) = 1/(tau s + 1)^n, n = filter_order (1 or 2).
    forgetting: the RLS forgetting factor per control period, in (0, 1] (1: none).
    covariance_initial: P(0) = diag of these per cart, in (N s/m)^2, N^2, N^2 per unit regressor
    power. covariance_trace_max: the covariance limit (forgetting stops where trace(P) would pass it).
    rate_max: |theta_hat_dot| limits (N s/m per s, N/s, N/s) of b, Ff, Delta_n.
    sign_width_m_per_s: the width of S_f(v) = tanh(v / width) in the regressor.
    gate_velocity_m_per_s, gate_hold_s: a cart's data enter only once |v| > gate has held for
    gate_hold_s (S_f models sliding friction; a stuck cart's friction is any force up to Ff).
    """

    filter_time_constant_s: float = 0.02
    filter_order: int = 2
    forgetting: float = 0.999
    covariance_initial: tuple[float, float, float] = (1e4, 1e3, 1e2)
    covariance_trace_max: float = 2e4
    rate_max: tuple[float, float, float] = (20.0, 10.0, 10.0)
    sign_width_m_per_s: float = 0.002
    gate_velocity_m_per_s: float = 0.005
    gate_hold_s: float = 0.05

    def __post_init__(self) -> None:
        for name in ("filter_time_constant_s", "covariance_trace_max", "sign_width_m_per_s"):
            value = getattr(self, name)
            require(_finite(value) and value > 0, f"diarc.{name}", value, "a finite number > 0")
        for name in ("gate_velocity_m_per_s", "gate_hold_s"):
            value = getattr(self, name)
            require(_finite(value) and value >= 0, f"diarc.{name}", value, "a finite number >= 0")
        require(
            self.filter_order in FILTER_ORDERS and not isinstance(self.filter_order, bool),
            "diarc.filter_order",
            self.filter_order,
            "1 or 2",
        )
        require(_finite(self.forgetting) and 0 < self.forgetting <= 1, "diarc.forgetting", self.forgetting, "in (0, 1]")
        for name in ("covariance_initial", "rate_max"):
            value = getattr(self, name)
            require(
                isinstance(value, (tuple, list)) and len(value) == 3 and all(_finite(v) and v > 0 for v in value),
                f"diarc.{name}",
                value,
                "three finite numbers > 0 (b, Ff, Delta_n)",
            )
        require(
            sum(self.covariance_initial) <= self.covariance_trace_max,
            "diarc.covariance_trace_max",
            self.covariance_trace_max,
            f">= the trace of covariance_initial ({sum(self.covariance_initial)})",
        )


class IndirectEstimator:
    """theta_hat from the plant's dynamics: `update(x, u_held, period_s)` once per sample."""

    def __init__(
        self,
        model: DesignModel,
        gains: EstimatorGains,
        lower: Sequence[float],
        upper: Sequence[float],
        initial: Sequence[float],
    ):
        self.model, self.gains = model, gains
        self.lower, self.upper, self.initial = tuple(lower), tuple(upper), tuple(initial)
        self.reset()

    def reset(self) -> None:
        p = self.gains.covariance_initial
        self.theta_hat = list(self.initial)
        self.filters = [[0.0] * 6, [0.0] * 6]  # per cart: H, H^2 of v, S_f(v), known
        self.covariance = [[p[0], 0.0, 0.0, p[1], 0.0, p[2]] for _ in range(2)]  # p11 p12 p13 p22 p23 p33
        self.moving_s = [0.0, 0.0]
        self.last_x: State = (0.0, 0.0, 0.0, 0.0)
        self.first = 1
        self.last = ((0.0,) * 4, (0.0,) * 4)  # per cart: y, phi1, phi2, prediction error
        self._cached_period, self._cached = None, []

    def filter_coefficients(self, period_s: float) -> tuple[float, float]:
        """a, b of `formulas.lowpass_stage` for this tau and period."""
        tau = self.gains.filter_time_constant_s
        return (2 * tau - period_s) / (2 * tau + period_s), period_s / (2 * tau + period_s)

    def _constants(self, period_s: float) -> list[dict[str, float]]:
        if self._cached_period != period_s:
            self._cached = [self.cart_arguments(cart, period_s) for cart in range(2)]
            self._cached_period = period_s
        return self._cached

    def cart_arguments(self, cart: int, period_s: float) -> dict[str, float]:
        """The constants of `formulas.diarc_cart` for `cart` (0 or 1), by parameter name."""
        g, m = self.gains, self.model
        fa, fb = self.filter_coefficients(period_s)
        j = 3 * cart
        out = {
            "mass": m.m1_kg if cart == 0 else m.m2_kg,
            "width": g.sign_width_m_per_s,
            "fa": fa,
            "fb": fb,
            "tau": g.filter_time_constant_s,
            "order": g.filter_order,
            "forget": g.forgetting,
            "trace_max": g.covariance_trace_max,
            "gate": g.gate_velocity_m_per_s,
            "hold_s": g.gate_hold_s,
            "period_s": period_s,
        }
        for i in range(3):
            out[f"lo{i + 1}"], out[f"hi{i + 1}"] = self.lower[j + i], self.upper[j + i]
            out[f"rmax{i + 1}"] = g.rate_max[i]
        return out

    def update(self, x: State, u_held: float, period_s: float) -> list[float]:
        """theta_hat after the sample at state x (m, m/s), u_held (V) having acted since the last one."""
        m = self.model
        known = diarc_known(m.k_n_per_m, m.a1_n_per_v, m.a2_n_s_per_m, u_held, x[0], x[2], x[3])
        xl = self.last_x
        known_last = diarc_known(m.k_n_per_m, m.a1_n_per_v, m.a2_n_s_per_m, u_held, xl[0], xl[2], xl[3])
        last = []
        for cart, c in enumerate(self._constants(period_s)):
            j = 3 * cart
            v, vl = x[1 + 2 * cart], xl[1 + 2 * cart]
            out = diarc_cart(
                c["mass"], known[cart], known_last[cart], v, vl, c["width"], *self.filters[cart],
                c["fa"], c["fb"], c["tau"], c["order"], self.first, *self.covariance[cart],
                *self.theta_hat[j : j + 3], c["lo1"], c["lo2"], c["lo3"], c["hi1"], c["hi2"], c["hi3"],
                c["rmax1"], c["rmax2"], c["rmax3"], c["forget"], c["trace_max"],
                c["gate"], c["hold_s"], self.moving_s[cart], period_s,
            )  # fmt: skip
            self.filters[cart] = list(out[0:6])
            self.covariance[cart] = list(out[6:12])
            self.theta_hat[j : j + 3] = out[12:15]
            self.moving_s[cart] = out[15]
            last.append(tuple(out[16:20]))
        self.last = tuple(last)
        self.last_x = tuple(x)
        self.first = 0
        return self.theta_hat
