"""Engine effects: each lands in the model or the loop and changes what it says it changes."""

from __future__ import annotations

import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from fosc_mj.errors import ConfigError
from fosc_mj.experiments import stress
from fosc_mj.plant import effects
from fosc_mj.plant.engine import Plant
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import SCENARIOS, apply_settings, from_dict, to_dict

PAPER = SCENARIOS["paper"]


def with_effects(duration_s=2.0, **chosen):
    return PAPER.replace(duration_s=duration_s, effects=chosen)


def edited_plant(**chosen) -> Plant:
    full = effects.validate(chosen)
    return Plant(PAPER.plant, PAPER.engine, edit=lambda spec: effects.edit_spec(spec, full))


@pytest.mark.parametrize("name", list(effects.EFFECTS))
def test_every_effect_runs_with_its_defaults(name):
    run = run_scenario(with_effects(1.0, **{name: {}}))
    assert run.result.samples == 1000 and np.all(np.isfinite(run.result.x))


def test_hard_stiction_sets_noslip():
    assert edited_plant(hard_stiction={"noslip_iterations": 3}).model.opt.noslip_iterations == 3


def test_motor_lag_is_a_first_order_lag_of_the_force():
    tau = 0.01
    plant = edited_plant(motor_lag={"time_constant_s": tau})
    assert plant.model.actuator_dyntype[0] == mujoco.mjtDyn.mjDYN_FILTEREXACT
    plant.voltage_v = 3.0
    plant.step(round(tau / plant.model.opt.timestep))
    mujoco.mj_forward(plant.model, plant.data)  # the force from the activation reached at t = tau
    expected = plant.params.motor_force_per_volt_n_per_v * 3.0 * (1 - math.exp(-1))
    back_emf = plant.params.motor_back_emf_damping_n_s_per_m * plant.y2dot_m_per_s
    assert plant.motor_force_n == pytest.approx(expected - back_emf, rel=2e-2)


def test_voltage_limit_is_lower_than_the_controller_assumes():
    run = run_scenario(with_effects(2.0, voltage_limit={"volts": 2.0}))
    assert np.max(np.abs(run.result.u_v)) <= 2.0
    assert run.scenario.design_model.voltage_limit_v == 6.0
    assert np.max(np.abs(run.result.u_command_v)) > 2.0


def test_flexible_mode_adds_a_sprung_mass_of_the_requested_frequency():
    plant = edited_plant(flexible_mode={"mass_kg": 0.2, "frequency_hz": 15.0})
    m = plant.model
    assert m.nq == 3 and m.nv == 3
    joint = m.joint("appendage_slide")
    assert m.jnt_stiffness[joint.id] == pytest.approx(0.2 * (2 * math.pi * 15.0) ** 2)
    assert m.body("appendage").mass[0] == pytest.approx(0.2)


def test_encoder_quantises_positions_and_differences_velocities():
    loop = effects.LoopEffects(effects.validate({"encoder": {"resolution_m": 1e-4}}), 1e-3)
    first = loop.measure((0.01234, 0.5, -0.00049, 0.0))
    second = loop.measure((0.01236, 0.5, -0.00049, 0.0))
    assert first[0] == pytest.approx(0.0123) and first[2] == pytest.approx(-0.0005)
    assert first[1] == 0.0  # no previous sample yet
    assert second[0] == pytest.approx(0.0124) and second[1] == pytest.approx(0.1)  # one count per 1 ms


def test_sensor_noise_is_seeded_and_has_the_requested_spread():
    chosen = effects.validate({"sensor_noise": {"std_m": 1e-3, "std_m_per_s": 0.0}})
    a, b = (effects.LoopEffects(chosen, 1e-3, seed=5) for _ in range(2))
    xs = np.array([a.measure((0.0, 0.0, 0.0, 0.0)) for _ in range(4000)])
    ys = np.array([b.measure((0.0, 0.0, 0.0, 0.0)) for _ in range(4000)])
    np.testing.assert_array_equal(xs, ys)
    assert np.std(xs[:, 0]) == pytest.approx(1e-3, rel=0.05) and np.all(xs[:, 1] == 0.0)


def test_delay_applies_each_voltage_whole_periods_later():
    run = run_scenario(with_effects(1.0, delay={"periods": 3}))
    r = run.result
    np.testing.assert_array_equal(r.u_v[3:], np.clip(r.u_command_v[:-3], -6, 6))
    assert np.all(r.u_v[:3] == 0.0)


def test_disturbance_steps_in_at_its_start_time():
    chosen = effects.validate({"disturbance": {"cart": 2, "amplitude_n": 0.7, "start_s": 0.5}})
    force = effects.LoopEffects(chosen, 1e-3).forces()
    assert force(0.4, None) == (0.0, 0.0) and force(0.6, None) == (0.0, 0.7)
    sine = effects.LoopEffects(effects.validate({"disturbance": {"frequency_hz": 1.0, "start_s": 0.0}}), 1e-3)
    assert sine.forces()(0.25, None)[0] == pytest.approx(0.5)


def test_an_impulse_disturbance_delivers_amplitude_times_duration():
    chosen = {"disturbance": {"amplitude_n": 5.0, "start_s": 0.5, "duration_s": 0.01}}
    force = effects.LoopEffects(effects.validate(chosen), 1e-3).forces()
    assert force(0.499, None) == (0.0, 0.0) and force(0.505, None) == (5.0, 0.0) and force(0.511, None) == (0.0, 0.0)
    base = run_scenario(with_effects(1.5)).result
    kicked = run_scenario(with_effects(1.5, **chosen)).result
    before = kicked.t_s < 0.5
    np.testing.assert_array_equal(kicked.x[before], base.x[before])  # nothing before the kick
    assert np.max(np.abs(kicked.tracking_error_m - base.tracking_error_m)) > 1e-5  # and a visible one after


def test_end_stops_hold_the_carts_inside_their_range():
    run = run_scenario(with_effects(3.0, end_stops={"range_m": 0.01}))
    x = run.result.x
    assert np.max(np.abs(x[:, [0, 2]])) < 0.0105  # a stiff stop: a fraction of a millimetre at 6 V
    assert np.max(x[:, 2]) > 0.0095  # the 40 mm move pressed the forced cart against its stop


def test_cart_collision_stops_cart_1_at_the_gap_and_only_there():
    free = run_scenario(with_effects(3.0)).result.x
    hit = run_scenario(with_effects(3.0, cart_collision={"gap_m": 0.002})).result.x
    assert np.max(free[:, 0] - free[:, 2]) > 0.005  # without it, cart 1 passes through cart 2
    assert 0.002 < np.max(hit[:, 0] - hit[:, 2]) < 0.0025  # stiff contact: a fraction of a mm deep
    quiet = free[:, 0] - free[:, 2] < 0.0015  # far from contact the two runs agree until the first strike
    first = np.argmax(~quiet)
    np.testing.assert_allclose(hit[:first], free[:first], atol=1e-12)


def test_asymmetric_friction_is_symmetric_frictionloss_plus_a_constant_force():
    plant = PAPER.plant
    forward = effects.engine_plant(plant, effects.validate({"asymmetric_friction": {"cart": 2, "extra_n": 0.4}}))
    assert forward.coulomb_cart2_n == plant.coulomb_cart2_n + 0.2 and forward.disturbance_cart2_n == 0.2
    assert forward.coulomb_cart1_n == plant.coulomb_cart1_n and forward.disturbance_cart1_n == 0.0
    back = effects.engine_plant(plant, effects.validate({"asymmetric_friction": {"extra_n": -0.4}}))
    assert back.coulomb_cart1_n == plant.coulomb_cart1_n + 0.2 and back.disturbance_cart1_n == -0.2
    assert effects.EFFECTS["asymmetric_friction"].hooks == ("engine_plant",)


@pytest.mark.parametrize(("push_n", "moves"), [(1.3, False), (1.6, True), (-1.1, True), (-0.9, False)])
def test_asymmetric_friction_sticks_and_breaks_away_at_its_levels(push_n, moves):
    """Hard stiction, cart 1 with 0.5 N more friction forward: it breaks away forward beyond
    Ff + 0.5 = 1.534 N and backward beyond Ff = 1.034 N."""
    from fosc_mj.plant.builder import build_plant

    s = PAPER.replace(effects={"hard_stiction": {}, "asymmetric_friction": {"extra_n": 0.5}})
    plant = build_plant(s)
    plant.apply_disturbances(push_n, 0.0)
    plant.step(200)
    y1 = plant.y1_m
    assert (abs(y1) > 1e-5) == moves and (not moves or y1 * push_n > 0), y1


def test_hard_stiction_keeps_a_higher_engine_noslip():
    from fosc_mj.plant.builder import build_plant
    from fosc_mj.plant.model import EngineOptions

    s = PAPER.replace(engine=EngineOptions(noslip_iterations=7), effects={"hard_stiction": {}})
    assert build_plant(s).model.opt.noslip_iterations == 7


def test_disturbance_starts_at_the_sample_the_summed_clock_calls_its_start():
    clock = 0.0
    for _ in range(1100):
        clock += 1e-3
    assert clock < 1.1  # 1.0999999999999897: the step that reaches 1.1 s
    force = effects.LoopEffects(effects.validate({"disturbance": {"start_s": 1.1}}), 1e-3).forces()
    assert force(clock, None) == (0.5, 0.0) and force(clock - 1e-3, None) == (0.0, 0.0)


def test_effects_round_trip_through_the_scenario_document():
    s = apply_settings(PAPER, []).replace(effects={"motor_lag": {"time_constant_s": 0.02}, "delay": {}})
    back = from_dict(to_dict(s))
    assert back.effects == {"motor_lag": {"time_constant_s": 0.02}, "delay": {"periods": 1}}


@pytest.mark.parametrize(
    ("chosen", "message"),
    [
        ({"warp": {}}, "unknown effect 'warp'"),
        ({"motor_lag": {"tau": 1.0}}, "unknown parameter of effect motor_lag 'tau'"),
        ({"motor_lag": {"time_constant_s": 5.0}}, "effects.motor_lag.time_constant_s = 5.0 is invalid"),
        ({"delay": {"periods": 1.5}}, "an integer in [1, 50]"),
        ({"encoder": 3}, "effects.encoder = 3 is invalid"),
    ],
)
def test_bad_effects_are_one_line_errors(chosen, message):
    with pytest.raises(ConfigError) as info:
        PAPER.replace(effects=chosen)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_effects_command_lists_every_effect():
    out = subprocess.run([sys.executable, "-m", "fosc_mj", "effects"], capture_output=True, text=True).stdout
    catalog, settings = out.split("\n\n", 1)
    assert [line.split()[0] for line in catalog.splitlines() if not line.startswith(" ")] == list(effects.EFFECTS)
    for setting in stress.SETTINGS:  # what a sweep may walk besides the effects
        assert setting in settings


def test_every_effect_declares_hooks_and_defaults_inside_its_ranges():
    for name, effect in effects.EFFECTS.items():
        assert effect.hooks, name
        assert effect.in_model or effect.in_loop
        defaults = effects.validate({name: {}})[name]
        for key, p in effect.parameters.items():
            assert p.low <= defaults[key] <= p.high
            assert isinstance(defaults[key], int if p.integer else float), f"{name}.{key}"


def test_model_effects_and_loop_effects_are_told_apart():
    assert effects.EFFECTS["motor_lag"].hooks == ("edit_spec",) and not effects.EFFECTS["motor_lag"].in_loop
    assert effects.EFFECTS["voltage_limit"].hooks == ("engine_plant",)
    assert effects.EFFECTS["encoder"].hooks == ("measurement",) and not effects.EFFECTS["encoder"].in_model
    assert effects.EFFECTS["delay"].hooks == ("actuation",)
    assert effects.EFFECTS["disturbance"].hooks == ("force",) and not effects.EFFECTS["disturbance"].in_environment


def test_loop_stages_run_in_registry_order_whatever_order_the_scenario_lists_them():
    encoder, noise = {"resolution_m": 1e-4}, {"std_m": 1e-6, "std_m_per_s": 0.0}
    forward = effects.LoopEffects(effects.validate({"encoder": encoder, "sensor_noise": noise}), 1e-3, seed=4)
    backward = effects.LoopEffects(effects.validate({"sensor_noise": noise, "encoder": encoder}), 1e-3, seed=4)
    xs = [(0.01 + 1e-5 * k, 0.0, -0.002, 0.0) for k in range(50)]
    a, b = [forward.measure(x) for x in xs], [backward.measure(x) for x in xs]
    assert a == b
    counts = np.array([m[0] for m in a]) / 1e-4
    assert np.all(np.abs(counts - np.round(counts)) > 1e-6)  # noise after quantisation: not whole counts


def test_the_builder_applies_engine_plant_changes_to_the_model_only():
    from fosc_mj.plant.builder import build_plant

    scenario = PAPER.replace(effects={"voltage_limit": {"volts": 3.0}})
    plant = build_plant(scenario)
    assert tuple(plant.model.actuator_ctrlrange[plant.motor_index]) == (-3.0, 3.0)
    assert plant.params == scenario.engine_plant and scenario.design_model.voltage_limit_v == 6.0


@pytest.mark.parametrize(
    "chosen",
    [
        {"disturbance": {}},
        {"disturbance": {"cart": 2, "frequency_hz": 3.0, "start_s": 1.1, "amplitude_n": 1.5, "duration_s": 0.7}},
        {"disturbance": {"amplitude_n": 5.0, "start_s": 0.5, "duration_s": 0.01}, "hard_stiction": {}},
        {"asymmetric_friction": {"extra_n": -0.8}, "hard_stiction": {}},
    ],
    ids=["step", "sine-cart2", "impulse-hard", "asymmetric"],
)
def test_applied_force_effects_run_on_the_compiled_loop_bit_for_bit(chosen, monkeypatch):
    scenario = with_effects(2.0, **chosen)
    runs = {}
    for flag in ("0", "1"):
        monkeypatch.setenv("FOSC_MJ_NATIVE", flag)
        runs[flag] = run_scenario(scenario, "arc").result
    python, compiled = runs["0"], runs["1"]
    assert (python.extras["controller_path"], compiled.extras["controller_path"]) == ("python", "native")
    for name in ("x", "u_command_v", "u_v", "signals"):
        assert getattr(python, name).tobytes() == getattr(compiled, name).tobytes(), name
    assert np.abs(compiled.x - run_scenario(with_effects(2.0), "arc").result.x).max() > 1e-6  # it acted


def test_the_printed_disturbance_force_equals_its_python_definition_bit_for_bit():
    from fosc_mj.plant.effects.disturbance import disturbance_force
    from fosc_mj.sim import native

    lib = native.build(("linear",))
    rng = np.random.default_rng(3)
    out = np.zeros(1)
    edges = (0.0, -0.0, 1.0, 0.5, 1.1, 1.0999999999999897, math.inf, -math.inf, math.nan)
    for _ in range(2000):
        args = [edges[rng.integers(len(edges))] if rng.random() < 0.3 else float(rng.normal() * 3) for _ in range(6)]
        try:
            expected = disturbance_force(*args)
        except ValueError:  # Python's sin(inf) raises, C's is NaN; a run's clock and start are finite
            continue
        lib.fosc_formula_disturbance_force(native.pointer(np.array(args)), native.pointer(out))
        assert np.array([expected]).tobytes() == out.tobytes(), args
