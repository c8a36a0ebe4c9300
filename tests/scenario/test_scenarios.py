"""Scenarios as data: every registered one runs; TOML round trip; compare equals separate runs."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from fosc_mj.catalog.controllers import CONTROLLERS
from fosc_mj.errors import ConfigError
from fosc_mj.run import compare
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import SCENARIOS, apply_settings, load_toml, to_toml


@pytest.mark.parametrize("name", list(SCENARIOS))
@pytest.mark.parametrize("controller", CONTROLLERS)
def test_every_registered_scenario_runs_with_finite_signals_and_metrics(name, controller):
    run = run_scenario(SCENARIOS[name].replace(duration_s=1.0), controller)
    r = run.result
    assert r.samples == 1000 and not r.diverged
    for buffer in (r.x, r.ref, r.u_v, r.u_command_v, r.signals):
        assert np.all(np.isfinite(buffer))
    # settling_time_s is nan by design for a 1 s run that has not settled yet
    values = run.metrics.to_dict()
    assert all(math.isfinite(v) for k, v in values.items() if isinstance(v, float) and k != "settling_time_s")


def test_a_scenario_written_to_toml_and_read_back_runs_identically(tmp_path):
    original = apply_settings(SCENARIOS["p2p_fast"], ["arc.k1=28", "plant.coulomb_cart2_n=1.2", "duration_s=2"])
    path = tmp_path / "fast.toml"
    path.write_text(to_toml(original))
    loaded = load_toml(str(path))
    assert loaded == original
    a, b = run_scenario(original), run_scenario(loaded)
    np.testing.assert_array_equal(a.result.x, b.result.x)
    assert {k: v for k, v in a.metrics.to_dict().items() if k != "wall_time_s"} == {
        k: v for k, v in b.metrics.to_dict().items() if k != "wall_time_s"
    }


def test_a_partial_toml_file_lays_over_its_base(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('base = "sinusoid"\nduration_s = 3.0\n[reference]\namplitude_m = 0.01\n[arc]\nk1 = 20.0\n')
    s = load_toml(str(path))
    assert s.name == "mine" and s.duration_s == 3.0 and s.arc.k1 == 20.0
    assert s.reference.amplitude_m == 0.01 and s.reference.frequency_hz == SCENARIOS["sinusoid"].reference.frequency_hz


def test_malformed_toml_names_line_and_column(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("duration_s = 3.0\n[arc\nk1 = 2\n")
    with pytest.raises(ConfigError, match=r"is not valid TOML: .*line 2, column") as info:
        load_toml(str(path))
    assert "\n" not in str(info.value)


def test_compare_ranks_arc_first_and_equals_separate_runs(tmp_path):
    scenario = SCENARIOS["paper"]
    runs = compare.compare(scenario, compare.DEFAULT_CONTROLLERS)
    table = compare.rows(runs)
    assert min(table, key=lambda r: r["e_rms_m"])["controller"] == "arc"
    assert min(table, key=lambda r: r["e_final_max_m"])["controller"] == "arc"
    alone = run_scenario(scenario, "lqr").metrics
    assert {k: v for k, v in alone.to_dict().items() if k != "wall_time_s"} == {
        k: v for k, v in runs["lqr"].metrics.to_dict().items() if k != "wall_time_s"
    }
    csv_rows = list(csv.DictReader(compare.write_table(runs, tmp_path / "t.csv").open()))
    assert [r["controller"] for r in csv_rows] == list(compare.DEFAULT_CONTROLLERS)
    assert float(csv_rows[0]["e_rms_m"]) == runs["arc"].metrics.e_rms_m
    text = compare.markdown(runs)
    assert text.splitlines()[0].startswith("| controller | L2[e] mm")
    assert len(text.splitlines()) == 2 + len(runs)


def test_compare_cli_json_is_a_list_with_the_metrics_keys(tmp_path):
    cmd = [sys.executable, "-m", "fosc_mj", "compare", "--duration-s", "1", "--controllers", "arc,lqr", "--json"]
    cmd += ["--save", str(tmp_path / "all.rrd"), "--plot", str(tmp_path / "all.png")]
    result = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    table = json.loads(result.stdout)
    assert [r["controller"] for r in table] == ["arc", "lqr"]
    assert set(table[0]) == {"controller", *run_scenario(SCENARIOS["paper"].replace(duration_s=0.01)).metrics.to_dict()}
    assert (tmp_path / "all.rrd").stat().st_size > 0 and (tmp_path / "all.png").stat().st_size > 0


def test_list_and_show(tmp_path):
    listed = subprocess.run([sys.executable, "-m", "fosc_mj", "list"], capture_output=True, text=True, timeout=120)
    assert [line.split()[0] for line in listed.stdout.splitlines()] == list(SCENARIOS)
    shown = subprocess.run(
        [sys.executable, "-m", "fosc_mj", "show", "filtered_step", "--set", "arc.k1=21"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    path = tmp_path / "shown.toml"
    path.write_text(shown.stdout)
    assert load_toml(str(path)) == apply_settings(SCENARIOS["filtered_step"], ["arc.k1=21"])


def test_a_compare_recording_holds_every_run_side_by_side(tmp_path):
    from fosc_mj.viz import readback

    runs = compare.compare(SCENARIOS["paper"].replace(duration_s=0.5), ("arc", "pid"))
    path = compare.save_recording(runs, tmp_path / "side_by_side.rrd")
    back = readback.read(path, ["/arc/tracking/error", "/pid/tracking/error"])
    for name in ("arc", "pid"):
        np.testing.assert_array_equal(
            back.series[f"/{name}/tracking/error"][1][:, 0], 1e3 * runs[name].result.tracking_error_m
        )
        # each run in its own colour and legend entry in the panel that holds them all
        assert back.names[f"/{name}/tracking/error"] == [f"z1 {name} [mm]"]
    assert back.properties["arc_scenario:controller"] == "arc"


# docs/results.md: ARC's protocol gains, best by the protocol's objective, settle after 15 s at k = 1 and 2
ARC_MEETS_WIE_BERNSTEIN = {"wie_bernstein": False, "wie_bernstein_soft": True, "wie_bernstein_stiff": False}


@pytest.mark.parametrize("name", ["wie_bernstein", "wie_bernstein_soft", "wie_bernstein_stiff"])
def test_wie_bernstein_settling_specification(name):
    """Settle within 0.1 m in 15 s after a unit impulse, for k = 1, 0.5, 2 (controllers assume k = 1)."""
    scenario = SCENARIOS[name]
    runs = compare.compare(scenario, compare.DEFAULT_CONTROLLERS)
    verdict = {name: compare.meets_spec(run.metrics, scenario.settling_spec_s) for name, run in runs.items()}
    assert verdict == {"arc": ARC_MEETS_WIE_BERNSTEIN[name], "drc": True, "lqr": True, "pid": False}
    assert all(r.metrics.u_max_v <= 1.0 for r in runs.values())
    assert "<= 15 s" in compare.markdown(runs).splitlines()[0]


@pytest.mark.parametrize("name", ["wie_bernstein", "wie_bernstein_soft", "wie_bernstein_stiff"])
def test_the_gains_arcs_wie_bernstein_study_started_from_meet_the_specification(name):
    """docs/results.md: the grid-chosen start settles within 6.4 s at every k."""
    from fosc_mj.scenario.tuned import STUDY_STARTS

    scenario = SCENARIOS[name].replace(arc=STUDY_STARTS["arc_wie_bernstein"])
    metrics = compare.compare(scenario, ("arc",))["arc"].metrics
    assert compare.meets_spec(metrics, scenario.settling_spec_s) and metrics.settling_time_s < 6.4
