"""voltage_limit: the amplifier saturates lower than the controller assumes (the engine's plant
gets the lower limit; the controllers keep the scenario's)."""

from __future__ import annotations

from fosc_mj.plant.effects.base import Effect, Parameter, Params
from fosc_mj.plant.params import PlantParams


def engine_plant(params: PlantParams, p: Params) -> PlantParams:
    return params.with_overrides(voltage_limit_v=p["volts"])


EFFECT = Effect(
    name="voltage_limit",
    breaks="the controller's voltage limit: the amplifier saturates lower than the controller assumes",
    parameters={"volts": Parameter(4.0, 0.5, 6.0, "V")},
    engine_plant=engine_plant,
)
