"""Integrated direct/indirect adaptive robust control (DIARC, after Yao and Palmer 2002, Yao 2003).

The control law is the project's ARC (`controllers.arc`: the generated kernel, anti-windup, the
robust terms) with theta_hat taken from the indirect estimator (`indirect_estimator`), which
identifies each cart's dynamics (3), in place of ARC's tracking-error-driven law (30). A fast
dynamic compensation d_c per cart, adapted from the tracking errors like the Delta_n components of
(30) but bounded and rate limited, is added to Delta_n where the kernel reads it: it takes the
lumped residual the estimates do not capture. docs/diarc.md states the equations.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass, field

from fosc_mj.errors import is_finite_number as _finite
from fosc_mj.errors import require
from fosc_mj.theta import THETA_NAMES

from .arc import ArcController, ArcGains, ThetaBounds
from .arc_derivation import OUT, OUTPUTS
from .base import DesignModel, Reference, State
from .formulas import diarc_step, offset
from .indirect_estimator import EstimatorGains, IndirectEstimator

KERNEL_SIGNALS = ("z1", "z2", "z3", "z4", "alpha2", "alpha3", "ua", "us")


@dataclass(frozen=True)
class DiarcGains(EstimatorGains):
    """The estimator's settings (`EstimatorGains`) and the dynamic compensation d_c of each cart:
    adaptation gains dc_gain (as ARC's Gamma for Delta_n), bounds |d_c| <= dc_max_n (N) and rate
    limits |d_c'| <= dc_rate_max_n_per_s (N/s). The control law's gains are the scenario's [arc]."""

    dc_gain: tuple[float, float] = (200.0, 200.0)
    dc_max_n: tuple[float, float] = (0.3, 0.3)
    dc_rate_max_n_per_s: tuple[float, float] = (5.0, 5.0)

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("dc_gain", "dc_max_n", "dc_rate_max_n_per_s"):
            value = getattr(self, name)
            require(
                isinstance(value, (tuple, list)) and len(value) == 2 and all(_finite(v) and v >= 0 for v in value),
                f"diarc.{name}",
                value,
                "two finite numbers >= 0 (cart 1, cart 2)",
            )


@dataclass
class DiarcController:
    """DIARC: ARC's law (gains `arc`), theta_hat from the indirect estimator, d_c added to Delta_n."""

    model: DesignModel = field(default_factory=DesignModel)
    arc: ArcGains = field(default_factory=ArcGains)
    gains: DiarcGains = field(default_factory=DiarcGains)
    bounds: ThetaBounds = field(default_factory=ThetaBounds)

    signal_names = (
        *KERNEL_SIGNALS,
        "V4",
        *(f"theta_hat_{n}" for n in THETA_NAMES),
        "dc1",
        "dc2",
        "estimator_error1",
        "estimator_error2",
    )

    def __post_init__(self) -> None:
        self.name = "diarc"
        self.law = ArcController(self.model, self.arc, self.bounds, adapt=False)
        self.estimator = IndirectEstimator(
            self.model, self.gains, self.bounds.lower, self.bounds.upper, self.bounds.initial
        )
        g = self.gains
        fixed = {
            "limit_v": self.model.voltage_limit_v,
            "aw_rate_per_s": self.arc.anti_windup_rate_per_s,
            "full": int(self.arc.adaptation == "full"),
            "gdc1": g.dc_gain[0],
            "gdc2": g.dc_gain[1],
            "dcmax1": g.dc_max_n[0],
            "dcmax2": g.dc_max_n[1],
            "dcrate1": g.dc_rate_max_n_per_s[0],
            "dcrate2": g.dc_rate_max_n_per_s[1],
            "hold_s": g.gate_hold_s,
        }
        self.step_constants = fixed  # diarc_step's parameters that are neither kernel values nor state
        self._fixed = tuple(fixed.values())
        # the pool diarc_step's parameters are bound from, by name (kernel outputs first, as in ARC)
        pool = (*OUTPUTS, *self.law._arguments, "xi", "period_s", *fixed, "dc1", "dc2", "moving1_s", "moving2_s")
        self._step_slots = tuple(pool.index(n) for n in inspect.signature(diarc_step).parameters)
        self.reset()

    def reset(self) -> None:
        self.estimator.reset()
        self.xi = 0.0
        self.dc = [0.0, 0.0]
        self.u_held = 0.0

    @property
    def theta_hat(self) -> list[float]:
        return self.estimator.theta_hat

    def sample(self, t: float, x: State, ref: Reference, period_s: float) -> tuple[float, tuple[float, ...]]:
        th = self.estimator.update(x, self.u_held, period_s)
        dc1, dc2 = self.dc
        kernel_theta = (th[0], th[1], offset(th[2], dc1), th[3], th[4], offset(th[5], dc2))
        out, pool = self.law._evaluate(x, ref, kernel_theta, self.xi, period_s)
        moving = self.estimator.moving_s
        pool = (*pool[: len(pool) - len(self.law._fixed)], *self._fixed, dc1, dc2, moving[0], moving[1])
        u, self.xi, v4, dc_next1, dc_next2, self.u_held = diarc_step(*[pool[i] for i in self._step_slots])
        (_, _, _, e1), (_, _, _, e2) = self.estimator.last
        signals = (*(out[getattr(OUT, n)] for n in KERNEL_SIGNALS), v4, *th, dc1, dc2, e1, e2)
        self.dc = [dc_next1, dc_next2]
        return u, signals
