"""What MuJoCo calls a bad state ends a run as diverged, on both loops: it never resets the state
to rest and carries on, so nothing after that moment can read as tracking."""

from __future__ import annotations

import json

import mujoco
import pytest

from fosc_mj import cli
from fosc_mj.plant.engine import Plant
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import SCENARIOS, build_controller
from fosc_mj.sim.simulation import Simulation
from fosc_mj.viz import readback

SHORT = SCENARIOS["paper"].replace(duration_s=1.0)


@pytest.mark.parametrize("start_m", [2e10, 9e9], ids=["beyond-mujocos-limit", "below-it"])
def test_a_start_outside_the_sane_range_diverges_before_the_first_sample_on_both_loops(start_m, monkeypatch):
    scenario = SHORT.replace(initial_state=(start_m, 0.0, 0.0, 0.0))
    results = {}
    for native in ("0", "1"):
        monkeypatch.setenv("FOSC_MJ_NATIVE", native)
        results[native] = result = run_scenario(scenario, "arc").result
        assert result.diverged and result.samples == 0
        assert result.stop_reason.startswith("state left its sane range at t = 0.0000 s")
    assert results["0"].stop_reason == results["1"].stop_reason


def test_the_cli_exits_3_and_the_recording_says_where_the_run_stopped(tmp_path, capsys):
    # beyond 1e10 m MuJoCo used to reset the carts to rest, and the run reported "tracking"
    rrd, metrics = tmp_path / "r.rrd", tmp_path / "m.json"
    args = ["run", "--set", "initial_state=[2e10,0,0,0]", "--duration-s", "0.1", "--save", str(rrd)]
    assert cli.main([*args, "--metrics", str(metrics)]) == 3
    assert "stopped: state left its sane range at t = 0.0000 s" in capsys.readouterr().out
    assert json.loads(metrics.read_text())["outcome"] == "diverged"
    properties = readback.read(rrd).properties
    assert properties["scenario:stop_reason"].startswith("state left its sane range at t = 0.0000 s")
    assert cli.main(["run", "--from-recording", str(rrd), "--quiet"]) == 3  # and its re-run diverges too


def test_the_engine_keeps_a_bad_state_instead_of_resetting_it():
    plant = Plant(SHORT.engine_plant, SHORT.engine)
    assert plant.model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_AUTORESET

    def blow_up(t, x):  # a force no rail survives, from 0.5 s on (continuous in x: every RK4 stage)
        return (1e300 if t >= 0.5 else 0.0), 0.0

    ctrl = build_controller(SHORT, "arc")
    result = Simulation(plant, ctrl, SHORT.reference, duration_s=1.0, plant_forces=blow_up).run()
    assert result.diverged and result.stop_reason.startswith("state left its sane range at t = 0.50")
    assert 500 <= result.samples <= 502 and result.t_s[-1] < 0.503


@pytest.mark.parametrize(
    ("warning", "words"),
    [("mjWARN_BADQPOS", "positions"), ("mjWARN_BADQVEL", "velocities"), ("mjWARN_BADCTRL", "controls")],
)
@pytest.mark.parametrize("native", [False, True], ids=["python", "native"])
def test_a_warning_of_the_engine_ends_the_run_on_both_loops(warning, words, native):
    plant = Plant(SHORT.engine_plant, SHORT.engine)
    injected_at = []

    def raise_warning(result, rows):  # between two chunks, as if MuJoCo had met a bad value
        if rows >= 300 and not injected_at:
            plant.data.warning[getattr(mujoco.mjtWarning, warning)].number = 1
            injected_at.append(rows)

    ctrl = build_controller(SHORT, "arc")
    sim = Simulation(plant, ctrl, SHORT.reference, duration_s=1.0, progress=raise_warning, native=native)
    result = sim.run()
    assert sim.path == ("native" if native else "python")
    assert result.diverged and result.stop_reason.startswith(f"MuJoCo reported bad {words} at t = ")
    assert injected_at[0] <= result.samples <= injected_at[0] + 1  # at the next period's check
