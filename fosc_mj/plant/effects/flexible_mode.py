"""flexible_mode: an unmodelled mass on a spring (a structural mode) rides on cart 1.

`frequency_hz` sets the appendage's own frequency, sqrt(stiffness / mass_kg) / 2 pi, with cart 1
held still; coupled to the free carts the mode sits higher (at the defaults about 20.9 Hz for
20 Hz, and 28 Hz with mass_kg = 1)."""

from __future__ import annotations

import math

import mujoco

from fosc_mj.plant.effects.base import Effect, Parameter, Params


def edit_spec(spec: mujoco.MjSpec, p: Params) -> None:
    mass, w = p["mass_kg"], 2 * math.pi * p["frequency_hz"]
    body = spec.body("cart1").add_body(name="appendage", pos=[0.0, 0.0, 0.03])
    body.add_joint(
        name="appendage_slide",
        type=mujoco.mjtJoint.mjJNT_SLIDE,
        axis=[1.0, 0.0, 0.0],
        stiffness=[mass * w * w, 0.0, 0.0],
        damping=[2 * p["damping_ratio"] * mass * w, 0.0, 0.0],
    )
    body.add_geom(name="appendage_box", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.01, 0.01, 0.01], mass=mass)


EFFECT = Effect(
    name="flexible_mode",
    breaks="two rigid carts: an unmodelled mass on a spring rides on cart 1 (frequency_hz: with cart 1 held)",
    parameters={
        "mass_kg": Parameter(0.1, 0.01, 1.0, "kg"),
        "frequency_hz": Parameter(20.0, 2.0, 200.0, "Hz"),
        "damping_ratio": Parameter(0.02, 0.0, 1.0, ""),
    },
    edit_spec=edit_spec,
)
