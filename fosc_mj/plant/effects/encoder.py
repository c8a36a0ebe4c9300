"""encoder: positions quantised to whole counts, velocities differenced from them over one period."""

from __future__ import annotations

import numpy as np

from fosc_mj.measurement import backward_difference, quantise
from fosc_mj.plant.effects.base import Effect, Parameter, Params, State


class EncoderMeasurement:
    def __init__(self, p: Params, control_period_s: float):
        self.resolution_m = p["resolution_m"]
        self.control_period_s = control_period_s
        self._last_q: tuple[float, float] | None = None
        # the compiled loop runs the same formulas with these constants (fosc_mj.sim.native)
        self.native = ("encoder", (self.resolution_m, control_period_s))

    def reset(self, rng: np.random.Generator) -> None:
        self._last_q = None

    def measure(self, x: State) -> State:
        y1, v1, y2, v2 = x
        res, period = self.resolution_m, self.control_period_s
        q1, q2 = quantise(y1, res), quantise(y2, res)
        first = int(self._last_q is None)
        last = self._last_q or (q1, q2)
        v1, v2 = backward_difference(q1, last[0], period, first), backward_difference(q2, last[1], period, first)
        self._last_q = (q1, q2)
        return (q1, v1, q2, v2)


EFFECT = Effect(
    name="encoder",
    breaks="exact state feedback: positions quantised by an encoder, velocities differenced from them",
    parameters={"resolution_m": Parameter(22.75e-6, 1e-7, 1e-3, "m")},
    measurement=EncoderMeasurement,
)
