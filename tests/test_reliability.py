"""Reliability: a catalog of bad inputs (each a one-line error, exit 2), random scenario documents
(each runs or fails cleanly), controller faults that keep what was computed, determinism."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fosc_mj import cli
from fosc_mj.controllers.arc import ArcController
from fosc_mj.errors import FoscError
from fosc_mj.study.runner import run_scenario
from fosc_mj.study.scenario import SCENARIOS, from_dict
from fosc_mj.viz import readback

ENV = dict(os.environ, RERUN_ANALYTICS="0")

BAD_TOML = {
    "malformed.toml": "duration_s = \n",
    "unknown_field.toml": "durration_s = 3.0\n",
    "unknown_section.toml": "[plantt]\nmass_cart1_kg = 1.0\n",
    "wrong_type.toml": '[plant]\nmass_cart1_kg = "heavy"\n',
    "negative_gain.toml": "[arc]\nk2 = -1.0\n",
    "bounds_inverted.toml": (
        "[theta_bounds]\nlower = [1.0, 0.0, -2.0, 0.0, 0.0, -2.0]\nupper = [0.5, 2.0, 2.0, 6.0, 2.0, 2.0]\n"
    ),
    "theta0_outside.toml": "[theta_bounds]\ninitial = [9.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n",
    "gamma_zero.toml": "[arc]\ngamma = [0.0, 1.0, 1.0, 1.0, 1.0, 1.0]\n",
    "bad_base.toml": 'base = "papr"\n',
    "bad_reference.toml": '[reference]\ntype = "ramp"\n',
    "step_not_smooth.toml": '[reference]\ntype = "filtered_step"\norder = 2\n',
    "period_not_multiple.toml": "control_period_s = 0.0015\n",
    "nonfinite.toml": "[plant]\nspring_stiffness_n_per_m = inf\n",
    "bad_mismatch.toml": "[mismatch]\nmass_cart9_kg = 1.1\n",
    "section_not_table.toml": "plant = 3\n",
}

BAD_ARGS = [
    (["run", "--controller", "mpc"], "invalid choice: 'mpc'"),
    (["run", "nosuch"], "unknown scenario 'nosuch'"),
    (["run", "--duration-s", "-1"], "duration_s = -1.0 is invalid"),
    (["run", "--duration-s", "nan"], "duration_s = nan is invalid"),
    (["run", "--seed", "-3"], "seed = -3 is invalid"),
    (["run", "--set", "arc.k1=-3"], "gains.k1 = -3 is invalid"),
    (["run", "--set", "plant.voltage_limit_v=0"], "voltage_limit_v = 0 is invalid"),
    (["run", "--set", "engine.timestep_s=0.5"], "timestep_s = 0.5 is invalid"),
    (["run", "--set", "engine.noslip_iterations=1.5"], "noslip_iterations = 1.5 is invalid"),
    (["run", "--set", "arc.robust=fuzzy"], "gains.robust = 'fuzzy' is invalid"),
    (["run", "--from-recording", "/nonexistent.rrd"], "recording '/nonexistent.rrd' does not exist"),
    (["compare", "--controllers", ""], "--controllers '' is empty"),
    (["plot", "/nonexistent.rrd"], "recording '/nonexistent.rrd' does not exist"),
]


def fosc(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "fosc_mj", *args], capture_output=True, text=True, env=ENV, timeout=300, cwd=cwd
    )


def assert_one_line_error(result: subprocess.CompletedProcess, code: int = 2) -> str:
    assert result.returncode == code, (result.returncode, result.stderr)
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("fosc-mj: error: "), result.stderr
    assert "Traceback" not in result.stderr
    return lines[0]


@pytest.mark.parametrize("name", list(BAD_TOML))
def test_bad_scenario_files_give_one_line_errors(tmp_path, name):
    path = tmp_path / name
    path.write_text(BAD_TOML[name])
    line = assert_one_line_error(fosc("run", str(path), "--duration-s", "0.01"))
    assert "allowed" in line or "valid" in line or "TOML" in line


@pytest.mark.parametrize(("args", "message"), BAD_ARGS)
def test_bad_command_lines_give_one_line_errors(args, message):
    assert message in assert_one_line_error(fosc(*args))


def test_the_catalog_holds_at_least_25_distinct_bad_inputs():
    assert len(BAD_TOML) + len(BAD_ARGS) >= 25


@pytest.mark.parametrize("damage", ["truncated", "not_rrd", "empty"])
def test_a_damaged_recording_gets_one_line_naming_the_file_and_the_damage(tmp_path, damage):
    good = run_scenario(SCENARIOS["paper"].replace(duration_s=0.2)).save_recording(tmp_path / "good.rrd")
    data = good.read_bytes()
    path = tmp_path / f"{damage}.rrd"
    path.write_bytes({"truncated": data[: len(data) // 2], "not_rrd": b"PK\x03\x04" + data[4:], "empty": b""}[damage])
    for command in (("run", "--from-recording", str(path)), ("plot", str(path))):
        line = assert_one_line_error(fosc(*command))
        assert f"recording '{path}' is not a valid .rrd (" in line, line
        assert "warning" not in line


def test_a_recording_from_another_program_is_refused(tmp_path):
    import rerun as rr

    path = tmp_path / "foreign.rrd"
    rec = rr.RecordingStream("someone_else")
    rec.save(path)
    rec.log("/x", rr.Scalars(1.0))
    rec.flush()
    rec.disconnect()
    assert "holds no fosc-mj scenario" in assert_one_line_error(fosc("run", "--from-recording", str(path)))


documents = st.fixed_dictionaries(
    {},
    optional={
        "duration_s": st.one_of(st.floats(-1, 0.05), st.text(max_size=3), st.integers(-2, 1)),
        "controller": st.sampled_from(["arc", "drc", "pid", "lqr", "arc_paper", "mpc", ""]),
        "seed": st.one_of(st.integers(-5, 5), st.floats(allow_nan=True)),
        "plant": st.dictionaries(
            st.sampled_from(["mass_cart1_kg", "coulomb_cart1_n", "voltage_limit_v", "masss"]),
            st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=2), st.booleans()),
            max_size=2,
        ),
        "arc": st.dictionaries(
            st.sampled_from(["k1", "gamma", "robust", "w3"]),
            st.one_of(st.floats(-10, 100), st.lists(st.floats(-1, 10), max_size=7), st.text(max_size=4)),
            max_size=2,
        ),
        "reference": st.fixed_dictionaries(
            {"type": st.sampled_from(["point_to_point", "sinusoid", "filtered_step", "bogus"])},
            optional={"amplitude_m": st.floats(-0.1, 0.1), "order": st.integers(0, 9)},
        ),
    },
)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(documents)
def test_random_scenario_documents_either_run_or_fail_with_a_fosc_error(document):
    try:
        scenario = from_dict({**document, "duration_s": 0.02} if "duration_s" not in document else document)
        run = run_scenario(scenario)
    except FoscError as exc:
        assert "\n" not in str(exc) and str(exc)
        return
    assert run.result.samples > 0


class Faulty(ArcController):
    def sample(self, t, x, ref, period):
        if t > 0.5:
            raise RuntimeError("sensor dropout")
        return super().sample(t, x, ref, period)


def test_a_controller_fault_keeps_a_valid_recording_and_exits_4(monkeypatch, tmp_path, capsys):
    import fosc_mj.study.runner as runner

    monkeypatch.setattr(runner, "build_controller", lambda scenario, name: Faulty())
    rrd, metrics_path = tmp_path / "fault.rrd", tmp_path / "fault.json"
    code = cli.main(["run", "--duration-s", "2", "--save", str(rrd), "--metrics", str(metrics_path)])
    assert code == 4
    err = capsys.readouterr().err
    assert "arc raised RuntimeError at t = 0.50" in err and "sensor dropout" in err
    t, _ = readback.read(rrd, ["/tracking/position"]).series["/tracking/position"]
    assert t.size == 500 and t[-1] == pytest.approx(0.499)  # every period completed before the fault
    assert json.loads(metrics_path.read_text())["steps"] == 500
    monkeypatch.undo()
    assert run_scenario(SCENARIOS["paper"].replace(duration_s=0.2)).result.samples == 200  # the next run works


def test_same_scenario_and_seed_give_bit_identical_buffers_metrics_and_recordings(tmp_path):
    scenario = SCENARIOS["p2p_fast"].replace(duration_s=1.0)
    a, b = run_scenario(scenario), run_scenario(scenario)
    for name in ("t_s", "x", "ref", "u_v", "u_command_v", "signals"):
        np.testing.assert_array_equal(getattr(a.result, name), getattr(b.result, name))
    assert {k: v for k, v in a.metrics.items() if k != "wall_time_s"} == {
        k: v for k, v in b.metrics.items() if k != "wall_time_s"
    }
    paths = [Path(run.save_recording(tmp_path / f"{i}.rrd")) for i, run in enumerate((a, b))]
    backs = [readback.read(p, ["/control/voltage", "/adaptation/theta_hat"]).series for p in paths]
    for entity in backs[0]:
        np.testing.assert_array_equal(backs[0][entity][1], backs[1][entity][1])


def test_two_simulations_in_one_process_never_share_controller_state():
    s = SCENARIOS["paper"].replace(duration_s=0.5)
    first = run_scenario(s)
    run_scenario(s.replace(plant=s.plant.with_overrides(coulomb_cart1_n=2.0)))  # a different run between
    again = run_scenario(s)
    np.testing.assert_array_equal(first.result.signals, again.result.signals)


def test_soak_a_600_s_run_grows_memory_only_by_its_buffers(tmp_path):
    """A 600 s run (600 000 steps) against a 60 s one: peak memory grows by about the buffers the
    run keeps (216 bytes per sample), not by what it streams to its recording in chunks."""
    probe = (
        "import resource, sys; from fosc_mj import cli; "
        "code = cli.main(['run', '--quiet', '--duration-s', sys.argv[1], '--save', sys.argv[2]]); "
        "print(code, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)"
    )
    peaks = {}
    for duration in (60, 600):
        path = tmp_path / f"soak{duration}.rrd"
        out = subprocess.run(
            [sys.executable, "-c", probe, str(duration), str(path)],
            capture_output=True,
            text=True,
            env=ENV,
            timeout=600,
        )
        code, peak_kb = out.stdout.split()
        assert code == "0", out.stderr
        peaks[duration] = int(peak_kb) * 1024
        t, _ = readback.read(path, ["/tracking/error"]).series["/tracking/error"]
        assert t.size == duration * 1000
    buffers = (600 - 60) * 1000 * 8 * (1 + 4 + 5 + 2 + 15)
    assert peaks[600] - peaks[60] < 1.5 * buffers, (peaks, buffers)


def test_the_api_can_raise_simulation_diverged_naming_time_and_state():
    from fosc_mj.controllers.linear import PidGains
    from fosc_mj.errors import SimulationDiverged

    unstable = SCENARIOS["paper"].replace(
        controller="pid",
        pid=PidGains(kp_v_per_m=1e7, ki_v_per_m_s=1.0, kd_v_s_per_m=1e4),
        plant=SCENARIOS["paper"].plant.with_overrides(voltage_limit_v=1e9),
        duration_s=5.0,
    )
    with pytest.raises(SimulationDiverged, match=r"pid diverged: state left its sane range at t = \d") as info:
        run_scenario(unstable, raise_on_divergence=True)
    error = info.value
    assert error.exit_code == 3 and 0 < error.time_s < 5.0 and len(error.state) == 4
    assert error.run.metrics["diverged"] is True and error.run.result.samples == error.run.metrics["steps"]


def _listening_inodes() -> set[str]:
    inodes = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if Path(table).exists():
            for line in Path(table).read_text().splitlines()[1:]:
                fields = line.split()
                if fields[3] == "0A":  # LISTEN
                    inodes.add(fields[9])
    return inodes


@pytest.mark.skipif(not Path("/proc/net/tcp").exists(), reason="reads sockets from /proc")
def test_a_run_listens_on_no_network_port(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-m", "fosc_mj", "run", "--duration-s", "60", "--save", str(tmp_path / "x.rrd"), "--quiet"],
        env=ENV,
    )
    try:
        import time

        time.sleep(5.0)  # inside the simulation loop, recording open
        own = {
            os.readlink(f"/proc/{proc.pid}/fd/{fd}")[8:-1]
            for fd in os.listdir(f"/proc/{proc.pid}/fd")
            if os.readlink(f"/proc/{proc.pid}/fd/{fd}").startswith("socket:[")
        }
        assert not own & _listening_inodes()
    finally:
        proc.kill()
        proc.wait()
