"""sensor_noise: seeded Gaussian noise on the measured positions and velocities."""

from __future__ import annotations

import numpy as np

from fosc_mj.measurement import noisy
from fosc_mj.plant.effects.base import Effect, Parameter, Params, State


class NoiseMeasurement:
    def __init__(self, p: Params, control_period_s: float):
        self.std_m, self.std_m_per_s = p["std_m"], p["std_m_per_s"]
        self.rng: np.random.Generator | None = None
        # the compiled loop applies `noisy` with these constants to the numbers `draws` gives
        self.native = ("noise", (self.std_m, self.std_m_per_s))

    def reset(self, rng: np.random.Generator) -> None:
        self.rng = rng  # the run's one generator: draws follow the scenario seed

    def draws(self, samples: int) -> np.ndarray:
        """(samples, 4) the standard normals `measure` would draw over that many samples, in order
        (the generator's stream is the same drawn at once or four at a time)."""
        return self.rng.standard_normal((samples, 4))

    def measure(self, x: State) -> State:
        y1, v1, y2, v2 = x
        e = self.rng.standard_normal(4)
        y1, y2 = noisy(y1, self.std_m, e[0]), noisy(y2, self.std_m, e[1])
        v1, v2 = noisy(v1, self.std_m_per_s, e[2]), noisy(v2, self.std_m_per_s, e[3])
        return (y1, v1, y2, v2)


EFFECT = Effect(
    name="sensor_noise",
    breaks="exact state feedback: seeded Gaussian noise on measured positions and velocities",
    parameters={"std_m": Parameter(1e-6, 0.0, 1e-3, "m"), "std_m_per_s": Parameter(1e-4, 0.0, 0.1, "m/s")},
    measurement=NoiseMeasurement,
)
