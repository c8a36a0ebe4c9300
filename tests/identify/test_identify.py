"""`fosc-mj identify`: what a log can fix, validated on held-out engine plants, and the twin it writes."""

from __future__ import annotations

import tomllib

import numpy as np
import pytest

from fosc_mj import cli
from fosc_mj.errors import ConfigError
from fosc_mj.identify import excitation, playback, report, rig_log
from fosc_mj.identify import fit as fitting
from fosc_mj.identify.unknowns import quantities_of, unknowns
from fosc_mj.identify.validation import PERTURBED, TOLERANCE, held_out, known_masses
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import SCENARIOS, load_toml

DRAWS, LOG_S = 5, 20.0  # the validation at a reduced size (docs/identify.md measures 20 draws of 60 s)


def test_a_log_cannot_tell_a_plant_from_its_scaled_copy_nor_b2_from_a2():
    """Why one mass or force must be known, and why only b2 + a2 is identified: the engine's
    motion is the same (to rounding) for a plant with every mass and force doubled, and for b2 and
    a2 traded against each other."""
    paper = SCENARIOS["paper"]
    design = excitation.design(paper.plant, duration_s=10.0)
    p = paper.plant
    doubled = p.with_overrides(
        **{n: 2 * getattr(p, n) for n in PERTURBED if n != "motor_force_per_volt_n_per_v"},
        motor_force_per_volt_n_per_v=2 * p.motor_force_per_volt_n_per_v,
    )
    traded = p.with_overrides(
        damping_cart2_n_s_per_m=p.damping_cart2_n_s_per_m + 2.0,
        motor_back_emf_damping_n_s_per_m=p.motor_back_emf_damping_n_s_per_m - 2.0,
    )
    logs = [playback.play(paper.replace(plant=plant), design)[0] for plant in (p, doubled, traded)]
    assert np.abs(logs[0].y_m).max() > 0.05
    for other in logs[1:]:
        np.testing.assert_allclose(other.y_m, logs[0].y_m, rtol=0, atol=1e-9)
    with pytest.raises(ConfigError, match="only up to one scale factor"):
        unknowns({"damping_cart2_n_s_per_m": 3.0}, p)  # splits the sum, anchors nothing
    assert unknowns({"motor_force_per_volt_n_per_v": 1.7}, p).free[:2] == ("mass_cart1_kg", "mass_cart2_kg")


@pytest.mark.slow
def test_identify_recovers_held_out_engine_plants_with_intervals_that_cover_them(tmp_path):
    """Engine plants drawn within +-30 %, logged with `excite --play`: k and a1 within 3 %, b1,
    b2 + a2 and both Coulomb levels within 10 %, and the 95 % intervals cover at least 90 %."""
    covered, total = 0, 0
    for draw in range(DRAWS):
        scenario, truth = held_out(draw)
        log, _ = playback.play(scenario, excitation.design(scenario.plant, duration_s=LOG_S, seed=draw))
        path = rig_log.write(tmp_path / f"rig{draw}.csv", log)
        out = tmp_path / f"twin{draw}.toml"
        assert cli.main(["identify", str(path), "--known", known_masses(truth), "--out", str(out), "--quiet"]) == 0
        twin = load_toml(str(out))
        estimated, true = quantities_of(twin.plant), quantities_of(truth)
        assert "hard_stiction" in twin.effects  # the engine's stiction fits better than the soft one
        for name, share in TOLERANCE.items():
            assert estimated[name] == pytest.approx(true[name], rel=share), (draw, name)
        text = out.read_text()
        for name in TOLERANCE:
            low, high = report.interval(text, name)
            covered += low <= true[name] <= high
            total += 1
    assert covered >= 0.9 * total, f"{covered} of {total} intervals cover the truth"


def test_a_closed_loop_log_identifies_within_twice_the_tolerances_or_is_refused_with_the_reason(tmp_path):
    """ARC tracking the testbed's point-to-point moves on a held-out plant: its voltage follows
    its positions, so the log may not excite every parameter apart."""
    scenario, truth = held_out(DRAWS)
    run = run_scenario(scenario.replace(duration_s=20.0))
    log = playback.log_of(run.result, scenario, source="closed loop")
    path = rig_log.write(tmp_path / "closed.csv", log)
    out = tmp_path / "twin.toml"
    code = cli.main(["identify", str(path), "--known", known_masses(truth), "--out", str(out), "--quiet"])
    if code != 0:
        assert not out.exists()
        return
    estimated, true = quantities_of(load_toml(str(out)).plant), quantities_of(truth)
    for name, share in TOLERANCE.items():
        assert estimated[name] == pytest.approx(true[name], rel=2 * share), name


def test_a_log_that_does_not_excite_a_parameter_is_refused_in_one_line(tmp_path, capsys):
    """A log of the carts at rest under a small voltage (below breakaway) moves nothing: k and
    the rest are not identified, so no twin is written."""
    t = np.arange(3000) * 1e-3
    log = rig_log.from_arrays(t, 0.2 * np.sin(2 * t), np.zeros((3000, 2)), (43956.0, 43956.0), source="still")
    path = rig_log.write(tmp_path / "still.csv", log)
    out = tmp_path / "twin.toml"
    assert (
        cli.main(["identify", str(path), "--known", "mass_cart1_kg=1.039", "--out", str(out), "--stiction", "soft"])
        == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "do not identify" in err and "closed-loop" in err
    assert not out.exists()


def test_a_saturated_log_is_refused_in_one_line(tmp_path, capsys):
    """A command at the 6 V limit most of the time: the motor got the amplifier's limit, not the log's."""
    t = np.arange(3000) * 1e-3
    u = 8.0 * np.sign(np.sin(2 * np.pi * t))
    log = rig_log.from_arrays(t, u, 0.01 * np.column_stack([np.sin(t), np.sin(t)]), (43956.0, 43956.0), source="s")
    path = rig_log.write(tmp_path / "saturated.csv", log)
    assert cli.main(["identify", str(path), "--known", "mass_cart1_kg=1.039", "--out", str(tmp_path / "t.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "commands 6 V or more in 100 % of its samples" in err
    assert not (tmp_path / "t.toml").exists()


def test_the_twin_runs_and_holds_its_estimates_with_their_provenance(tmp_path):
    scenario, truth = held_out(0)
    log, _ = playback.play(scenario, excitation.design(scenario.plant, duration_s=12.0))
    path = rig_log.write(tmp_path / "rig.parquet", log)
    out = tmp_path / "twin.toml"
    args = ["identify", str(path), "--known", known_masses(truth), "--out", str(out), "--stiction", "hard", "--quiet"]
    assert cli.main(args) == 0
    text = out.read_text()
    assert f"sha256 {log.digest()[:16]}" in text and "multiple shooting" in text and "# known: mass_cart1_kg" in text
    doc = tomllib.loads(text)
    assert doc["base"] == "testbed" and doc["mismatch"] == {} and "hard_stiction" in doc["effects"]
    assert (tmp_path / "twin_fit.png").stat().st_size > 10_000
    assert "| k (N/m) |" in (tmp_path / "twin_fit.md").read_text()
    twin = load_toml(str(out))
    assert twin.plant.mass_cart1_kg == truth.mass_cart1_kg
    assert twin.plant.motor_back_emf_damping_n_s_per_m == SCENARIOS["testbed"].plant.motor_back_emf_damping_n_s_per_m
    assert run_scenario(twin.replace(duration_s=3.0)).metrics.outcome == "tracking"


def test_the_fit_leaves_the_quantisation_and_no_more_on_a_noiseless_log():
    """On its own engine plant (exact model, hard stiction, no noise) the residual is the rounding
    to whole counts: uniform over one count, RMS 1/sqrt(12) = 0.29, or less where a cart stands."""
    scenario = SCENARIOS["testbed"].replace(mismatch={"spring_stiffness_n_per_m": 1.2})
    log, _ = playback.play(scenario, excitation.design(scenario.plant, duration_s=12.0))
    result = fitting.fit(
        [log], SCENARIOS["testbed"], unknowns({"mass_cart1_kg": 1.039, "mass_cart2_kg": 2.0911}, scenario.plant)
    )
    assert 0.15 < result.rms_counts < 1 / 12**0.5 + 0.02
    assert result.values["spring_stiffness_n_per_m"] == pytest.approx(156.0, rel=1e-3)
    assert result.converged
