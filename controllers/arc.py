"""Bin Yao's adaptive robust controller (ARC) of Section III, and DRC (the same, not adapting).

Each sample evaluates the generated kernel (eqs. 7-26, see `arc_derivation`), then advances
theta_hat over the control period with tau = z2 phi2 + z4 phi4 (eq. 30) through the
discontinuous projection (5)-(6). theta = (b1, Ff1, Delta1n, b2, Ff2, Delta2n) in SI units.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from fosc_mj.errors import is_finite_number as _finite
from fosc_mj.errors import require

from . import arc_derivation
from .arc_generated import load_kernel
from .base import DesignModel, Reference, State
from .projection import projected_step

THETA_NAMES = ("b1", "Ff1", "Delta1n", "b2", "Ff2", "Delta2n")
ADAPTATION_FUNCTIONS = ("paper", "full")


@dataclass(frozen=True)
class ThetaBounds:
    """Omega_theta of Assumption 1 (N s/m, N, N for each cart) and the initial estimate."""

    lower: tuple[float, ...] = (0.0, 0.0, -3.0, 0.0, 0.0, -3.0)
    upper: tuple[float, ...] = (10.0, 3.0, 3.0, 10.0, 3.0, 3.0)
    initial: tuple[float, ...] = (0.0,) * 6  # the paper: "initial values ... all chosen to be zero"

    def __post_init__(self) -> None:
        for name in ("lower", "upper", "initial"):
            value = getattr(self, name)
            require(
                len(value) == 6 and all(_finite(v) for v in value),
                f"theta_bounds.{name}",
                value,
                "six finite numbers (b1, Ff1, Delta1n, b2, Ff2, Delta2n)",
            )
        for i, (lo, hi, th0) in enumerate(zip(self.lower, self.upper, self.initial, strict=True)):
            require(lo <= hi, f"theta_bounds.lower[{THETA_NAMES[i]}]", lo, f"<= upper = {hi}")
            require(lo <= th0 <= hi, f"theta_bounds.initial[{THETA_NAMES[i]}]", th0, f"inside [{lo}, {hi}]")

    @property
    def width(self) -> tuple[float, ...]:
        """theta_M = theta_max - theta_min, the largest possible |theta_tilde|."""
        return tuple(hi - lo for lo, hi in zip(self.lower, self.upper, strict=True))

    def contains(self, theta: tuple[float, ...]) -> bool:
        return all(lo <= th <= hi for lo, th, hi in zip(self.lower, theta, self.upper, strict=True))


@dataclass(frozen=True)
class ArcGains:
    """Gains of the three backstepping steps (1/s), the adaptation rates Gamma and the robust terms.

    k2s1 = k2 + c_phi2 ||Gamma phi2||^2 (eq. 11) and k4s1 = k4 + c_phi4 ||Gamma phi4|| (eq. 26).
    The smooth sign is S_f(v) = tanh(v / friction_sign_width_m_per_s).
    robust = "linear": constant-gain robust terms ks2, ks3, ks4 (1/s); "rigorous": -h^2 z/(4 eps)
    with h computed from Omega_theta and delta1, delta2 (m/s^2), see `arc_derivation`.
    """

    k1: float = 30.0
    k2: float = 30.0
    k3: float = 30.0
    k4: float = 30.0
    w3: float = 1.0
    w4: float = 1.0
    c_phi2: float = 0.0
    c_phi4: float = 0.0
    gamma: tuple[float, ...] = (200.0, 200.0, 200.0, 200.0, 200.0, 200.0)
    friction_sign_width_m_per_s: float = 0.005
    robust: str = "linear"
    compensation: str = "state"
    adaptation: str = "paper"
    # Anti-windup (saturation-aware ARC): an auxiliary state xi (m/s) follows the part of z4 that
    # the voltage limit causes, xi_dot = -c xi + (a1/m2)(sat(u) - u), and z4 - xi drives feedback
    # and adaptation. c = 0 turns it off: the paper's ARC, blind to saturation.
    anti_windup_rate_per_s: float = 0.0
    ks2: float = 10.0
    ks3: float = 10.0
    ks4: float = 10.0
    eps2: float = 1e-3
    eps3: float = 1e-3
    eps4: float = 1e-3
    delta1: float = 1.0
    delta2: float = 1.0
    h2: float = 2.0
    h3: float = 0.1
    h4: float = 5.0

    def __post_init__(self) -> None:
        positive = ("k1", "k2", "k3", "k4", "w3", "w4", "friction_sign_width_m_per_s", "ks2", "ks3", "ks4")
        for name in (*positive, "eps2", "eps3", "eps4", "h2", "h3", "h4"):
            value = getattr(self, name)
            require(_finite(value) and value > 0, f"gains.{name}", value, "a finite number > 0")
        for name in ("c_phi2", "c_phi4", "delta1", "delta2", "anti_windup_rate_per_s"):
            value = getattr(self, name)
            require(_finite(value) and value >= 0, f"gains.{name}", value, "a finite number >= 0")
        require(
            len(self.gamma) == 6 and all(_finite(g) and g > 0 for g in self.gamma),
            "gains.gamma",
            self.gamma,
            "six finite numbers > 0 (Gamma is positive definite diagonal)",
        )
        require(
            self.robust in arc_derivation.ROBUST_FORMS, "gains.robust", self.robust, "'linear', 'tanh' or 'rigorous'"
        )
        require(
            self.adaptation in ADAPTATION_FUNCTIONS,
            "gains.adaptation",
            self.adaptation,
            "'paper' (tau = z2 phi2 + w4 z4 phi4, eq. 30) or 'full' (adds the regressors x2's error carries)",
        )
        require(
            self.compensation in arc_derivation.COMPENSATIONS,
            "gains.compensation",
            self.compensation,
            "'state' (the paper) or 'desired' (desired compensation)",
        )

    @property
    def lambda_v(self) -> float:
        """Decay rate of Theorem 1: 2 min(k1, k2, k3, k4) (k1 belongs there: V4 includes z1^2/2)."""
        return 2.0 * min(self.k1, self.k2, self.k3, self.k4)

    @property
    def epsilon_v(self) -> float:
        """eps_V = eps2 + eps3 + eps4 of Theorem 1 (rigorous robust terms only)."""
        return self.eps2 + self.eps3 + self.eps4


@dataclass
class ArcController:
    """ARC (adapt=True) or DRC (adapt=False: theta_hat stays at its initial value)."""

    model: DesignModel = field(default_factory=DesignModel)
    gains: ArcGains = field(default_factory=ArcGains)
    bounds: ThetaBounds = field(default_factory=ThetaBounds)
    adapt: bool = True

    signal_names = (
        "z1", "z2", "z3", "z4", "alpha2", "alpha3", "ua", "us", "V4",
        *(f"theta_hat_{n}" for n in THETA_NAMES),
    )  # fmt: skip

    def __post_init__(self) -> None:
        self.name = "arc" if self.adapt else "drc"
        g, m = self.gains, self.model
        self._kernel = load_kernel(g.robust, g.compensation)
        consts = [m.m1_kg, m.m2_kg, m.k_n_per_m, m.a1_n_per_v, m.a2_n_s_per_m]
        consts += [g.k1, g.k2, g.k3, g.k4, g.w3, g.w4, g.c_phi2, g.c_phi4, *g.gamma, g.friction_sign_width_m_per_s]
        if g.robust == "linear":
            consts += [g.ks2, g.ks3, g.ks4]
        elif g.robust == "tanh":
            consts += [g.eps2, g.eps3, g.eps4, g.h2, g.h3, g.h4]
        else:
            consts += [g.eps2, g.eps3, g.eps4, *self.bounds.width, g.delta1, g.delta2]
        self._consts = tuple(consts)
        self.reset()

    def reset(self) -> None:
        self.theta_hat = list(self.bounds.initial)
        self.xi = 0.0

    def evaluate(self, x: State, ref: Reference, theta_hat: tuple[float, ...] | None = None) -> dict[str, float]:
        """Every quantity of the design at (x, ref, theta_hat), by name (see arc_derivation.OUTPUTS)."""
        th = self.theta_hat if theta_hat is None else theta_hat
        values = self._kernel(*x, *th, *ref, *self._consts)
        return dict(zip(arc_derivation.OUTPUTS, values, strict=True))

    def rates(
        self, x: State, ref: Reference, theta_hat, xi: float
    ) -> tuple[float, tuple[float, ...], tuple[float, ...] | None, float]:
        """At (x, ref, theta_hat, xi): the control u (V), the kernel outputs, Gamma tau (the
        adaptation rate before projection; None for DRC) and xi_dot (m/s^2). `sample` steps them
        over one control period; a continuous-time integrator (the scipy peer in `fosc_mj.study.bench`)
        can integrate them as they are."""
        if xi:
            x = (x[0], x[1], x[2], x[3] - xi)
        out = self._kernel(*x, *theta_hat, *ref, *self._consts)
        z2, z3, z4, u = out[1], out[2], out[3], out[13]
        g = self.gains
        xi_rate = 0.0
        aw = g.anti_windup_rate_per_s
        if aw > 0:
            m = self.model
            limit = m.voltage_limit_v
            u += m.a2_n_s_per_m * xi / m.a1_n_per_v  # the back-EMF term must see the true x4
            excess = (limit if u > limit else -limit if u < -limit else u) - u
            xi_rate = -aw * xi + m.a1_n_per_v / m.m2_kg * excess
        if not self.adapt:
            return u, out, None, xi_rate
        # tau = z2 phi2 + w4 z4 phi4 (eq. 30, weighted). "full" adds what x2's model error carries
        # into z3_dot and z4_dot: phi2 (- w3 z3 da2/dx2 - w4 z4 da3/dx2).
        c2 = z2
        if g.adaptation == "full":
            c2 -= g.w3 * z3 * out[_DA2_DX2] + g.w4 * z4 * out[_DA3_DX2]
        gm, c4 = g.gamma, g.w4 * z4
        p21, p22, p23, p44, p45, p46 = out[14:20]
        rate = (gm[0] * c2 * p21, gm[1] * c2 * p22, gm[2] * c2 * p23,
                gm[3] * c4 * p44, gm[4] * c4 * p45, gm[5] * c4 * p46)  # fmt: skip
        return u, out, rate, xi_rate

    def sample(self, t: float, x: State, ref: Reference, period_s: float) -> tuple[float, tuple[float, ...]]:
        th, xi = self.theta_hat, self.xi
        u, out, rate, xi_rate = self.rates(x, ref, th, xi)
        z1, z2, z3, z4 = out[:4]
        if self.gains.anti_windup_rate_per_s > 0:
            self.xi = xi + period_s * xi_rate
        w3, w4 = self.gains.w3, self.gains.w4
        v4 = 0.5 * (z1 * z1 + z2 * z2 + w3 * z3 * z3 + w4 * z4 * z4)
        signals = (z1, z2, z3, z4, out[7], out[10], out[11], out[12], v4, *th)  # alpha2, alpha3, ua, us
        if rate is not None:
            self.theta_hat = projected_step(th, rate, period_s, self.bounds.lower, self.bounds.upper)
        return u, signals


_DA2_DX2 = arc_derivation.OUTPUTS.index("da2_dx2")
_DA3_DX2 = arc_derivation.OUTPUTS.index("da3_dx2")
