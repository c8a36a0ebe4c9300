"""`fosc-mj show` comments every field and still loads; the glossary; warnings where a number misleads."""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

import pytest

from fosc_mj import cli
from fosc_mj.cli.common import GLOSSARY, INDICES, format_metrics
from fosc_mj.errors import ConfigError
from fosc_mj.plant.params import PlantParams
from fosc_mj.run import compare
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import SCENARIOS, from_dict, to_dict, to_toml
from fosc_mj.scenario.annotations import allowed_range, unit_of
from fosc_mj.sim.metrics import METRIC_KEYS

DOCS = Path(__file__).resolve().parents[2] / "docs" / "glossary.md"


@pytest.mark.parametrize("name", ["paper", "wie_bernstein", "sinusoid"])
def test_commented_toml_loads_back_to_the_same_scenario(name, tmp_path):
    scenario = SCENARIOS[name]
    text = to_toml(scenario)
    assert from_dict(tomllib.loads(text)) == scenario
    assert tomllib.loads(text) == tomllib.loads(to_toml(scenario, comments=False))


def test_every_field_has_a_comment_with_unit_and_range():
    lines = to_toml(SCENARIOS["paper"]).splitlines()
    fields = [i for i, line in enumerate(lines) if " = " in line and not line.startswith(("#", " ", "type ="))]
    uncommented = [
        lines[i] for i in fields if not lines[i - 1].startswith("#") and not lines[i].startswith("description")
    ]
    assert not uncommented
    text = "\n".join(lines)
    unwrapped = text.replace("\n# ", " ")  # a long comment wraps over several lines
    assert "# [N s/m]; allowed: a finite number >= 0\ndamping_cart1_n_s_per_m" in text
    for expected in (
        "allowed: six finite numbers > 0",  # gamma
        "accuracy eps2",
        "robust gain of step 1, on z2",  # the paper's numbering: step 3 designs u
        "extra gain c_phi2",
        "bound h2",
    ):
        assert expected in unwrapped, expected
    mismatch = unwrapped[: unwrapped.index("\n[mismatch]")].rsplit("\n\n", 1)[-1]
    assert "factor" in mismatch and all(key in mismatch for key in PlantParams.field_names())


def test_units_come_from_names_and_ranges_from_the_validators():
    assert unit_of("kalman_force_std_n_per_sqrt_s") == "N/sqrt(s)"
    assert unit_of("ki_v_per_m_s") == "V/(m s)"
    assert unit_of("counts_per_m_cart1") == "counts/m" and unit_of("k1") == ""
    plant = PlantParams()
    with pytest.raises(ConfigError, match="allowed: a finite number > 0"):
        dataclasses.replace(plant, mass_cart1_kg=-1.0)
    assert allowed_range(plant, "mass_cart1_kg") == "a finite number > 0"
    assert allowed_range(plant, "disturbance_cart1_n") == "a finite number"


def test_the_glossary_is_in_help_and_in_the_docs(capsys):
    page = DOCS.read_text()
    for term, meaning in INDICES:
        assert f"| {term} | {meaning} |" in page
        assert meaning in GLOSSARY
    for key in (*METRIC_KEYS, "settling_time_s"):
        assert f"| `{key}` |" in page, key
    for command in ("run", "compare", "demo", "plot", "stress"):
        with pytest.raises(SystemExit):
            cli.main([command, "--help"])
        out = " ".join(capsys.readouterr().out.split())
        assert "c_u L2[delta u] / L2[u]" in out, command


def test_summary_line_names_and_warnings(capsys):
    short = run_scenario(SCENARIOS["paper"].replace(duration_s=1.0), "pid")
    line = format_metrics("paper", "pid", short.metrics, has_estimates=False)
    assert line.startswith("paper / pid: L2[e] ") and "e_M " in line and "u_M " in line
    assert "theta_hat" not in line
    assert "warning: e_F is e_M: the run (1 s) is not longer than the final window (5 s)" in line
    # a voltage limit far below what the move needs: saturated most of the time
    plant = SCENARIOS["paper"].plant.with_overrides(voltage_limit_v=0.5)
    starved = run_scenario(SCENARIOS["paper"].replace(duration_s=6.0, plant=plant), "arc")
    share = starved.metrics.saturation_fraction
    assert share > compare.SATURATION_WARNING_FRACTION
    line = format_metrics("paper", "arc", starved.metrics)
    assert f"warning: saturated {100 * share:.0f} % of the time (over 20 %)" in line
    assert "theta_hat in bounds" in line and "e_F is e_M" not in line
    if starved.metrics.outcome != "tracking":
        assert f"outcome {starved.metrics.outcome}: the control did not settle" in line
    table = compare.markdown({"arc": starved})
    assert table.splitlines()[-1].startswith("arc: warning: ")
    cycling = dataclasses.replace(starved.metrics, saturation_fraction=0.0, outcome="limit_cycle")
    assert compare.metric_warnings(cycling) == [
        "outcome limit_cycle: the control did not settle into tracking"
    ]


def test_run_prints_no_theta_line_for_pid(capsys):
    assert cli.main(["run", "--controller", "lqr", "--duration-s", "0.2"]) == 0
    out = capsys.readouterr().out
    assert "L2[e]" in out and "theta_hat" not in out and "RMS" not in out


def test_show_command_writes_the_comments(capsys, tmp_path):
    assert cli.main(["show", "paper"]) == 0
    text = capsys.readouterr().out
    assert text.startswith("# fosc-mj scenario 'paper'")
    path = tmp_path / "mine.toml"
    path.write_text(text)
    assert to_dict(from_dict(tomllib.loads(path.read_text()))) == to_dict(SCENARIOS["paper"])
