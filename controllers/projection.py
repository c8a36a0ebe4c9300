"""The discontinuous projection (5) and its sampled-time implementation, componentwise over theta.

Each component is `formulas.proj_component` / `formulas.projected_component`, the definitions the
compiled loop is printed from.
"""

from __future__ import annotations

from collections.abc import Sequence

from .formulas import proj_component, projected_component


def proj(theta_hat: Sequence[float], rate: Sequence[float], lo: Sequence[float], hi: Sequence[float]) -> list[float]:
    """Eq. (5): zero each component of `rate` that would push theta_hat out through a bound it sits on."""
    return [proj_component(th, r, a, b) for th, r, a, b in zip(theta_hat, rate, lo, hi, strict=True)]


def projected_step(
    theta_hat: Sequence[float], rate: Sequence[float], dt: float, lo: Sequence[float], hi: Sequence[float]
) -> list[float]:
    """One control period of theta_hat_dot = Proj(Gamma tau) (eq. 6), integrated by forward Euler.

    A step that would cross a bound stops on it: the sampled counterpart of (5), so P1
    (theta_hat in Omega_theta) holds exactly at every sample, whatever the rate.
    """
    return [projected_component(th, r, dt, a, b) for th, r, a, b in zip(theta_hat, rate, lo, hi, strict=True)]
