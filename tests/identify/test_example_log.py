"""The example log docs/identify.md ships: what the command it names writes, and what its
tutorial's `identify` recovers from it."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from fosc_mj import cli
from fosc_mj.identify import rig_log
from fosc_mj.identify.unknowns import quantities_of
from fosc_mj.plant.builder import engine_params
from fosc_mj.scenario import SCENARIOS, load_toml

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "examples" / "synthetic_rig_log.csv"
HIDDEN = {  # the page's --set mismatch.* of the example
    "mass_cart1_kg": 1.2,
    "mass_cart2_kg": 0.8,
    "spring_stiffness_n_per_m": 0.8,
    "coulomb_cart1_n": 1.2,
    "coulomb_cart2_n": 1.2,
}


def test_the_example_log_is_what_the_documented_command_writes_and_says_it_is_synthetic(tmp_path):
    sets = [a for k, v in HIDDEN.items() for a in ("--set", f"mismatch.{k}={v}")]
    path = tmp_path / "again.csv"
    assert cli.main(["excite", "--play", "testbed", *sets, "--duration-s", "20", "--log", str(path), "--quiet"]) == 0
    shipped, again = rig_log.read(EXAMPLE), rig_log.read(path)
    np.testing.assert_allclose(again.u_v, shipped.u_v, rtol=0, atol=1e-12)
    differ = np.abs(again.counts() - shipped.counts()) > 0  # a count may round the other way on another CPU
    assert differ.mean() < 1e-3 and np.abs(again.counts() - shipped.counts()).max() <= 1
    assert shipped.notes[0].startswith("synthetic: simulated by fosc-mj excite --play testbed, not recorded on a rig")


@pytest.mark.slow
def test_the_tutorials_identify_recovers_the_example_rig(tmp_path):
    truth = engine_params(SCENARIOS["testbed"].plant, HIDDEN, {})
    out = tmp_path / "twin.toml"
    known = "mass_cart1_kg=1.2468,mass_cart2_kg=1.67288"  # the page's weighed masses
    assert known == f"mass_cart1_kg={truth.mass_cart1_kg:.6g},mass_cart2_kg={truth.mass_cart2_kg:.6g}"
    assert cli.main(["identify", str(EXAMPLE), "--known", known, "--out", str(out), "--quiet"]) == 0
    estimated, true = quantities_of(load_toml(str(out)).plant), quantities_of(truth)
    for name, value in true.items():
        assert estimated[name] == pytest.approx(value, rel=0.01), name
    assert cli.main(["run", str(out), "--duration-s", "2", "--quiet"]) == 0
