"""`LoopEffects`: the loop hooks of a scenario's effects, chained in registry order for one run.

Between the engine and the controller: measurement stages (true state -> what the controller
sees), actuation stages (voltage computed -> voltage arriving) and applied forces on the carts.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np

from fosc_mj.plant.effects.base import Params, State


class LoopEffects:
    """The loop stages of `effects` (validated, by name), with one random generator per run."""

    def __init__(self, effects: Mapping[str, Params], control_period_s: float, seed: int = 0):
        from fosc_mj.plant.effects import chosen

        self.effects = effects
        self.control_period_s = control_period_s
        self.seed = seed
        selected = chosen(effects)
        self._measurements = [e.measurement(p, control_period_s) for e, p in selected if e.measurement]
        self._actuations = [e.actuation(p, control_period_s) for e, p in selected if e.actuation]
        self._forces = [e.force(p) for e, p in selected if e.force]
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)  # one generator per run, from the scenario seed
        for stage in (*self._measurements, *self._actuations):
            stage.reset(self.rng)

    @property
    def measurements(self) -> tuple:
        """The measurement stages, in registry order (the compiled loop copies them)."""
        return tuple(self._measurements)

    @property
    def actuations(self) -> tuple:
        """The actuation stages, in registry order."""
        return tuple(self._actuations)

    @property
    def measuring(self) -> bool:
        """Whether a measurement stage changes what the controller receives."""
        return bool(self._measurements)

    @property
    def active(self) -> bool:
        """Whether anything stands between the engine's state and the controller (or its voltage)."""
        return bool(self._measurements or self._actuations)

    def measure(self, x: State) -> State:
        """The state as the controller sees it (called once per control period)."""
        for stage in self._measurements:
            x = stage.measure(x)
        return tuple(x)

    def actuate(self, u: float) -> float:
        """The voltage that arrives now, given the one just computed."""
        for stage in self._actuations:
            u = stage.actuate(u)
        return u

    def forces(self) -> Callable[[float, tuple], tuple[float, float]] | None:
        """Extra forces on the carts (N) as a function of (t, x), or None when there are none."""
        parts = list(self._forces)
        if not parts:
            return None

        def force(t: float, x) -> tuple[float, float]:
            total = [0.0, 0.0]
            for part in parts:
                cart, value = part(t, x)
                total[cart - 1] += value
            return total[0], total[1]

        # the compiled loop applies one force whose arguments the effect declares (`native`)
        force.native = parts[0].native if len(parts) == 1 and hasattr(parts[0], "native") else None
        return force
