"""cart_collision: cart 1 strikes cart 2 once y1 - y2 reaches the gap (a frictionless contact pair)."""

from __future__ import annotations

import mujoco

from fosc_mj.plant.effects.base import Effect, Parameter, Params

BUMPER_RADIUS_M = 0.005


def edit_spec(spec: mujoco.MjSpec, p: Params) -> None:
    # Two massless bumpers, cart 1's front face against cart 2's back, `gap_m` apart at rest;
    # an explicit contact pair (every other geom has contype 0). The spring acts on y2 - y1,
    # not on the bodies' positions, so contact comes when y1 - y2 = gap.
    gap, radius = p["gap_m"], BUMPER_RADIUS_M
    cart1, cart2 = spec.body("cart1"), spec.body("cart2")
    face1 = spec.geom("cart1_box").size[0]
    offset = cart2.pos[0] - cart1.pos[0]
    sphere = mujoco.mjtGeom.mjGEOM_SPHERE
    cart1.add_geom(name="bumper1", type=sphere, size=[radius, 0, 0], pos=[face1 + radius, 0, 0], mass=0.0)
    pos2 = face1 + 3 * radius + gap - offset
    cart2.add_geom(name="bumper2", type=sphere, size=[radius, 0, 0], pos=[pos2, 0, 0], mass=0.0)
    pair = spec.add_pair(geomname1="bumper1", geomname2="bumper2")
    pair.solref = [0.005, 1.0]  # stiff, critically damped: carts, not cushions
    pair.condim = 1  # a frictionless strike along the rail
    spec.option.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONTACT)  # the MJCF turns contacts off


EFFECT = Effect(
    name="cart_collision",
    breaks="carts that pass through each other: cart 1 strikes cart 2 once y1 - y2 reaches the gap",
    parameters={"gap_m": Parameter(0.002, 1e-4, 0.1, "m")},
    edit_spec=edit_spec,
)
