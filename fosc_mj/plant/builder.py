"""The one plant builder: a scenario's plant, engine options, mismatch and effects -> the compiled
model and its `Plant`. `fosc-mj run`, the dm_control environment, the passive viewer and the
bench all build through here, so the model they step is the same, field for field.

The engine's plant is the scenario's `plant` with the `mismatch` factors applied, then every
effect's `engine_plant` change (e.g. a lower voltage limit); the controllers keep `plant`. The
model is that plant written into the MJCF, with the engine options and every effect's model edit.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import mujoco

from fosc_mj.errors import unknown_name
from fosc_mj.plant import effects as effect_registry
from fosc_mj.plant.engine import Plant
from fosc_mj.plant.model import EngineOptions
from fosc_mj.plant.params import PlantParams


class PlantSource(Protocol):
    """What the builder reads (a `fosc_mj.scenario.Scenario` is one)."""

    plant: PlantParams
    engine: EngineOptions
    mismatch: Mapping[str, float]
    effects: Mapping[str, Mapping[str, float]]


def engine_params(
    plant: PlantParams, mismatch: Mapping[str, float], effects: Mapping[str, Mapping[str, float]]
) -> PlantParams:
    """The plant MuJoCo simulates: `plant` with the `mismatch` factors, then the effects' changes."""
    for key in mismatch:
        if key not in PlantParams.field_names():
            raise unknown_name("mismatch parameter", str(key), PlantParams.field_names())
    scaled = plant.with_overrides(**{k: getattr(plant, k) * f for k, f in mismatch.items()})
    return effect_registry.engine_plant(scaled, effects)


def build_plant(source: PlantSource) -> Plant:
    """The compiled model of `source` with its data, reset to rest (compile before any callback)."""
    chosen = source.effects
    edit = (lambda spec: effect_registry.edit_spec(spec, chosen)) if chosen else None
    return Plant(engine_params(source.plant, source.mismatch, chosen), source.engine, edit=edit)


def build_model(source: PlantSource) -> mujoco.MjModel:
    """The compiled model alone (what `build_plant(source).model` is)."""
    return build_plant(source).model
