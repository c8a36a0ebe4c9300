"""delay: each voltage arrives whole control periods after it is computed (a FIFO of zeros first)."""

from __future__ import annotations

from collections import deque

import numpy as np

from fosc_mj.plant.effects.base import Effect, Parameter, Params


class DelayActuation:
    def __init__(self, p: Params, control_period_s: float):
        self.periods = int(p["periods"])
        self._queue: deque[float] = deque()
        self.native = ("delay", (self.periods,))  # the compiled loop keeps the same FIFO

    def reset(self, rng: np.random.Generator) -> None:
        self._queue = deque([0.0] * self.periods)

    def actuate(self, u_v: float) -> float:
        self._queue.append(u_v)
        return self._queue.popleft()


EFFECT = Effect(
    name="delay",
    breaks="a voltage applied the instant it is computed: it arrives whole control periods later",
    parameters={"periods": Parameter(1, 1, 50, "control periods", integer=True)},
    actuation=DelayActuation,
)
