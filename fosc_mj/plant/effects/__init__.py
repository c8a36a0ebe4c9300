"""Engine effects: named, parameterised, composable departures of the plant from the design model.

One file per effect declares it (`base.Effect`: parameters with ranges, what it breaks, and the
hooks it implements: a model edit on the MjSpec, a change of the engine's plant parameters, a
measurement or actuation stage of the loop, an applied force); `EFFECTS` registers them. A
scenario lists them under `effects` (TOML: `[effects.motor_lag] time_constant_s = 0.005`; CLI:
`--effect motor_lag` or `--effect motor_lag:time_constant_s=0.01`). `fosc-mj effects` lists them.

Adding an effect: a module beside these with an `EFFECT = Effect(...)`, and its name in
`_BUILT_IN` below; or, from outside the package, `EFFECTS.register(Effect(...))`.
Every reader (validation, the plant builder, the loop, stress axes, the environment, the CLI)
goes through `EFFECTS`, in registration order, whatever order a scenario lists them in.
"""

from __future__ import annotations

from collections.abc import Mapping

import mujoco

from fosc_mj.errors import ConfigError, is_finite_number, require, unknown_name
from fosc_mj.plant.effects import (
    asymmetric_friction,
    cart_collision,
    delay,
    disturbance,
    encoder,
    end_stops,
    flexible_mode,
    hard_stiction,
    motor_lag,
    sensor_noise,
    stiction_stiffness,
    voltage_limit,
)
from fosc_mj.plant.effects.base import Actuation, CartForce, Effect, Measurement, Parameter, Params
from fosc_mj.plant.effects.cart_collision import BUMPER_RADIUS_M
from fosc_mj.plant.effects.loop import LoopEffects
from fosc_mj.plant.params import PlantParams
from fosc_mj.registry import Registry

EFFECTS: Registry[Effect] = Registry("effect")

_BUILT_IN = (
    hard_stiction,
    stiction_stiffness,
    motor_lag,
    voltage_limit,
    flexible_mode,
    encoder,
    sensor_noise,
    delay,
    disturbance,
    end_stops,
    cart_collision,
    asymmetric_friction,
)
for _module in _BUILT_IN:
    EFFECTS.register(_module.EFFECT)


def validate(effects: Mapping) -> dict[str, dict[str, float]]:
    """Effects with every parameter filled in from its default, or a one-line `ConfigError`."""
    if not isinstance(effects, Mapping):
        raise ConfigError(f"effects = {effects!r} is invalid; allowed: a table of effect name = parameters")
    full = {}
    for name, given in effects.items():
        if name not in EFFECTS:
            raise unknown_name("effect", str(name), EFFECTS)
        given = given or {}
        if not isinstance(given, Mapping):
            raise ConfigError(f"effects.{name} = {given!r} is invalid; allowed: a table of its parameters")
        params = EFFECTS[name].parameters
        values = {}
        for key in given:
            if key not in params:
                raise unknown_name(f"parameter of effect {name}", str(key), params)
        for key, p in params.items():
            value = given.get(key, p.default)
            ok = is_finite_number(value)
            ok = ok and p.low <= value <= p.high and (not p.integer or float(value).is_integer())
            require(ok, f"effects.{name}.{key}", value, p.allowed)
            values[key] = int(value) if p.integer else float(value)
        full[name] = values
    return full


def chosen(effects: Mapping[str, Params]) -> list[tuple[Effect, Params]]:
    """(effect, parameters) of every effect in `effects`, in registration order."""
    for name in effects:
        EFFECTS.lookup(name)
    return [(effect, effects[name]) for name, effect in EFFECTS.items() if name in effects]


def edit_spec(spec: mujoco.MjSpec, effects: Mapping[str, Params]) -> None:
    """Apply the model edits of `effects` to the spec (after the plant's parameters are written)."""
    for effect, p in chosen(effects):
        if effect.edit_spec is not None:
            effect.edit_spec(spec, p)


def engine_plant(params: PlantParams, effects: Mapping[str, Params]) -> PlantParams:
    """`params` with the engine-plant changes of `effects` (e.g. a lower voltage limit)."""
    for effect, p in chosen(effects):
        if effect.engine_plant is not None:
            params = effect.engine_plant(params, p)
    return params


def describe() -> str:
    lines = []
    for e in EFFECTS.values():
        params = ", ".join(
            f"{k}={p.default:g} [{p.low:g}, {p.high:g}]{' ' + p.unit if p.unit else ''}"
            for k, p in e.parameters.items()
        )
        lines.append(f"{e.name:14s} {params}\n{'':14s} breaks: {e.breaks}")
        env = "honoured" if e.in_environment else "refused (a force applied inside the control loop)"
        lines.append(f"{'':14s} hooks: {', '.join(e.hooks)}; environment: {env}")
    lines.append(
        "\nBeside the effects, `fosc-mj stress` sweeps (and `--set` changes) the engine and the loop:\n"
        "  engine.timestep_s (0, 0.01] s, engine.integrator = euler, implicit, implicitfast, rk4,\n"
        "  engine.noslip_iterations [0, 100], scenario.control_period_s [1e-4, 0.05] s (the ZOH period;\n"
        "  a sweep shrinks the timestep to divide it), mismatch.<plant parameter> (a factor, e.g.\n"
        "  mismatch.coulomb_cart1_n=3: friction beyond the adaptation bounds)."
    )
    from fosc_mj.plant.sensing import describe as describe_sensing

    lines.append(describe_sensing())
    return "\n".join(lines)


__all__ = [
    "BUMPER_RADIUS_M",
    "EFFECTS",
    "Actuation",
    "CartForce",
    "Effect",
    "LoopEffects",
    "Measurement",
    "Params",
    "Parameter",
    "chosen",
    "describe",
    "edit_spec",
    "engine_plant",
    "validate",
]
