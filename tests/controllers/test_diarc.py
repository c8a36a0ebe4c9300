"""DIARC (controllers/diarc.py, controllers/indirect_estimator.py): the estimator's regression,
RLS, the projection and rate limits, and the targets on the design-exact and the engine plants.

Truth on the design-exact plant of tests/controllers/test_theorems.py: b = the plant's damping (2, 3 N s/m),
Ff = FF on both carts, Delta_n = (0.3, -0.4) N. On `paper` the engine's values are the plant's
damping and Coulomb levels (the Delta_n are zero).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fosc_mj import EngineOptions, Plant
from fosc_mj.controllers.arc import ArcController, ThetaBounds
from fosc_mj.controllers.base import DesignModel
from fosc_mj.controllers.diarc import DiarcController, DiarcGains
from fosc_mj.controllers.formulas import limited_component
from fosc_mj.controllers.indirect_estimator import IndirectEstimator
from fosc_mj.controllers.reference import MultiSine
from fosc_mj.errors import ConfigError
from fosc_mj.plant.params import PlantParams
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import SCENARIOS, apply_settings
from fosc_mj.sim.simulation import Simulation
from fosc_mj.theta import THETA_NAMES
from research.estimates_study import DESIGN_EXACT_ARC, DESIGN_EXACT_BOUNDS
from tests.controllers.test_theorems import FF, WIDTH, design_model_plant, smooth_friction

THETA = THETA_NAMES
PLANT = PlantParams()
EXACT_TRUTH = (PLANT.damping_cart1_n_s_per_m, FF, 0.3, PLANT.damping_cart2_n_s_per_m, FF, -0.4)
# The Theorem 2 test's ARC gains and bounds: DIARC's control law on the design-exact plant
THEOREM2_ARC, THEOREM2_BOUNDS = DESIGN_EXACT_ARC, DESIGN_EXACT_BOUNDS
EXACT_MODEL = DesignModel(voltage_limit_v=100.0)  # the plant's amplifier: what the estimator assumes applied


def theta_of(result) -> np.ndarray:
    """(samples, 6) theta_hat as recorded."""
    return result.signals[:, [result.signal_names.index(f"theta_hat_{n}") for n in THETA]]


def exact_run(controller, *, timestep_s=1e-3, integrator="implicitfast", duration_s=20.0):
    plant = design_model_plant(timestep_s=timestep_s, voltage_limit_v=100.0)
    if integrator != "implicitfast":
        plant = Plant(
            engine=EngineOptions(timestep_s=timestep_s, integrator=integrator),
            coulomb_cart1_n=0.0, coulomb_cart2_n=0.0, disturbance_cart1_n=0.3, disturbance_cart2_n=-0.4,
            voltage_limit_v=100.0,
        )  # fmt: skip
    return Simulation(
        plant, controller, MultiSine(ramp_s=1.0), duration_s=duration_s, control_period_s=timestep_s,
        plant_forces=smooth_friction(),
    ).run()  # fmt: skip


# --- the filtered regression ----------------------------------------------------------------------


def regression_residual(timestep_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Per cart: RMS of y and of y - phi' theta_true along a recorded run (ARC drives the design-exact
    plant, integrated by RK4 so that the engine solves the continuous dynamics (3) the regression
    describes), replayed through the estimator's own formulas; the filters' start is left out."""
    gains = DiarcGains(sign_width_m_per_s=WIDTH)
    result = exact_run(
        ArcController(model=EXACT_MODEL, gains=THEOREM2_ARC, bounds=THEOREM2_BOUNDS),
        timestep_s=timestep_s, integrator="rk4", duration_s=6.0,
    )  # fmt: skip
    est = IndirectEstimator(EXACT_MODEL, gains, THEOREM2_BOUNDS.lower, THEOREM2_BOUNDS.upper, (0.0,) * 6)
    rows = []
    for k in range(result.samples):
        est.update(tuple(result.x[k]), float(result.u_v[k - 1]) if k else 0.0, timestep_s)
        rows.append([v for cart in est.last for v in cart[:3]])
    rows = np.asarray(rows)[result.t_s > 0.5]
    y_rms, r_rms = [], []
    for cart in range(2):
        y, f1, f2 = rows[:, 3 * cart], rows[:, 3 * cart + 1], rows[:, 3 * cart + 2]
        b, ff, delta = EXACT_TRUTH[3 * cart : 3 * cart + 3]
        y_rms.append(math.sqrt(np.mean(y**2)))
        r_rms.append(math.sqrt(np.mean((y - (f1 * b + f2 * ff - delta)) ** 2)))
    return np.asarray(y_rms), np.asarray(r_rms)


def test_the_filtered_regression_equals_the_plant_dynamics_along_a_recorded_trajectory():
    """y_f = phi_f' theta holds to the trapezoidal filters' discretisation error: below 2e-4 of y
    at 1 kHz, and at least 3x smaller at 2 kHz (second order, not a model error)."""
    y1, r1 = regression_residual(1e-3)
    y2, r2 = regression_residual(5e-4)
    assert np.all(y1 > 0.5), y1  # N: the regression carries real forces
    assert np.all(r1 / y1 < 2e-4), r1 / y1
    assert np.all(r1 / r2 > 3.0), r1 / r2


# --- RLS on a synthetic regression ----------------------------------------------------------------


def test_rls_converges_to_a_known_theta_on_a_synthetic_regression():
    """Velocities chosen, and the spring and voltage set so that each cart obeys (3) exactly with a
    known theta: the estimator (limits far away) recovers theta to 0.1 %. Forgetting keeps P from
    collapsing while the projection clips the first, wild estimates."""
    model = DesignModel()
    truth = (1.7, 0.8, -0.25, 2.6, 1.2, 0.35)
    bounds = ThetaBounds(lower=(0, 0, -3, 0, 0, -3), upper=(10, 3, 3, 10, 3, 3))
    gains = DiarcGains(
        forgetting=0.998, covariance_initial=(1e4, 1e3, 1e3), covariance_trace_max=1e5,
        rate_max=(1e6, 1e6, 1e6), gate_velocity_m_per_s=0.0, gate_hold_s=0.0,
    )  # fmt: skip
    est = IndirectEstimator(model, gains, bounds.lower, bounds.upper, (0.0,) * 6)
    period, w = 1e-3, gains.sign_width_m_per_s

    def forces(t: float) -> tuple[float, float, float, float]:
        """v1, v2 (m/s), the spring force k (y2 - y1) and a1 u (N) that make (3) hold at t."""
        v1 = 0.05 * math.sin(3.1 * t) + 0.02 * math.sin(8.3 * t + 0.3)
        v2 = 0.04 * math.sin(2.3 * t) + 0.03 * math.sin(6.7 * t + 0.3)
        acc1 = 0.05 * 3.1 * math.cos(3.1 * t) + 0.02 * 8.3 * math.cos(8.3 * t + 0.3)
        acc2 = 0.04 * 2.3 * math.cos(2.3 * t) + 0.03 * 6.7 * math.cos(6.7 * t + 0.3)
        spring = model.m1_kg * acc1 + truth[0] * v1 + truth[1] * math.tanh(v1 / w) + truth[2]
        drive = model.m2_kg * acc2 + (truth[3] + model.a2_n_s_per_m) * v2 + truth[4] * math.tanh(v2 / w)
        return v1, v2, spring, drive + truth[5] + spring

    for k in range(int(8.0 / period)):
        t = k * period
        v1, v2, spring, drive = forces(t)
        held = forces(t - 0.5 * period)[3] if k else drive  # the voltage over the period: its midpoint value
        est.update((0.0, v1, spring / model.k_n_per_m, v2), held / model.a1_n_per_v, period)
    np.testing.assert_allclose(est.theta_hat, truth, rtol=1e-3, atol=1e-4)


# --- projection and rate limits -------------------------------------------------------------------


def test_limited_component_holds_the_rate_and_the_bounds_on_random_steps():
    rng = np.random.default_rng(3)
    period = 1e-3
    for _ in range(2000):
        lo, hi = sorted(rng.uniform(-2, 2, 2))
        theta = float(np.clip(rng.uniform(-2.5, 2.5), lo, hi))
        step, rate_max = float(rng.normal(0, 0.05)), float(rng.uniform(0.1, 50))
        out = limited_component(theta, step, period, rate_max, lo, hi)
        assert lo <= out <= hi
        assert abs(out - theta) <= rate_max * period * (1 + 1e-12)
        expected = float(np.clip(theta + period * float(np.clip(step / period, -rate_max, rate_max)), lo, hi))
        if not ((theta >= hi and step > 0) or (theta <= lo and step < 0)):
            assert out == pytest.approx(expected, abs=1e-15)
        else:
            assert out == theta  # eq. (5): a rate out through the bound it sits on is zeroed


def test_projection_and_rate_limits_hold_at_every_sample_of_a_run():
    """Bounds below the truth (the estimate must sit on them) and tight rate limits: at every
    sample theta_hat and d_c stay inside their bounds and move no faster than their limits."""
    base = SCENARIOS["paper"]
    bounds = ThetaBounds(lower=(0.0, 0.0, -0.1, 0.0, 0.0, -0.1), upper=(1.5, 2.0, 0.1, 6.0, 0.8, 0.1))
    gains = DiarcGains(rate_max=(5.0, 2.0, 0.5), dc_max_n=(0.2, 0.2), dc_rate_max_n_per_s=(3.0, 3.0))
    scenario = base.replace(theta_bounds=bounds, diarc=gains, duration_s=6.0)
    result = run_scenario(scenario, "diarc").result
    theta, period = theta_of(result), scenario.control_period_s
    assert np.all(theta >= np.asarray(bounds.lower)) and np.all(theta <= np.asarray(bounds.upper))
    limit = np.asarray(gains.rate_max * 2) * period * (1 + 1e-12)
    assert np.all(np.abs(np.diff(theta, axis=0)) <= limit)
    assert np.any(theta[:, 0] == 1.5) and np.any(theta[:, 4] == 0.8)  # the bounds were reached
    dc = result.signals[:, [result.signal_names.index("dc1"), result.signal_names.index("dc2")]]
    assert np.all(np.abs(dc) <= 0.2)
    assert np.all(np.abs(np.diff(dc, axis=0)) <= 3.0 * period * (1 + 1e-12))


# --- targets --------------------------------------------------------------------------------------


def test_on_the_design_exact_plant_every_estimate_ends_within_5_percent_of_truth():
    """The Theorem 2 plant (MuJoCo, implicitfast) driven by `multisine`, DIARC with the Theorem 2
    test's control law: every parameter (all six are nonzero) ends within 5 %."""
    controller = DiarcController(
        model=EXACT_MODEL, arc=THEOREM2_ARC, gains=DiarcGains(sign_width_m_per_s=WIDTH), bounds=THEOREM2_BOUNDS
    )
    final = theta_of(exact_run(controller))[-1]
    error = (final - np.asarray(EXACT_TRUTH)) / np.asarray(EXACT_TRUTH)
    assert np.all(np.abs(error) < 0.05), dict(zip(THETA, np.round(error, 4), strict=True))


PAPER_TRUTH = {
    "b1": PLANT.damping_cart1_n_s_per_m,
    "Ff1": PLANT.coulomb_cart1_n,
    "b2": PLANT.damping_cart2_n_s_per_m,
    "Ff2": PLANT.coulomb_cart2_n,
}


def _stiction(scenario, stiction: str):
    return scenario if stiction == "soft" else scenario.replace(effects={**scenario.effects, "hard_stiction": {}})


@pytest.fixture(scope="module")
def paper_runs():
    """DIARC and ARC on `paper`, soft and hard stiction."""
    cases = {"paper/soft": SCENARIOS["paper"], "paper/hard": _stiction(SCENARIOS["paper"], "hard")}
    return {case: {c: run_scenario(s, c) for c in ("arc", "diarc")} for case, s in cases.items()}


def _estimate_errors(metrics) -> dict[str, float]:
    final = dict(zip(THETA, metrics.theta_hat_final, strict=True))
    return {n: (final[n] - truth) / truth for n, truth in PAPER_TRUTH.items()}


def test_on_paper_under_soft_stiction_b_and_ff_end_within_20_percent_and_no_estimate_sits_on_a_bound(paper_runs):
    metrics = paper_runs["paper/soft"]["diarc"].metrics
    errors = _estimate_errors(metrics)
    assert all(abs(e) < 0.20 for e in errors.values()), errors
    assert max(metrics.theta_at_bound_fraction) <= 0.05, metrics.theta_at_bound_fraction


def test_on_paper_under_hard_stiction_the_ff_are_identified_and_the_b_are_not(paper_runs):
    """docs/diarc.md: a cart that sticks in every hold leaves the viscous terms unexcited on the
    point-to-point reference (research.diarc_estimates measures it over the benchmark's cases)."""
    metrics = paper_runs["paper/hard"]["diarc"].metrics
    errors = _estimate_errors(metrics)
    assert abs(errors["Ff1"]) < 0.20 and abs(errors["Ff2"]) < 0.20, errors
    assert abs(errors["b1"]) > 0.20 and abs(errors["b2"]) > 0.20, errors


@pytest.mark.parametrize("case", ["paper/soft", "paper/hard"])
def test_at_the_protocols_settings_diarc_tracks_on_paper_behind_arc(paper_runs, case):
    """docs/diarc.md: at its protocol settings DIARC's RMS z1 on `paper` is beyond 1.1x ARC's."""
    arc, diarc = (paper_runs[case][c].metrics for c in ("arc", "diarc"))
    assert diarc.outcome == "tracking"
    assert diarc.e_rms_m > 1.1 * arc.e_rms_m, (diarc.e_rms_m, arc.e_rms_m)


# --- registration, gains, metrics -----------------------------------------------------------------


def test_bad_diarc_gains_are_one_line_errors():
    for setting, allowed in (
        ("diarc.filter_order=3", "1 or 2"),
        ("diarc.forgetting=1.5", "(0, 1]"),
        ("diarc.rate_max=[1.0, 2.0]", "three finite numbers > 0"),
        ("diarc.dc_max_n=[-1.0, 1.0]", "two finite numbers >= 0"),
    ):
        with pytest.raises(ConfigError) as info:
            apply_settings(SCENARIOS["paper"], [setting])
        assert "\n" not in str(info.value) and allowed in str(info.value), str(info.value)


def test_metrics_carry_the_final_estimates_and_none_for_controllers_without_them():
    scenario = SCENARIOS["paper"].replace(duration_s=0.5)
    diarc = run_scenario(scenario, "diarc")
    theta = theta_of(diarc.result)
    assert diarc.metrics.theta_hat_final == [float(v) for v in theta[-1]]
    assert len(diarc.metrics.theta_at_bound_fraction) == 6
    pid = run_scenario(scenario, "pid").metrics
    assert pid.theta_hat_final is None and pid.theta_at_bound_fraction is None


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_compare_arc_and_diarc_runs_on_every_registered_scenario(name, capsys):
    import json

    from fosc_mj import cli

    assert cli.main(["compare", name, "--controllers", "arc,diarc", "--duration-s", "2", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["controller"] for r in rows] == ["arc", "diarc"]
    bounds = SCENARIOS[name].theta_bounds
    for row in rows:
        assert not row["diverged"] and row["sim_time_s"] == pytest.approx(2.0, abs=0.01)
        assert all(math.isfinite(row[k]) for k in ("e_rms_m", "e_max_m", "u_rms_v"))
        theta = np.array(row["theta_hat_final"])  # projected: inside the scenario's bounds
        assert np.all(theta >= np.array(bounds.lower)) and np.all(theta <= np.array(bounds.upper))
        again = run_scenario(SCENARIOS[name].replace(duration_s=2.0), row["controller"]).metrics
        assert row["e_rms_m"] == again.e_rms_m and row["theta_hat_final"] == again.theta_hat_final
