"""`excite` and `identify` at their edges: an hour's excitation in bounded memory and stopped by a
signal at once, a play that diverges, the engine's warnings in one line, logs that lack what a fit
needs, a --known value the fit contradicts, outputs checked before the fit, a log's own unit."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
import warnings

import mujoco
import numpy as np
import pytest

from fosc_mj import cli
from fosc_mj.errors import ConfigError
from fosc_mj.identify import excitation, playback, report, rig_log, unknowns
from fosc_mj.plant.params import PlantParams
from fosc_mj.scenario import SCENARIOS, to_dict
from tests.support import ENV

EXAMPLE_KNOWN = "mass_cart1_kg=1.039,mass_cart2_kg=2.0911"


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("fosc-mj: error: ") and "; allowed: " in err[0], err
    return err[0]


# --- excite ------------------------------------------------------------------------------------------


def _exhaustive(plant: PlantParams, design: excitation.Excitation) -> tuple[float, float]:
    """Every level in one batch over the whole run: the search the lazy one must agree with."""
    from mujoco import rollout

    from fosc_mj.plant.model import EngineOptions, load

    model = load(plant, EngineOptions(timestep_s=1e-3))
    data = mujoco.MjData(model)
    kind = mujoco.mjtState.mjSTATE_FULLPHYSICS
    start = np.zeros(mujoco.mj_stateSize(model, kind))
    mujoco.mj_getState(model, data, start, kind)
    shape = design.u_v / np.abs(design.u_v).max()
    amplitude = excitation.AMPLITUDE_SHARE * plant.voltage_limit_v
    controls = np.stack([amplitude * level * shape for level in excitation.LEVELS])[:, :, None]
    states, _ = rollout.rollout(model, data, start[None], controls)
    peaks = np.abs(states[:, :, 1:3]).max(axis=(1, 2))
    best = next(i for i, peak in enumerate(peaks) if peak <= design.travel_m)
    return excitation.LEVELS[best], float(peaks[best])


@pytest.mark.parametrize(("duration_s", "travel_m"), [(12.0, 0.3), (20.0, 0.05)])
def test_the_level_search_runs_in_bounded_chunks_and_finds_the_exhaustive_searchs_level(
    monkeypatch, duration_s, travel_m
):
    from mujoco import rollout

    calls = []
    original = rollout.rollout

    def recording(model, data, state, control, **kw):
        calls.append(control.shape)
        return original(model, data, state, control, **kw)

    monkeypatch.setattr(rollout, "rollout", recording)
    plant = PlantParams()
    design = excitation.design(plant, duration_s=duration_s, travel_m=travel_m)
    monkeypatch.undo()
    assert max(steps for _, steps, _ in calls) <= excitation.CHUNK_STEPS  # a chunk's states, never the whole run
    level, peak = _exhaustive(plant, design)
    assert np.abs(design.u_v).max() == pytest.approx(excitation.AMPLITUDE_SHARE * plant.voltage_limit_v * level)
    assert design.peak_excursion_m == pytest.approx(peak, rel=1e-9)


@pytest.mark.slow
def test_an_hours_excitation_stops_within_a_second_of_sigterm_and_writes_nothing(tmp_path):
    path = tmp_path / "hour.csv"
    cmd = [sys.executable, "-m", "fosc_mj", "excite", "--out", str(path), "--duration-s", "3600"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    time.sleep(8.0)  # past the layout, inside the level search's rollouts
    assert proc.poll() is None, proc.communicate()
    sent = time.monotonic()
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert time.monotonic() - sent < 1.0, "SIGTERM acted on after a second"
    assert proc.returncode == 143 and "Traceback" not in err, err
    assert not path.exists() and not list(tmp_path.iterdir())


def test_a_play_that_diverges_exits_3_and_says_its_log_is_partial(tmp_path, capsys):
    """The engine's motor 10x the nominal: the carts leave the sane range at 1.8 s of 12."""
    path = tmp_path / "rig.csv"
    args = ["excite", "--play", "testbed", "--set", "mismatch.motor_force_per_volt_n_per_v=10", "--duration-s", "12"]
    assert cli.main([*args, "--log", str(path)]) == 3
    out = capsys.readouterr().out
    assert "stopped: state left its sane range at t = 1.79" in out
    assert f"partial log (its first 1.791 s of 12 s; not a whole experiment) written to {path}" in out
    assert "identify it" not in out
    log = rig_log.read(path)
    assert log.samples == 1791 and any(note.startswith("partial: 1.791 s of") for note in log.notes)


def test_the_engines_warnings_are_one_line_and_the_handler_is_restored(capfd):
    model = mujoco.MjModel.from_xml_string(
        '<mujoco><worldbody><body><joint name="j" type="slide"/><geom size=".1"/></body></worldbody>'
        '<actuator><motor joint="j"/></actuator></mujoco>'
    )
    previous = mujoco.get_mju_user_warning()
    with pytest.warns(UserWarning, match=r"^MuJoCo warned 3 times while testing \(3x 'Nan, Inf or huge value in CTRL"):
        with playback.engine_warnings("while testing") as seen:
            for _ in range(3):
                data = mujoco.MjData(model)
                data.ctrl[:] = np.nan
                mujoco.mj_step(model, data)
    assert sum(seen.values()) == 3 and "WARNING" not in capfd.readouterr().out + capfd.readouterr().err
    assert mujoco.get_mju_user_warning() is previous


def test_a_play_the_engine_warns_on_says_so_in_one_line(tmp_path, capfd):
    args = ["excite", "--play", "testbed", "--set", "mismatch.motor_force_per_volt_n_per_v=1e200", "--duration-s", "12"]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert cli.main([*args, "--log", str(tmp_path / "rig.csv"), "--quiet"]) == 3
    captured = capfd.readouterr()
    assert "WARNING" not in captured.out + captured.err
    said = [str(w.message) for w in caught if "MuJoCo" in str(w.message)]
    assert len(said) == 1 and said[0].startswith("MuJoCo warned once while playing it on testbed"), said


# --- identify: what a log lacks ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def played() -> rig_log.RigLog:
    """12 s of `excite` on the testbed's engine plant, logged in counts."""
    log, _ = playback.play(SCENARIOS["testbed"], excitation.design(SCENARIOS["testbed"].plant, duration_s=12.0))
    return log


def _variant(log: rig_log.RigLog, *, u=None, readings=None, counts=True) -> rig_log.RigLog:
    readings = log.readings if readings is None else readings
    scale = log.counts_per_m if counts else None
    return rig_log.from_readings(log.t_s, log.u_v if u is None else u, readings, scale, source="rig")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ("constant", "the logs do not excite the plant: the voltage is constant (1 V throughout log"),
        ("voltage flipped", "a positive voltage drives cart 2 backwards"),
        ("counts flipped", "a positive voltage drives cart 2 backwards"),
        ("cart 1 flipped", "cart 1 moves against the spring that drives it"),
        ("cart 1 still", "the logs do not excite the spring mode (cart 1 spans 0 mm in log"),
    ],
)
def test_a_log_that_lacks_what_the_fit_needs_is_refused_before_it_naming_what(
    played, tmp_path, monkeypatch, capsys, change, message
):
    from fosc_mj.identify import fit

    monkeypatch.setattr(fit, "fit", lambda *a, **k: pytest.fail("fitted a log it should refuse"))
    flip = {"cart 1 flipped": [-1, 1], "counts flipped": [-1, -1], "cart 1 still": [0, 1]}.get(change, [1, 1])
    u = {"constant": np.ones_like(played.u_v), "voltage flipped": -played.u_v}.get(change, played.u_v)
    path = rig_log.write(tmp_path / "rig.csv", _variant(played, u=u, readings=played.readings * flip))
    assert cli.main(["identify", str(path), "--known", EXAMPLE_KNOWN, "--out", str(tmp_path / "t.toml")]) == 2
    assert message in one_line_error(capsys)
    assert not (tmp_path / "t.toml").exists()


# --- identify: outputs, --known, units ---------------------------------------------------------------------


@pytest.mark.parametrize("blocker", ["folder figure", "fifo figure", "folder report", "fifo report"])
def test_every_output_is_checked_before_the_fit(played, tmp_path, monkeypatch, capsys, blocker):
    from fosc_mj.identify import fit

    monkeypatch.setattr(fit, "fit", lambda *a, **k: pytest.fail("fitted before checking the outputs"))
    path = rig_log.write(tmp_path / "rig.csv", played)
    kind, output = blocker.split()
    target = tmp_path / ("twin_fit.png" if output == "figure" else "twin_fit.md")
    target.mkdir() if kind == "folder" else os.mkfifo(target)
    assert cli.main(["identify", str(path), "--known", EXAMPLE_KNOWN, "--out", str(tmp_path / "twin.toml")]) == 2
    line = one_line_error(capsys)
    assert str(target) in line and ("folder" in line if kind == "folder" else "FIFO" in line)
    assert not (tmp_path / "twin.toml").exists()
    assert target.is_dir() if kind == "folder" else target.is_fifo()


@pytest.fixture(scope="module")
def positions_log(played, tmp_path_factory) -> str:
    """The played log in metres, as a rig that exports positions writes it."""
    log = rig_log.from_readings(played.t_s, played.u_v, played.y_m, None, source="metres")
    return str(rig_log.write(tmp_path_factory.mktemp("positions") / "rig.csv", log))


def test_a_logs_residual_is_said_in_its_own_unit(positions_log, tmp_path, capsys):
    out = tmp_path / "twin.toml"
    args = ["identify", positions_log, "--known", EXAMPLE_KNOWN, "--out", str(out), "--stiction", "hard"]
    assert cli.main(args) == 0
    printed = capsys.readouterr().out
    assert " mm RMS" in printed and "counts RMS" not in printed
    for text in (out.read_text(), (tmp_path / "twin_fit.md").read_text()):
        assert "# residual: " in text or "- residual: " in text
        assert "mm RMS" in text and "counts RMS" not in text and "quantisation" not in text


def test_a_known_split_beyond_the_identified_sum_is_refused_and_no_twin_written(positions_log, tmp_path, capsys):
    out = tmp_path / "twin.toml"
    known = f"{EXAMPLE_KNOWN},motor_back_emf_damping_n_s_per_m=1e30"
    args = ["identify", positions_log, "--known", known, "--out", str(out), "--stiction", "hard"]
    assert cli.main(args) == 2
    line = one_line_error(capsys)
    assert "--known motor_back_emf_damping_n_s_per_m=1e+30 exceeds the identified b2 + a2" in line
    assert "negative damping" in line and not out.exists()


def test_a_split_within_the_interval_leaves_the_twin_the_fitted_sum():
    wanted = unknowns.unknowns({"mass_cart1_kg": 1.0, "motor_back_emf_damping_n_s_per_m": 11.0}, PlantParams())
    line = unknowns.split_contradiction(wanted, 10.0, 12.0)
    assert (
        line.startswith("--known motor_back_emf_damping_n_s_per_m=11 exceeds") and "damping_cart2_n_s_per_m = 0" in line
    )
    values = {**unknowns.quantities_of(PlantParams()), unknowns.SUM: 10.0}
    plant = unknowns.plant_of(values, wanted.split_with, PlantParams())
    assert plant.motor_back_emf_damping_n_s_per_m == 10.0 and plant.damping_cart2_n_s_per_m == 0.0
    with pytest.raises(ConfigError, match=r"^the fit drove k \(N/m\) to 0: the logs do not fix it"):
        unknowns.plant_of({**values, "spring_stiffness_n_per_m": 0.0}, wanted.split_with, PlantParams())


def test_a_twin_that_diverges_under_its_controller_is_said(capfd):
    from fosc_mj.cli.identify import _twin_runs

    doc = to_dict(SCENARIOS["testbed"])
    doc["plant"] = {**doc["plant"], "motor_back_emf_damping_n_s_per_m": 1e30}
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        with playback.engine_warnings("while running the twin"):
            lines = _twin_runs(doc)
    assert len(lines) == 1 and lines[0].startswith("the twin diverges under arc within 2 s")
    assert "WARNING" not in capfd.readouterr().err
    assert _twin_runs(to_dict(SCENARIOS["testbed"])) == []


def test_the_residual_of_counts_is_in_counts(played):
    class Fitted:
        rms_counts = 0.31

    assert report.residual(Fitted(), [played]) == "0.31 counts RMS"
    metres = rig_log.from_readings(played.t_s, played.u_v, played.y_m, None)
    assert report.residual(Fitted(), [metres]) == "0.00031 mm RMS"
