"""Scenarios: everything one run needs, as data, and the builders that turn it into objects.

The default scenario is the paper's experiment (Sec. IV-B): the testbed plant with Coulomb
friction of about 0.6 V on both carts, theta_hat(0) = 0, a 1 kHz loop, 20 s of a precision
point-to-point move (40 mm in 1 s, 1 s holds).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from fosc_mj.controllers.arc import ArcController, ArcGains, ThetaBounds
from fosc_mj.controllers.base import Controller, DesignModel
from fosc_mj.controllers.linear import LqrController, LqrWeights, PidController, PidGains
from fosc_mj.controllers.reference import FilteredStep, MultiSine, PointToPoint, Sinusoid
from fosc_mj.errors import require, unknown_name
from fosc_mj.model import EngineOptions
from fosc_mj.params import PlantParams

CONTROLLERS = ("arc", "drc", "pid", "lqr")
REFERENCES = {
    "point_to_point": PointToPoint,
    "sinusoid": Sinusoid,
    "multisine": MultiSine,
    "filtered_step": FilteredStep,
}


@dataclass(frozen=True)
class Scenario:
    name: str = "paper"
    description: str = "The paper's experiment: ARC from zero estimates, 0.6 V Coulomb on both carts, 20 s"
    plant: PlantParams = field(default_factory=PlantParams)
    engine: EngineOptions = field(default_factory=EngineOptions)
    reference: object = field(default_factory=PointToPoint)
    controller: str = "arc"
    arc: ArcGains = field(default_factory=ArcGains)
    theta_bounds: ThetaBounds = field(default_factory=ThetaBounds)
    pid: PidGains = field(default_factory=PidGains)
    lqr: LqrWeights = field(default_factory=LqrWeights)
    control_period_s: float = 1e-3
    duration_s: float = 20.0
    final_window_s: float = 5.0
    seed: int = 0

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise unknown_name("controller", str(self.controller), CONTROLLERS)
        require(
            isinstance(self.seed, int) and not isinstance(self.seed, bool) and self.seed >= 0,
            "seed",
            self.seed,
            "an integer >= 0",
        )
        require(
            isinstance(self.final_window_s, (int, float)) and 0 < self.final_window_s,
            "final_window_s",
            self.final_window_s,
            "a number > 0 s",
        )

    def replace(self, **changes) -> Scenario:
        return dataclasses.replace(self, **changes)

    @property
    def design_model(self) -> DesignModel:
        """What the controllers know: masses, spring and motor constants (not b, Ff, Delta)."""
        p = self.plant
        return DesignModel(
            m1_kg=p.mass_cart1_kg,
            m2_kg=p.mass_cart2_kg,
            k_n_per_m=p.spring_stiffness_n_per_m,
            a1_n_per_v=p.motor_force_per_volt_n_per_v,
            a2_n_s_per_m=p.motor_back_emf_damping_n_s_per_m,
        )


def build_controller(scenario: Scenario, name: str | None = None) -> Controller:
    """The controller `name` (default: the scenario's) configured from the scenario."""
    name = name or scenario.controller
    model = scenario.design_model
    # The linear baselines are given the nominal viscous damping: the strongest honest baseline.
    b1, b2 = scenario.plant.damping_cart1_n_s_per_m, scenario.plant.damping_cart2_n_s_per_m
    if name in ("arc", "drc"):
        return ArcController(model, scenario.arc, scenario.theta_bounds, adapt=name == "arc")
    if name == "pid":
        return PidController(model, scenario.pid, b1, b2)
    if name == "lqr":
        return LqrController(model, scenario.lqr, b1, b2, control_period_s=scenario.control_period_s)
    raise unknown_name("controller", name, CONTROLLERS)


SCENARIOS: dict[str, Scenario] = {"paper": Scenario()}


def get_scenario(name: str) -> Scenario:
    if name not in SCENARIOS:
        raise unknown_name("scenario", name, SCENARIOS)
    return SCENARIOS[name]
