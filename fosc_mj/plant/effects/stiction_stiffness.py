"""stiction_stiffness: how firmly MuJoCo's soft frictionloss holds a stuck cart (its impedance)."""

from __future__ import annotations

import mujoco

from fosc_mj.plant.effects.base import Effect, Parameter, Params


def edit_spec(spec: mujoco.MjSpec, p: Params) -> None:
    d0 = p["impedance"]  # creep ~ push * timeconst * (1 - d0) / (2 d0): ~1e-3 m/s at 1 N, the defaults
    for joint in ("y1", "y2"):
        spec.joint(joint).solimp_friction[:2] = [d0, d0]


EFFECT = Effect(
    name="stiction_stiffness",
    breaks="soft frictionloss: how firmly a stuck cart sticks, from MuJoCo's creep (0.9) to nearly hard",
    parameters={"impedance": Parameter(0.99, 0.5, 0.99999, "")},
    edit_spec=edit_spec,
)
