"""Every scenario x controller (soft and hard stiction), every effect and one recording give the
numbers pinned in tests/golden/: bit for bit on the machine that wrote them (its fingerprint,
tests/golden/machine.json), within the stated tolerance (tests/golden.py) anywhere, and bit for
bit under other BLAS kernels, which no shipped number may depend on."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from fosc_mj.machine import fingerprint
from tests import golden

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def pinned() -> dict:
    return json.loads(golden.GOLDEN_FILE.read_text())


@pytest.fixture(scope="module")
def series() -> dict:
    return golden.recording_series()


@pytest.fixture(scope="module")
def current(series) -> dict:
    return json.loads(json.dumps(golden.collect(series)))  # the same JSON round trip as the pinned file


@pytest.fixture(scope="module")
def elsewhere() -> list[str]:
    """How this machine differs from the one that wrote the golden files (empty: the same one)."""
    return golden.machine_differences(json.loads(golden.MACHINE_FILE.read_text()), fingerprint())


def _bit_for_bit_here(elsewhere: list[str]) -> None:
    if elsewhere:
        pytest.skip("golden files written on another machine (" + "; ".join(elsewhere) + "): compared within tolerance")


@pytest.mark.slow
def test_every_run_gives_the_pinned_metrics_bit_for_bit(pinned, current, elsewhere):
    _bit_for_bit_here(elsewhere)
    changed = golden.run_differences(pinned["runs"], current["runs"], exact=True)
    assert not changed, "\n".join(changed[:20])


@pytest.mark.slow
def test_the_recording_holds_the_pinned_series_bit_for_bit(pinned, current, elsewhere):
    _bit_for_bit_here(elsewhere)
    assert current["recording"] == pinned["recording"]


@pytest.mark.slow
def test_every_run_gives_the_pinned_metrics_within_tolerance(pinned, current):
    changed = golden.run_differences(pinned["runs"], current["runs"], exact=False)
    assert not changed, "\n".join(changed[:20])


@pytest.mark.slow
def test_the_recording_holds_the_pinned_series_within_tolerance(series):
    pinned = golden.load_series()
    changed = golden.series_differences(pinned, golden.thinned(series))
    assert not changed, "\n".join(changed[:20])
    assert sum(v.size for _, v in pinned.values()) > 2_000  # every column of every series is there


def _sixth_digit(value: float) -> float:
    """`value` with one unit added in its sixth significant digit (41.2345 -> 41.2346)."""
    return value + 10.0 ** (math.floor(math.log10(abs(value))) - 5)


def _changed(gain: str):
    """The paper's experiment with one ARC or LQR-I gain changed in its sixth digit."""
    from fosc_mj.scenario import SCENARIOS

    paper = SCENARIOS["paper"]
    if gain == "arc.k1":
        return "paper/arc/soft", paper.replace(arc=dataclasses.replace(paper.arc, k1=_sixth_digit(paper.arc.k1)))
    q = list(paper.lqr.q_state)
    q[0] = _sixth_digit(q[0])
    return "paper/lqr/soft", paper.replace(lqr=dataclasses.replace(paper.lqr, q_state=tuple(q)))


@pytest.mark.parametrize("gain", ["arc.k1", "lqr.q_state[0]"])
def test_the_tolerance_fails_a_gain_changed_in_its_sixth_digit(pinned, gain):
    name, scenario = _changed(gain)
    changed = {name: golden._run(scenario, name.split("/")[1])}
    differences = golden.run_differences({name: pinned["runs"][name]}, changed, exact=False)
    assert any(d.startswith(f"{name}.e_rms_m") for d in differences), differences


@pytest.mark.slow
def test_no_golden_number_depends_on_the_blas_kernels(current, tmp_path):
    """In a child process with OpenBLAS's kernels for another CPU, every number holds bit for bit."""
    core = "Sandybridge" if os.environ.get("OPENBLAS_CORETYPE") == "Prescott" else "Prescott"
    env = {**os.environ, "OPENBLAS_CORETYPE": core}
    out_file = tmp_path / "other_kernels.json"
    command = [sys.executable, "-m", "tests.golden", "--out", str(out_file)]
    done = subprocess.run(command, cwd=ROOT, env=env, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    other = json.loads(out_file.read_text())
    assert other["machine"]["blas_numpy"] != fingerprint()["blas_numpy"]  # the kernels did change
    changed = golden.run_differences(current["runs"], other["runs"], exact=True)
    changed += [f"recording {e}" for e in current["recording"] if current["recording"][e] != other["recording"][e]]
    assert not changed, "\n".join(changed[:20])
