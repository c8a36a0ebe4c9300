"""Engine effects: named, parameterised, composable departures of the plant from the design model.

Each effect either edits the MJCF through `mujoco.MjSpec` (the model), or acts in the loop (what
the controller measures, when its voltage arrives, extra forces). A scenario lists them under
`effects` (TOML: `[effects.motor_lag] time_constant_s = 0.005`; CLI: `--effect motor_lag` or
`--effect motor_lag:time_constant_s=0.01`). `fosc-mj effects` lists them with ranges.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import mujoco
import numpy as np

from fosc_mj.errors import ConfigError, is_finite_number, require, unknown_name


@dataclass(frozen=True)
class Parameter:
    default: float
    low: float
    high: float
    unit: str


@dataclass(frozen=True)
class Effect:
    name: str
    breaks: str  # the assumption of the design model it breaks
    parameters: Mapping[str, Parameter]


EFFECTS = {
    e.name: e
    for e in (
        Effect(
            "hard_stiction",
            "S_f(v) friction: a stuck cart truly sticks (MuJoCo's noslip) instead of creeping",
            {"noslip_iterations": Parameter(1, 1, 10, "")},
        ),
        Effect(
            "stiction_stiffness",
            "soft frictionloss: how firmly a stuck cart sticks, from MuJoCo's creep (0.9) to nearly hard",
            {"impedance": Parameter(0.99, 0.5, 0.99999, "")},
        ),
        Effect(
            "motor_lag",
            "F = a1 u - a2 y2' instantly (eq. 2): the voltage reaches the force through a first-order lag",
            {"time_constant_s": Parameter(0.005, 1e-4, 0.2, "s")},
        ),
        Effect(
            "voltage_limit",
            "the controller's voltage limit: the amplifier saturates lower than the controller assumes",
            {"volts": Parameter(4.0, 0.5, 6.0, "V")},
        ),
        Effect(
            "flexible_mode",
            "two rigid carts: an unmodelled mass on a spring rides on cart 1",
            {
                "mass_kg": Parameter(0.1, 0.01, 1.0, "kg"),
                "frequency_hz": Parameter(20.0, 2.0, 200.0, "Hz"),
                "damping_ratio": Parameter(0.02, 0.0, 1.0, ""),
            },
        ),
        Effect(
            "encoder",
            "exact state feedback: positions quantised by an encoder, velocities differenced from them",
            {"resolution_m": Parameter(22.75e-6, 1e-7, 1e-3, "m")},
        ),
        Effect(
            "sensor_noise",
            "exact state feedback: seeded Gaussian noise on measured positions and velocities",
            {"std_m": Parameter(1e-6, 0.0, 1e-3, "m"), "std_m_per_s": Parameter(1e-4, 0.0, 0.1, "m/s")},
        ),
        Effect(
            "delay",
            "a voltage applied the instant it is computed: it arrives whole control periods later",
            {"periods": Parameter(1, 1, 50, "control periods")},
        ),
        Effect(
            "disturbance",
            "Delta bounded and constant: an external force on a cart, a step (frequency 0) or a sinusoid,"
            " lasting duration_s (0: to the end; e.g. 0.01 s: an impulse of amplitude x duration N s)",
            {
                "cart": Parameter(1, 1, 2, ""),
                "amplitude_n": Parameter(0.5, -20.0, 20.0, "N"),
                "frequency_hz": Parameter(0.0, 0.0, 50.0, "Hz"),
                "start_s": Parameter(1.0, 0.0, 1e4, "s"),
                "duration_s": Parameter(0.0, 0.0, 1e4, "s"),
            },
        ),
        Effect(
            "end_stops",
            "an unbounded rail: both carts hit end stops at +-range",
            {"range_m": Parameter(0.05, 1e-3, 1.0, "m")},
        ),
        Effect(
            "cart_collision",
            "carts that pass through each other: cart 1 strikes cart 2 once y1 - y2 reaches the gap",
            {"gap_m": Parameter(0.002, 1e-4, 0.1, "m")},
        ),
        Effect(
            "asymmetric_friction",
            "S_f(v) odd (the same friction both ways): a cart's Coulomb force is larger moving one way",
            {"cart": Parameter(1, 1, 2, ""), "extra_n": Parameter(0.5, -3.0, 3.0, "N")},
        ),
    )
}

INTEGER_PARAMETERS = {
    ("hard_stiction", "noslip_iterations"),
    ("delay", "periods"),
    ("disturbance", "cart"),
    ("asymmetric_friction", "cart"),
}
# Smooth width of the direction switch of asymmetric_friction (m/s): plant forces must be continuous
# in (t, x) (they act at every integrator stage); 1 mm/s is well below the moves' speeds.
ASYMMETRY_WIDTH_M_PER_S = 1e-3
BUMPER_RADIUS_M = 0.005


def validate(effects: Mapping) -> dict[str, dict[str, float]]:
    """Effects with every parameter filled in from its default, or a one-line `ConfigError`."""
    if not isinstance(effects, Mapping):
        raise ConfigError(f"effects = {effects!r} is invalid; allowed: a table of effect name = parameters")
    full = {}
    for name, given in effects.items():
        if name not in EFFECTS:
            raise unknown_name("effect", str(name), EFFECTS)
        given = given or {}
        if not isinstance(given, Mapping):
            raise ConfigError(f"effects.{name} = {given!r} is invalid; allowed: a table of its parameters")
        params = EFFECTS[name].parameters
        values = {}
        for key in given:
            if key not in params:
                raise unknown_name(f"parameter of effect {name}", str(key), params)
        for key, p in params.items():
            value = given.get(key, p.default)
            integer = (name, key) in INTEGER_PARAMETERS
            ok = is_finite_number(value)
            ok = ok and p.low <= value <= p.high and (not integer or float(value).is_integer())
            kind = "an integer" if integer else "a number"
            require(ok, f"effects.{name}.{key}", value, f"{kind} in [{p.low:g}, {p.high:g}] {p.unit}".rstrip())
            values[key] = int(value) if integer else float(value)
        full[name] = values
    return full


def edit_spec(spec: mujoco.MjSpec, effects: Mapping[str, Mapping[str, float]]) -> None:
    """Apply the model effects to the spec (after the plant's parameters are written)."""
    if "hard_stiction" in effects:
        spec.option.noslip_iterations = int(effects["hard_stiction"]["noslip_iterations"])
    if "stiction_stiffness" in effects:
        d0 = effects["stiction_stiffness"]["impedance"]  # creep ~ push * timeconst * (1 - d0) / d0
        for joint in ("y1", "y2"):
            spec.joint(joint).solimp_friction[:2] = [d0, d0]
    if "motor_lag" in effects:
        motor = spec.actuator("motor")
        motor.dyntype = mujoco.mjtDyn.mjDYN_FILTEREXACT  # exact for any time constant, even below dt
        motor.dynprm[0] = effects["motor_lag"]["time_constant_s"]
    # voltage_limit acts on the engine's plant parameters (Scenario.engine_plant), not here
    if "flexible_mode" in effects:
        p = effects["flexible_mode"]
        mass, w = p["mass_kg"], 2 * math.pi * p["frequency_hz"]
        body = spec.body("cart1").add_body(name="appendage", pos=[0.0, 0.0, 0.03])
        body.add_joint(
            name="appendage_slide",
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[1.0, 0.0, 0.0],
            stiffness=[mass * w * w, 0.0, 0.0],
            damping=[2 * p["damping_ratio"] * mass * w, 0.0, 0.0],
        )
        body.add_geom(name="appendage_box", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.01, 0.01, 0.01], mass=mass)
    if "end_stops" in effects:
        r = effects["end_stops"]["range_m"]
        for joint in ("y1", "y2"):
            j = spec.joint(joint)
            j.range = [-r, r]
            j.limited = mujoco.mjtLimited.mjLIMITED_TRUE
            j.solref_limit = [0.005, 1.0]  # a stiff stop (MuJoCo's default 0.02 s lets a 6 V push sink ~1 mm)
    if "cart_collision" in effects:
        # Two massless bumpers, cart 1's front face against cart 2's back, `gap_m` apart at rest;
        # an explicit contact pair (every other geom has contype 0). The spring acts on y2 - y1,
        # not on the bodies' positions, so contact comes when y1 - y2 = gap.
        gap, radius = effects["cart_collision"]["gap_m"], BUMPER_RADIUS_M
        cart1, cart2 = spec.body("cart1"), spec.body("cart2")
        face1 = spec.geom("cart1_box").size[0]
        offset = cart2.pos[0] - cart1.pos[0]
        sphere = mujoco.mjtGeom.mjGEOM_SPHERE
        cart1.add_geom(name="bumper1", type=sphere, size=[radius, 0, 0], pos=[face1 + radius, 0, 0], mass=0.0)
        pos2 = face1 + 3 * radius + gap - offset
        cart2.add_geom(name="bumper2", type=sphere, size=[radius, 0, 0], pos=[pos2, 0, 0], mass=0.0)
        pair = spec.add_pair(geomname1="bumper1", geomname2="bumper2")
        pair.solref = [0.005, 1.0]  # stiff, critically damped: carts, not cushions
        pair.condim = 1  # a frictionless strike along the rail
        spec.option.disableflags &= ~int(mujoco.mjtDisableBit.mjDSBL_CONTACT)  # the MJCF turns contacts off


@dataclass
class LoopEffects:
    """What happens between the engine and the controller: measurement, delay, extra forces."""

    effects: Mapping[str, Mapping[str, float]]
    control_period_s: float
    seed: int = 0

    def __post_init__(self) -> None:
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)  # one generator per run, from the scenario seed
        self._last_q: tuple[float, float] | None = None
        periods = int(self.effects.get("delay", {}).get("periods", 0))
        self._queue: deque[float] = deque([0.0] * periods)

    @property
    def active(self) -> bool:
        return any(name in self.effects for name in ("encoder", "sensor_noise", "delay"))

    def measure(self, x: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        """The state as the controller sees it (called once per control period)."""
        y1, v1, y2, v2 = x
        if "encoder" in self.effects:
            res = self.effects["encoder"]["resolution_m"]
            q1, q2 = res * round(y1 / res), res * round(y2 / res)
            last = self._last_q or (q1, q2)
            v1, v2 = (q1 - last[0]) / self.control_period_s, (q2 - last[1]) / self.control_period_s
            self._last_q = (q1, q2)
            y1, y2 = q1, q2
        if "sensor_noise" in self.effects:
            n = self.effects["sensor_noise"]
            e = self.rng.standard_normal(4)
            y1, y2 = y1 + n["std_m"] * e[0], y2 + n["std_m"] * e[1]
            v1, v2 = v1 + n["std_m_per_s"] * e[2], v2 + n["std_m_per_s"] * e[3]
        return (y1, v1, y2, v2)

    def actuate(self, u: float) -> float:
        """The voltage that arrives now, given the one just computed (a FIFO of `periods`)."""
        if not self._queue:
            return u
        self._queue.append(u)
        return self._queue.popleft()

    def forces(self) -> Callable[[float, tuple], tuple[float, float]] | None:
        """Extra forces on the carts (N) as a function of (t, x), or None when there are none."""
        parts = []
        if "disturbance" in self.effects:
            p = self.effects["disturbance"]
            cart, amp, f, start = int(p["cart"]), p["amplitude_n"], p["frequency_hz"], p["start_s"]
            end = start + p["duration_s"] if p["duration_s"] > 0 else math.inf

            def disturbance(t: float, x) -> tuple[int, float]:
                if not start <= t < end:
                    return cart, 0.0
                return cart, amp * (math.sin(2 * math.pi * f * (t - start)) if f > 0 else 1.0)

            parts.append(disturbance)
        if "asymmetric_friction" in self.effects:
            p = self.effects["asymmetric_friction"]
            cart, extra = int(p["cart"]), p["extra_n"]
            velocity = 1 if cart == 1 else 3

            def asymmetry(t: float, x) -> tuple[int, float]:
                # extra > 0: |extra| more friction moving forward (+x); extra < 0: moving backward
                moving = math.tanh(math.copysign(1.0, extra) * x[velocity] / ASYMMETRY_WIDTH_M_PER_S)
                return cart, -extra * max(0.0, moving)

            parts.append(asymmetry)
        if not parts:
            return None

        def force(t: float, x) -> tuple[float, float]:
            total = [0.0, 0.0]
            for part in parts:
                cart, value = part(t, x)
                total[cart - 1] += value
            return total[0], total[1]

        return force


def describe() -> str:
    lines = []
    for e in EFFECTS.values():
        params = ", ".join(
            f"{k}={p.default:g} [{p.low:g}, {p.high:g}]{' ' + p.unit if p.unit else ''}"
            for k, p in e.parameters.items()
        )
        lines.append(f"{e.name:14s} {params}\n{'':14s} breaks: {e.breaks}")
    lines.append(
        "\nBeside the effects, `fosc-mj stress` sweeps (and `--set` changes) the engine and the loop:\n"
        "  engine.timestep_s (0, 0.01] s, engine.integrator = euler, implicit, implicitfast, rk4,\n"
        "  engine.noslip_iterations [0, 100], scenario.control_period_s [1e-4, 0.05] s (the ZOH period;\n"
        "  a sweep shrinks the timestep to divide it), mismatch.<plant parameter> (a factor, e.g.\n"
        "  mismatch.coulomb_cart1_n=3: friction beyond the adaptation bounds)."
    )
    return "\n".join(lines)
