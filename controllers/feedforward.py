"""Model feed-forward from the flatness of the frictionless design model (eq. 3 with Ff = Delta = 0).

y1 is a flat output: y2 = y1 + (m1 y1'' + b1 y1')/k and u = (m2 y2'' + (a2 + b2) y2' + k (y2 - y1))/a1,
so a reference smooth to 4th order gives the whole desired state and voltage (`formulas.flat_feedforward`).
"""

from __future__ import annotations

from dataclasses import dataclass

from .base import DesignModel, Reference
from .formulas import flat_feedforward

CONSTANT_NAMES = ("m1", "m2", "k", "a1", "a2", "b1", "b2")  # the formulas' names of `FlatFeedforward.constants`


@dataclass(frozen=True)
class FlatFeedforward:
    model: DesignModel
    b1_n_s_per_m: float
    b2_n_s_per_m: float

    @property
    def constants(self) -> tuple[float, ...]:
        """The values of CONSTANT_NAMES: the leading arguments of the formulas that use them."""
        m = self.model
        return (m.m1_kg, m.m2_kg, m.k_n_per_m, m.a1_n_per_v, m.a2_n_s_per_m, self.b1_n_s_per_m, self.b2_n_s_per_m)

    def __call__(self, ref: Reference) -> tuple[tuple[float, float, float, float], float]:
        """(desired x = (y1, y1', y2, y2'), feed-forward voltage) for a reference (y_d, ..., y_d'''')."""
        xd1, xd2, xd3, xd4, u = flat_feedforward(*self.constants, *ref)
        return (xd1, xd2, xd3, xd4), u
