"""disturbance: an external force on one cart, a step (frequency 0) or a sinusoid, from start_s for
duration_s (0: to the end; a short duration makes an impulse of amplitude x duration).

Sign: a positive amplitude pushes the cart toward +x, the opposite of eq. (1)'s Delta (which enters
with a minus sign): amplitude_n = a is Delta = -a. The onset is exact: MuJoCo's clock is a sum of
timesteps (1.1 s is reached as 1.0999999999999897 s), so instants within ONSET_TOLERANCE_S of the
start or the end count as reached."""

from __future__ import annotations

import math
from math import sin

from fosc_mj.plant.effects.base import CartForce, Effect, Parameter, Params

# well above the summed clock's rounding (1e-11 s after 1e4 s of 1 ms steps), well below a timestep
ONSET_TOLERANCE_S = 1e-9


# A formula (fosc_mj.sim.native.formula_c prints it into the compiled loop, operation for operation).
def disturbance_force(t: float, amplitude: float, frequency: float, start: float, begin: float, end: float) -> float:
    """The `disturbance` effect's force (N, toward +x) at time t: a step (frequency 0) or a sinusoid
    from `start`, on while begin <= t < end (the start and end with the clock's tolerance)."""
    return (
        (amplitude * (sin(2.0 * 3.141592653589793 * frequency * (t - start)) if frequency > 0.0 else 1.0))
        if (begin <= t and t < end)
        else 0.0
    )


def force(p: Params) -> CartForce:
    cart, amp, f, start = int(p["cart"]), p["amplitude_n"], p["frequency_hz"], p["start_s"]
    end = start + p["duration_s"] - ONSET_TOLERANCE_S if p["duration_s"] > 0 else math.inf
    begin = start - ONSET_TOLERANCE_S

    def disturbance(t: float, x) -> tuple[int, float]:
        return cart, disturbance_force(t, amp, f, start, begin, end)

    # what the compiled loop needs to apply the same force (disturbance_force's arguments)
    disturbance.native = (cart, amp, f, start, begin, end)
    return disturbance


EFFECT = Effect(
    name="disturbance",
    breaks="Delta bounded and constant: an external force on a cart (positive: toward +x), a step (frequency 0)"
    " or a sinusoid, lasting duration_s (0: to the end; e.g. 0.01 s: an impulse of amplitude x duration N s)",
    parameters={
        "cart": Parameter(1, 1, 2, "", integer=True),
        "amplitude_n": Parameter(0.5, -20.0, 20.0, "N"),
        "frequency_hz": Parameter(0.0, 0.0, 50.0, "Hz"),
        "start_s": Parameter(1.0, 0.0, 1e4, "s"),
        "duration_s": Parameter(0.0, 0.0, 1e4, "s"),
    },
    force=force,
)
