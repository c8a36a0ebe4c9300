"""Bin Yao's adaptive robust controller (ARC) of Section III, and DRC (the same, not adapting).

Each sample evaluates the generated kernel (eqs. 7-26, see `arc_derivation`), then `formulas.arc_step`:
anti-windup, V4, and theta_hat over the control period with tau = z2 phi2 + z4 phi4 (eq. 30)
through the discontinuous projection (5)-(6). theta = (b1, Ff1, Delta1n, b2, Ff2, Delta2n) in SI units.

Formula parameters are bound by name, the same rule as the compiled loop's (`fosc_mj.sim.native`):
a parameter named like a kernel output takes that output, one named like a kernel argument takes
that argument, the rest (xi, period_s, bounds, flags) come from the controller.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from fosc_mj.errors import is_finite_number as _finite
from fosc_mj.errors import require
from fosc_mj.theta import THETA_NAMES

from . import arc_derivation
from .arc_derivation import OUT, OUTPUTS
from .arc_generated import load_kernel
from .base import DesignModel, Reference, State
from .formulas import arc_kernel_x4, arc_rates, arc_step

KERNEL_SIGNALS = ("z1", "z2", "z3", "z4", "alpha2", "alpha3", "ua", "us")  # kernel outputs recorded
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

    signal_names = (*KERNEL_SIGNALS, "V4", *(f"theta_hat_{n}" for n in THETA_NAMES))

    def __post_init__(self) -> None:
        self.name = "arc" if self.adapt else "drc"
        g, m = self.gains, self.model
        self._kernel = load_kernel(g.robust, g.compensation)
        values = {"m1": m.m1_kg, "m2": m.m2_kg, "k": m.k_n_per_m, "a1": m.a1_n_per_v, "a2": m.a2_n_s_per_m}
        values.update((n, getattr(g, n)) for n in ("k1", "k2", "k3", "k4", "w3", "w4", "c_phi2", "c_phi4"))
        values.update((f"g{i + 1}", v) for i, v in enumerate(g.gamma))
        values["v_s"] = g.friction_sign_width_m_per_s
        values.update((n, getattr(g, n)) for n in ("ks2", "ks3", "ks4", "eps2", "eps3", "eps4", "h2", "h3", "h4"))
        values.update((f"thM{i + 1}", v) for i, v in enumerate(self.bounds.width))
        values.update(delta1=g.delta1, delta2=g.delta2)
        self._arguments = arc_derivation.arguments(g.robust)
        self._consts = tuple(values[n] for n in self._arguments[len(_VARYING) :])  # the kernel's order
        fixed = self.step_constants()
        self._fixed = tuple(fixed.values())
        pool = (*OUTPUTS, *self._arguments, "xi", "period_s", *fixed)
        self._rate_slots, self._step_slots = _slots(arc_rates, pool), _slots(arc_step, pool)
        self.reset()

    def step_constants(self) -> dict[str, float]:
        """The parameters of `formulas.arc_step` that are neither kernel inputs or outputs nor state."""
        g, lo, hi = self.gains, self.bounds.lower, self.bounds.upper
        out = {
            "limit_v": self.model.voltage_limit_v,
            "aw_rate_per_s": g.anti_windup_rate_per_s,
            "full": int(g.adaptation == "full"),
            "adapt": int(self.adapt),
        }
        out.update((f"lo{i + 1}", v) for i, v in enumerate(lo))
        out.update((f"hi{i + 1}", v) for i, v in enumerate(hi))
        return out

    def reset(self) -> None:
        self.theta_hat = list(self.bounds.initial)
        self.xi = 0.0

    def evaluate(self, x: State, ref: Reference, theta_hat: tuple[float, ...] | None = None) -> dict[str, float]:
        """Every quantity of the design at (x, ref, theta_hat), by name (see arc_derivation.OUTPUTS)."""
        th = self.theta_hat if theta_hat is None else theta_hat
        values = self._kernel(*x, *th, *ref, *self._consts)
        return dict(zip(OUTPUTS, values, strict=True))

    def _evaluate(self, x: State, ref: Reference, theta_hat, xi: float, period_s: float) -> tuple[tuple, tuple]:
        """The kernel at (x, ref, theta_hat, xi), and the pool its formulas' arguments are bound from."""
        args = (x[0], x[1], x[2], arc_kernel_x4(x[3], xi), *theta_hat, *ref, *self._consts)
        out = self._kernel(*args)
        return out, (*out, *args, xi, period_s, *self._fixed)

    def rates(
        self, x: State, ref: Reference, theta_hat, xi: float
    ) -> tuple[float, tuple[float, ...], tuple[float, ...] | None, float]:
        """At (x, ref, theta_hat, xi): the control u (V), the kernel outputs, Gamma tau (the
        adaptation rate before projection; None for DRC) and xi_dot (m/s^2). `sample` steps them
        over one control period; a continuous-time integrator (the scipy peer in `benchmarks.scipy_peer`)
        can integrate them as they are."""
        out, pool = self._evaluate(x, ref, theta_hat, xi, 0.0)
        u, xi_rate, *rate = arc_rates(*[pool[i] for i in self._rate_slots])
        return u, out, (tuple(rate) if self.adapt else None), xi_rate

    def sample(self, t: float, x: State, ref: Reference, period_s: float) -> tuple[float, tuple[float, ...]]:
        th = self.theta_hat
        out, pool = self._evaluate(x, ref, th, self.xi, period_s)
        u, self.xi, v4, *theta_next = arc_step(*[pool[i] for i in self._step_slots])
        recorded = (*out, v4, *th)
        signals = tuple(recorded[i] for i in _SIGNAL_SLOTS)
        self.theta_hat = theta_next
        return u, signals


_VARYING = arc_derivation.STATE + arc_derivation.THETA + arc_derivation.REFERENCE  # not constants


def signal_sources() -> tuple[tuple[str, str], ...]:
    """Where each of `ArcController.signal_names` comes from: ("kernel", output), ("step", "v4") (an
    output of `formulas.arc_step`) or ("theta", "thN") (the kernel argument: theta_hat before the update)."""
    out = []
    for name in ArcController.signal_names:
        if name in OUTPUTS:
            out.append(("kernel", name))
        elif name == "V4":
            out.append(("step", "v4"))
        else:
            out.append(("theta", f"th{THETA_NAMES.index(name.removeprefix('theta_hat_')) + 1}"))
    return tuple(out)


def _slots(formula: Callable, pool: Sequence[str]) -> tuple[int, ...]:
    """Where each parameter of `formula` sits in `pool` (its first occurrence: kernel outputs first)."""
    return tuple(pool.index(name) for name in inspect.signature(formula).parameters)


# signals from the pool (*kernel outputs, V4, *theta_hat before the update)
_SIGNAL_SLOTS = tuple(
    getattr(OUT, name) if kind == "kernel" else len(OUTPUTS) + (0 if kind == "step" else int(name[2:]))
    for kind, name in signal_sources()
)
