"""disturbance: an external force on one cart, a step (frequency 0) or a sinusoid, from start_s for
duration_s (0: to the end; a short duration makes an impulse of amplitude x duration)."""

from __future__ import annotations

import math

from fosc_mj.plant.effects.base import CartForce, Effect, Parameter, Params


def force(p: Params) -> CartForce:
    cart, amp, f, start = int(p["cart"]), p["amplitude_n"], p["frequency_hz"], p["start_s"]
    end = start + p["duration_s"] if p["duration_s"] > 0 else math.inf

    def disturbance(t: float, x) -> tuple[int, float]:
        if not start <= t < end:
            return cart, 0.0
        return cart, amp * (math.sin(2 * math.pi * f * (t - start)) if f > 0 else 1.0)

    return disturbance


EFFECT = Effect(
    name="disturbance",
    breaks="Delta bounded and constant: an external force on a cart, a step (frequency 0) or a sinusoid,"
    " lasting duration_s (0: to the end; e.g. 0.01 s: an impulse of amplitude x duration N s)",
    parameters={
        "cart": Parameter(1, 1, 2, "", integer=True),
        "amplitude_n": Parameter(0.5, -20.0, 20.0, "N"),
        "frequency_hz": Parameter(0.0, 0.0, 50.0, "Hz"),
        "start_s": Parameter(1.0, 0.0, 1e4, "s"),
        "duration_s": Parameter(0.0, 0.0, 1e4, "s"),
    },
    force=force,
)
