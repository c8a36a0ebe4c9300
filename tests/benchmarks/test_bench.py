"""The benchmark script runs (smoke sizes) and produces every figure; its numbers are not asserted."""

from __future__ import annotations

import json

import pytest

from benchmarks import bench


@pytest.mark.slow
def test_bench_smoke_produces_every_figure_and_rewrites_only_the_docs_block(tmp_path):
    out = tmp_path / "bench.json"
    page = tmp_path / "performance.md"
    start, end = bench.DOCS_BLOCK
    page.write_text(f"# before\n\n{start}\nold table\n{end}\n\nafter\n", encoding="utf-8")
    assert bench.main(["--smoke", "--json", str(out), "--docs", str(page)]) == 0
    figures = json.loads(out.read_text())
    text = page.read_text(encoding="utf-8")
    assert text.startswith(f"# before\n\n{start}\n") and text.endswith(f"\n{end}\n\nafter\n")
    assert "old table" not in text and bench.docs_table(figures) in text
    assert f"{figures['closed_loop_over_bare_step']:.2f}x" in text and f"{figures['cpu_count']} cores" in text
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
        "sweep_over_bare_step_limit",
        "benchmark_runs_per_s",
        "cold_fosc_mj_run_s",
    )
    for key in keys:
        assert figures[key] > 0, key
    parts = figures["sweep_share_loop"] * figures["sweep_share_run_setup"] * figures["sweep_share_pool"]
    assert abs(parts - figures["sweep_over_bare_step_limit"]) < 1e-9 * parts  # the share, factored
    extra = figures["recording_extra_over_floor"]  # the short and the long run, both recorded paths
    assert len(extra) == 2 and all(set(v) == {"streamed_save", "write_at_end"} for v in extra.values())


def test_a_docs_page_without_the_figures_block_is_refused_before_anything_runs(tmp_path):
    import pytest

    from fosc_mj.errors import FoscError

    page = tmp_path / "page.md"
    page.write_text("no block here\n", encoding="utf-8")
    with pytest.raises(FoscError, match="has no <!-- make bench: figures --> ... <!-- end --> block"):
        bench.main(["--smoke", "--json", str(tmp_path / "b.json"), "--docs", str(page)])
    assert not (tmp_path / "b.json").exists()


def test_the_scipy_peer_is_the_same_closed_loop_to_its_accuracy():
    """The bench's solve_ivp peer must track like `fosc-mj run`, or the speed ratio compares unlike things."""
    import numpy as np

    from benchmarks import scipy_peer
    from fosc_mj.run.single import run_scenario
    from fosc_mj.scenario import Scenario

    scenario = Scenario().replace(duration_s=3.0)
    peer = scipy_peer.simulate(scenario, rtol=1e-3, atol=1e-6)
    ours = run_scenario(scenario).result
    assert peer.success and peer.x.shape == ours.x.shape
    assert np.max(np.abs(peer.x[:, 0] - ours.x[:, 0])) < 2e-4  # both follow the 40 mm moves
    rms = [float(np.sqrt(np.mean(e**2))) for e in (peer.tracking_error_m, ours.tracking_error_m)]
    assert 0.5 < rms[0] / rms[1] < 2.0


def test_the_recording_writer_sends_what_rerun_sdks_own_builders_give():
    """The writer builds its arrow columns itself (one copy, no per-row partitions) for the speed the
    bench measures; every column, index and descriptor must equal what rerun-sdk's builders give."""
    import numpy as np
    import rerun as rr

    from fosc_mj.run.single import lyapunov_rate, run_scenario
    from fosc_mj.scenario import Scenario
    from fosc_mj.viz import recording

    scenario = Scenario().replace(duration_s=0.5)
    result = run_scenario(scenario).result
    sent = []

    class Capture:
        def log(self, *args, **kwargs):
            pass

        def send_columns(self, entity, *, indexes, columns):
            sent.append(
                (
                    entity,
                    [i.as_arrow_array() for i in indexes],
                    [(c.component_descriptor(), c.as_arrow_array()) for c in columns],
                )
            )

    recording.send_rows(Capture(), result, 100, 400, lyapunov=lyapunov_rate(scenario, "arc"), geometry={}, first=False)
    rows = slice(100, 400)
    times = rr.TimeColumn(recording.TIMELINE, duration=result.t_s[rows]).as_arrow_array()
    by_entity = {entity: (index, columns) for entity, index, columns in sent}
    for s in recording.series(result, lyapunov_rate(scenario, "arc")):
        index, columns = by_entity.pop(s.entity)
        assert index[0].equals(times)
        (want,) = rr.Scalars.columns(scalars=np.column_stack(s.columns(result, rows)))
        assert columns[0][0] == want.component_descriptor()
        assert columns[0][1].equals(want.as_arrow_array()) and columns[0][1].type == want.as_arrow_array().type
    stride = 20  # 50 Hz at 1 kHz
    scene = slice(100, 400, stride)
    t, n = result.t_s[scene], len(result.t_s[scene])
    p1 = np.column_stack([result.x[scene, 0], np.zeros(n), np.full(n, 0.03)])
    p2 = np.column_stack([0.2 + result.x[scene, 2], np.zeros(n), np.full(n, 0.03)])
    strips = np.stack([p1 + [0.04, 0, 0], p2 - [0.05, 0, 0]], axis=1)
    want = {
        "/world/cart1": rr.Transform3D.columns(translation=p1),
        "/world/cart2": rr.Transform3D.columns(translation=p2),
        "/world/spring": rr.LineStrips3D.columns(strips=strips, colors=np.tile([51, 179, 77], (n, 1))).partition(
            [1] * n
        ),
    }
    assert sorted(by_entity) == sorted(want)
    scene_times = rr.TimeColumn(recording.TIMELINE, duration=t).as_arrow_array()
    for entity, columns in want.items():
        index, got = by_entity[entity]
        assert index[0].equals(scene_times)
        assert [d for d, _ in got] == [c.component_descriptor() for c in columns]
        for (_, array), column in zip(got, columns, strict=True):
            assert array.type == column.as_arrow_array().type and array.equals(column.as_arrow_array())
