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
from fosc_mj.sim.simulation import control_callback
from fosc_mj.study.runner import run_scenario
from fosc_mj.study.scenario import SCENARIOS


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
