"""A dm_control environment of the floating oscillator, built the dm_control way.

`load(scenario="paper", **overrides)` returns a `dm_env.Environment`: a `Physics` subclass with
named accessors over the model `fosc-mj run` steps (`fosc_mj.plant.builder`: the scenario's
parameters, mismatch and every model effect) and a `Task` whose observation holds positions,
velocities, the reference and its four derivatives, and whose action is the motor voltage within
the voltage limit. One environment step is one control period; the voltage is held over it,
exactly as in `fosc-mj run`.

Loop effects: measurement stages (encoder, sensor_noise) act on the observation's position and
velocity, and actuation stages (delay) on the action, exactly as the run's loop applies them
(once per control period, from the same seed). Effects that apply a force inside the control loop
(disturbance) need a control callback, which the environment does not run:
`load` refuses them with a one-line `ConfigError`.

Reward: exp(-(z1 / 1 mm)^2), z1 = y1 - y_d after the step: 1 on the reference, 0.37 at 1 mm off.

Control callback: the environment takes its control from the action only. dm_control's legacy
stepping (mj_step2 then mj_step1) would let the action overwrite whatever a `mjcb_control`
callback wrote, silently mixing two controllers; so `before_step` refuses to run while a control
callback is installed. Controllers act as policies instead (`policy`).
"""

from __future__ import annotations

import collections
import os

os.environ.setdefault("MUJOCO_GL", "disable")  # headless: no renderer, no GLFW "DISPLAY missing" warnings

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from dm_control import mujoco as dm_mujoco  # noqa: E402
from dm_control.mujoco.wrapper import core  # noqa: E402
from dm_control.rl import control  # noqa: E402
from dm_control.suite import base  # noqa: E402
from dm_env import specs  # noqa: E402

from fosc_mj.catalog.controllers import build_controller  # noqa: E402
from fosc_mj.errors import ConfigError  # noqa: E402
from fosc_mj.plant.builder import build_model  # noqa: E402
from fosc_mj.plant.effects import EFFECTS, LoopEffects  # noqa: E402
from fosc_mj.scenario import Scenario, apply_settings, resolve  # noqa: E402

REWARD_SCALE_M = 1e-3


class Physics(dm_mujoco.Physics):
    """Named accessors for the signals of eq. (3)."""

    def state_x(self) -> tuple[float, float, float, float]:
        q, v = self.named.data.qpos, self.named.data.qvel
        return (float(q["y1"][0]), float(v["y1"][0]), float(q["y2"][0]), float(v["y2"][0]))

    def y1(self) -> float:
        return float(self.named.data.qpos["y1"][0])

    def y2(self) -> float:
        return float(self.named.data.qpos["y2"][0])

    def positions(self) -> np.ndarray:
        return np.array([self.y1(), self.y2()])

    def velocities(self) -> np.ndarray:
        v = self.named.data.qvel
        return np.array([v["y1"][0], v["y2"][0]])

    def motor_force(self) -> float:
        return float(self.named.data.actuator_force["motor"])


class TrackingTask(base.Task):
    """Track the scenario's reference with y1 by choosing the motor voltage."""

    def __init__(self, scenario: Scenario, random=None, *, loop_seed: int | None = None):
        super().__init__(random=random)
        self.scenario = scenario
        self.limit = scenario.engine_plant.voltage_limit_v
        refuse_unsupported_effects(scenario)
        seed = scenario.seed if loop_seed is None else loop_seed
        # the run's measurement and actuation stages (encoder, noise, delay), in the same order
        self.loop = LoopEffects(scenario.effects, scenario.control_period_s, seed=seed)

    def initialize_episode(self, physics: Physics) -> None:
        self.loop.reset()
        y1, v1, y2, v2 = self.scenario.initial_state
        with physics.reset_context():
            physics.named.data.qpos["y1"], physics.named.data.qvel["y1"] = y1, v1
            physics.named.data.qpos["y2"], physics.named.data.qvel["y2"] = y2, v2
            p = self.scenario.engine_plant
            physics.named.data.qfrc_applied["y1"] = -p.disturbance_cart1_n  # Delta_1n of eq. (1)
            physics.named.data.qfrc_applied["y2"] = -p.disturbance_cart2_n

    def action_spec(self, physics: Physics) -> specs.BoundedArray:
        return specs.BoundedArray((1,), np.float64, -self.limit, self.limit, name="voltage_v")

    def before_step(self, action, physics: Physics) -> None:
        if mujoco.get_mjcb_control() is not None:
            raise ConfigError(
                "a MuJoCo control callback is installed; the environment takes its control from the action only"
            )
        u = np.asarray(action, float)
        if self.loop.active:  # the voltage that arrives now (a delay's FIFO), as in the run's loop
            u = np.asarray([self.loop.actuate(float(u.reshape(-1)[0]))])
        physics.set_control(np.clip(u, -self.limit, self.limit))

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        """Called once per step (and at reset): the measurement stages advance once per call."""
        y1, v1, y2, v2 = self.loop.measure(physics.state_x()) if self.loop.active else physics.state_x()
        obs = collections.OrderedDict()
        obs["position"] = np.array([y1, y2], dtype=float)
        obs["velocity"] = np.array([v1, v2], dtype=float)
        obs["reference"] = np.asarray(self.scenario.reference(physics.data.time), float)
        return obs

    def get_reward(self, physics: Physics) -> float:
        z1 = physics.y1() - self.scenario.reference(physics.data.time)[0]
        return float(np.exp(-((z1 / REWARD_SCALE_M) ** 2)))


def refuse_unsupported_effects(scenario: Scenario) -> None:
    """A one-line `ConfigError` for the first effect of `scenario` the environment cannot honour."""
    for name in scenario.effects:
        if not EFFECTS.lookup(name).in_environment:
            allowed = ", ".join(n for n, e in EFFECTS.items() if e.in_environment)
            raise ConfigError(
                f"effect {name!r} applies a force inside the control loop, which the environment does not run; "
                f"allowed in the environment: {allowed}"
            )


def physics_for(scenario: Scenario) -> Physics:
    """The model `fosc-mj run` steps, every model effect included (one builder for both; an XML
    round trip would round to 6 digits)."""
    return Physics.from_model(core.MjModel(build_model(scenario)))


def load(scenario: str | Scenario = "paper", *, seed: int | None = None, **overrides) -> control.Environment:
    """The environment for a scenario (a name, a .toml path or a `Scenario`); `overrides` are
    `--set`-style assignments with dots written as double underscores: `arc__k1=25, duration_s=5`."""
    if isinstance(scenario, str):
        scenario = resolve(scenario)
    settings = [f"{key.replace('__', '.')}={_literal(value)}" for key, value in overrides.items()]
    scenario = apply_settings(scenario, settings) if settings else scenario
    refuse_unsupported_effects(scenario)
    physics = physics_for(scenario)
    task = TrackingTask(scenario, random=scenario.seed if seed is None else seed, loop_seed=seed)
    period = scenario.control_period_s
    return control.Environment(
        physics,
        task,
        time_limit=scenario.duration_s,
        n_sub_steps=max(1, round(period / physics.model.opt.timestep)),
    )


def policy(scenario: Scenario, controller: str | None = None):
    """A controller of the scenario as a policy: observation -> action. It advances its own state
    (theta_hat) once per call, so call it exactly once per environment step."""
    ctrl = build_controller(scenario, controller)
    ctrl.reset()
    period = scenario.control_period_s
    state = {"t": 0.0}

    def act(observation) -> np.ndarray:
        p, v, ref = observation["position"], observation["velocity"], observation["reference"]
        x = (float(p[0]), float(v[0]), float(p[1]), float(v[1]))
        u, _ = ctrl.sample(state["t"], x, tuple(float(r) for r in ref), period)
        state["t"] += period
        return np.array([u])

    return act


def _literal(value) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value)
