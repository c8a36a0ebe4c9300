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
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import SCENARIOS, from_dict
from fosc_mj.viz import readback
from tests.support import ENV, fosc, fosc_here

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
    (["run", "--controller", "mpc"], "unknown controller 'mpc'; valid: adrc, arc"),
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
    # values whose runs overflowed or divided by zero deep inside, now refused with their range
    (["run", "--set", "engine.timestep_s=5e-324"], "timestep_s = 5e-324 is invalid; allowed: a number in [1e-6"),
    (["run", "--set", "control_period_s=1e308"], "control_period_s = 1e+308 is invalid"),
    (["run", "--set", "control_period_s=18446744073709551617"], "control_period_s = 18446744073709551617 is"),
    (["run", "--set", "reference.move_s=1e300"], "reference.move_s = 1e+300 is invalid"),
    (["run", "sinusoid", "--set", "reference.ramp_s=1e308"], "reference.ramp_s = 1e+308 is invalid"),
    (["run", "multisine", "--set", "reference.frequencies_hz=[1e300,1,1]"], "reference.frequency_hz = 1e+300"),
    (["run", "sinusoid", "--set", "reference.offset_m=x"], "reference.offset_m = 'x' is invalid"),
    (["run", "--set", "final_window_s=1e-300"], "final_window_s = 1e-300 is invalid"),
    (["run", "--set", "lqr.q_integral=1e308"], "lqr.q_integral = 1e+308 is invalid"),
    # a bool is no number: true used to run as 1.0
    (["run", "--set", "lqr.r=true"], "lqr.r = True is invalid"),
    (["run", "--set", "pid.kp_v_per_m=true"], "pid.kp_v_per_m = True is invalid"),
    (["run", "--set", "final_window_s=true"], "final_window_s = True is invalid"),
    (["stress", "--effect", "mismatch.mass_cart1_kg=2:1", "--samples", "1"], "LOW 2 is not below HIGH 1"),
    (["run", "--connect", "rerun+http://[::1"], "is not a Rerun URL (Invalid IPv6 URL)"),
    (["run", "--connect", "rerun+http://127.0.0.1:99999/proxy"], "is not a Rerun URL (Port out of range"),
    # the same values through the other commands that build scenarios
    (["compare", "--set", "engine.timestep_s=5e-324"], "timestep_s = 5e-324 is invalid"),
    (["compare", "--set", "control_period_s=18446744073709551617"], "control_period_s = 18446744073709551617 is"),
    (["compare", "--set", "lqr.r=true"], "lqr.r = True is invalid"),
    (["tune", "lqr", "--trials", "1", "--set", "lqr.q_integral=1e308"], "lqr.q_integral = 1e+308 is invalid"),
    (["tune", "pid", "--trials", "1", "--set", "final_window_s=true"], "final_window_s = True is invalid"),
    (["stress", "--samples", "1", "--set", "engine.timestep_s=5e-324"], "timestep_s = 5e-324 is invalid"),
    (["stress", "multisine", "--samples", "1", "--set", "reference.frequencies_hz=[1e300,1,1]"],
     "reference.frequency_hz = 1e+300"),
    # a value too long to read is quoted short: the message stays one line a person reads
    (["run", "--set", "initial_state=[" + ",".join(["0"] * 60_000) + "]"], "initial_state"),
    # the storages follow the output rules from the command line too
    (["tune", "pid", "--trials", "1", "--storage", "journal:/dev/null"], "is not a regular file"),
    (["tune", "pid", "--trials", "1", "--storage", "sqlite:///:memory:"], "keeps the study in memory"),
    # a rig's log and what is known about the rig
    (["identify", "/nonexistent.csv", "--known", "mass_cart1_kg=1"], "log '/nonexistent.csv' does not exist"),
    (["identify", "/nonexistent.csv"], "only up to one scale factor on every mass and force"),
    (["identify", "x.csv", "--known", "mass_cart1_kg=nan"], "--known mass_cart1_kg=nan is invalid"),
    (["identify", "x.csv", "--known", "k=130"], "--known 'k=130' is invalid; allowed: NAME=VALUE pairs"),
    (["identify", "x.csv", "--known", "mass_cart1_kg=1", "--window-s", "0"], "--window-s = 0.0 is invalid"),
    (["identify", "x.csv", "--known", "mass_cart1_kg=1", "--counts-per-m", "-5"], "--counts-per-m '-5' is invalid"),
    (["identify", "x.csv", "--known", "mass_cart1_kg=1", "--columns", "t=time"], "--columns 't=time' is invalid"),
    (["identify", "x.csv", "--known", "mass_cart1_kg=1", "--scenario", "nosuch"], "unknown scenario 'nosuch'"),
    (["excite", "--out", "x.csv", "--duration-s", "1e300"], "--duration-s = 1e+300 is invalid"),
    (["excite", "--out", "x.csv", "--travel-m", "nan"], "--travel-m = nan is invalid"),
    (["excite", "--play", "testbed", "--set", "plant.voltage_limit_v=0"], "voltage_limit_v = 0 is invalid"),
    (["run", "--log", "x.txt"], "x.txt"),
]

NOMINAL_ONLY = ("--training", "0")  # tune the nominal cases alone: a trial in a fraction of the time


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
    line = assert_one_line_error(fosc_here("run", str(path), "--duration-s", "0.01", cwd=tmp_path))
    assert "allowed" in line or "valid" in line or "TOML" in line


@pytest.mark.parametrize(("args", "message"), BAD_ARGS, ids=lambda v: " ".join(v)[:60] if isinstance(v, list) else "")
def test_bad_command_lines_give_one_line_errors(args, message, tmp_path):
    """In this process (`cli.main`): the message and the nothing-written are the command's own."""
    line = assert_one_line_error(fosc_here(*args, cwd=tmp_path))
    assert message in line and len(line) < 300
    assert list(tmp_path.iterdir()) == []  # refused before any output: not even an empty runs/


@pytest.mark.parametrize("case", [0, len(BAD_ARGS) // 2, len(BAD_ARGS) - 1])
def test_the_console_script_gives_the_same_one_line_errors(case, tmp_path):
    """The same refusals through `python -m fosc_mj`, a fresh process, for a sample of them."""
    args, message = BAD_ARGS[case]
    line = assert_one_line_error(fosc(*args, cwd=tmp_path))
    assert message in line and list(tmp_path.iterdir()) == []


def test_a_tiny_positive_lqr_weight_is_allowed_and_runs():
    """q_integral = 5e-324 is inside (0, 1e15]: a valid (if useless) weight runs, it is not refused."""
    done = fosc("run", "--controller", "lqr", "--set", "lqr.q_integral=5e-324", "--duration-s", "0.2", "--quiet")
    assert done.returncode == 0 and done.stderr.strip() == "", done.stderr


def test_a_password_in_a_storage_url_never_reaches_the_terminal(tmp_path):
    done = fosc("tune", "pid", "--trials", "1", "--storage", "postgresql://bob:s3cret@127.0.0.1:1/db", cwd=tmp_path)
    line = assert_one_line_error(done)
    assert "bob:***@" in line and "s3cret" not in done.stderr + done.stdout
    assert list(tmp_path.iterdir()) == []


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
    import fosc_mj.run.single as runner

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
    assert {k: v for k, v in a.metrics.to_dict().items() if k != "wall_time_s"} == {
        k: v for k, v in b.metrics.to_dict().items() if k != "wall_time_s"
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


@pytest.mark.slow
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
    assert error.run.metrics.diverged is True and error.run.result.samples == error.run.metrics.steps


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


# Output paths as a user may type them. Each case: the command line (run in a fresh folder that
# holds a file `blocker`, a folder `existing`, a FIFO `fifo.json` and a symlink `link.json`, with
# HOME there too), the exit code, a fragment of its output, and the files it must leave.
LONG_NAME = "m" * 260 + ".json"
OUTPUT_CASES = [
    (["run", "--save", "out/"], 0, "recording written to out/paper_arc.rrd", ["out/paper_arc.rrd"]),
    (["run", "--metrics", "out/"], 0, "metrics written to out/paper_arc.json", ["out/paper_arc.json"]),
    (["run", "--plot", "out/"], 0, "figure written to out/paper_arc.png", ["out/paper_arc.png"]),
    (["run", "--metrics", "existing"], 0, "written to existing/paper_arc.json", ["existing/paper_arc.json"]),
    (["run", "--plot", "existing"], 0, "written to existing/paper_arc.png", ["existing/paper_arc.png"]),
    (["run", "--metrics", "."], 0, "written to paper_arc.json", ["paper_arc.json"]),
    (["run", "--metrics", "~"], 0, "paper_arc.json", ["paper_arc.json"]),
    (["run", "--save", "~/sub/"], 0, "sub/paper_arc.rrd", ["sub/paper_arc.rrd"]),
    (["run", "--metrics", "a/b/c/m.json"], 0, "written to a/b/c/m.json", ["a/b/c/m.json"]),
    (["run", "--plot", "f.svg"], 0, "figure written to f.svg", ["f.svg"]),
    (["run", "--metrics", "link.json"], 0, "written to link.json", ["link.json"]),
    (["run", "--metrics", "m.txt"], 2, "--metrics 'm.txt' does not end in .json", []),
    (["run", "--plot", "fig"], 2, "--plot 'fig' does not end in .png or .pdf or .svg", []),
    (["run", "--save", "x"], 2, "--save 'x' does not end in .rrd", []),
    (["run", "--metrics", "/dev/null"], 2, "'/dev/null': it is a character device, not a file", []),
    (["run", "--metrics", "fifo.json"], 2, "'fifo.json': it is a FIFO, not a file", []),
    (["run", "--metrics", "blocker/m.json"], 2, "cannot write metrics 'blocker/m.json': 'blocker' is not a folder", []),
    (["run", "--save", "blocker/deep/r.rrd"], 2, "cannot write recording", []),
    (["run", "--plot", "/proc/fosc.png"], 2, "cannot write figure '/proc/fosc.png'", []),
    (["run", "--save", ""], 2, "--save '' is not a path", []),
    (["run", "--metrics", LONG_NAME], 2, "the name is longer than 241 bytes", []),
    # short enough for the folder, too long once the hidden temporary name adds its 14 bytes
    (["run", "--metrics", "a" * 245 + ".json"], 2, "the name is longer than 241 bytes", []),
    (["run", "--metrics", "existing/", "--plot", "existing/"], 0, "existing/paper_arc.png",
     ["existing/paper_arc.json", "existing/paper_arc.png"]),
    (["run", "--set", "duration_s=1e300"], 2, "buffers take", []),
    (["run", "--set", "duration_s=1e12"], 2, "% of the", []),
    (["compare", "--controllers", "pid", "--table", "t.txt"], 2, "--table 't.txt' does not end in .csv or .json", []),
    (["compare", "--controllers", "pid", "--plot", "cmp/"], 0, "figure written to cmp/paper_compare.png",
     ["cmp/paper_compare.png"]),
    (["compare", "--controllers", "pid", "--save", "/dev/null"], 2, "it is a character device", []),
    (["demo", "why_adapt", "--out", "blocker"], 2, "cannot write into --out 'blocker'", []),
    (["stress", "--out", "blocker/x", "--samples", "1"], 2, "cannot write into --out 'blocker/x'", []),
    (["plot", "missing.rrd", "--out", "/dev/null"], 2, "it is a character device", []),
]  # fmt: skip


def _workspace(root: Path) -> Path:
    (root / "blocker").write_text("x")
    (root / "existing").mkdir()
    os.mkfifo(root / "fifo.json")
    (root / "target.txt").write_text("keep me")
    (root / "link.json").symlink_to(root / "target.txt")
    return root


def fosc_in(cwd: Path, *args: str) -> subprocess.CompletedProcess:
    return fosc(*args, cwd=cwd, env=ENV | {"HOME": str(cwd)})


@pytest.mark.parametrize(
    ("args", "code", "fragment", "files"), OUTPUT_CASES, ids=[" ".join(c[0])[:60] for c in OUTPUT_CASES]
)
def test_every_output_path_form_writes_where_expected_or_is_refused_before_the_run(
    tmp_path, args, code, fragment, files
):
    cwd = _workspace(tmp_path)
    short = args[0] in ("run", "compare", "demo") and "--set" not in args
    extra = ["--duration-s", "0.05"] if short else []
    result = fosc_in(cwd, *args, *extra)
    output = result.stdout + result.stderr
    assert result.returncode == code, output
    assert fragment in output, output
    assert "Traceback" not in output
    if code == 2:
        assert_one_line_error(result)
        assert not list(cwd.glob("**/paper_*")), "a refused command wrote a file"
    for claimed in [line.split(" written to ", 1)[1].split(" (")[0] for line in result.stdout.splitlines()
                    if " written to " in line]:  # fmt: skip
        assert (cwd / os.path.expanduser(claimed)).is_file(), f"claims {claimed}, which does not exist"
    for name in files:
        assert (cwd / name).is_file() and not (cwd / name).is_symlink(), name
    assert (cwd / "target.txt").read_text() == "keep me"  # a symlink is replaced, never followed
    assert not [p.name for p in cwd.rglob(".*.tmp.*")], "a temporary file was left behind"


def test_the_catalog_of_output_forms_covers_every_kind_of_path():
    assert len(OUTPUT_CASES) >= 30
    assert len(BAD_TOML) + len(BAD_ARGS) + len(OUTPUT_CASES) >= 55


def test_files_get_the_users_umask_not_mkstemps_0600(tmp_path):
    probe = (
        "import os, sys; os.umask(0o027); from fosc_mj import outputs; "
        "outputs.write_text(sys.argv[1], 'x'); print(oct(os.stat(sys.argv[1]).st_mode & 0o777))"
    )
    out = subprocess.run([sys.executable, "-c", probe, str(tmp_path / "m.json")], capture_output=True, text=True)
    assert out.stdout.strip() == "0o640", out.stderr


def test_concurrent_writers_leave_one_whole_file_and_a_reader_never_sees_half(tmp_path):
    import threading

    from fosc_mj import outputs

    path = tmp_path / "t.json"
    texts = [str(i) * 2_000_000 for i in range(4)]
    seen: list[int] = []
    done = threading.Event()

    def reader():
        while not done.is_set():
            if path.exists():
                seen.append(len(path.read_text()))

    watcher = threading.Thread(target=reader)
    watcher.start()
    writers = [threading.Thread(target=outputs.write_text, args=(path, text)) for text in texts]
    for w in writers:
        w.start()
    for w in writers:
        w.join()
    done.set()
    watcher.join()
    assert path.read_text() in texts
    assert set(seen) <= {2_000_000}  # whole files only
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.json"]


def test_a_run_too_long_for_memory_is_refused_before_it_starts_with_the_size_and_the_limit():
    from fosc_mj.sim import simulation

    with pytest.raises(FoscError, match=r"needs 1e\+15 samples whose buffers take .* the limit is .*available"):
        simulation.require_memory(1e12, 1e-3, 15)
    simulation.require_memory(600.0, 1e-3, 15)  # the soak test's run fits


@pytest.mark.parametrize("fraction", [0.0, 0.001, 0.05, 0.3, 0.5, 0.77, 0.95, 0.999])
def test_a_recording_cut_at_any_point_is_read_or_refused_in_one_line(tmp_path, fraction, capsys):
    good = run_scenario(SCENARIOS["paper"].replace(duration_s=0.5)).save_recording(tmp_path / "good.rrd")
    data = good.read_bytes()
    cut = tmp_path / "cut.rrd"
    cut.write_bytes(data[: int(len(data) * fraction)])
    code = cli.main(["plot", str(cut), "--out", str(tmp_path / "cut.png")])
    out, err = capsys.readouterr()
    if code == 0:
        assert (tmp_path / "cut.png").is_file() and "figure written to" in out
    else:
        assert code == 2 and len(err.strip().splitlines()) == 1 and err.startswith("fosc-mj: error: "), err
        assert not (tmp_path / "cut.png").exists()


def _raw_times(path: Path) -> dict[str, np.ndarray]:
    """Every time row of every entity as stored (before readback drops a time sent twice)."""
    import warnings

    from rerun.chunk import RrdReader

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reader = RrdReader(path)
    rows: dict[str, list] = {}
    for chunk in reader.stream(store=reader.recordings()[0]):
        batch = chunk.to_record_batch()
        if chunk.is_static or "sim_time" not in batch.schema.names:
            continue
        scalars = "Scalars:scalars" in batch.schema.names
        t = batch.column("sim_time").cast("int64").to_numpy(zero_copy_only=False)
        rows.setdefault(("series:" if scalars else "scene:") + chunk.entity_path, []).append(t)
    return {entity: np.concatenate(parts) for entity, parts in rows.items()}


@pytest.mark.slow
def test_interrupted_long_recordings_hold_every_time_once_and_end_together(tmp_path):
    """Six long `--save` runs, SIGINT and SIGTERM alternating, each at a random moment of its loop:
    every entity of every file holds each time once, all series end at the same time, and the
    file plots."""
    import random
    import signal
    import time

    rng = random.Random(20)
    for i in range(6):
        sig, code = [(signal.SIGINT, 130), (signal.SIGTERM, 143)][i % 2]
        path = tmp_path / f"long{i}.rrd"
        cmd = [sys.executable, "-m", "fosc_mj", "run", "--duration-s", "600", "--save", str(path)]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
        deadline = time.monotonic() + 120
        while not list(tmp_path.glob(f".long{i}.*.tmp.rrd")) and time.monotonic() < deadline:
            assert proc.poll() is None, proc.communicate()[1]
            time.sleep(0.005)
        time.sleep(rng.uniform(0.0, 1.5))  # somewhere in the loop: between chunks, or inside one
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=120)
        assert proc.returncode in (code, 0), err  # 0: the run ended before the signal
        assert "Traceback" not in err
        times = _raw_times(path)
        for entity, t in times.items():
            assert np.unique(t).size == t.size, f"run {i}: {entity} holds a time twice"
        ends = {int(t.max()) for entity, t in times.items() if entity.startswith("series:")}
        assert len(ends) == 1, f"run {i}: the series end at different times {sorted(ends)}"
        assert cli.main(["plot", str(path), "--out", str(tmp_path / f"long{i}.png")]) == 0


def _xvfb():
    import shutil

    return shutil.which("Xvfb")


@pytest.mark.skipif(_xvfb() is None, reason="needs Xvfb for a display (apt-get install -y xvfb)")
@pytest.mark.parametrize("demo", ["why_adapt", "friction"])
def test_demo_with_mujocos_viewer_under_xvfb_exits_0(tmp_path, demo):
    read_end, write_end = os.pipe()
    xvfb = subprocess.Popen(
        [_xvfb(), "-displayfd", str(write_end), "-screen", "0", "1024x768x24", "-nolisten", "tcp"],
        pass_fds=(write_end,),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(write_end)
    try:
        with os.fdopen(read_end) as f:
            display = f.readline().strip()
        assert display, "Xvfb did not start"
        env = ENV | {"DISPLAY": f":{display}"}
        cmd = [sys.executable, "-m", "fosc_mj", "demo", demo, "--viewer", "--duration-s", "1", "--out", str(tmp_path)]
        result = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
        assert result.returncode == 0, result.stderr
        assert (tmp_path / f"demo_{demo}.rrd").is_file() and (tmp_path / f"demo_{demo}.png").is_file()
    finally:
        xvfb.terminate()
        xvfb.wait(timeout=30)


@pytest.mark.parametrize(
    "args",
    [["list"], ["show", "sinusoid"], ["compare", "--controllers", "arc,pid", "--duration-s", "0.2", "--json"]],
    ids=["list", "show", "compare-json"],
)
def test_a_reader_that_closes_the_pipe_ends_the_command_quietly(args, tmp_path):
    """`fosc-mj list | head -1`: the reader is gone before the output is; no traceback, exit 141."""
    read_end, write_end = os.pipe()
    os.close(read_end)  # every write to stdout fails with EPIPE, as after `head` has exited
    try:
        done = subprocess.run(
            [sys.executable, "-m", "fosc_mj", *args],
            stdout=write_end,
            stderr=subprocess.PIPE,
            text=True,
            env=ENV,
            cwd=tmp_path,
            timeout=300,
        )
    finally:
        os.close(write_end)
    assert (done.returncode, done.stderr) == (141, "")


def _children(pid: int) -> list[int]:
    try:
        text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    except OSError:
        return []
    return [int(c) for c in text.split()]


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"  # a zombie has exited


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux's /proc to find the workers")
@pytest.mark.parametrize(
    "command",
    [
        ["stress", "paper", "--samples", "40", "--duration-s", "20", "--workers", "2", "--out", "out"],
        ["report", "doubling", "--workers", "2"],
    ],
    ids=["stress", "report"],
)
def test_pool_workers_end_when_their_parent_is_killed(command, tmp_path):
    import signal
    import time

    proc = subprocess.Popen(
        [sys.executable, "-m", "fosc_mj", *command],
        cwd=tmp_path,
        env=ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 120
        while len(workers := _children(proc.pid)) < 2 and time.monotonic() < deadline:
            assert proc.poll() is None
            time.sleep(0.05)
        assert len(workers) >= 2, "the pool did not start"
        time.sleep(1.0)  # the workers are inside their runs
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        deadline = time.monotonic() + 10
        while any(_alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(_alive(w) for w in workers), "a worker outlived its parent"
    finally:
        proc.kill()
        for w in _children(proc.pid):
            os.kill(w, signal.SIGKILL)


def test_a_killed_writers_temporary_is_removed_by_the_next_run_to_that_name(tmp_path):
    """kill -9 during `run --save r.rrd` leaves a hidden .r.*.tmp.rrd; the next writer of r.rrd
    removes it, and leaves alone the temporary of a writer that is still alive."""
    import signal
    import time

    from fosc_mj import outputs

    def long_run(name: str) -> subprocess.Popen:
        cmd = [sys.executable, "-m", "fosc_mj", "run", "--duration-s", "600", "--save", name, "--quiet"]
        return subprocess.Popen(cmd, cwd=tmp_path, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def temporaries() -> list[Path]:
        return sorted(tmp_path.glob(".r.*.tmp.rrd"))

    killed = long_run("r.rrd")
    deadline = time.monotonic() + 120
    while not temporaries() and time.monotonic() < deadline:
        time.sleep(0.05)
    killed.send_signal(signal.SIGKILL)
    killed.wait(timeout=30)
    (stale,) = temporaries()
    old = time.time() - 10 * outputs.ABANDONED_AFTER_S
    os.utime(stale, (old, old))
    alive = long_run("r.rrd")  # a living writer of the same name: it may remove the stale file itself
    try:
        deadline = time.monotonic() + 120
        while not [p for p in temporaries() if p != stale] and time.monotonic() < deadline:
            assert alive.poll() is None
            time.sleep(0.05)
        living = [p for p in temporaries() if p != stale]
        for p in temporaries():
            os.utime(p, (old, old))  # both old enough: only the lock tells them apart
        done = fosc("run", "--duration-s", "0.1", "--save", "r.rrd", "--quiet", cwd=tmp_path)
        assert done.returncode == 0, done.stderr
        assert not stale.exists() and all(p.exists() for p in living) and living
        assert (tmp_path / "r.rrd").is_file()
    finally:
        alive.kill()
        alive.wait(timeout=30)


_FULL_DISK = """
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write beyond the limit fails with EFBIG instead
resource.setrlimit(resource.RLIMIT_FSIZE, (8192, 8192))
from fosc_mj import cli
sys.exit(cli.main(sys.argv[1:]))
"""


@pytest.mark.parametrize(
    "args",
    [
        ["run", "--duration-s", "1", "--plot", "x.pdf", "--quiet"],
        ["tune", "pid", *NOMINAL_ONLY, "--trials", "3", "--duration-s", "0.1", "--stiction", "soft"]
        + ["--storage", "journal:j.log"],
    ],
    ids=["figure", "tuning-journal"],
)
def test_a_write_the_file_system_refuses_is_one_line_and_leaves_no_partial_file(args, tmp_path):
    """Files may grow to 8 KiB only (RLIMIT_FSIZE, as a full disk would stop them)."""
    done = subprocess.run(
        [sys.executable, "-c", _FULL_DISK, *args], cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=300
    )
    error = [line for line in done.stderr.splitlines() if not line.startswith("fosc-mj: warning:")]
    assert done.returncode == 2 and len(error) == 1 and error[0].startswith("fosc-mj: error: "), done.stderr
    assert "File too large" in error[0] and "Traceback" not in done.stderr
    assert not list(tmp_path.glob(".*.tmp*")) and not (tmp_path / "x.pdf").exists()


def test_a_journal_cut_by_a_full_disk_is_refused_on_resume_with_the_command_that_mends_it(tmp_path):
    """A full disk (the file-size limit) stops a journal study mid-line; --resume then names the cut
    line and the `truncate` that keeps every whole line, and after it the study goes on."""
    import optuna
    import optuna.storages.journal as journal

    args = ["tune", "pid", *NOMINAL_ONLY, "--duration-s", "0.1", "--stiction", "soft", "--study", "j", "--quiet"]
    done = subprocess.run([sys.executable, "-c", _FULL_DISK, *args, "--trials", "3", "--storage", "journal:j.log"],
                          cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=300)  # fmt: skip
    error = [line for line in done.stderr.splitlines() if not line.startswith("fosc-mj: warning:")]
    assert done.returncode == 2 and len(error) == 1 and "Traceback" not in done.stderr, done.stderr
    cut = (tmp_path / "j.log").read_bytes()
    if cut.endswith(b"\n"):  # the limit fell between two lines: cut one as a kill mid-write would
        (tmp_path / "j.log").write_bytes(cut + b'{"op_code": 5, "worker_id"')
    resume = [sys.executable, "-m", "fosc_mj", *args, "--trials", "1", "--storage", "journal:j.log", "--resume"]
    refused = subprocess.run(resume, cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=300)
    line = assert_one_line_error(refused)
    assert "its last line is cut" in line and "truncate -s " in line
    size = int(line.split("truncate -s ")[1].split()[0])
    whole = (tmp_path / "j.log").read_bytes()
    assert whole[:size].endswith(b"\n") and b"\n" not in whole[size:]
    os.truncate(tmp_path / "j.log", size)
    resumed = subprocess.run(resume, cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    storage = optuna.storages.JournalStorage(journal.JournalFileBackend(str(tmp_path / "j.log")))
    states = {t.state for t in optuna.load_study(study_name="j", storage=storage).trials}
    assert optuna.trial.TrialState.COMPLETE in states


def test_a_sqlite_study_on_a_full_disk_is_one_line_and_resumes_with_no_trial_left_running(tmp_path):
    """The database grows until the file-size limit (as a full disk) refuses a commit mid-study."""
    import optuna

    storage = f"sqlite:///{tmp_path / 's.db'}"
    args = ["tune", "pid", *NOMINAL_ONLY, "--duration-s", "0.1", "--stiction", "soft", "--study", "s"]
    limited = _FULL_DISK.replace("(8192, 8192)", "(125_000, 125_000)")
    done = subprocess.run(
        [sys.executable, "-c", limited, *args, "--trials", "40", "--storage", storage, "--quiet"],
        cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=300,
    )
    error = [line for line in done.stderr.splitlines() if not line.startswith("fosc-mj: warning:")]
    assert done.returncode == 2 and len(error) == 1 and "Traceback" not in done.stderr, done.stderr
    assert "disk I/O error" in error[0] and "allowed: free space" in error[0]
    resumed = subprocess.run(
        [sys.executable, "-m", "fosc_mj", *args, "--trials", "2", "--storage", storage, "--resume", "--quiet"],
        cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=300,
    )
    assert resumed.returncode == 0, resumed.stderr
    states = {t.state for t in optuna.load_study(study_name="s", storage=storage).trials}
    assert optuna.trial.TrialState.RUNNING not in states and optuna.trial.TrialState.COMPLETE in states


def test_a_full_disk_under_a_pdf_figure_is_one_line(tmp_path):
    """On a real full file system matplotlib's PDF writer fails in its own cleanup (AttributeError)
    after the ENOSPC: the error names the ENOSPC. Needs a 12 KiB tmpfs (root with mount rights)."""
    small = tmp_path / "small"
    small.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=12k", "tmpfs", str(small)], capture_output=True)
    if mounted.returncode != 0:
        pytest.skip("cannot mount a small tmpfs here (needs root with mount rights)")
    try:
        done = fosc("run", "--duration-s", "1", "--plot", "x.pdf", "--quiet", cwd=small)
        assert done.returncode == 2, done.stderr
        assert (
            done.stderr.strip() == "fosc-mj: error: cannot write figure 'x.pdf': No space left on device; "
            "allowed: a writable path"
        )
        assert list(small.iterdir()) == []
    finally:
        subprocess.run(["umount", str(small)], check=False)


def test_a_full_disk_message_keeps_the_whole_resume_command_however_long(tmp_path):
    """The command a full disk's message gives is typed back as it is: never cut, whatever the
    length of the study's name, its storage's path and its flags."""
    import shlex

    folder = tmp_path / ("a-long-folder-name-for-the-study-journal" * 2)
    folder.mkdir()
    name = "s" * 64
    storage = f"journal:{folder / 'journal-of-a-study-with-a-long-name.log'}"
    args = ["tune", "pid", *NOMINAL_ONLY, "--duration-s", "0.1", "--stiction", "soft", "--study", name, "--quiet"]
    done = subprocess.run([sys.executable, "-c", _FULL_DISK, *args, "--trials", "5", "--storage", storage],
                          cwd=tmp_path, env=ENV, capture_output=True, text=True, timeout=300)  # fmt: skip
    error = [line for line in done.stderr.splitlines() if not line.startswith("fosc-mj: warning:")]
    assert done.returncode == 2 and len(error) == 1 and "Traceback" not in done.stderr, done.stderr
    assert len(error[0]) > 300 and "..." not in error[0].split("continue with: ")[1], error[0]
    command = shlex.split(error[0].split("continue with: ")[1])
    assert command[:2] == ["fosc-mj", "tune"] and command[command.index("--study") + 1] == name
    assert command[command.index("--storage") + 1] == storage and "--resume" in command
    assert 1 <= int(command[command.index("--trials") + 1]) <= 5
    assert set(args[1:-1]) <= set(command)  # every flag of the study, --quiet aside
