"""A dm_control environment of the floating oscillator, built the dm_control way.

`load(scenario="paper", **overrides)` returns a `dm_env.Environment`: a `Physics` subclass with
named accessors over the same MJCF (edited from the scenario's parameters through MjSpec) and a
`Task` whose observation holds positions, velocities, the reference and its four derivatives, and
whose action is the motor voltage within the voltage limit. One environment step is one control
period; the voltage is held over it, exactly as in `fosc-mj run`.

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

from fosc_mj.errors import ConfigError  # noqa: E402
from fosc_mj.plant.model import load as load_model  # noqa: E402
from fosc_mj.study.scenario import Scenario, apply_settings, build_controller, resolve  # noqa: E402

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

    def __init__(self, scenario: Scenario, random=None):
        super().__init__(random=random)
        self.scenario = scenario
        self.limit = scenario.engine_plant.voltage_limit_v

    def initialize_episode(self, physics: Physics) -> None:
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
        physics.set_control(np.clip(np.asarray(action, float), -self.limit, self.limit))

    def get_observation(self, physics: Physics) -> collections.OrderedDict:
        obs = collections.OrderedDict()
        obs["position"] = physics.positions()
        obs["velocity"] = physics.velocities()
        obs["reference"] = np.asarray(self.scenario.reference(physics.data.time), float)
        return obs

    def get_reward(self, physics: Physics) -> float:
        z1 = physics.y1() - self.scenario.reference(physics.data.time)[0]
        return float(np.exp(-((z1 / REWARD_SCALE_M) ** 2)))


def physics_for(scenario: Scenario) -> Physics:
    """The same compiled model as `fosc-mj run` uses (an XML round trip would round to 6 digits)."""
    return Physics.from_model(core.MjModel(load_model(scenario.engine_plant, scenario.engine)))


def load(scenario: str | Scenario = "paper", *, seed: int | None = None, **overrides) -> control.Environment:
    """The environment for a scenario (a name, a .toml path or a `Scenario`); `overrides` are
    `--set`-style assignments with dots written as double underscores: `arc__k1=25, duration_s=5`."""
    if isinstance(scenario, str):
        scenario = resolve(scenario)
    settings = [f"{key.replace('__', '.')}={_literal(value)}" for key, value in overrides.items()]
    scenario = apply_settings(scenario, settings) if settings else scenario
    physics = physics_for(scenario)
    task = TrackingTask(scenario, random=scenario.seed if seed is None else seed)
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
