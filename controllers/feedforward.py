"""Model feed-forward from the flatness of the frictionless design model (eq. 3 with Ff = Delta = 0).

y1 is a flat output: y2 = y1 + (m1 y1'' + b1 y1')/k and u = (m2 y2'' + (a2 + b2) y2' + k (y2 - y1))/a1,
so a reference smooth to 4th order gives the whole desired state and voltage.
"""

from __future__ import annotations

from dataclasses import dataclass

from .base import DesignModel, Reference


@dataclass(frozen=True)
class FlatFeedforward:
    model: DesignModel
    b1_n_s_per_m: float
    b2_n_s_per_m: float

    def __call__(self, ref: Reference) -> tuple[tuple[float, float, float, float], float]:
        """(desired x = (y1, y1', y2, y2'), feed-forward voltage) for a reference (y_d, ..., y_d'''')."""
        m = self.model
        m1, m2, k, a1, a2 = m.m1_kg, m.m2_kg, m.k_n_per_m, m.a1_n_per_v, m.a2_n_s_per_m
        b1, b2 = self.b1_n_s_per_m, self.b2_n_s_per_m
        y, y1, y2, y3, y4 = ref
        q = y + (m1 * y2 + b1 * y1) / k
        q1 = y1 + (m1 * y3 + b1 * y2) / k
        q2 = y2 + (m1 * y4 + b1 * y3) / k
        u = (m2 * q2 + (a2 + b2) * q1 + k * (q - y)) / a1
        return (y, y1, q, q1), u
