"""Physical parameters of the floating-oscillator plant, each with its source.

`PlantParams` is the single source of the numbers: `fosc_mj.plant.model.load` writes them into the
MJCF through `mujoco.MjSpec`, and `fosc_mj.plant.model.params_from_model` reads them back.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from fosc_mj.errors import is_finite_number as _finite
from fosc_mj.errors import require, unknown_name


@dataclass(frozen=True)
class MotorConstants:
    """DC motor and gearing behind eq. (2). The paper gives only the form of eq. (2); these are
    Quanser IP02-class values (the cart family of the paper's testbed, Quanser/Wincon)."""

    gear_ratio: float = 3.71  # Kg, planetary gearbox of the IP02 cart
    torque_constant_n_m_per_a: float = 0.00767  # Kt
    back_emf_constant_v_s_per_rad: float = 0.00767  # Km (= Kt in SI for a DC motor)
    armature_resistance_ohm: float = 2.6  # Rm
    pinion_radius_m: float = 6.35e-3  # r, motor pinion on the rack

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            require(_finite(value) and value > 0, f"motor.{f.name}", value, "a finite number > 0")

    @property
    def force_per_volt_n_per_v(self) -> float:
        """a1 = Kg Kt / (Rm r) of eq. (3)."""
        return self.gear_ratio * self.torque_constant_n_m_per_a / (self.armature_resistance_ohm * self.pinion_radius_m)

    @property
    def back_emf_damping_n_s_per_m(self) -> float:
        """a2 = Kg^2 Kt Km / (Rm r^2) of eq. (3)."""
        return (
            self.gear_ratio**2
            * self.torque_constant_n_m_per_a
            * self.back_emf_constant_v_s_per_rad
            / (self.armature_resistance_ohm * self.pinion_radius_m**2)
        )


_MOTOR = MotorConstants()
_COULOMB_VOLTS = 0.6  # paper, Sec. IV-B: Coulomb friction "equivalent to about 0.6 volt" on each cart


@dataclass(frozen=True)
class PlantParams:
    """The plant of eq. (1)-(3) in SI units.

    Sources: m1, m2, k and the 6 V limit are the paper's testbed (Sec. IV-B); a1, a2 come from
    `MotorConstants`; the Coulomb levels are 0.6 V times a1 (paper: "about 0.6 volt" per cart);
    b1, b2 are not given by the paper and are chosen in the plausible 2-5 N s/m range for
    IP02-class carts; Delta_1n, Delta_2n (constant disturbances of eq. 1, entering with a minus
    sign) default to zero.
    """

    mass_cart1_kg: float = 1.039
    mass_cart2_kg: float = 2.0911
    spring_stiffness_n_per_m: float = 130.0
    damping_cart1_n_s_per_m: float = 2.0
    damping_cart2_n_s_per_m: float = 3.0
    coulomb_cart1_n: float = round(_COULOMB_VOLTS * _MOTOR.force_per_volt_n_per_v, 6)
    coulomb_cart2_n: float = round(_COULOMB_VOLTS * _MOTOR.force_per_volt_n_per_v, 6)
    disturbance_cart1_n: float = 0.0
    disturbance_cart2_n: float = 0.0
    motor_force_per_volt_n_per_v: float = round(_MOTOR.force_per_volt_n_per_v, 6)
    motor_back_emf_damping_n_s_per_m: float = round(_MOTOR.back_emf_damping_n_s_per_m, 6)
    voltage_limit_v: float = 6.0

    def __post_init__(self) -> None:
        for name in (
            "mass_cart1_kg",
            "mass_cart2_kg",
            "spring_stiffness_n_per_m",
            "motor_force_per_volt_n_per_v",
            "voltage_limit_v",
        ):
            value = getattr(self, name)
            require(_finite(value) and value > 0, name, value, "a finite number > 0")
        for name in (
            "damping_cart1_n_s_per_m",
            "damping_cart2_n_s_per_m",
            "coulomb_cart1_n",
            "coulomb_cart2_n",
            "motor_back_emf_damping_n_s_per_m",
        ):
            value = getattr(self, name)
            require(_finite(value) and value >= 0, name, value, "a finite number >= 0")
        for name in ("disturbance_cart1_n", "disturbance_cart2_n"):
            value = getattr(self, name)
            require(_finite(value), name, value, "a finite number")

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    def with_overrides(self, **overrides: float) -> PlantParams:
        """A copy with fields replaced; unknown names raise a `ConfigError` listing valid ones."""
        for name in overrides:
            if name not in self.field_names():
                raise unknown_name("plant parameter", name, self.field_names())
        return dataclasses.replace(self, **{k: float(v) for k, v in overrides.items()})

    @property
    def mode_rad_per_s(self) -> float:
        """Oscillatory mode of the frictionless plant, sqrt(k (1/m1 + 1/m2))."""
        k, m1, m2 = self.spring_stiffness_n_per_m, self.mass_cart1_kg, self.mass_cart2_kg
        return math.sqrt(k * (1.0 / m1 + 1.0 / m2))

    def as_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)
