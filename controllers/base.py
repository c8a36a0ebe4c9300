"""The interface every controller implements, and the design-model constants they share."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from fosc_mj.errors import is_finite_number as _finite
from fosc_mj.errors import require

State = tuple[float, float, float, float]  # x = (y1, y1dot, y2, y2dot), m and m/s
Reference = tuple[float, float, float, float, float]  # y_d and its derivatives 1..4, SI


@dataclass(frozen=True)
class DesignModel:
    """The known constants of the design model (4): masses, spring, motor, voltage limit (SI units).

    The defaults are the paper's testbed as `fosc_mj.plant.params.PlantParams()` gives it (its
    docstring states each source); controllers may not import the plant, so the numbers are
    repeated here and tests/plant/test_model.py holds the two equal. A scenario's controllers get
    theirs from its plant (`Scenario.design_model`)."""

    m1_kg: float = 1.039
    m2_kg: float = 2.0911
    k_n_per_m: float = 130.0
    a1_n_per_v: float = 1.723543
    a2_n_s_per_m: float = 7.723564
    voltage_limit_v: float = 6.0  # what the controller assumes the amplifier can give

    def __post_init__(self) -> None:
        for name in ("m1_kg", "m2_kg", "k_n_per_m", "a1_n_per_v", "voltage_limit_v"):
            value = getattr(self, name)
            require(_positive(value), f"design_model.{name}", value, "a finite number > 0")
        require(
            _finite(self.a2_n_s_per_m) and self.a2_n_s_per_m >= 0,
            "design_model.a2_n_s_per_m",
            self.a2_n_s_per_m,
            "a finite number >= 0",
        )


class Controller(Protocol):
    """A sampled controller: `sample` returns the voltage for one control period and then advances
    its own internal state (estimates, integrators) over that period, exactly once."""

    name: str
    signal_names: tuple[str, ...]  # controller-specific signals, one value each per sample

    def reset(self) -> None: ...

    def sample(self, t: float, x: State, ref: Reference, period_s: float) -> tuple[float, tuple[float, ...]]:
        """Return (u in V, unsaturated; the values of `signal_names` at time t)."""
        ...


def _positive(value: object) -> bool:
    return _finite(value) and value > 0  # type: ignore[operator]
