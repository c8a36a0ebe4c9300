"""The formulas of a sampled measurement: an encoder's counts, their backward difference and
additive Gaussian noise. One definition for the plant's `encoder` and `sensor_noise` effects, the
measurement stage (`fosc_mj.sim.sensing`) and the estimators; the compiled loop prints the same
arithmetic from them (`fosc_mj.sim.native.formula_c`).
"""

from __future__ import annotations


def quantise(y: float, resolution: float) -> float:
    """An encoder's reading: y in whole counts of `resolution` (m), rounded half to even by adding
    and removing 1.5 * 2^52 (exact for |y / resolution| < 2^51); resolution 0: y itself."""
    return resolution * (y / resolution + 6755399441055744.0 - 6755399441055744.0) if resolution > 0.0 else y


def backward_difference(q: float, last: float, period_s: float, first: int) -> float:
    """(q_k - q_{k-1}) / T; 0 at the first sample."""
    return 0.0 if first else (q - last) / period_s


def noisy(value: float, std: float, draw: float) -> float:
    """A measured value with Gaussian noise of standard deviation `std`; `draw` is standard normal."""
    return value + std * draw
