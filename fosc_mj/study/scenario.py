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
from fosc_mj.controllers.reference import FilteredStep, MultiSine, PointToPoint, Setpoint, Sinusoid
from fosc_mj.errors import ConfigError, is_finite_number, is_number, require, unknown_name
from fosc_mj.plant.model import EngineOptions
from fosc_mj.plant.params import PlantParams

CONTROLLERS = ("arc", "drc", "pid", "lqr", "arc_paper")

# Omega_theta of the experiment: b in [0, 6] N s/m, Ff in [0, 2] N (about 1.2 V), Delta_n in [-2, 2] N.
EXPERIMENT_BOUNDS = ThetaBounds(lower=(0.0, 0.0, -2.0, 0.0, 0.0, -2.0), upper=(6.0, 2.0, 2.0, 6.0, 2.0, 2.0))


def _tanh_robust(h2: float, h3: float, h4: float, small_signal_gain: float, w3: float, w4: float) -> dict:
    """eps_i of the kappa-tanh robust terms from the small-signal gain they should have near zero:
    kappa h^2 w / eps = gain (1/s), so each robust term acts like a linear gain until it saturates at h."""
    kappa = 0.2785
    return dict(
        h2=h2,
        h3=h3,
        h4=h4,
        eps2=kappa * h2**2 / small_signal_gain,
        eps3=kappa * h3**2 * w3 / small_signal_gain,
        eps4=kappa * h4**2 * w4 / small_signal_gain,
    )


# The project's ARC (README "Departures from the paper"): weighted V4, bounded tanh robust terms,
# desired compensation. Tuned on the engine plant, soft and hard stiction alike (README "Tuning").
PROJECT_ARC = ArcGains(
    k1=35.0,
    k2=40.0,
    k3=80.0,
    k4=50.0,
    w3=125.0,
    w4=1250.0,
    gamma=(1.0, 100.0, 50.0, 1.0, 300.0, 200.0),
    friction_sign_width_m_per_s=0.002,
    robust="tanh",
    compensation="desired",
    anti_windup_rate_per_s=10.0,
    **_tanh_robust(h2=3.0, h3=0.6, h4=2.0, small_signal_gain=80.0, w3=125.0, w4=1250.0),
)

# The paper's ARC as written: w3 = w4 = 1, state compensation, constant-gain robust terms.
PAPER_ARC = ArcGains(
    k1=25.0, k2=25.0, k3=25.0, k4=25.0, gamma=(10.0,) * 6, friction_sign_width_m_per_s=0.01, ks2=5.0, ks3=5.0, ks4=5.0
)
REFERENCES = {
    "point_to_point": PointToPoint,
    "sinusoid": Sinusoid,
    "multisine": MultiSine,
    "filtered_step": FilteredStep,
    "setpoint": Setpoint,
}


@dataclass(frozen=True)
class Scenario:
    name: str = "paper"
    description: str = "The paper's experiment: ARC from zero estimates, 0.6 V Coulomb on both carts, 20 s"
    plant: PlantParams = field(default_factory=PlantParams)
    engine: EngineOptions = field(default_factory=EngineOptions)
    reference: object = field(default_factory=PointToPoint)
    controller: str = "arc"
    arc: ArcGains = PROJECT_ARC
    arc_paper: ArcGains = PAPER_ARC
    theta_bounds: ThetaBounds = EXPERIMENT_BOUNDS
    pid: PidGains = field(default_factory=PidGains)
    lqr: LqrWeights = field(default_factory=LqrWeights)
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

    def __post_init__(self) -> None:
        for name in ("duration_s", "control_period_s"):
            value = getattr(self, name)
            require(
                is_finite_number(value) and value > 0,
                name,
                value,
                "a finite number > 0 s",
            )
        require(
            isinstance(self.reference, tuple(REFERENCES.values())),
            "reference",
            type(self.reference).__name__,
            ", ".join(REFERENCES),
        )
        if self.controller not in CONTROLLERS:
            raise unknown_name("controller", str(self.controller), CONTROLLERS)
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
            is_number(self.divergence_limit_m) and self.divergence_limit_m > 0,
            "divergence_limit_m",
            self.divergence_limit_m,
            "a number > 0 m",
        )
        from fosc_mj.plant.effects import validate

        object.__setattr__(self, "effects", validate(self.effects))
        for name in ("settling_band_m", "settling_spec_s"):
            value = getattr(self, name)
            require(is_finite_number(value) and value >= 0, name, value, "a number >= 0")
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

    @property
    def engine_plant(self) -> PlantParams:
        """The plant MuJoCo simulates: `plant` with the `mismatch` factors (and a lower voltage
        limit, the `voltage_limit` effect) applied; the controllers keep `plant`."""
        changes = {k: getattr(self.plant, k) * f for k, f in self.mismatch.items()}
        if "voltage_limit" in self.effects:
            changes["voltage_limit_v"] = self.effects["voltage_limit"]["volts"]
        return self.plant.with_overrides(**changes)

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


def build_controller(scenario: Scenario, name: str | None = None) -> Controller:
    """The controller `name` (default: the scenario's) configured from the scenario."""
    name = name or scenario.controller
    model = scenario.design_model
    # The linear baselines are given the nominal viscous damping: the strongest honest baseline.
    b1, b2 = scenario.plant.damping_cart1_n_s_per_m, scenario.plant.damping_cart2_n_s_per_m
    if name in ("arc", "drc"):
        return ArcController(model, scenario.arc, scenario.theta_bounds, adapt=name == "arc")
    if name == "arc_paper":
        controller = ArcController(model, scenario.arc_paper, scenario.theta_bounds)
        controller.name = "arc_paper"
        return controller
    if name == "pid":
        return PidController(model, scenario.pid, b1, b2)
    if name == "lqr":
        return LqrController(model, scenario.lqr, b1, b2, control_period_s=scenario.control_period_s)
    raise unknown_name("controller", name, CONTROLLERS)


# Wie & Bernstein's benchmark (the paper's reference [1]) on the same MJCF: m1 = m2 = k = 1, a bare
# force actuator (a1 = 1 N/V, no back-EMF), |u| <= 1, no friction nor damping; a unit impulse on the
# free mass at t = 0 (y1'(0) = 1 m/s); settle within 0.1 m in about 15 s, for k in [0.5, 2] while the
# controllers assume k = 1. Gains chosen by a small grid over the three k (README "Wie-Bernstein").
WIE_BERNSTEIN_PLANT = PlantParams(
    mass_cart1_kg=1.0,
    mass_cart2_kg=1.0,
    spring_stiffness_n_per_m=1.0,
    damping_cart1_n_s_per_m=0.0,
    damping_cart2_n_s_per_m=0.0,
    coulomb_cart1_n=0.0,
    coulomb_cart2_n=0.0,
    motor_force_per_volt_n_per_v=1.0,
    motor_back_emf_damping_n_s_per_m=0.0,
    voltage_limit_v=1.0,
)
WIE_BERNSTEIN_ARC = ArcGains(
    k1=0.5,
    k2=0.5,
    k3=0.5,
    k4=0.5,
    w3=1.0,
    w4=1.0,
    gamma=(0.5,) * 6,
    friction_sign_width_m_per_s=0.05,
    robust="tanh",
    compensation="desired",
    anti_windup_rate_per_s=1.0,
    **_tanh_robust(h2=0.3, h3=0.3, h4=0.3, small_signal_gain=1.0, w3=1.0, w4=1.0),
)
WIE_BERNSTEIN = Scenario(
    name="wie_bernstein",
    description="Wie-Bernstein benchmark: m1 = m2 = k = 1, |u| <= 1, unit impulse; settle to 0.1 m in 15 s",
    plant=WIE_BERNSTEIN_PLANT,
    reference=Setpoint(),
    arc=WIE_BERNSTEIN_ARC,
    theta_bounds=ThetaBounds(lower=(0.0, 0.0, -0.2, 0.0, 0.0, -0.2), upper=(0.5, 0.2, 0.2, 0.5, 0.2, 0.2)),
    pid=PidGains(kp_v_per_m=0.1, ki_v_per_m_s=0.02, kd_v_s_per_m=0.5),
    lqr=LqrWeights(q_state=(10.0, 1.0, 1.0, 1.0), q_integral=0.01, r=1.0),
    duration_s=30.0,
    initial_state=(0.0, 1.0, 0.0, 0.0),
    settling_band_m=0.1,
    settling_spec_s=15.0,
    divergence_limit_m=50.0,
)

SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario(),
        Scenario(
            name="sinusoid",
            description="A 20 mm, 0.5 Hz sinusoid faded in over 1 s: friction reverses at every peak",
            reference=Sinusoid(amplitude_m=0.02, frequency_hz=0.5, ramp_s=1.0),
        ),
        Scenario(
            name="multisine",
            description="Three sinusoids (0.25, 0.7, 1.6 Hz; 23 mm in all) faded in over 1 s",
            reference=MultiSine(ramp_s=1.0),
        ),
        Scenario(
            name="filtered_step",
            description="A 20 mm step at 0.5 s through a 5th-order low-pass (Remark 2: V4(0) = 0), 10 s",
            reference=FilteredStep(amplitude_m=0.02, step_time_s=0.5, cutoff_rad_per_s=8.0),
            duration_s=10.0,
        ),
        Scenario(
            name="p2p_slow",
            description="20 mm moves in 2 s with 1 s holds: long creeping approaches into stiction",
            reference=PointToPoint(distance_m=0.02, move_s=2.0, hold_s=1.0),
            duration_s=24.0,
        ),
        Scenario(
            name="p2p_fast",
            description="40 mm moves in 0.5 s with 0.5 s holds: near the 6 V limit",
            reference=PointToPoint(distance_m=0.04, move_s=0.5, hold_s=0.5),
        ),
        WIE_BERNSTEIN,
        WIE_BERNSTEIN.replace(
            name="wie_bernstein_soft",
            description="Wie-Bernstein with the true k = 0.5 (controllers assume k = 1)",
            mismatch={"spring_stiffness_n_per_m": 0.5},
        ),
        WIE_BERNSTEIN.replace(
            name="wie_bernstein_stiff",
            description="Wie-Bernstein with the true k = 2 (controllers assume k = 1)",
            mismatch={"spring_stiffness_n_per_m": 2.0},
        ),
    )
}


def get_scenario(name: str) -> Scenario:
    if name not in SCENARIOS:
        raise unknown_name("scenario", name, SCENARIOS)
    return SCENARIOS[name]


def to_dict(scenario: Scenario) -> dict:
    """A plain, JSON-able description of the scenario (the inverse of `from_dict`)."""
    data = dataclasses.asdict(scenario)
    data["reference"] = {"type": _reference_name(scenario.reference), **dataclasses.asdict(scenario.reference)}
    return data


SECTIONS = {
    "plant": PlantParams,
    "engine": EngineOptions,
    "arc": ArcGains,
    "arc_paper": ArcGains,
    "theta_bounds": ThetaBounds,
    "pid": PidGains,
    "lqr": LqrWeights,
}


def from_dict(data: dict, base: Scenario | None = None) -> Scenario:
    """Rebuild a scenario from `to_dict` output, or from a partial document laid over `base`
    (default: the paper's experiment; a document may name one with `base = "NAME"`). Unknown or
    bad fields raise a one-line `ConfigError`."""
    data = dict(data)
    if "base" in data:
        base = get_scenario(str(data.pop("base")))
    base = base or Scenario()
    kwargs: dict = {}
    if "reference" in data:
        reference = dict(data.pop("reference"))
        kind = reference.pop("type", _reference_name(base.reference))
        if kind not in REFERENCES:
            raise unknown_name("reference type", str(kind), REFERENCES)
        start = base.reference if type(base.reference) is REFERENCES[kind] else REFERENCES[kind]()
        kwargs["reference"] = _build(start, reference, f"reference ({kind})")
    top_level = {f.name for f in dataclasses.fields(Scenario)}
    for key, value in data.items():
        if key in SECTIONS:
            if not isinstance(value, dict):
                raise ConfigError(f"{key} = {value!r} is invalid; allowed: a table of {SECTIONS[key].__name__} fields")
            kwargs[key] = _build(getattr(base, key), value, key)
        elif key in top_level and key != "reference":
            kwargs[key] = tuple(value) if isinstance(value, list) else value
        else:
            raise unknown_name("scenario field", key, sorted(top_level | {"base"}))
    return dataclasses.replace(base, **kwargs)


def _build(start, values: dict, section: str):
    names = {f.name for f in dataclasses.fields(start)}
    for key in values:
        if key not in names:
            raise unknown_name(f"field of [{section}]", key, names)
    converted = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    try:
        return dataclasses.replace(start, **converted)
    except TypeError as exc:  # e.g. a list where a number belongs, caught by a comparison
        raise ConfigError(f"[{section}] has a value of the wrong type ({exc}); allowed: see `fosc-mj show`") from None


def _reference_name(reference: object) -> str:
    for name, cls in REFERENCES.items():
        if type(reference) is cls:
            return name
    raise unknown_name("reference type", type(reference).__name__, REFERENCES)


def load_toml(path: str) -> Scenario:
    """A scenario from a TOML file: any subset of `to_dict`'s fields, over `base` (default: paper)."""
    import tomllib
    from pathlib import Path

    file = Path(path)
    try:
        text = file.read_text()
    except OSError as exc:
        raise ConfigError(
            f"cannot read scenario file {path!r}: {exc.strerror}; allowed: a readable TOML file"
        ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"scenario file {path!r} is not valid TOML: {exc}") from None
    data.setdefault("name", file.stem)
    return from_dict(data)


def to_toml(scenario: Scenario) -> str:
    import tomli_w

    return tomli_w.dumps(to_dict(scenario))


def resolve(name_or_path: str) -> Scenario:
    """A registered scenario by name, or a TOML file by path."""
    if name_or_path.endswith(".toml"):
        return load_toml(name_or_path)
    return get_scenario(name_or_path)


def apply_settings(scenario: Scenario, settings: list[str]) -> Scenario:
    """`--set section.key=value` (or `key=value` for top-level fields); values are TOML literals,
    and a bare word is taken as a string."""
    import tomllib

    data = to_dict(scenario)
    for item in settings:
        if "=" not in item:
            raise ConfigError(f"--set {item!r} is invalid; allowed: section.key=value, e.g. arc.k1=25")
        dotted, raw = item.split("=", 1)
        try:
            value = tomllib.loads(f"v = {raw}")["v"]
        except tomllib.TOMLDecodeError:
            value = raw
        parts = dotted.strip().split(".")
        if len(parts) == 1:
            data[parts[0]] = value
        elif len(parts) == 2:
            section, key = parts
            if section not in data or not isinstance(data[section], dict):
                raise unknown_name("section", section, [*SECTIONS, "reference"])
            data[section][key] = value
        else:
            raise ConfigError(f"--set {item!r} is invalid; allowed: section.key=value with one dot")
    return from_dict(data, base=scenario)
