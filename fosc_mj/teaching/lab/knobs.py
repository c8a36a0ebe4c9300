"""What the lab's page sets, as the CLI would take it, and the runs it asks for.

A `Choice` holds the page's knobs. `runs_of(choice)` builds each run's scenario the way `fosc-mj
run` does (`--set` assignments, `--effect NAME:key=value`, `--duration-s`), so a bad value is the
CLI's own one-line `ConfigError`. A gain knob is a factor on the gain the scenario holds (a gain
spans decades, so the page moves its log10). A demo, once chosen, supplies the runs (each with its
own scenario and controller) and its note; the knobs then apply to every run of it.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from fosc_mj.catalog.controllers import CONTROLLERS
from fosc_mj.errors import ConfigError
from fosc_mj.plant.effects import EFFECTS
from fosc_mj.run.single import Run, run_scenario
from fosc_mj.scenario import SCENARIOS, Scenario, apply_settings, resolve
from fosc_mj.teaching.measures import MM

MAX_DURATION_S = 60.0  # a page waits for its runs: keep each well under a few seconds
# what one change of the knobs may cost, all its runs together: the duration alone does not bound
# it (a typed engine.timestep_s=1e-5 makes a 5 s run 500,000 steps); the compiled loop steps about
# 300,000 a second, and a run keeps some 600 bytes per control period (about 180 MB at the cap)
MAX_STEPS = 600_000
MAX_PERIODS = 300_000
GAIN_DECADES = 1.0  # a gain knob moves its gain from a tenth to ten times the scenario's
# above a demo's note once a knob has moved: the note's numbers are those of the demo's own runs
KNOBS_MOVED = "(The note below describes the demo's own runs; the plots show them with the knobs moved.)"


@dataclass(frozen=True)
class Choice:
    """The page's knobs. `gain_log10`: (controller, field) -> log10 of the factor on that gain;
    `effect`: (name, parameter, value) or None; `settings`: extra `--set` assignments."""

    scenario: str = "paper"
    controllers: tuple[str, ...] = ("arc", "pid")
    demo: str | None = None
    duration_s: float = 5.0
    gain_log10: dict[tuple[str, str], float] = field(default_factory=dict)
    effect: tuple[str, str, float] | None = None
    settings: tuple[str, ...] = ()


@dataclass(frozen=True)
class Outcome:
    """What the page draws: the runs by label, and the note of the demo chosen (Markdown) or None."""

    runs: dict[str, Run]
    note: str | None


def gain_knobs(scenario: Scenario, controller: str) -> dict[str, float | tuple[float, ...]]:
    """The gains of `controller` in `scenario` a knob can scale, field -> value: every positive
    float, and every tuple of non-negative floats (one knob scales it whole: ARC's six adaptation
    rates move together)."""
    gains = CONTROLLERS.lookup(controller).gains(scenario)
    out: dict[str, float | tuple[float, ...]] = {}
    for f in dataclasses.fields(gains):
        value = getattr(gains, f.name)
        if _is_gain(value) and value > 0:
            out[f.name] = value
        elif isinstance(value, tuple) and value and all(_is_gain(v) and v >= 0 for v in value) and any(value):
            out[f.name] = value
    return out


def _is_gain(value: object) -> bool:
    return isinstance(value, float) and math.isfinite(value)


def effect_knobs() -> dict[str, dict[str, tuple[float, float, float, str]]]:
    """Effect -> parameter -> (default, low, high, unit), for the effect picker and its slider."""
    return {
        name: {key: (p.default, p.low, p.high, p.unit) for key, p in effect.parameters.items()}
        for name, effect in EFFECTS.items()
    }


def _gain_settings(scenario: Scenario, choice: Choice, controller: str) -> list[str]:
    """`--set SECTION.KEY=VALUE` for each gain knob of `controller` moved off 0."""
    section = CONTROLLERS.lookup(controller).gains_field
    values = gain_knobs(scenario, controller)
    out = []
    for (name, key), log10 in choice.gain_log10.items():
        if name != controller or log10 == 0.0:
            continue
        if key not in values:
            raise ConfigError(f"gain {controller}.{key} has no knob; allowed: {', '.join(values) or 'none'}")
        if not (math.isfinite(log10) and abs(log10) <= GAIN_DECADES):
            raise ConfigError(f"gain factor 10^{log10!r} is invalid; allowed: 10^x with x in [-1, 1]")
        value = values[key]
        scaled = [v * 10.0**log10 for v in value] if isinstance(value, tuple) else value * 10.0**log10
        out.append(f"{section}.{key}={scaled!r}")
    return out


def _configured(scenario: Scenario, choice: Choice, controller: str) -> Scenario:
    """`scenario` with the knobs applied, as `fosc-mj run --set ... --effect ... --duration-s` would."""
    scenario = apply_settings(scenario, list(choice.settings))
    scenario = apply_settings(scenario, _gain_settings(scenario, choice, controller))
    if choice.effect is not None:
        name, key, value = choice.effect
        scenario = scenario.replace(effects={**scenario.effects, name: {key: value}})
    return scenario.replace(duration_s=choice.duration_s)


def check(choice: Choice) -> None:
    """A one-line ConfigError for knobs the page itself could send wrong (the rest is the CLI's)."""
    if not (isinstance(choice.duration_s, float) and 0.0 < choice.duration_s <= MAX_DURATION_S):
        allowed = f"a number in (0, {MAX_DURATION_S:g}] s"
        raise ConfigError(f"duration {choice.duration_s!r} s is invalid; allowed: {allowed}")
    if choice.demo is None:
        if choice.scenario not in SCENARIOS:
            raise ConfigError(f"scenario {choice.scenario!r} is unknown; allowed: {', '.join(SCENARIOS)}")
        if not choice.controllers:
            raise ConfigError("no controller chosen; allowed: one or more of " + ", ".join(CONTROLLERS))
    if choice.effect is not None and choice.effect[0] not in EFFECTS:
        raise ConfigError(f"effect {choice.effect[0]!r} is unknown; allowed: {', '.join(EFFECTS)}")


def runs_of(choice: Choice) -> Outcome:
    """Every run the knobs ask for, in the page's order (a demo's runs in the demo's)."""
    check(choice)
    if choice.demo is not None:
        from fosc_mj.teaching.demos import DEMOS  # the package registers every demo

        demo = DEMOS.lookup(choice.demo)
        built = demo.build(choice.duration_s, None)
        note = demo.note(built.facts)
        if not moved(choice):  # the demo's own runs, which its note describes
            return Outcome(dict(built.runs), note)
        planned = {label: (run.scenario, run.controller) for label, run in built.runs.items()}
        note = f"{KNOBS_MOVED}\n\n{note}"
    else:
        base = resolve(choice.scenario)
        planned = {name: (base, name) for name in choice.controllers}
        note = None
    scenarios = {label: (_configured(s, choice, c), c) for label, (s, c) in planned.items()}  # all checked first
    check_cost([s for s, _ in scenarios.values()])
    return Outcome({label: run_scenario(s, c) for label, (s, c) in scenarios.items()}, note)


def check_cost(scenarios: list[Scenario]) -> None:
    """A one-line ConfigError where these runs together exceed MAX_STEPS engine steps or
    MAX_PERIODS control periods."""
    steps = sum(round(s.duration_s / s.engine.timestep_s) for s in scenarios)
    periods = sum(round(s.duration_s / s.control_period_s) for s in scenarios)
    for amount, limit, what in ((steps, MAX_STEPS, "engine steps"), (periods, MAX_PERIODS, "control periods")):
        if amount > limit:
            raise ConfigError(
                f"these {len(scenarios)} run(s) need {amount:,} {what}; allowed: at most {limit:,} per change "
                "(a shorter duration, a longer engine.timestep_s or control_period_s, or fewer controllers)"
            )


def moved(choice: Choice) -> bool:
    """Whether any knob beyond the scenario, controllers, demo and duration is off its default."""
    return any(choice.gain_log10.values()) or choice.effect is not None or bool(choice.settings)


def split_settings(text: str) -> tuple[str, ...]:
    """`KEY=VALUE, KEY=VALUE` as typed in the page: split at the commas outside brackets, so a
    list value (`arc.gamma=[1, 100, 50, 1, 300, 200]`) stays one assignment."""
    parts, depth, current = [], 0, []
    for char in text:
        depth += {"[": 1, "]": -1}.get(char, 0)
        if char == "," and depth <= 0:
            parts.append("".join(current))
            current = []
        else:
            current.append(char)
    parts.append("".join(current))
    return tuple(part.strip() for part in parts if part.strip())


def series(run: Run) -> dict[str, np.ndarray]:
    """What the page plots of one run: t (s), z1 (mm), u (V), and theta_hat_b1 ... theta_hat_Delta2n
    where it has them."""
    r = run.result
    out = {"t_s": r.t_s, "z1_mm": r.tracking_error_m * MM, "u_v": r.u_v}
    for i, name in enumerate(r.signal_names):
        if name.startswith("theta_hat_"):
            out[name] = r.signals[:, i]
    return out
