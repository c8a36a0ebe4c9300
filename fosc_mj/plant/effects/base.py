"""What an engine effect declares: its parameters (ranges, integer-ness), the assumption of the
design model it breaks, and the hooks it implements.

Hooks (each optional; an effect has at least one), all given the effect's validated parameters `p`:

- `edit_spec(spec, p)`: change the MJCF through `mujoco.MjSpec` after the plant's parameters are
  written (bodies, joints, actuator dynamics, contacts, solver options);
- `engine_plant(params, p) -> PlantParams`: change the parameters the engine simulates (the
  controllers keep the scenario's `plant`);
- `measurement(p, control_period_s) -> Measurement`: a stage between the true state and what the
  controller sees, called once per control period;
- `actuation(p, control_period_s) -> Actuation`: a stage between the voltage computed and the one
  that arrives, called once per control period;
- `force(p) -> CartForce`: an extra force on one cart as a function of (t, x), applied at every
  integrator stage (it must be continuous in t and x).

Model hooks (`edit_spec`, `engine_plant`) act wherever a plant is built (`fosc_mj.plant.builder`);
loop hooks act in `fosc_mj.plant.effects.loop.LoopEffects`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from fosc_mj.errors import ConfigError, is_finite_number, require
from fosc_mj.registry import is_identifier

if TYPE_CHECKING:
    import mujoco

    from fosc_mj.plant.params import PlantParams

Params = Mapping[str, float]  # an effect's validated parameters, every one filled in
State = tuple[float, float, float, float]  # x = (y1, y1', y2, y2'), m and m/s
CartForce = Callable[[float, State], tuple[int, float]]  # (t, x) -> (cart 1 or 2, force in N)


@dataclass(frozen=True)
class Parameter:
    """One parameter of an effect: its default, the closed range [low, high] allowed, its unit."""

    default: float
    low: float
    high: float
    unit: str = ""
    integer: bool = False

    def __post_init__(self) -> None:
        for name in ("default", "low", "high"):
            value = getattr(self, name)
            require(is_finite_number(value), f"parameter.{name}", value, "a finite number")
        require(self.low <= self.high, "parameter.low", self.low, f"a number <= high ({self.high:g})")
        require(
            self.low <= self.default <= self.high,
            "parameter.default",
            self.default,
            f"a number in [{self.low:g}, {self.high:g}]",
        )
        require(isinstance(self.unit, str), "parameter.unit", self.unit, "a string (empty: no unit)")
        require(isinstance(self.integer, bool), "parameter.integer", self.integer, "true or false")
        if self.integer:
            for name in ("default", "low", "high"):
                value = getattr(self, name)
                require(float(value).is_integer(), f"parameter.{name}", value, "a whole number (integer parameter)")

    @property
    def allowed(self) -> str:
        kind = "an integer" if self.integer else "a number"
        return f"{kind} in [{self.low:g}, {self.high:g}] {self.unit}".rstrip()


class Measurement(Protocol):
    """A per-run stage of what the controller measures (encoder counts, noise...)."""

    def reset(self, rng: np.random.Generator) -> None:
        """Back to the start of a run; `rng` is the run's one generator (from the scenario seed)."""

    def measure(self, x: State) -> State:
        """The state as this stage passes it on (called once per control period)."""


class Actuation(Protocol):
    """A per-run stage between the voltage computed and the one that arrives (delays...)."""

    def reset(self, rng: np.random.Generator) -> None: ...

    def actuate(self, u_v: float) -> float:
        """The voltage that arrives now, given the one passed in (called once per control period)."""


HOOKS = ("edit_spec", "engine_plant", "measurement", "actuation", "force")
MODEL_HOOKS = ("edit_spec", "engine_plant")


@dataclass(frozen=True)
class Effect:
    """A named, parameterised departure of the plant from the design model (see the module doc)."""

    name: str
    breaks: str  # the assumption of the design model it breaks, one line
    parameters: Mapping[str, Parameter]
    edit_spec: Callable[[mujoco.MjSpec, Params], None] | None = None
    engine_plant: Callable[[PlantParams, Params], PlantParams] | None = None
    measurement: Callable[[Params, float], Measurement] | None = None
    actuation: Callable[[Params, float], Actuation] | None = None
    force: Callable[[Params], CartForce] | None = None

    def __post_init__(self) -> None:
        if not is_identifier(self.name):
            raise ConfigError(f"effect name {self.name!r} is invalid; allowed: lower-case letters, digits and _")
        require(
            isinstance(self.breaks, str) and self.breaks.strip() and "\n" not in self.breaks,
            f"effect {self.name}: breaks",
            self.breaks,
            "one non-empty line",
        )
        require(
            isinstance(self.parameters, Mapping)
            and all(is_identifier(k) and isinstance(v, Parameter) for k, v in self.parameters.items()),
            f"effect {self.name}: parameters",
            self.parameters,
            "a table of lower-case names = Parameter",
        )
        for hook in HOOKS:
            value = getattr(self, hook)
            require(value is None or callable(value), f"effect {self.name}: {hook}", value, "a function or None")
        require(
            any(getattr(self, hook) is not None for hook in HOOKS),
            f"effect {self.name}: hooks",
            "none",
            f"at least one of {', '.join(HOOKS)}",
        )

    @property
    def hooks(self) -> tuple[str, ...]:
        """The hooks this effect implements, in the order the pipeline calls them."""
        return tuple(hook for hook in HOOKS if getattr(self, hook) is not None)

    @property
    def in_model(self) -> bool:
        """Whether it changes the compiled model or the engine's plant parameters."""
        return any(getattr(self, hook) is not None for hook in MODEL_HOOKS)

    @property
    def in_loop(self) -> bool:
        """Whether it acts in the control loop (measurement, actuation or an applied force)."""
        return any(getattr(self, hook) is not None for hook in HOOKS if hook not in MODEL_HOOKS)

    @property
    def in_environment(self) -> bool:
        """Whether `fosc_mj.env` can honour it: model hooks act on its model, measurement and
        actuation on its observation and action; an applied force acts at every integrator stage,
        which needs a control callback that the environment does not run."""
        return self.force is None
