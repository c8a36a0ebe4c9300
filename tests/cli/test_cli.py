"""The command line: the run contract (metrics JSON keys, exit codes) and one-line errors."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from fosc_mj import cli
from fosc_mj.controllers.linear import PidGains
from fosc_mj.scenario import SCENARIOS, Scenario
from fosc_mj.sim import metrics
from tests.support import fosc


def test_run_writes_the_metrics_json_contract(tmp_path):
    out = tmp_path / "nested" / "m.json"
    result = fosc("run", "--duration-s", "2", "--metrics", str(out))
    assert result.returncode == 0, result.stderr
    data = json.loads(out.read_text())
    assert list(data) == [*metrics.METRIC_KEYS, "versions"]
    assert data["versions"]["blas_numpy"].startswith("OpenBLAS") and "kernels: " in data["versions"]["blas_numpy"]
    assert data["steps"] == 2000 and data["sim_time_s"] == pytest.approx(2.0)
    assert data["diverged"] is False and data["theta_hat_in_bounds"] is True
    assert "paper / arc" in result.stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "--controller", "mpc"], "unknown controller 'mpc'; valid: adrc, arc"),
        (["run", "nosuch"], "unknown scenario 'nosuch'; valid: filtered_step, multisine, p2p_fast"),
        (["run", "sinusiod"], "unknown scenario 'sinusiod' (did you mean 'sinusoid'?)"),
        (["run", "--set", "arc.k1=-3"], "gains.k1 = -3 is invalid; allowed: a finite number > 0"),
        (["run", "--set", "plant.mass_cart1_kg=abc"], "mass_cart1_kg = 'abc' is invalid"),
        (["run", "--set", "arc.kk1=3"], "unknown field of [arc] 'kk1' (did you mean 'k1'?)"),
        (["run", "--set", "nonsense"], "--set 'nonsense' is invalid; allowed: section.key=value"),
        (["run", "--set", "engine.integrator=rk5"], "unknown integrator 'rk5' (did you mean 'rk4'?)"),
        (["run", "--set", "reference.type=spline"], "unknown reference type 'spline'"),
        (["compare", "--controllers", "arc,mpc"], "unknown controller 'mpc'"),
        (["run", "missing.toml"], "cannot read scenario file 'missing.toml'"),
        (["run", "--duration-s", "-1"], "duration_s = -1.0 is invalid"),
        (["run", "--duration-s", "abc"], "invalid float value: 'abc'"),
        (["run", "--seed", "-3"], "seed = -3 is invalid"),
        (["frobnicate"], "argument COMMAND: unknown choice 'frobnicate'; valid: benchmark, compare"),
        (["runn"], "unknown choice 'runn' (did you mean 'run'?)"),
        (["stress", "--backend", "rayy"], "argument --backend: unknown choice 'rayy' (did you mean 'ray'?)"),
        (["stress", "--format", "parquett"], "choice 'parquett' (did you mean 'parquet'?); valid: csv, parquet"),
    ],
)
def test_bad_input_exits_2_with_one_line_and_no_traceback(args, message):
    result = fosc(*args)
    assert result.returncode == 2
    assert message in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert "Traceback" not in result.stderr


def test_unwritable_metrics_path_exits_2(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    result = fosc("run", "--duration-s", "0.1", "--metrics", str(blocker / "m.json"))
    assert result.returncode == 2 and "cannot write metrics" in result.stderr


def test_a_diverging_run_exits_3_and_says_where_it_stopped(monkeypatch, tmp_path, capsys):
    unstable = Scenario(
        name="unstable",
        controller="pid",
        pid=PidGains(kp_v_per_m=1e7, ki_v_per_m_s=1.0, kd_v_s_per_m=1e4),
        plant=Scenario().plant.with_overrides(voltage_limit_v=1e9),
        duration_s=5.0,
    )
    monkeypatch.setitem(SCENARIOS, "unstable", unstable)
    out = tmp_path / "m.json"
    assert cli.main(["run", "unstable", "--metrics", str(out)]) == 3
    assert json.loads(out.read_text())["diverged"] is True
    assert "stopped: state left its sane range at t =" in capsys.readouterr().out


def test_output_flags_without_paths_get_sensible_names_and_a_rerun_overwrites(tmp_path):
    from fosc_mj.viz import readback

    cmd = [sys.executable, "-m", "fosc_mj", "run", "sinusoid", "--duration-s", "0.5", "--save", "--metrics", "--plot"]
    for _ in range(2):
        result = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path)
        assert result.returncode == 0, result.stderr
    names = sorted(p.name for p in (tmp_path / "runs").iterdir())
    assert names == ["sinusoid_arc.json", "sinusoid_arc.png", "sinusoid_arc.rrd"]
    series = readback.read(tmp_path / "runs" / "sinusoid_arc.rrd", ["/tracking/position"]).series
    assert series["/tracking/position"][1].shape == (500, 3)  # overwritten, not appended


def test_compare_to_an_unwritable_table_exits_2(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    result = fosc("compare", "--duration-s", "0.1", "--table", str(blocker / "t.csv"))
    assert result.returncode == 2 and "cannot write table" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("name", "hint"), [("arcc", "did you mean 'arc'?"), ("ARC", "did you mean 'arc'?"), ("mpc", "")]
)
def test_an_unknown_controller_is_one_line_naming_the_closest(name, hint, capsys):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(["run", "--controller", name, "--duration-s", "0.1"])
    err = capsys.readouterr().err
    assert exit_info.value.code == 2 and err.count("\n") == 1
    assert f"unknown controller {name!r}" in err and hint in err and "valid: adrc, arc, arc_paper" in err
