"""The benchmark script runs (smoke sizes) and produces every figure; its numbers are not asserted."""

from __future__ import annotations

import json

from fosc_mj.study import bench


def test_bench_smoke_produces_every_figure(tmp_path):
    out = tmp_path / "bench.json"
    assert bench.main(["--smoke", "--json", str(out)]) == 0
    figures = json.loads(out.read_text())
    keys = (
        "closed_loop_over_bare_step",
        "python_loop_over_bare_step",
        "recorded_over_unrecorded",
        "streamed_save_over_unrecorded",
        "recording_size_bytes",
        "python_path_recorded_over_unrecorded",
        "rerun_floor_buffers_over_unrecorded",
        "rerun_floor_blueprint_over_unrecorded",
        "scipy_solve_ivp_over_fosc_mj_run",
        "scipy_e_rms_m",
        "fosc_mj_e_rms_m",
        "sweep_serial_runs_per_s",
        "sweep_parallel_runs_per_s",
        "sweep_scaling",
        "cold_fosc_mj_run_s",
    )
    for key in keys:
        assert figures[key] > 0, key


def test_the_scipy_peer_is_the_same_closed_loop_to_its_accuracy():
    """The bench's solve_ivp peer must track like `fosc-mj run`, or the speed ratio compares unlike things."""
    import numpy as np

    from fosc_mj.study import scipy_peer
    from fosc_mj.study.runner import run_scenario
    from fosc_mj.study.scenario import Scenario

    scenario = Scenario().replace(duration_s=3.0)
    peer = scipy_peer.simulate(scenario, rtol=1e-3, atol=1e-6)
    ours = run_scenario(scenario).result
    assert peer.success and peer.x.shape == ours.x.shape
    assert np.max(np.abs(peer.x[:, 0] - ours.x[:, 0])) < 2e-4  # both follow the 40 mm moves
    rms = [float(np.sqrt(np.mean(e**2))) for e in (peer.tracking_error_m, ours.tracking_error_m)]
    assert 0.5 < rms[0] / rms[1] < 2.0
