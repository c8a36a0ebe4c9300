"""The benchmark script runs (smoke sizes) and produces every figure; its numbers are not asserted."""

from __future__ import annotations

import json

from fosc_mj import bench


def test_bench_smoke_produces_every_figure(tmp_path):
    out = tmp_path / "bench.json"
    assert bench.main(["--smoke", "--json", str(out)]) == 0
    figures = json.loads(out.read_text())
    keys = ("recorded_over_unrecorded", "recording_size_bytes", "closed_loop_over_bare_step", "sweep_scaling")
    for key in keys:
        assert figures[key] > 0
