"""Linear baselines under the controller interface: a PID on y1 and an LQR with integral action.

Both add the flatness feed-forward of the frictionless design model (`feedforward`) and know the
nominal viscous damping; neither compensates friction. Gains are tuned as stated in the README.
The laws themselves are `formulas.pid_sample` and `formulas.lqr_sample` (the compiled loop's too).

Anti-windup is conditional integration (`formulas.integral_step`), on by default: while the
command lies beyond the design model's voltage limit, the integrator does not move in the
direction that pushes it further out. Conditional integration rather than back-calculation
because it adds no time constant to tune (a comparison under an equal tuning budget keeps the
same search space as without it) and reads the same for PID (integral term +ki int e) and LQR-I
(-K5 int z1, K5 computed by the Riccati equation, of either sign). `anti_windup = false` gives
the plain integrator, the law bit for bit as it was without the option.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fosc_mj.errors import ConfigError, is_finite_number, require

from . import portable_linalg as linalg
from .base import DesignModel, Reference, State
from .feedforward import FlatFeedforward
from .formulas import lqr_sample, pid_sample


@dataclass(frozen=True)
class PidGains:
    """u = u_ff + kp e + ki int(e) + kd de/dt with e = y_d - y1 (V/m, V/(m s), V s/m);
    anti_windup: conditional integration against the design model's voltage limit."""

    kp_v_per_m: float = 100.0
    ki_v_per_m_s: float = 200.0
    kd_v_s_per_m: float = 20.0
    anti_windup: bool = True

    def __post_init__(self) -> None:
        for name in ("kp_v_per_m", "ki_v_per_m_s", "kd_v_s_per_m"):
            value = getattr(self, name)
            require(is_finite_number(value) and value > 0, f"pid.{name}", value, "a finite number > 0")
        require(isinstance(self.anti_windup, bool), "pid.anti_windup", self.anti_windup, "true or false")


@dataclass
class PidController:
    model: DesignModel = field(default_factory=DesignModel)
    gains: PidGains = field(default_factory=PidGains)
    b1_n_s_per_m: float = 2.0
    b2_n_s_per_m: float = 3.0
    name: str = "pid"
    signal_names = ("e", "e_integral", "u_ff")

    def __post_init__(self) -> None:
        self._ff = FlatFeedforward(self.model, self.b1_n_s_per_m, self.b2_n_s_per_m)
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0

    def sample(self, t: float, x: State, ref: Reference, period_s: float) -> tuple[float, tuple[float, ...]]:
        g = self.gains
        gains = (g.kp_v_per_m, g.ki_v_per_m_s, g.kd_v_s_per_m)
        windup = (self.model.voltage_limit_v, int(g.anti_windup))
        out = pid_sample(*self._ff.constants, *gains, self.integral, period_s, *windup, *ref, x[0], x[1])
        self.integral = out[1]
        return out[0], out[2:]  # u, then (e, e_integral, u_ff) as signal_names


# Weights a Riccati solution in doubles can carry: the shipped ones lie within 1e-3..3e10, a tuning
# study's within 10x of them; near 1e308 the equation's terms overflow.
MAX_WEIGHT, MIN_R = 1e15, 1e-12


@dataclass(frozen=True)
class LqrWeights:
    """Discrete LQR on (x - x_d, int(y1 - y_d)): diagonal state weights (SI units^-2) and R (1/V^2);
    anti_windup: conditional integration against the design model's voltage limit."""

    q_state: tuple[float, float, float, float] = (1e6, 1e3, 1e5, 1e2)
    q_integral: float = 1e11
    r: float = 1.0
    anti_windup: bool = True

    def __post_init__(self) -> None:
        q, qi, r = self.q_state, self.q_integral, self.r
        require(
            len(q) == 4 and all(is_finite_number(v) and 0 <= v <= MAX_WEIGHT for v in q),
            "lqr.q_state",
            q,
            f"four numbers in [0, {MAX_WEIGHT:g}]",
        )
        require(is_finite_number(qi) and 0 < qi <= MAX_WEIGHT, "lqr.q_integral", qi, f"a number in (0, {MAX_WEIGHT:g}]")
        require(
            is_finite_number(r) and MIN_R <= r <= MAX_WEIGHT, "lqr.r", r, f"a number in [{MIN_R:g}, {MAX_WEIGHT:g}]"
        )
        require(isinstance(self.anti_windup, bool), "lqr.anti_windup", self.anti_windup, "true or false")


def lqr_gain(model: DesignModel, b1: float, b2: float, weights: LqrWeights, period_s: float) -> np.ndarray:
    """K (1x5) of the discrete LQR for the ZOH-discretised frictionless design model plus an integrator.
    Solved in plain floats (`portable_linalg`), so the gain has the same bits on every CPU."""
    m1, m2, k, a1, a2 = model.m1_kg, model.m2_kg, model.k_n_per_m, model.a1_n_per_v, model.a2_n_s_per_m
    A = np.array(
        [
            [0, 1, 0, 0, 0],
            [-k / m1, -b1 / m1, k / m1, 0, 0],
            [0, 0, 0, 1, 0],
            [k / m2, 0, -k / m2, -(a2 + b2) / m2, 0],
            [1, 0, 0, 0, 0],  # d/dt int(y1 - y_d) = y1 - y_d
        ]
    )
    B = np.array([[0], [0], [0], [a1 / m2], [0]])
    M = linalg.expm(linalg.matrix(np.block([[A, B], [np.zeros((1, 6))]]) * period_s))
    Ad, Bd = [row[:5] for row in M[:5]], [row[5:] for row in M[:5]]
    Q = linalg.matrix(np.diag([*weights.q_state, weights.q_integral]))
    R = [[float(weights.r)]]
    P = linalg.solve_dare(Ad, Bd, Q, R)
    Bt_P = linalg.matmul(linalg.transpose(Bd), P)
    return np.array(linalg.solve(linalg.add(R, linalg.matmul(Bt_P, Bd)), linalg.matmul(Bt_P, Ad)))


@dataclass
class LqrController:
    model: DesignModel = field(default_factory=DesignModel)
    weights: LqrWeights = field(default_factory=LqrWeights)
    b1_n_s_per_m: float = 2.0
    b2_n_s_per_m: float = 3.0
    control_period_s: float = 1e-3
    name: str = "lqr"
    signal_names = ("z1", "e_integral", "u_ff")

    def __post_init__(self) -> None:
        self._ff = FlatFeedforward(self.model, self.b1_n_s_per_m, self.b2_n_s_per_m)
        try:
            K = lqr_gain(self.model, self.b1_n_s_per_m, self.b2_n_s_per_m, self.weights, self.control_period_s)
        except (ValueError, OverflowError, ZeroDivisionError) as exc:  # no discrete LQR for these weights, plant
            raise ConfigError(
                f"the LQR-I gain for {self.weights} cannot be solved ({exc}); allowed: other [lqr] weights"
            ) from None
        self.gain = tuple(float(v) for v in K.ravel())
        self.reset()

    def reset(self) -> None:
        self.integral = 0.0

    def sample(self, t: float, x: State, ref: Reference, period_s: float) -> tuple[float, tuple[float, ...]]:
        windup = (self.model.voltage_limit_v, int(self.weights.anti_windup))
        out = lqr_sample(*self._ff.constants, *self.gain, self.integral, period_s, *windup, *ref, *x)
        self.integral = out[1]
        return out[0], out[2:]  # u, then (z1, e_integral, u_ff) as signal_names
