"""Yao's indices checked against values computed by hand on small synthetic signals."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from fosc_mj.errors import ConfigError
from fosc_mj.sim import metrics
from fosc_mj.sim.result import SimulationResult


def synthetic(e, u, u_command=None, period=0.5) -> SimulationResult:
    n = len(e)
    t = np.arange(n) * period
    x = np.zeros((n, 4))
    x[:, 0] = e  # y_d = 0, so z1 = y1
    return SimulationResult(
        controller="test",
        signal_names=("theta_hat_b1",),
        t_s=t,
        x=x,
        ref=np.zeros((n, 5)),
        u_command_v=np.asarray(u if u_command is None else u_command, float),
        u_v=np.asarray(u, float),
        signals=np.array([[0.5]] * n),
        voltage_limit_v=6.0,
        control_period_s=period,
        steps=n,
    )


def test_indices_equal_hand_computed_values():
    r = synthetic(e=[0.0, 3.0, -4.0, 1.0], u=[1.0, 3.0, 3.0, -1.0], u_command=[1.0, 7.0, 3.0, -1.0])
    m = metrics.compute(r, final_window_s=1.0, theta_bounds=((0.0,), (1.0,)))
    assert m.e_rms_m == pytest.approx(math.sqrt((0 + 9 + 16 + 1) / 4))
    assert m.e_max_m == 4.0
    assert m.e_final_max_m == 4.0  # t = 1.0, 1.5 are inside the last 1 s (t_end = 1.5)
    assert m.u_rms_v == pytest.approx(math.sqrt((1 + 9 + 9 + 1) / 4))
    assert m.u_max_v == 3.0
    # delta u = (2, 0, -4): L2 = sqrt(20/3); c_u = L2[delta u] / L2[u]
    assert m.c_u == pytest.approx(math.sqrt(20 / 3) / math.sqrt(20 / 4))
    assert m.saturation_fraction == 0.25
    assert m.theta_hat_in_bounds is True
    assert m.sim_time_s == 2.0
    assert list(m.to_dict()) == list(metrics.METRIC_KEYS)


def test_theta_hat_out_of_bounds_is_reported():
    r = synthetic(e=[0.0, 1.0], u=[0.0, 0.0])
    assert metrics.compute(r, theta_bounds=((0.0,), (0.4,))).theta_hat_in_bounds is False


def test_metrics_json_has_no_nan_and_keeps_the_contract_keys(tmp_path):
    r = synthetic(e=[], u=[])
    path = metrics.write_json(metrics.compute(r), tmp_path / "m.json")
    data = json.loads(path.read_text())
    assert list(data) == [*metrics.METRIC_KEYS, "versions"]
    assert data["e_rms_m"] is None


def test_the_typed_metrics_are_the_json_contract_and_read_back_from_it(tmp_path):
    import dataclasses

    fields = [f.name for f in dataclasses.fields(metrics.Metrics)]
    assert fields[: len(metrics.METRIC_KEYS)] == list(metrics.METRIC_KEYS)  # the JSON keys, in order
    assert fields[len(metrics.METRIC_KEYS) :] == ["settling_time_s", "error"]  # settling only when asked
    r = synthetic(e=[0.0, 3.0, -4.0, 1.0], u=[1.0, 3.0, -3.0, 1.0])
    m = metrics.compute(r, final_window_s=1.0, settling_band_m=0.5)
    assert list(m.to_dict()) == [*metrics.METRIC_KEYS, "settling_time_s"]
    assert metrics.Metrics.from_dict(m.to_dict()) == m
    empty = metrics.compute(synthetic(e=[], u=[]))
    data = json.loads(metrics.write_json(empty, tmp_path / "m.json").read_text())
    back = metrics.Metrics.from_dict(data)  # JSON's nulls are NaN again; the vectors stay None
    assert math.isnan(back.e_rms_m) and back.theta_hat_final is None and back.settling_time_s is None
    assert back.to_dict().keys() == empty.to_dict().keys()
    failed = metrics.Metrics.failed("boom", final_window_s=5.0)
    assert failed.diverged and failed.outcome == "diverged" and failed.error == "boom"
    assert "error" not in failed.to_dict() and math.isnan(failed.e_final_max_m)


def test_unwritable_metrics_path_is_a_one_line_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(ConfigError, match="cannot write metrics"):
        metrics.write_json(metrics.compute(synthetic(e=[], u=[])), blocker / "m.json")


def _outcome(command, window_s=100.0, diverged=False) -> str:
    r = synthetic(e=[0.0] * len(command), u=np.clip(command, -6.0, 6.0), u_command=command)
    r.diverged = diverged
    return metrics.outcome(r, window_s)


def test_outcome_names_a_bang_bang_final_window_a_limit_cycle():
    bang = [7.0, 7.0, -7.0, -7.0, 7.0, 7.0]  # all saturated, reversing twice
    assert _outcome(bang) == "limit_cycle"
    # saturated but on one side only: pinned, not cycling (that is tracking badly, not a cycle)
    assert _outcome([7.0] * 6) == "tracking"
    # reversing but saturated in only half the window: not more than half, so tracking
    assert _outcome([7.0, 1.0, -7.0, 1.0, 7.0, 1.0]) == "tracking"
    # one reversal is a single swing, not a cycle
    assert _outcome([7.0, 7.0, 7.0, -7.0, -7.0, -7.0]) == "tracking"


def test_outcome_reads_the_final_window_only():
    early_cycle = [7.0, -7.0, 7.0, -7.0, 0.0, 0.0, 0.0, 0.0]  # period 0.5 s: the last 2 s are calm
    assert _outcome(early_cycle, window_s=2.0) == "tracking"
    assert _outcome(early_cycle[::-1], window_s=2.0) == "limit_cycle"


def test_outcome_diverged_wins_and_is_in_the_metrics():
    assert _outcome([0.0, 0.0], diverged=True) == "diverged"
    r = synthetic(e=[0.0, 1.0], u=[6.0, -6.0], u_command=[9.0, -9.0])
    m = metrics.compute(r, final_window_s=10.0)
    assert m.outcome in metrics.OUTCOMES and list(m.to_dict()) == list(metrics.METRIC_KEYS)
