"""motor_lag: the voltage reaches the motor force through a first-order (electrical) lag."""

from __future__ import annotations

import mujoco

from fosc_mj.plant.effects.base import Effect, Parameter, Params


def edit_spec(spec: mujoco.MjSpec, p: Params) -> None:
    motor = spec.actuator("motor")
    motor.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT  # exact for any time constant, even below dt
    motor.dynprm[0] = p["time_constant_s"]


EFFECT = Effect(
    name="motor_lag",
    breaks="F = a1 u - a2 y2' instantly (eq. 2): the voltage reaches the force through a first-order lag",
    parameters={"time_constant_s": Parameter(0.005, 1e-4, 0.2, "s")},
    edit_spec=edit_spec,
)
