"""asymmetric_friction: a cart's Coulomb force is larger moving one way (an applied force)."""

from __future__ import annotations

import math

from fosc_mj.plant.effects.base import CartForce, Effect, Parameter, Params

# Smooth width of the direction switch (m/s): plant forces must be continuous in (t, x) (they act
# at every integrator stage); 1 mm/s is well below the moves' speeds.
ASYMMETRY_WIDTH_M_PER_S = 1e-3


def force(p: Params) -> CartForce:
    cart, extra = int(p["cart"]), p["extra_n"]
    velocity = 1 if cart == 1 else 3

    def asymmetry(t: float, x) -> tuple[int, float]:
        # extra > 0: |extra| more friction moving forward (+x); extra < 0: moving backward
        moving = math.tanh(math.copysign(1.0, extra) * x[velocity] / ASYMMETRY_WIDTH_M_PER_S)
        return cart, -extra * max(0.0, moving)

    return asymmetry


EFFECT = Effect(
    name="asymmetric_friction",
    breaks="S_f(v) odd (the same friction both ways): a cart's Coulomb force is larger moving one way",
    parameters={"cart": Parameter(1, 1, 2, "", integer=True), "extra_n": Parameter(0.5, -3.0, 3.0, "N")},
    force=force,
)
