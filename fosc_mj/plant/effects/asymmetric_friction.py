"""asymmetric_friction: a cart's Coulomb force is larger moving one way.

Asymmetric Coulomb friction, F+ moving forward (+x) and F- moving backward, is exactly a symmetric
Coulomb force of (F+ + F-)/2 plus a constant force of -(F+ - F-)/2 on that cart: at rest the cart
breaks away forward beyond F+ and backward beyond F-, moving it feels F+ or F-. So the effect
changes the engine's plant: the cart's `frictionloss` rises by |extra_n|/2 and its constant
disturbance Delta_n (eq. 1, entering with a minus sign) by extra_n/2. MuJoCo then sticks and breaks
away at the right levels (hard stiction included), and the compiled loop runs it.
"""

from __future__ import annotations

import dataclasses

from fosc_mj.plant.effects.base import Effect, Parameter, Params
from fosc_mj.plant.params import PlantParams


def engine_plant(params: PlantParams, p: Params) -> PlantParams:
    """extra_n > 0: F+ = Ff + extra_n, F- = Ff; extra_n < 0: F- = Ff + |extra_n|, F+ = Ff."""
    cart, extra = int(p["cart"]), p["extra_n"]
    coulomb, disturbance = f"coulomb_cart{cart}_n", f"disturbance_cart{cart}_n"
    return dataclasses.replace(
        params,
        **{
            coulomb: getattr(params, coulomb) + abs(extra) / 2,
            disturbance: getattr(params, disturbance) + extra / 2,
        },
    )


EFFECT = Effect(
    name="asymmetric_friction",
    breaks="S_f(v) odd (the same friction both ways): a cart's Coulomb force is larger moving one way",
    parameters={"cart": Parameter(1, 1, 2, "", integer=True), "extra_n": Parameter(0.5, -3.0, 3.0, "N")},
    engine_plant=engine_plant,
)
