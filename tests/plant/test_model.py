"""The MJCF plant is the paper's eq. (1)-(3): checked against independent computations."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest
from scipy.linalg import expm

from fosc_mj import ConfigError, EngineOptions, Plant, PlantParams, load, params_from_model
from fosc_mj.plant.model import default_model_path

FRICTIONLESS = dict(coulomb_cart1_n=0.0, coulomb_cart2_n=0.0)


def multitone_voltage(t: float) -> float:
    return (
        1.5 * math.sin(2 * math.pi * 0.5 * t)
        + 1.0 * math.sin(2 * math.pi * 2.1 * t)
        + 0.5 * math.cos(2 * math.pi * 5.3 * t)
    )


def eq3_matrices(p: PlantParams) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time eq. (3) without friction, written from the paper, x = (y1, y1dot, y2, y2dot)."""
    m1, m2, k = p.mass_cart1_kg, p.mass_cart2_kg, p.spring_stiffness_n_per_m
    b1, b2 = p.damping_cart1_n_s_per_m, p.damping_cart2_n_s_per_m
    a1, a2 = p.motor_force_per_volt_n_per_v, p.motor_back_emf_damping_n_s_per_m
    A = np.array(
        [
            [0, 1, 0, 0],
            [-k / m1, -b1 / m1, k / m1, 0],
            [0, 0, 0, 1],
            [k / m2, 0, -k / m2, -(a2 + b2) / m2],
        ]
    )
    B = np.array([0, 0, 0, a1 / m2])
    return A, B


def reference_response(p: PlantParams, dt: float, n: int) -> np.ndarray:
    """Exact zero-order-hold solution of eq. (3) (matrix exponential), the voltage held per step."""
    A, B = eq3_matrices(p)
    M = expm(np.block([[A, B[:, None]], [np.zeros((1, 5))]]) * dt)
    Ad, Bd = M[:4, :4], M[:4, 4]
    x = np.zeros(4)
    out = np.empty((n, 4))
    for i in range(n):
        x = Ad @ x + Bd * multitone_voltage(i * dt)
        out[i] = x
    return out


def mujoco_response(integrator: str, dt: float, n: int) -> np.ndarray:
    plant = Plant(engine=EngineOptions(timestep_s=dt, integrator=integrator), **FRICTIONLESS)
    out = np.empty((n, 4))
    for i in range(n):
        plant.voltage_v = multitone_voltage(i * dt)
        plant.step()
        out[i] = plant.state
    return out


def position_error(integrator: str, dt: float, duration_s: float) -> float:
    n = round(duration_s / dt)
    params = PlantParams().with_overrides(**FRICTIONLESS)
    ref = reference_response(params, dt, n)
    sim = mujoco_response(integrator, dt, n)
    return float(np.max(np.abs(sim[:, [0, 2]] - ref[:, [0, 2]])))


def test_rk4_open_loop_matches_eq3_within_a_micrometre_over_10_s():
    assert position_error("rk4", 1e-3, 10.0) < 1e-6


@pytest.mark.parametrize("integrator", ["implicitfast", "euler"])
def test_first_order_integrators_converge_at_first_order(integrator):
    coarse = position_error(integrator, 1e-3, 5.0)
    fine = position_error(integrator, 5e-4, 5.0)
    assert coarse < 2e-4  # the reference motion is ~cm: a first-order error of well under 1 %
    assert 1.7 < coarse / fine < 2.3


def test_sliding_friction_is_exactly_coulomb():
    plant = Plant()
    plant.reset(y1dot_m_per_s=0.1, y2dot_m_per_s=-0.2)
    ff = plant.params.coulomb_cart1_n
    np.testing.assert_allclose(plant.data.qfrc_constraint, [-ff, +ff], atol=1e-9)


@pytest.mark.parametrize(
    ("noslip_iterations", "creep_bound_m_per_s"),
    [(0, 1e-3), (3, 1e-12)],  # soft frictionloss creeps (~4e-4 m/s at 0.5 Ff); noslip sticks
)
def test_push_below_coulomb_leaves_cart_stuck(noslip_iterations, creep_bound_m_per_s):
    plant = Plant(engine=EngineOptions(noslip_iterations=noslip_iterations))
    plant.apply_disturbances(extra_cart1_n=0.99 * plant.params.coulomb_cart1_n)
    plant.step(2000)
    assert abs(plant.y1dot_m_per_s) < creep_bound_m_per_s
    assert abs(plant.y1_m) < 2 * creep_bound_m_per_s * 2.0


def test_push_above_coulomb_accelerates_at_net_force_over_mass():
    plant = Plant()
    push = 3.0
    plant.apply_disturbances(extra_cart1_n=push)
    mujoco.mj_forward(plant.model, plant.data)
    p = plant.params
    expected = (push - p.coulomb_cart1_n) / p.mass_cart1_kg
    assert plant.data.qacc[0] == pytest.approx(expected, rel=1e-9)


def test_linearised_mode_is_sqrt_k_over_reduced_mass():
    undamped = dict(
        FRICTIONLESS, damping_cart1_n_s_per_m=0.0, damping_cart2_n_s_per_m=0.0, motor_back_emf_damping_n_s_per_m=0.0
    )
    plant = Plant(engine=EngineOptions(timestep_s=1e-4), **undamped)
    m, d = plant.model, plant.data
    A = np.zeros((2 * m.nv + m.na, 2 * m.nv + m.na))
    mujoco.mjd_transitionFD(m, d, 1e-6, True, A, None, None, None)
    s = np.log(np.linalg.eigvals(A).astype(complex)) / m.opt.timestep
    oscillatory = s[np.abs(s.imag) > 1.0]
    assert oscillatory.size == 2
    assert np.abs(oscillatory.imag) == pytest.approx(plant.params.mode_rad_per_s, rel=1e-3)
    assert plant.params.mode_rad_per_s == pytest.approx(13.685, abs=1e-3)  # not the paper's 16.5


@pytest.mark.parametrize("voltage", [-9.0, -6.0, -2.5, 0.0, 3.3, 6.0, 12.0])
def test_actuator_force_is_eq2_and_saturates_at_the_voltage_limit(voltage):
    plant = Plant()
    plant.reset(y2dot_m_per_s=0.37)
    plant.voltage_v = voltage
    mujoco.mj_forward(plant.model, plant.data)
    p = plant.params
    expected = p.motor_force_per_volt_n_per_v * np.clip(voltage, -6, 6) - p.motor_back_emf_damping_n_s_per_m * 0.37
    assert plant.motor_force_n == pytest.approx(expected, abs=1e-12)
    assert plant.data.sensor("motor_force").data[0] == pytest.approx(expected, abs=1e-12)


def test_spring_force_is_k_times_stretch():
    plant = Plant()
    plant.reset(y1_m=0.01, y2_m=0.03)
    assert plant.spring_force_n == pytest.approx(130.0 * 0.02, rel=1e-12)


def test_every_mjcf_element_is_named():
    model = load()
    kinds = {
        mujoco.mjtObj.mjOBJ_BODY: model.nbody,
        mujoco.mjtObj.mjOBJ_JOINT: model.njnt,
        mujoco.mjtObj.mjOBJ_GEOM: model.ngeom,
        mujoco.mjtObj.mjOBJ_SITE: model.nsite,
        mujoco.mjtObj.mjOBJ_TENDON: model.ntendon,
        mujoco.mjtObj.mjOBJ_ACTUATOR: model.nu,
        mujoco.mjtObj.mjOBJ_SENSOR: model.nsensor,
        mujoco.mjtObj.mjOBJ_LIGHT: model.nlight,
        mujoco.mjtObj.mjOBJ_CAMERA: model.ncam,
        mujoco.mjtObj.mjOBJ_MATERIAL: model.nmat,
    }
    for kind, count in kinds.items():
        first = 1 if kind == mujoco.mjtObj.mjOBJ_BODY else 0  # body 0 is MuJoCo's implicit world
        for i in range(first, count):
            assert mujoco.mj_id2name(model, kind, i), f"{kind.name} {i} has no name"


def test_the_shipped_xml_holds_the_default_parameters():
    raw = mujoco.MjModel.from_xml_path(str(default_model_path()))
    assert params_from_model(raw).as_dict() == pytest.approx(PlantParams().as_dict(), rel=1e-12)


def test_every_override_lands_in_the_compiled_model():
    rng = np.random.default_rng(7)
    for _ in range(5):
        values = {
            name: float(rng.uniform(0.5, 3.0) * default)
            for name, default in PlantParams().as_dict().items()
            if not name.startswith("disturbance") and default > 0
        }
        params = PlantParams(**values)
        assert params_from_model(load(params)).as_dict() == pytest.approx(params.as_dict(), rel=1e-12)


def test_engine_options_land_in_the_compiled_model():
    model = load(engine=EngineOptions(timestep_s=5e-4, integrator="rk4", noslip_iterations=2))
    assert model.opt.timestep == 5e-4
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_RK4
    assert model.opt.noslip_iterations == 2


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        (dict(mass_cart1_kg=0.0), "mass_cart1_kg = 0.0 is invalid; allowed: a finite number > 0"),
        (dict(spring_stiffness_n_per_m=-1.0), "spring_stiffness_n_per_m = -1.0"),
        (dict(damping_cart2_n_s_per_m=-0.1), "allowed: a finite number >= 0"),
        (dict(coulomb_cart1_n=float("nan")), "coulomb_cart1_n = nan"),
        (dict(voltage_limit_v=0.0), "voltage_limit_v = 0.0"),
        (
            dict(spring_stifness_n_per_m=1.0),
            "unknown plant parameter 'spring_stifness_n_per_m' (did you mean 'spring_stiffness_n_per_m'?)",
        ),
    ],
)
def test_bad_parameters_raise_one_line_errors(kwargs, message):
    with pytest.raises(ConfigError) as info:
        load(**kwargs)
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_missing_and_malformed_model_files_raise_one_line_errors(tmp_path):
    with pytest.raises(ConfigError, match="does not exist"):
        load(model_path=tmp_path / "absent.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ConfigError, match="is not valid MJCF") as info:
        load(model_path=bad)
    assert "\n" not in str(info.value)
    unnamed = tmp_path / "unnamed.xml"
    unnamed.write_text("<mujoco><worldbody/></mujoco>")
    with pytest.raises(ConfigError, match="no element named"):
        load(model_path=unnamed)


def test_the_design_model_defaults_are_the_paper_plant():
    from fosc_mj.controllers.base import DesignModel
    from fosc_mj.scenario import Scenario

    assert DesignModel() == Scenario().design_model  # controllers may not import the plant: held here


def test_the_builder_scales_by_the_mismatch_then_applies_the_effects():
    from fosc_mj.plant.builder import build_model, engine_params
    from fosc_mj.scenario import Scenario

    s = Scenario(mismatch={"mass_cart1_kg": 1.5, "voltage_limit_v": 0.5}, effects={"voltage_limit": {"volts": 4.0}})
    params = engine_params(s.plant, s.mismatch, s.effects)
    assert params.mass_cart1_kg == s.plant.mass_cart1_kg * 1.5 and params.voltage_limit_v == 4.0
    assert params_from_model(build_model(s)) == params == s.engine_plant
    with pytest.raises(ConfigError, match="unknown mismatch parameter 'mass'"):
        engine_params(s.plant, {"mass": 2.0}, {})
