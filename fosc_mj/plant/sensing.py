"""The measurement stage between the plant and the controller: per cart a sensor, then a state
estimator; the controllers receive only the estimated state.

`Sensing` (a scenario's `[sensing]` table) declares it; the default is exact sensing (the engine's
positions and velocities, bit for bit as without the stage). Sensors, per cart:

- `exact`: the engine's position;
- `encoder`: the position quantised to whole counts (`counts_per_m_cartN`);
- either with optional seeded Gaussian noise (`noise_std_m_cartN`) and a delay of whole control
  periods (`delay_periods_cartN`).

Estimators (`estimator`), for both carts:

- `ideal`: the measured positions and the engine's velocities (no estimation);
- `difference`: backward difference of the measured position, then a Butterworth low-pass
  (`filter_order`, `cutoff_hz` below the loop's Nyquist frequency);
- `kalman`: a steady-state Kalman filter on the discrete nominal linear model with the applied
  voltage as known input (`controllers.estimators.KalmanEstimator`, run by `fosc_mj.sim.sensing`);
  friction as disturbance states (`kalman_friction = "disturbance"`) or as a known sign term
  (`"sign"`).

Noise draws come from `Gaussian` (splitmix64 and Box-Muller on the platform's libm), a generator
the compiled loop reproduces number for number.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from fosc_mj.errors import ConfigError, is_finite_number, require, unknown_name
from fosc_mj.plant.effects.base import Parameter

SENSORS = {
    "exact": "the engine's position",
    "encoder": "an incremental encoder: the position in whole counts (counts_per_m_cartN)",
}
ESTIMATORS = {
    "ideal": "measured positions, the engine's velocities (no estimation)",
    "difference": "backward difference, then a Butterworth low-pass (filter_order, cutoff_hz)",
    "kalman": "steady-state Kalman filter on the nominal linear model with the known voltage "
    "(kalman_friction, kalman_accel_std_m_per_s2, kalman_force_std_n_per_sqrt_s)",
}
TESTBED_RESOLUTION_M = 22.75e-6  # the paper's encoders: 22.75 um per count
# A floor on the Kalman filter's measurement noise (m): an exact sensor still needs R > 0.
MIN_MEASUREMENT_STD_M = 1e-9
FRICTION_MODES = ("disturbance", "sign")  # controllers.estimators.FRICTION_MODES

PARAMETERS: dict[str, Parameter] = {
    "counts_per_m_cart1": Parameter(1.0 / TESTBED_RESOLUTION_M, 1e2, 1e9, "counts/m"),
    "counts_per_m_cart2": Parameter(1.0 / TESTBED_RESOLUTION_M, 1e2, 1e9, "counts/m"),
    "noise_std_m_cart1": Parameter(0.0, 0.0, 1e-3, "m"),
    "noise_std_m_cart2": Parameter(0.0, 0.0, 1e-3, "m"),
    "delay_periods_cart1": Parameter(0, 0, 50, "control periods", integer=True),
    "delay_periods_cart2": Parameter(0, 0, 50, "control periods", integer=True),
    "filter_order": Parameter(2, 0, 4, "", integer=True),
    "cutoff_hz": Parameter(50.0, 0.1, 1e5, "Hz (below the loop's Nyquist frequency)"),
    "kalman_accel_std_m_per_s2": Parameter(0.5, 1e-6, 1e4, "m/s^2"),
    "kalman_force_std_n_per_sqrt_s": Parameter(5.0, 1e-6, 1e4, "N/sqrt(s)"),
    "kalman_sign_width_m_per_s": Parameter(1e-3, 1e-6, 1.0, "m/s"),
}


@dataclass(frozen=True)
class Sensing:
    """What the controller measures and how it estimates the state (module doc)."""

    sensor_cart1: str = "exact"
    sensor_cart2: str = "exact"
    counts_per_m_cart1: float = 1.0 / TESTBED_RESOLUTION_M
    counts_per_m_cart2: float = 1.0 / TESTBED_RESOLUTION_M
    noise_std_m_cart1: float = 0.0
    noise_std_m_cart2: float = 0.0
    delay_periods_cart1: int = 0
    delay_periods_cart2: int = 0
    estimator: str = "ideal"
    filter_order: int = 2
    cutoff_hz: float = 50.0
    kalman_friction: str = "disturbance"
    kalman_accel_std_m_per_s2: float = 0.5
    kalman_force_std_n_per_sqrt_s: float = 5.0
    kalman_sign_width_m_per_s: float = 1e-3

    def __post_init__(self) -> None:
        for cart in (1, 2):
            name = getattr(self, f"sensor_cart{cart}")
            if name not in SENSORS:
                raise unknown_name(f"sensing.sensor_cart{cart}", str(name), SENSORS)
        if self.estimator not in ESTIMATORS:
            raise unknown_name("sensing.estimator", str(self.estimator), ESTIMATORS)
        if self.kalman_friction not in FRICTION_MODES:
            raise unknown_name("sensing.kalman_friction", str(self.kalman_friction), FRICTION_MODES)
        for key, p in PARAMETERS.items():
            value = getattr(self, key)
            ok = is_finite_number(value) and p.low <= value <= p.high
            ok = ok and (not p.integer or float(value).is_integer())
            require(ok, f"sensing.{key}", value, p.allowed)
            if p.integer:
                object.__setattr__(self, key, int(value))

    @property
    def exact(self) -> bool:
        """Whether the controller gets the engine's state unchanged (no stage at all)."""
        sensors_exact = all(
            getattr(self, f"sensor_cart{c}") == "exact"
            and getattr(self, f"noise_std_m_cart{c}") == 0
            and getattr(self, f"delay_periods_cart{c}") == 0
            for c in (1, 2)
        )
        return sensors_exact and self.estimator == "ideal"

    def check_period(self, control_period_s: float) -> None:
        """One-line error where a parameter does not fit the loop's period (cutoff above Nyquist)."""
        nyquist = 0.5 / control_period_s
        if self.estimator == "difference" and self.filter_order > 0 and not self.cutoff_hz < nyquist:
            raise ConfigError(
                f"sensing.cutoff_hz = {self.cutoff_hz!r} is invalid; allowed: a number in [0.1, {nyquist:g}) Hz "
                f"(below the Nyquist frequency of the {1 / control_period_s:g} Hz loop)"
            )

    def resolution_m(self, cart: int) -> float:
        """The quantum of cart `cart`'s position (0 for an exact sensor)."""
        if getattr(self, f"sensor_cart{cart}") != "encoder":
            return 0.0
        return 1.0 / getattr(self, f"counts_per_m_cart{cart}")


class Gaussian:
    """Standard normal draws from splitmix64 (uniforms in (0, 1)) and Box-Muller (both of each
    pair's numbers), seeded by an integer: simple enough for the compiled loop to repeat exactly."""

    MASK = (1 << 64) - 1

    def __init__(self, seed: int):
        self.state = (seed * 0x9E3779B97F4A7C15 + 0x632BE59BD9B4E019) & self.MASK
        self._spare: float | None = None

    def _uniform(self) -> float:
        m = self.MASK
        self.state = (self.state + 0x9E3779B97F4A7C15) & m
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & m
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & m
        z ^= z >> 31
        return ((z >> 11) + 0.5) * (1.0 / 9007199254740992.0)

    def draw(self) -> float:
        if self._spare is not None:
            value, self._spare = self._spare, None
            return value
        u1, u2 = self._uniform(), self._uniform()
        radius = math.sqrt(-2.0 * math.log(u1))
        angle = 2.0 * math.pi * u2
        self._spare = radius * math.sin(angle)
        return radius * math.cos(angle)


def describe() -> str:
    """The sensors, estimators and their parameters with ranges (for `fosc-mj effects`)."""
    lines = ["\nSensing ([sensing] table, --set sensing.KEY=VALUE; default: exact sensing, ideal estimator):"]
    lines += [f"  sensor    {name:10s} {text}" for name, text in SENSORS.items()]
    lines += [f"  estimator {name:10s} {text}" for name, text in ESTIMATORS.items()]
    lines.append(f"  kalman_friction: {', '.join(FRICTION_MODES)}")
    for key, p in PARAMETERS.items():
        lines.append(f"  {key:30s} {p.default:g} [{p.low:g}, {p.high:g}] {p.unit}".rstrip())
    return "\n".join(lines)
