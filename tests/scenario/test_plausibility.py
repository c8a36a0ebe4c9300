"""Valid but implausible values are warned about in one line each, and the run goes ahead."""

from __future__ import annotations

import subprocess
import sys

import pytest

from fosc_mj.scenario import SCENARIOS, apply_settings
from fosc_mj.scenario.plausibility import implausible


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_no_shipped_scenario_is_implausible(name):
    assert implausible(SCENARIOS[name]) == []


def test_a_mass_in_grams_and_a_distance_in_millimetres_are_named():
    slipped = apply_settings(SCENARIOS["paper"], ["plant.mass_cart1_kg=1039", "reference.distance_m=0.6"])
    lines = implausible(slipped)
    assert len(lines) == 2
    assert lines[0].startswith("plant.mass_cart1_kg = 1039 is 1e+03x the testbed's 1.039")
    assert lines[1].startswith("the reference reaches 0.6 m, past half the divergence limit 1 m")


def test_a_reference_beyond_the_end_stops_is_named():
    stopped = SCENARIOS["paper"].replace(effects={"end_stops": {"range_m": 0.03}})
    assert implausible(stopped) == ["the reference reaches 0.04 m, beyond the end stops at +-0.03 m"]


def test_the_cli_warns_in_one_line_and_runs(tmp_path):
    args = ["run", "--set", "plant.mass_cart2_kg=2091.1", "--duration-s", "0.05", "--quiet"]
    result = subprocess.run([sys.executable, "-m", "fosc_mj", *args], capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 0
    assert result.stderr.splitlines() == [
        "fosc-mj: warning: plant.mass_cart2_kg = 2091.1 is 1e+03x the testbed's 2.0911: "
        "check its unit (SI, as the name says)"
    ]
