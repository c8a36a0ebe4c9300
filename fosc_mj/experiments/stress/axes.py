"""A sweep's axes: `SECTION.KEY=RANGE` parsed and checked against what each section allows, the
sweep's points (a grid, or seeded uniform draws) and the scenario at a point."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from fosc_mj.errors import ConfigError, unknown_name
from fosc_mj.experiments.stress import sensing_axes
from fosc_mj.plant.effects import EFFECTS
from fosc_mj.plant.model import INTEGRATORS, EngineOptions
from fosc_mj.plant.params import PlantParams
from fosc_mj.scenario import Scenario
from fosc_mj.scenario.assignments import parse_assignment

# The default sweep (no scenario, no axis): the paper's experiment over +-20 % on the plant's
# masses, spring and Coulomb levels, the uncertainty a testbed's identification leaves.
DEFAULT_AXES = (
    "mismatch.mass_cart1_kg=0.8:1.2",
    "mismatch.mass_cart2_kg=0.8:1.2",
    "mismatch.spring_stiffness_n_per_m=0.8:1.2",
    "mismatch.coulomb_cart1_n=0.8:1.2",
    "mismatch.coulomb_cart2_n=0.8:1.2",
)
MAX_RUNS = 100_000  # points x controllers: a day of 1 s runs on a 1-core machine... times a cluster

# Scenario settings a sweep may walk besides effects and mismatch: (low, high) or the allowed names
SETTINGS = {
    "engine.timestep_s": (1e-5, 0.01),
    "engine.noslip_iterations": (0, 100),
    "engine.integrator": tuple(INTEGRATORS),
    "scenario.control_period_s": (1e-4, 0.05),
}


@dataclass(frozen=True)
class Axis:
    section: str
    key: str
    values: tuple | None  # a grid (numbers, or names for engine.integrator)
    low: float | None = None  # or uniform draws in [low, high]
    high: float | None = None

    @property
    def label(self) -> str:
        return f"{self.section}.{self.key}"


def parse_axis(text: str) -> Axis:
    invalid = f"--effect {text!r} is invalid; allowed: SECTION.KEY=LOW:HIGH or SECTION.KEY=A,B,C"
    assignment = parse_assignment(text, error=invalid, toml=False)  # LOW:HIGH and A,B,C are no TOML
    section, dot, key = assignment.key.partition(".")
    spec = assignment.text
    if not dot or not spec:
        raise ConfigError(invalid)
    if section == "sensing":
        allowed = sensing_axes.allowed(key)
        if isinstance(allowed[0], str):
            return Axis(section, key, _names(spec, f"sensing.{key}", allowed))
        low_allowed, high_allowed = allowed
    elif section in ("engine", "scenario"):
        label = f"{section}.{key}"
        if label not in SETTINGS:
            known = [k.split(".", 1)[1] for k in SETTINGS if k.startswith(section)]
            raise unknown_name(f"{section} setting", key, known)
        allowed = SETTINGS[label]
        if isinstance(allowed[0], str):
            return Axis(section, key, _names(spec, label.replace("engine.", ""), allowed))
        low_allowed, high_allowed = allowed
    elif section == "mismatch":
        if key not in PlantParams.field_names():
            raise unknown_name("mismatch parameter", key, PlantParams.field_names())
        low_allowed, high_allowed = 0.05, 20.0
    elif section in EFFECTS:  # an effect's parameter, within its declared range
        params = EFFECTS[section].parameters
        if key not in params:
            raise unknown_name(f"parameter of effect {section}", key, params)
        low_allowed, high_allowed = params[key].low, params[key].high
    else:
        raise unknown_name("effect", section, [*EFFECTS, "mismatch", "engine", "scenario", "sensing"])
    try:
        if ":" in spec:
            low, high = (float(v) for v in spec.split(":", 1))
            numbers, axis = (low, high), Axis(section, key, None, low, high)
        else:
            numbers = tuple(float(v) for v in spec.split(","))
            axis = Axis(section, key, numbers)
    except ValueError:
        raise ConfigError(f"--effect {text!r}: {spec!r} is not LOW:HIGH or a comma list of numbers") from None
    if axis.values is None and not axis.low < axis.high:
        raise ConfigError(f"--effect {text!r}: LOW {axis.low:g} is not below HIGH {axis.high:g}; allowed: LOW < HIGH")
    for v in numbers:
        if not (math.isfinite(v) and low_allowed <= v <= high_allowed):
            raise ConfigError(f"--effect {text!r}: {v:g} is outside the allowed [{low_allowed:g}, {high_allowed:g}]")
    return axis


def _names(spec: str, kind: str, allowed: tuple[str, ...]) -> tuple[str, ...]:
    names = tuple(v.strip() for v in spec.split(","))
    for name in names:
        if name not in allowed:
            raise unknown_name(kind, name, allowed)
    return names


def plan(axes: list[Axis], samples: int, seed: int, *, controllers: int = 1) -> list[dict[str, float]]:
    """The points of the sweep: the grid's product, or `samples` uniform draws (grid axes cycle).
    Refused before anything is drawn: more than `MAX_RUNS` runs (points x `controllers`)."""
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ConfigError(f"--samples {samples} is invalid; allowed: an integer >= 1")
    grid = all(a.values is not None for a in axes)
    points = math.prod(len(a.values) for a in axes) if grid else samples
    if points * max(controllers, 1) > MAX_RUNS:
        what = " x ".join(str(len(a.values)) for a in axes) + " grid points" if grid else f"--samples {samples}"
        raise ConfigError(
            f"{what} x {controllers} controller(s) is {points * controllers} runs; allowed: at most {MAX_RUNS} "
            "runs in one sweep (fewer samples, grid values or controllers)"
        )
    rng = np.random.default_rng(seed)
    if grid:
        points = [{}]
        for a in axes:
            points = [{**p, a.label: v} for p in points for v in a.values]
        return points
    points = []
    for i in range(samples):
        point = {}
        for a in axes:
            point[a.label] = a.values[i % len(a.values)] if a.values is not None else float(rng.uniform(a.low, a.high))
        points.append(point)
    return points


def scenario_at(base: Scenario, point: dict) -> Scenario:
    effects = {k: dict(v) for k, v in base.effects.items()}
    mismatch = dict(base.mismatch)
    engine, changes, sensing = dataclasses.asdict(base.engine), {}, {}
    for label, value in point.items():
        section, key = label.split(".", 1)
        if section == "sensing":
            sensing[key] = value
        elif section == "mismatch":
            mismatch[key] = value
        elif section == "engine":
            engine[key] = int(value) if key == "noslip_iterations" else value
        elif section == "scenario":  # the control period; the timestep shrinks to divide it
            steps = max(1, math.ceil(value / engine["timestep_s"] - 1e-9))
            changes["control_period_s"], engine["timestep_s"] = value, value / steps
        else:
            effects.setdefault(section, {})[key] = value
    if sensing:
        changes["sensing"] = sensing_axes.apply(base.sensing, sensing)
    return base.replace(effects=effects, mismatch=mismatch, engine=EngineOptions(**engine), **changes)


def check_points(base: Scenario, points: list[dict]) -> None:
    """Build every point's scenario before any run: a value the scenario refuses (a cutoff above the
    loop's Nyquist frequency) or a sensing axis that changes nothing is one line, and nothing runs."""
    for point in points:
        scenario = scenario_at(base, point)
        sensing = {label.split(".", 1)[1]: v for label, v in point.items() if label.startswith("sensing.")}
        sensing_axes.check_effective(scenario.sensing, sensing, base.name)


