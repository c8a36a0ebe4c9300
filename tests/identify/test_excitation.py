"""`fosc-mj excite`: within the voltage limit and the rail travel, each part where its features say,
written for a rig, and played on a scenario's engine plant as a rig would log it."""

from __future__ import annotations

import numpy as np
import pytest

from fosc_mj import cli
from fosc_mj.errors import ConfigError
from fosc_mj.identify import excitation, playback, rig_log
from fosc_mj.plant.builder import engine_params
from fosc_mj.plant.params import PlantParams
from fosc_mj.scenario import SCENARIOS


@pytest.mark.parametrize("signal", excitation.SIGNALS)
def test_the_excitation_stays_within_the_voltage_limit_and_the_travel_and_holds_where_it_says(signal):
    plant = PlantParams()
    design = excitation.design(plant, duration_s=20.0, signal=signal, travel_m=0.1)
    assert np.abs(design.u_v).max() <= excitation.AMPLITUDE_SHARE * plant.voltage_limit_v + 1e-12
    # played here on the nominal plant, exact sensing: the carts stay within the travel
    log, _ = playback.play(SCENARIOS["paper"], design)
    assert np.abs(log.y_m).max() == pytest.approx(design.peak_excursion_m, rel=1e-3) and design.peak_excursion_m <= 0.1
    features = [f for f in design.features if f.name != "level"]
    assert [f.name for f in features] == ["hold", "steps", signal, "hold"]
    assert [f.start_s for f in features[1:]] == [f.end_s for f in features[:-1]]  # contiguous, nothing unsaid
    for hold in (features[0], features[-1]):
        span = (design.t_s >= hold.start_s) & (design.t_s < hold.end_s)
        assert not design.u_v[span].any()
    steps = design.u_v[(design.t_s >= features[1].start_s) & (design.t_s < features[1].end_s)]
    levels = sorted(set(np.round(steps / np.abs(steps).max(), 12)))
    assert levels == [-1.0, -excitation.STEP_LEVELS[0] / excitation.STEP_LEVELS[1], 0.0, 0.5, 1.0]


def test_excite_out_writes_the_voltage_with_each_parts_reason(tmp_path, capsys):
    path = tmp_path / "x.csv"
    assert cli.main(["excite", "--out", str(path), "--duration-s", "12"]) == 0
    printed = capsys.readouterr().out
    text = path.read_text()
    assert "b2 + a2 from the Coulomb levels" in text and "fix k and the masses' ratio" in text
    assert "excitation written to" in printed and "fix k" in printed
    rows = [line.split(",") for line in text.splitlines() if not line.startswith("#")]
    assert rows[0] == ["t_s", "u_v"]
    table = np.array(rows[1:], dtype=float)
    design = excitation.design(SCENARIOS["paper"].plant, duration_s=12.0)
    np.testing.assert_allclose(table[:, 1], design.u_v, atol=1e-6)
    assert cli.main(["excite", "--out", str(tmp_path / "x.mat"), "--duration-s", "12", "--quiet"]) == 0
    from scipy.io import loadmat

    np.testing.assert_array_equal(loadmat(str(tmp_path / "x.mat"))["u_v"].ravel(), design.u_v)


def test_excite_play_logs_the_engine_plant_through_the_scenarios_sensing(tmp_path):
    """On `testbed` with its engine's spring 20 % stiffer: the counts are the engine's positions on
    the encoder grid (the effects and sensing `run` builds), the voltage the excitation's."""
    path = tmp_path / "rig.csv"
    args = ["excite", "--play", "testbed", "--set", "mismatch.spring_stiffness_n_per_m=1.2", "--duration-s", "12"]
    assert cli.main([*args, "--log", str(path), "--quiet"]) == 0
    log = rig_log.read(path)
    scenario = SCENARIOS["testbed"].replace(mismatch={"spring_stiffness_n_per_m": 1.2}, seed=0)
    design = excitation.design(scenario.plant, duration_s=12.0)
    _, result = playback.play(scenario, design)
    np.testing.assert_array_equal(log.counts(), np.round(result.x[:, [0, 2]] * scenario.sensing.counts_per_m_cart1))
    np.testing.assert_array_equal(log.u_v, design.u_v)
    assert engine_params(scenario.plant, scenario.mismatch, scenario.effects).spring_stiffness_n_per_m == pytest.approx(
        156.0
    )
    assert "excitation: 0-1 s hold" in path.read_text()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        ([], "nothing to do"),
        (["--log", "x.csv"], "act on the played scenario"),
        (["--out", "x.csv", "--duration-s", "3"], "--duration-s = 3.0 is invalid"),
        (["--out", "x.csv", "--travel-m", "5"], "--travel-m = 5.0 is invalid"),
        (["--out", "x.txt"], "x.txt"),
        (["--play", "nowhere", "--log", "x.csv"], "nowhere"),
        (["--out", "x.csv", "--seed", "-1"], "--seed = -1 is invalid; allowed: an integer >= 0"),
        (["--play", "testbed", "--seed", "-1", "--log", "x.csv"], "--seed = -1 is invalid; allowed: an integer >= 0"),
        (["--play", "testbed", "--set", "plant.voltage_limit_v=1e308", "--log", "x.csv"], "voltage_limit_v = 1e+308"),
        (["--play", "testbed", "--set", "plant.mass_cart1_kg=1039", "--log", "x.csv"], "mass_cart1_kg = 1039"),
    ],
)
def test_bad_excite_arguments_are_one_line(tmp_path, monkeypatch, capsys, args, message):
    monkeypatch.chdir(tmp_path)
    assert cli.main(["excite", *args]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
    assert list(tmp_path.iterdir()) == []
    with pytest.raises(ConfigError):
        excitation.design(PlantParams(), signal="square")
    with pytest.raises(ConfigError, match="voltage_limit_v = 1e.308 is invalid"):
        excitation.design(PlantParams(voltage_limit_v=1e308))
