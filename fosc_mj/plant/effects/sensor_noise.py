"""sensor_noise: seeded Gaussian noise on the measured positions and velocities."""

from __future__ import annotations

import numpy as np

from fosc_mj.plant.effects.base import Effect, Parameter, Params, State


class NoiseMeasurement:
    def __init__(self, p: Params, control_period_s: float):
        self.std_m, self.std_m_per_s = p["std_m"], p["std_m_per_s"]
        self.rng: np.random.Generator | None = None

    def reset(self, rng: np.random.Generator) -> None:
        self.rng = rng  # the run's one generator: draws follow the scenario seed

    def measure(self, x: State) -> State:
        y1, v1, y2, v2 = x
        e = self.rng.standard_normal(4)
        y1, y2 = y1 + self.std_m * e[0], y2 + self.std_m * e[1]
        v1, v2 = v1 + self.std_m_per_s * e[2], v2 + self.std_m_per_s * e[3]
        return (y1, v1, y2, v2)


EFFECT = Effect(
    name="sensor_noise",
    breaks="exact state feedback: seeded Gaussian noise on measured positions and velocities",
    parameters={"std_m": Parameter(1e-6, 0.0, 1e-3, "m"), "std_m_per_s": Parameter(1e-4, 0.0, 0.1, "m/s")},
    measurement=NoiseMeasurement,
)
