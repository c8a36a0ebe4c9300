"""The control callback under MuJoCo's semantics: sampling, RK4, mj_forward, restoration."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from fosc_mj import EngineOptions, Plant
from fosc_mj.controllers.arc import ArcController, ThetaBounds
from fosc_mj.controllers.reference import PointToPoint
from fosc_mj.errors import ConfigError
from fosc_mj.sim.simulation import ControllerFault, Simulation, control_callback

TRUE_THETA = (2.0, 0.0, 0.0, 3.0, 0.0, 0.0)  # the default plant's b1, b2 without friction


class CountingArc(ArcController):
    def __post_init__(self):
        super().__post_init__()
        self.calls = 0

    def sample(self, *args):
        self.calls += 1
        return super().sample(*args)


def run(integrator="implicitfast", timestep=1e-3, period=1e-3, duration=2.0, extra_forward=False, **plant_kw):
    plant = Plant(engine=EngineOptions(timestep_s=timestep, integrator=integrator), **plant_kw)
    ctrl = CountingArc()
    sim = Simulation(plant, ctrl, PointToPoint(), duration_s=duration, control_period_s=period)
    if extra_forward:
        original = sim._divergence

        def with_forward(data, result, row):  # a user's extra mj_forward between control periods
            mujoco.mj_forward(plant.model, data)
            mujoco.mj_forward(plant.model, data)
            return original(data, result, row)

        sim._divergence = with_forward
    return sim.run(), ctrl


def test_adaptation_advances_once_per_control_period_under_rk4():
    result, ctrl = run(integrator="rk4", duration=1.0)
    assert ctrl.calls == result.samples == 1000
    assert result.steps == 1000


def test_control_period_multiple_of_timestep_samples_every_n_steps():
    result, ctrl = run(timestep=5e-4, period=2e-3, duration=1.0)
    assert ctrl.calls == result.samples == 500
    assert result.steps == 2000
    np.testing.assert_allclose(np.diff(result.t_s), 2e-3, atol=1e-12)


def test_extra_mj_forward_calls_leave_the_trajectory_unchanged():
    plain, _ = run(duration=1.0)
    forwarded, ctrl = run(duration=1.0, extra_forward=True)
    assert ctrl.calls == plain.samples
    assert np.max(np.abs(plain.x - forwarded.x)) <= 1e-12
    np.testing.assert_array_equal(plain.signals, forwarded.signals)


def test_rk4_and_euler_agree_to_their_integration_accuracy():
    rk4, _ = run(integrator="rk4", timestep=2.5e-4, duration=2.0)
    euler, _ = run(integrator="euler", timestep=2.5e-4, duration=2.0)
    # same 1 ms control samples; the plants differ by Euler's first-order error only
    assert np.max(np.abs(rk4.x[:, 0] - euler.x[:, 0])) < 2e-4


def test_previous_callback_is_restored_after_a_run_and_after_a_fault():
    class Broken(ArcController):
        def sample(self, *args):
            raise ZeroDivisionError("boom")

    def other(model, data):
        pass

    good, bad, after = Plant(), Plant(), Plant()  # models compile before any callback is installed
    with control_callback(other):
        Simulation(good, ArcController(), PointToPoint(), duration_s=0.05).run()
        assert mujoco.get_mjcb_control() is other
        with pytest.raises(ControllerFault, match="arc raised ZeroDivisionError at t = 0.0000 s: boom"):
            Simulation(bad, Broken(), PointToPoint(), duration_s=0.1).run()
        assert mujoco.get_mjcb_control() is other
    assert mujoco.get_mjcb_control() is None
    result = Simulation(after, ArcController(), PointToPoint(), duration_s=0.1).run()  # works normally
    assert result.samples == 100


def test_theta_hat_never_leaves_its_bounds_during_a_run():
    bounds = ThetaBounds(lower=(0, 0, -0.1, 0, 0, -0.1), upper=(0.5, 0.3, 0.1, 0.5, 0.3, 0.1))
    plant = Plant()
    ctrl = ArcController(bounds=bounds)
    result = Simulation(plant, ctrl, PointToPoint(), duration_s=3.0).run()
    theta = result.signals[:, -6:]
    assert np.all(theta >= np.array(bounds.lower)) and np.all(theta <= np.array(bounds.upper))
    assert np.any(theta == np.array(bounds.upper))  # the bounds were active: the check was not vacuous


def test_exact_estimates_track_to_within_the_sampling_error():
    """theta_hat = theta and no uncertainty: the error is the zero-order hold's alone, and it shrinks
    with the control period."""
    errors = {}
    for period in (1e-3, 5e-4):
        plant = Plant(engine=EngineOptions(timestep_s=period), coulomb_cart1_n=0.0, coulomb_cart2_n=0.0)
        ctrl = ArcController(bounds=ThetaBounds(initial=TRUE_THETA), adapt=False)
        result = Simulation(plant, ctrl, PointToPoint(), duration_s=4.0, control_period_s=period).run()
        errors[period] = float(np.max(np.abs(result.tracking_error_m)))
    assert errors[1e-3] < 2e-5
    assert errors[1e-3] / errors[5e-4] > 1.7


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(control_period_s=1.5e-3), "a whole multiple of the timestep"),
        (dict(control_period_s=0.0), "control_period_s = 0.0"),
        (dict(duration_s=float("inf")), "duration_s = inf"),
    ],
)
def test_bad_simulation_settings_are_rejected(kwargs, message):
    args = dict(duration_s=1.0, control_period_s=1e-3) | kwargs
    with pytest.raises(ConfigError, match=message):
        Simulation(Plant(), ArcController(), PointToPoint(), **args)


@pytest.mark.parametrize("native", [True, False], ids=["native", "python"])
def test_wall_time_is_the_loop_alone_not_the_progress_callbacks(native):
    import time

    def slow(result, rows):  # a live stream or a file writer: 20 ms at each of 5 reports
        time.sleep(0.02)

    plant = Plant()
    sim = Simulation(plant, ArcController(), PointToPoint(), duration_s=0.5, progress=slow, native=native)
    result = sim.run()
    quiet = Simulation(Plant(), ArcController(), PointToPoint(), duration_s=0.5, native=native).run()
    assert sim.path == ("native" if native else "python")
    assert result.wall_time_s < 0.05 + 3 * quiet.wall_time_s  # the 0.1 s of reporting is not in it
