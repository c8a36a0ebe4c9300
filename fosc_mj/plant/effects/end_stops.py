"""end_stops: both carts hit stiff joint limits at +-range_m."""

from __future__ import annotations

import mujoco

from fosc_mj.plant.effects.base import Effect, Parameter, Params


def edit_spec(spec: mujoco.MjSpec, p: Params) -> None:
    r = p["range_m"]
    for joint in ("y1", "y2"):
        j = spec.joint(joint)
        j.range = [-r, r]
        j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        j.solref_limit = [0.005, 1.0]  # a stiff stop (MuJoCo's default 0.02 s lets a 6 V push sink ~1 mm)


EFFECT = Effect(
    name="end_stops",
    breaks="an unbounded rail: both carts hit end stops at +-range",
    parameters={"range_m": Parameter(0.05, 1e-3, 1.0, "m")},
    edit_spec=edit_spec,
)
