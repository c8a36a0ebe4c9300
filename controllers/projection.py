"""The discontinuous projection (5) and its sampled-time implementation."""

from __future__ import annotations

from collections.abc import Sequence


def proj(theta_hat: Sequence[float], rate: Sequence[float], lo: Sequence[float], hi: Sequence[float]) -> list[float]:
    """Eq. (5): zero each component of `rate` that would push theta_hat out through a bound it sits on."""
    out = []
    for th, r, a, b in zip(theta_hat, rate, lo, hi, strict=True):
        out.append(0.0 if (th >= b and r > 0) or (th <= a and r < 0) else r)
    return out


def projected_step(
    theta_hat: Sequence[float], rate: Sequence[float], dt: float, lo: Sequence[float], hi: Sequence[float]
) -> list[float]:
    """One control period of theta_hat_dot = Proj(Gamma tau) (eq. 6), integrated by forward Euler.

    A step that would cross a bound stops on it: the sampled counterpart of (5), so P1
    (theta_hat in Omega_theta) holds exactly at every sample, whatever the rate.
    """
    step = proj(theta_hat, rate, lo, hi)
    return [min(b, max(a, th + dt * r)) for th, r, a, b in zip(theta_hat, step, lo, hi, strict=True)]
