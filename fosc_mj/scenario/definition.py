"""`Scenario`: everything one run needs, as data (a frozen dataclass validated on creation).

The default scenario is the paper's experiment (Sec. IV-B): the testbed plant with Coulomb
friction of about 0.6 V on both carts, theta_hat(0) = 0, a 1 kHz loop, 20 s of a precision
point-to-point move (40 mm in 1 s, 1 s holds).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from fosc_mj.catalog.controllers import CONTROLLERS, added_sections
from fosc_mj.controllers.adrc import AdrcGains
from fosc_mj.controllers.arc import ArcGains, ThetaBounds
from fosc_mj.controllers.base import DesignModel
from fosc_mj.controllers.diarc import DiarcGains
from fosc_mj.controllers.linear import LqrWeights, PidGains
from fosc_mj.controllers.reference import FilteredStep, MultiSine, PointToPoint, Setpoint, Sinusoid
from fosc_mj.errors import ConfigError, is_finite_number, require, unknown_name
from fosc_mj.names import require_name
from fosc_mj.plant import builder
from fosc_mj.plant.effects import validate as validate_effects
from fosc_mj.plant.model import EngineOptions
from fosc_mj.plant.params import PlantParams
from fosc_mj.plant.sensing import Sensing
from fosc_mj.scenario.tuned import (
    EXPERIMENT_BOUNDS,
    IDEAL_ADRC,
    IDEAL_ARC,
    IDEAL_DIARC,
    IDEAL_LQR,
    IDEAL_PID,
    PAPER_ARC,
)

REFERENCES = {
    "point_to_point": PointToPoint,
    "sinusoid": Sinusoid,
    "multisine": MultiSine,
    "filtered_step": FilteredStep,
    "setpoint": Setpoint,
}


# The control period a loop can run: 10 us (100 kHz) to 1 s. The discrete LQR and the Kalman
# filter are designed at it, and their Riccati equations have no solution far beyond either end.
MIN_CONTROL_PERIOD_S, MAX_CONTROL_PERIOD_S = 1e-5, 1.0
MAX_FINAL_WINDOW_S = 1e9
MAX_DIVERGENCE_LIMIT_M = 1e3  # |y| beyond it is divergence; velocities get ten times it per second


@dataclass(frozen=True)
class Scenario:
    name: str = "paper"
    description: str = "The paper's experiment: ARC from zero estimates, 0.6 V Coulomb on both carts, 20 s"
    plant: PlantParams = field(default_factory=PlantParams)
    engine: EngineOptions = field(default_factory=EngineOptions)
    reference: object = field(default_factory=PointToPoint)
    controller: str = "arc"
    arc: ArcGains = IDEAL_ARC
    arc_paper: ArcGains = PAPER_ARC
    theta_bounds: ThetaBounds = EXPERIMENT_BOUNDS
    # DIARC's estimator and dynamic compensation; its control law takes the [arc] gains
    diarc: DiarcGains = IDEAL_DIARC
    pid: PidGains = IDEAL_PID
    lqr: LqrWeights = IDEAL_LQR
    adrc: AdrcGains = IDEAL_ADRC
    control_period_s: float = 1e-3
    duration_s: float = 20.0
    final_window_s: float = 5.0
    seed: int = 0
    # y1, y1', y2, y2' at t = 0 (SI); a unit impulse on cart 1 at t = 0 is y1'(0) = 1/m1
    initial_state: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
    # plant parameter -> factor: the engine's plant differs from `plant`, which the controllers assume
    mismatch: dict = field(default_factory=dict)
    # settling: the time after which |z1| stays within the band; a spec (s) to judge it by (0: none)
    settling_band_m: float = 0.0
    settling_spec_s: float = 0.0
    # |y| beyond this (and |y'| beyond 10x it per second) stops the run as diverged
    divergence_limit_m: float = 1.0
    # engine effects by name -> parameters (fosc_mj.plant.effects; `fosc-mj effects` lists them)
    effects: dict = field(default_factory=dict)
    # what the controllers receive: per-cart sensors and a state estimator (fosc_mj.plant.sensing;
    # the default is exact sensing: the engine's state)
    sensing: Sensing = field(default_factory=Sensing)
    # the gains of controllers whose registration adds a section (ControllerSpec.default_gains),
    # by section; a section left out holds the registration's defaults
    gains: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        require_name("scenario", self.name)  # part of default output names: runs/<name>_<controller>.json
        require(
            is_finite_number(self.duration_s) and self.duration_s > 0,
            "duration_s",
            self.duration_s,
            "a finite number > 0 s",
        )
        period = self.control_period_s
        require(
            is_finite_number(period) and MIN_CONTROL_PERIOD_S <= period <= MAX_CONTROL_PERIOD_S,
            "control_period_s",
            period,
            f"a number in [{MIN_CONTROL_PERIOD_S:g}, {MAX_CONTROL_PERIOD_S:g}] s",
        )
        require(
            isinstance(self.reference, tuple(REFERENCES.values())),
            "reference",
            type(self.reference).__name__,
            ", ".join(REFERENCES),
        )
        if not isinstance(self.controller, str) or self.controller not in CONTROLLERS:
            raise unknown_name("controller", str(self.controller), CONTROLLERS)
        require(isinstance(self.gains, dict), "gains", self.gains, "a table of section = gains")
        added = added_sections()
        for section in added.keys() & {f.name for f in dataclasses.fields(self)}:
            raise ConfigError(
                f"a registration's default_gains names [{section}], a Scenario field; allowed: a new section"
            )
        for section, gains in self.gains.items():
            if section not in added:
                raise unknown_name("gains section", str(section), added)
            expected = type(added[section])
            require(isinstance(gains, expected), f"[{section}]", type(gains).__name__, f"a {expected.__name__}")
        # a section at its defaults is left out, so that equal scenarios compare equal
        object.__setattr__(self, "gains", {k: v for k, v in self.gains.items() if v != added[k]})
        CONTROLLERS[self.controller].gains(self)  # its gains field holds its gains type
        require(
            len(self.initial_state) == 4 and all(is_finite_number(v) for v in self.initial_state),
            "initial_state",
            self.initial_state,
            "four finite numbers (y1 m, y1' m/s, y2 m, y2' m/s)",
        )
        require(isinstance(self.mismatch, dict), "mismatch", self.mismatch, "a table of plant parameter = factor")
        for key, factor in self.mismatch.items():
            if key not in PlantParams.field_names():
                raise unknown_name("mismatch parameter", str(key), PlantParams.field_names())
            require(is_finite_number(factor) and factor > 0, f"mismatch.{key}", factor, "> 0")
        require(
            is_finite_number(self.divergence_limit_m) and 0 < self.divergence_limit_m <= MAX_DIVERGENCE_LIMIT_M,
            "divergence_limit_m",
            self.divergence_limit_m,
            f"a number in (0, {MAX_DIVERGENCE_LIMIT_M:g}] m",
        )
        object.__setattr__(self, "effects", validate_effects(self.effects))
        require(isinstance(self.sensing, Sensing), "sensing", type(self.sensing).__name__, "a [sensing] table")
        self.sensing.check_period(self.control_period_s)
        for name in ("settling_band_m", "settling_spec_s"):
            value = getattr(self, name)
            require(is_finite_number(value) and value >= 0, name, value, "a number >= 0")
        require(
            isinstance(self.seed, int) and not isinstance(self.seed, bool) and self.seed >= 0,
            "seed",
            self.seed,
            "an integer >= 0",
        )
        window = self.final_window_s
        require(
            is_finite_number(window) and period <= window <= MAX_FINAL_WINDOW_S,
            "final_window_s",
            window,
            f"a number in [control_period_s, {MAX_FINAL_WINDOW_S:g}] s (e_F is taken over it)",
        )

    @property
    def engine_plant(self) -> PlantParams:
        """The plant MuJoCo simulates: `plant` with the `mismatch` factors and the effects' changes
        (e.g. the lower limit of `voltage_limit`) applied; the controllers keep `plant`."""
        return builder.engine_params(self.plant, self.mismatch, self.effects)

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
            voltage_limit_v=p.voltage_limit_v,
        )
