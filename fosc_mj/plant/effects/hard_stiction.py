"""hard_stiction: a stuck cart truly sticks (MuJoCo's noslip solver) instead of creeping."""

from __future__ import annotations

import mujoco

from fosc_mj.plant.effects.base import Effect, Parameter, Params


def edit_spec(spec: mujoco.MjSpec, p: Params) -> None:
    # at least the effect's iterations: a higher engine.noslip_iterations is kept
    spec.option.noslip_iterations = max(int(spec.option.noslip_iterations), int(p["noslip_iterations"]))


EFFECT = Effect(
    name="hard_stiction",
    breaks="S_f(v) friction: a stuck cart truly sticks (MuJoCo's noslip) instead of creeping",
    parameters={"noslip_iterations": Parameter(1, 1, 10, "", integer=True)},
    edit_spec=edit_spec,
)
