"""The dm_control environment: dm_env conformance, determinism, and controllers as policies that
reproduce `fosc-mj run` bit for bit."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from absl.testing import absltest
from dm_env import test_utils

from fosc_mj import env
from fosc_mj.errors import ConfigError
from fosc_mj.plant.effects import EFFECTS
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import SCENARIOS
from fosc_mj.sim import simulation
from fosc_mj.sim.simulation import control_callback


class EnvironmentConformance(test_utils.EnvironmentTestMixin, absltest.TestCase):
    def make_object_under_test(self):
        return env.load("paper", duration_s=0.2)


def rollout(environment, act):
    ts = environment.reset()
    positions, rewards = [], []
    while not ts.last():
        ts = environment.step(act(ts.observation))
        positions.append(ts.observation["position"].copy())
        rewards.append(ts.reward)
    return np.array(positions), np.array(rewards)


@pytest.mark.parametrize("controller", ["arc", "drc", "pid", "lqr"])
def test_controllers_as_policies_reproduce_fosc_mj_run_exactly(controller):
    scenario = SCENARIOS["paper"].replace(duration_s=2.0)
    positions, rewards = rollout(env.load(scenario), env.policy(scenario, controller))
    run = run_scenario(scenario, controller)
    # the run records x at the start of each control period, the environment after it
    np.testing.assert_array_equal(positions[:-1, 0], run.result.x[1:, 0])
    np.testing.assert_array_equal(positions[:-1, 1], run.result.x[1:, 2])
    z1 = positions[:, 0] - np.array([scenario.reference((k + 1) * 1e-3)[0] for k in range(len(positions))])
    np.testing.assert_allclose(rewards, np.exp(-((z1 / 1e-3) ** 2)), rtol=1e-9)


def test_the_environment_is_deterministic_for_a_seed():
    actions = np.random.default_rng(3).uniform(-6, 6, size=(300, 1))
    runs = []
    for _ in range(2):
        e = env.load("sinusoid", duration_s=0.3, seed=7)
        it = iter(actions)
        runs.append(rollout(e, lambda obs, it=it: next(it)))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])


def test_observation_and_action_specs_follow_the_scenario():
    e = env.load("wie_bernstein")
    spec = e.action_spec()
    assert spec.shape == (1,) and spec.minimum == -1.0 and spec.maximum == 1.0
    obs = e.reset().observation
    assert list(obs) == ["position", "velocity", "reference"] and obs["reference"].shape == (5,)
    assert obs["velocity"][0] == 1.0  # the unit impulse on the free mass


def test_overrides_use_set_syntax():
    e = env.load("paper", arc__k1=20.0, plant__coulomb_cart1_n=0.5)
    assert e.task.scenario.arc.k1 == 20.0
    assert e.physics.named.model.dof_frictionloss["y1"] == 0.5


def test_the_environment_refuses_to_mix_its_action_with_a_control_callback():
    e = env.load("paper", duration_s=0.1)
    e.reset()
    with control_callback(lambda m, d: None):
        with pytest.raises(ConfigError, match="takes its control from the action only"):
            e.step(np.zeros(1))
    assert mujoco.get_mjcb_control() is None


# --- the environment and `fosc-mj run` step one model, every effect included ----------------------

HONOURED = [name for name, effect in EFFECTS.items() if effect.in_environment]
REFUSED = [name for name, effect in EFFECTS.items() if not effect.in_environment]


def model_run_steps(scenario, monkeypatch) -> mujoco.MjModel:
    """The MjModel that `run_scenario` hands to the simulation it steps."""
    seen = []
    real = simulation.Simulation.__init__

    def spy(self, plant, *args, **kwargs):
        seen.append(plant.model)
        real(self, plant, *args, **kwargs)

    monkeypatch.setattr(simulation.Simulation, "__init__", spy)
    run_scenario(scenario.replace(duration_s=0.01))
    monkeypatch.undo()
    assert len(seen) == 1
    return seen[0]


def assert_same_model(a: mujoco.MjModel, b: mujoco.MjModel) -> int:
    """Every array and size of the two models, and every field of their options, equal; returns how
    many fields were compared."""
    compared = 0
    for owner_a, owner_b, prefix in ((a, b, ""), (a.opt, b.opt, "opt.")):
        for name in dir(owner_a):
            if name.startswith("_"):
                continue
            value = getattr(owner_a, name)
            if isinstance(value, np.ndarray):
                np.testing.assert_array_equal(value, getattr(owner_b, name), err_msg=prefix + name)
            elif isinstance(value, (int, float, bytes)):
                assert getattr(owner_b, name) == value, prefix + name
            else:
                continue
            compared += 1
    return compared


@pytest.mark.parametrize("name", list(EFFECTS))
def test_the_environment_steps_the_model_fosc_mj_run_steps_for_every_effect(name, monkeypatch):
    scenario = SCENARIOS["paper"].replace(effects={name: {}})
    if name in REFUSED:
        with pytest.raises(ConfigError) as info:
            env.load(scenario)
        message = str(info.value)
        assert f"effect {name!r}" in message and "allowed in the environment: " in message and "\n" not in message
        for honoured in HONOURED:
            assert honoured in message.split("allowed in the environment: ")[1]
        return
    stepped = env.load(scenario).physics.model.ptr
    compared = assert_same_model(stepped, model_run_steps(scenario, monkeypatch))
    assert compared > 300  # the whole model, not a handful of fields


def test_a_lagged_motor_and_a_flexible_mode_reach_the_environment():
    scenario = SCENARIOS["paper"].replace(effects={"motor_lag": {}, "flexible_mode": {}})
    model = env.load(scenario).physics.model.ptr
    assert model.nq == 3 and model.na == 1
    assert model.actuator_dyntype[model.actuator("motor").id] == mujoco.mjtDyn.mjDYN_FILTEREXACT
    assert model.actuator_dynprm[model.actuator("motor").id, 0] == 0.005


def true_rollout(environment, act):
    """The true positions after each step (the observation may be measured through effects)."""
    ts = environment.reset()
    positions = []
    while not ts.last():
        ts = environment.step(act(ts.observation))
        x = environment.physics.state_x()
        positions.append((x[0], x[2]))
    return np.array(positions)


@pytest.mark.parametrize("name", HONOURED)
def test_with_every_honoured_effect_a_policy_reproduces_fosc_mj_run_exactly(name):
    scenario = SCENARIOS["paper"].replace(duration_s=0.5, effects={name: {}})
    positions = true_rollout(env.load(scenario), env.policy(scenario, "arc"))
    run = run_scenario(scenario, "arc")
    np.testing.assert_array_equal(positions[:-1, 0], run.result.x[1:, 0])
    np.testing.assert_array_equal(positions[:-1, 1], run.result.x[1:, 2])


def test_measurement_effects_act_on_the_observation_and_delay_on_the_action():
    scenario = SCENARIOS["paper"].replace(
        duration_s=0.01, initial_state=(1e-3, 0.0, 0.0, 0.0), effects={"encoder": {"resolution_m": 3e-4}, "delay": {}}
    )
    e = env.load(scenario)
    obs = e.reset().observation
    assert obs["position"][0] == pytest.approx(9e-4) and e.physics.y1() == 1e-3  # three counts of 0.3 mm
    e.step(np.array([5.0]))
    assert e.physics.data.ctrl[0] == 0.0  # one period late: the FIFO's zero arrives first
    e.step(np.array([0.0]))
    assert e.physics.data.ctrl[0] == 5.0
