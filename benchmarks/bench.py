"""`make bench`: costs measured side by side in one process, printed as ratios and saved as JSON.

    python -m benchmarks.bench [--smoke] [--json PATH] [--docs PAGE.md]

--smoke runs tiny sizes (the test suite uses it so the script cannot rot); its numbers mean nothing.
--docs also rewrites the figures table of PAGE.md (docs/performance.md: the block between
`<!-- make bench: figures -->` and `<!-- end -->`) from this run.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from fosc_mj.catalog.controllers import build_controller
from fosc_mj.errors import FoscError
from fosc_mj.plant.builder import build_plant
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import Scenario
from fosc_mj.sim.simulation import Simulation

LONG_RUN_S = 600.0  # the long recording measured beside the 20 s one
LONG_REPEATS = 3  # rounds of the long run (each: unrecorded, written at the end, streamed, floor)
DOCS_BLOCK = ("<!-- make bench: figures -->", "<!-- end -->")  # where --docs writes the table
DOCS_START = re.compile(r"^<!-- make bench: ([a-z0-9_]+) -->$")  # report.blocks finds blocks by it


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def measure(duration_s: float, repeats: int, long_s: float, long_repeats: int) -> dict[str, object]:
    load_start = os.getloadavg()[0]  # the 1-minute load: how shared the machine was
    scenario = Scenario().replace(duration_s=duration_s)
    workdir = Path(tempfile.mkdtemp(prefix="fosc-mj-bench-"))
    rrd = workdir / "bench.rrd"
    baseline = run_scenario(scenario)  # warm-up: kernel and native caches; the run the floors write

    # the sweep first, from a process that has written no recording yet, as `fosc-mj stress` runs
    # it (its workers fork; after rerun-sdk has run here they would start
    # fresh: fosc_mj.experiments.parallel.pool_context)
    from fosc_mj.experiments import stress

    axes = [stress.parse_axis("mismatch.coulomb_cart1_n=0.8:1.2")]
    n_runs = 8 * max(2, repeats)
    serial_s = _median_time(lambda: stress.sweep(scenario, axes, ("arc",), samples=n_runs, seed=0, workers=1), 1)
    workers = os.cpu_count() or 1
    parallel_s = _median_time(
        lambda: stress.sweep(scenario, axes, ("arc",), samples=n_runs, seed=0, workers=workers), 1
    )

    # the benchmark's runs on the same pool: held-out cases x soft, hard stiction x every controller
    from fosc_mj.experiments import benchmark
    from fosc_mj.scenario import cases as case_sets

    bench_jobs = benchmark.jobs_of(case_sets.drawn(scenario, 2, case_sets.TEST_SEED), benchmark.DEFAULT_CONTROLLERS)
    benchmark_s = _median_time(lambda: benchmark.run(bench_jobs, workers=workers), 1)

    baseline.save_recording(rrd)  # and rerun's first use
    costs = {
        length: recording_costs(length, n, workdir) for length, n in ((duration_s, repeats), (long_s, long_repeats))
    }
    short = costs[duration_s]
    unrecorded, recorded, streamed_s = short["unrecorded_s"], short["write_at_end_s"], short["streamed_save_s"]
    size = short["recording_size_bytes"]
    python_unrecorded, python_recorded = _python_path_recording(scenario, rrd, repeats)
    floor_buffers_s, floor_blueprint_s = _rerun_floors(baseline.result, workdir, repeats)
    extra_over_floor = {}
    for length, c in costs.items():
        extra_over_floor[f"{length:g}s"] = {
            "streamed_save": (c["streamed_save_s"] - c["unrecorded_s"]) / c["floor_s"],
            "write_at_end": (c["write_at_end_s"] - c["unrecorded_s"]) / c["floor_s"],
        }
    long = costs[long_s]
    # the short run's floor scaled to the long run's rows (the SDK's cost is linear in rows at this chunk size)
    scaled_floor_s = short["floor_s"] * long_s / duration_s

    # the loop itself (Simulation.run: callback, controller, buffers) against a bare mj_step of the
    # same compiled model, with the motor driven so that the carts slide as in the closed loop
    plant = build_plant(scenario)
    steps = round(duration_s / plant.model.opt.timestep)

    def bare():
        plant.reset()
        plant.data.ctrl[plant.motor_index] = 1.0
        mujoco.mj_step(plant.model, plant.data, steps)

    bare_s = _median_time(bare, repeats)
    loops = {}
    for path in (True, False):
        ctrl = build_controller(scenario, "arc")
        sim = Simulation(plant, ctrl, scenario.reference, duration_s=duration_s, native=path)
        loops[path] = statistics.median(sim.run().wall_time_s for _ in range(repeats))
    sensing_cost = _sensing_cost(duration_s, repeats)

    from benchmarks import scipy_peer

    peer_repeats = 1 if duration_s < 1 else 3
    peers = []  # the peer is deterministic: the timed runs' result is the one to report
    peer_s = _median_time(lambda: peers.append(scipy_peer.simulate(scenario, rtol=1e-3, atol=1e-6)), peer_repeats)
    peer = peers[-1]
    ours = baseline.metrics

    cold_repeats = 1 if duration_s < 1 else 3
    cold_s = _median_time(lambda: _cold_run(workdir, duration_s), cold_repeats)
    save = ("--save", str(workdir / "cold.rrd"))
    cold_save_s = _median_time(lambda: _cold_run(workdir, duration_s, *save), cold_repeats)
    return {
        "duration_s": duration_s,
        "repeats": repeats,
        "cpu_count": os.cpu_count() or 1,
        "load_average_start": load_start,
        "recording_extra_over_floor": extra_over_floor,
        "recording_costs": {f"{length:g}s": c for length, c in costs.items()},
        "long_run_extra_over_scaled_short_floor": {
            "streamed_save": (long["streamed_save_s"] - long["unrecorded_s"]) / scaled_floor_s,
            "write_at_end": (long["write_at_end_s"] - long["unrecorded_s"]) / scaled_floor_s,
        },
        "closed_loop_over_bare_step": loops[True] / bare_s,
        "python_loop_over_bare_step": loops[False] / bare_s,
        "encoder_kalman_over_exact_sensing": sensing_cost,
        "closed_loop_us_per_step": 1e6 * loops[True] / steps,
        "python_loop_us_per_step": 1e6 * loops[False] / steps,
        "bare_mj_step_us_per_step": 1e6 * bare_s / steps,
        "recorded_over_unrecorded": recorded / unrecorded,
        "streamed_save_over_unrecorded": streamed_s / unrecorded,
        "recording_size_bytes": size,
        "python_path_recorded_over_unrecorded": python_recorded / python_unrecorded,
        "rerun_floor_buffers_over_unrecorded": 1 + floor_buffers_s / unrecorded,
        "rerun_floor_blueprint_over_unrecorded": 1 + floor_blueprint_s / unrecorded,
        "unrecorded_run_s": unrecorded,
        "recorded_run_s": recorded,
        "scipy_solve_ivp_over_fosc_mj_run": peer_s / unrecorded,
        "scipy_solve_ivp_run_s": peer_s,
        "scipy_rhs_evaluations": peer.rhs_evaluations,
        "scipy_e_rms_m": float(np.sqrt(np.mean(peer.tracking_error_m**2))),
        "fosc_mj_e_rms_m": ours.e_rms_m,
        "sweep_serial_runs_per_s": n_runs / serial_s,
        "sweep_parallel_runs_per_s": n_runs / parallel_s,
        "sweep_workers": workers,
        "sweep_scaling": serial_s / parallel_s,
        "benchmark_runs_per_s": len(bench_jobs) / benchmark_s,
        # the share of the cores' bare-step limit the sweep reaches: runs/s x (steps x bare-step
        # time) / workers, 1.0 when each worker does nothing but mj_step
        "sweep_over_bare_step_limit": (n_runs / parallel_s) * bare_s / workers,
        # that share as the product of what bounds it: the loop's own work per step (controller,
        # sensing, buffers), a run's setup around its loop (model, reference table, metrics), the
        # pool's scaling over serial
        "sweep_share_loop": bare_s / loops[True],
        "sweep_share_run_setup": loops[True] * n_runs / serial_s,
        "sweep_share_pool": serial_s / (parallel_s * workers),
        "cold_fosc_mj_run_s": cold_s,
        "cold_fosc_mj_run_save_s": cold_save_s,
        "cli_run_save_over_cli_run": cold_save_s / cold_s,
    }


def _sensing_cost(duration_s: float, repeats: int) -> float:
    """The compiled loop's time on `testbed` (encoders, the Kalman filter) over its time on the same
    scenario with exact sensing; the runs alternate, and the ratio is of the medians."""
    from fosc_mj.plant.sensing import Sensing
    from fosc_mj.scenario import SCENARIOS
    from fosc_mj.sim.sensing import SensingStage

    scenario = SCENARIOS["testbed"].replace(duration_s=duration_s)
    plant = build_plant(scenario)

    def once(sensing: Sensing) -> float:
        stage = None if sensing.exact else SensingStage(sensing, scenario.plant, scenario.control_period_s)
        ctrl = build_controller(scenario, "arc")
        sim = Simulation(plant, ctrl, scenario.reference, duration_s=duration_s, sensing=stage, native=True)
        return sim.run().wall_time_s

    times: dict[bool, list[float]] = {True: [], False: []}
    for _ in range(max(3, repeats)):
        for exact in (True, False):
            times[exact].append(once(Sensing() if exact else scenario.sensing))
    return statistics.median(times[False]) / statistics.median(times[True])


def recording_costs(duration_s: float, repeats: int, workdir: Path) -> dict[str, float]:
    """Side by side, in rounds (one of each per round, so that a load change hits all four): the
    unrecorded run, the run written at the end (`save_recording`), the run streamed to a file while
    it goes (`fosc-mj run --save`) and the floor: rerun-sdk's most direct writer for the same rows.
    Medians over `repeats` rounds, seconds; `extra_over_floor` = (recorded - unrecorded) / floor."""
    from fosc_mj.run.single import lyapunov_rate, theta_reference
    from fosc_mj.viz.live import FILE_CHUNK_S, LiveSink, LiveStream

    scenario = Scenario().replace(duration_s=duration_s)
    rrd = workdir / f"costs_{duration_s:g}.rrd"
    lyapunov = lyapunov_rate(scenario, "arc")
    result = run_scenario(scenario).result

    def streamed():
        stream = LiveStream(LiveSink(save_path=str(rrd), chunk_s=FILE_CHUNK_S), lyapunov=lyapunov)
        run = run_scenario(scenario, progress=stream)
        stream.finish(run.result, run.provenance(), theta_reference(scenario))

    kinds = {
        "unrecorded_s": lambda: run_scenario(scenario),
        "write_at_end_s": lambda: run_scenario(scenario).save_recording(rrd),
        "streamed_save_s": streamed,
        "floor_s": lambda: _raw_buffers(result, workdir / "floor.rrd"),
    }
    times: dict[str, list[float]] = {kind: [] for kind in kinds}
    sizes = []
    for _ in range(repeats):
        for kind, fn in kinds.items():
            rrd.unlink(missing_ok=True)  # every kind writes a new file (no old one to delete in its time)
            (workdir / "floor.rrd").unlink(missing_ok=True)
            times[kind].append(_median_time(fn, 1))
            if kind == "streamed_save_s":
                sizes.append(rrd.stat().st_size)
    out = {kind: statistics.median(values) for kind, values in times.items()}
    out["recording_size_bytes"] = sizes[-1]
    out["floor_one_chunk_s"] = _median_time(lambda: _raw_buffers(result, workdir / "floor.rrd", chunk_rows=None), 1)
    return out


def _raw_buffers(result, path: Path, chunk_rows: int | None = -1) -> None:
    """The run's raw buffers (all 26 columns) as one entity through rerun-sdk's most direct writer,
    `ChunkStore.write_rrd` (no stream, no blueprint, no scene, no properties), in chunks of the
    recording writer's size (`chunk_rows=None`: one chunk, whatever the length)."""
    import rerun as rr
    from rerun.chunk import Chunk, ChunkStore

    from fosc_mj.viz.recording import CHUNK_ROWS

    step = CHUNK_ROWS if chunk_rows == -1 else (chunk_rows or max(1, result.samples))
    buffers = np.column_stack([result.ref, result.x, result.u_v, result.u_command_v, result.signals])
    chunks = [
        Chunk.from_columns(
            "/buffers",
            indexes=[rr.TimeColumn("sim_time", duration=result.t_s[i : i + step])],
            columns=rr.Scalars.columns(scalars=buffers[i : i + step]),
        )
        for i in range(0, result.samples, step)
    ]
    ChunkStore.from_chunks(chunks).write_rrd(path, application_id="fosc_mj", recording_id="f")


def _python_path_recording(scenario: Scenario, rrd: Path, repeats: int) -> tuple[float, float]:
    """Unrecorded and recorded run (seconds) on the Python reference loop (FOSC_MJ_NATIVE=0): the
    loop the 10 % recording budget was first set against."""
    previous = os.environ.get("FOSC_MJ_NATIVE")
    os.environ["FOSC_MJ_NATIVE"] = "0"
    try:
        unrecorded = _median_time(lambda: run_scenario(scenario), repeats)
        recorded = _median_time(lambda: run_scenario(scenario).save_recording(rrd), repeats)
    finally:
        if previous is None:
            os.environ.pop("FOSC_MJ_NATIVE")
        else:
            os.environ["FOSC_MJ_NATIVE"] = previous
    return unrecorded, recorded


def _rerun_floors(result, workdir: Path, repeats: int) -> tuple[float, float]:
    """What rerun-sdk needs before any fosc-mj code (seconds): the run's raw buffers as one entity
    through the SDK's most direct writer (`ChunkStore.write_rrd`: no stream, no blueprint, no
    scene, no properties), and an empty recording that carries only the run's blueprint."""
    import rerun as rr
    from rerun.chunk import Chunk, ChunkStore

    from fosc_mj.viz.blueprint import blueprint

    buffers = np.column_stack([result.ref, result.x, result.u_v, result.u_command_v, result.signals])
    index = [rr.TimeColumn("sim_time", duration=result.t_s)]

    def raw_buffers():
        chunk = Chunk.from_columns("/buffers", indexes=index, columns=rr.Scalars.columns(scalars=buffers))
        ChunkStore.from_chunks([chunk]).write_rrd(workdir / "floor.rrd", application_id="fosc_mj", recording_id="f")

    layout = blueprint(result.signal_names)

    def blueprint_only():
        rec = rr.RecordingStream("fosc_mj")
        rec.save(workdir / "floor.rrd", default_blueprint=layout)
        rec.flush()
        rec.disconnect()

    return _median_time(raw_buffers, repeats), _median_time(blueprint_only, repeats)


def _cold_run(workdir: Path, duration_s: float, *extra: str) -> None:
    """`fosc-mj run` in a fresh interpreter, imports included (the caches are warm)."""
    cmd = [sys.executable, "-m", "fosc_mj", "run", "--quiet", "--duration-s", str(duration_s)]
    cmd += ["--metrics", str(workdir / "cold.json"), *extra]
    subprocess.run(cmd, check=True, capture_output=True, env=os.environ | {"RERUN_ANALYTICS": "0"})


def _flat(figures: dict, prefix: str = ""):
    for key, value in figures.items():
        if isinstance(value, dict):
            yield from _flat(value, f"{prefix}{key}.")
        else:
            yield f"{prefix}{key}", value


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench", description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="tiny sizes, to check the script runs")
    parser.add_argument("--json", metavar="PATH", default="runs/bench.json", help="where to write the figures")
    parser.add_argument("--docs", metavar="PAGE.md", help="also rewrite the figures table of this page")
    args = parser.parse_args(argv)
    page = Path(args.docs) if args.docs else None
    if page is not None:  # refused before anything runs: a page without the block
        replace_block(page.read_text(encoding="utf-8"), "", str(page))
    figures = measure(0.2, 1, 0.4, 1) if args.smoke else measure(20.0, 5, LONG_RUN_S, LONG_REPEATS)
    width = max(map(len, figures))
    for key, value in _flat(figures):
        print(f"{key:{width}s} {value:.4g}" if isinstance(value, float) else f"{key:{width}s} {value}")
    path = Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(figures, indent=2) + "\n")
    print(f"written to {path}")
    if page is not None:
        page.write_text(replace_block(page.read_text(encoding="utf-8"), docs_table(figures), str(page)), "utf-8")
        print(f"figures table rewritten in {page}")
    return 0


def write_figures(figures: dict, table: str, json_path: str, page: Path | None, name: str) -> None:
    """Print `table`, write `figures` as JSON to `json_path`, and rewrite the `name` block of
    `page` (if given) with `table`: how every `make bench*` script ends."""
    print(table)
    path = Path(json_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(figures, indent=2) + "\n")
    print(f"written to {path}")
    if page is not None:
        page.write_text(replace_block(page.read_text(encoding="utf-8"), table, str(page), name), encoding="utf-8")
        print(f"{name} block rewritten in {page}")


def replace_block(text: str, body: str, where: str, name: str = "figures") -> str:
    """`text` with the `make bench: NAME` block's body replaced by `body` ("": only check the
    block is there)."""
    from fosc_mj.experiments.report.blocks import find_blocks, replace_blocks

    if name not in {b.name for b in find_blocks(text, where, DOCS_START)}:
        start, end = DOCS_BLOCK
        start = start.replace("figures", name)
        raise FoscError(f"{where} has no {start} ... {end} block; allowed: a page holding one")
    return replace_blocks(text, {name: body}, where, DOCS_START) if body else text


def docs_table(f: dict) -> str:
    """The figures table of docs/performance.md from `measure`'s figures."""
    long_key = max(f["recording_extra_over_floor"], key=lambda k: float(k.removesuffix("s")))  # "600s"
    long = f["recording_extra_over_floor"][long_key]
    rows = [
        (
            "closed-loop ARC per 1 ms step (compiled) / bare `mj_step` of the same model",
            f"{f['closed_loop_us_per_step']:.2f} / {f['bare_mj_step_us_per_step']:.2f} us = "
            f"**{f['closed_loop_over_bare_step']:.2f}x**",
            "<= 1.5x",
        ),
        (
            "the Python reference path per step / bare step",
            f"{f['python_loop_us_per_step']:.1f} us = {f['python_loop_over_bare_step']:.1f}x",
            "",
        ),
        (
            "`testbed` with its encoders and Kalman filter / the same with exact sensing (compiled)",
            f"**{f['encoder_kalman_over_exact_sensing']:.2f}x**",
            "<= 1.3x",
        ),
        (
            "`scipy.integrate.solve_ivp` (RK45, rtol 1e-3, tanh friction, the same ArcController continuous)"
            " / `fosc-mj` run",
            f"{f['scipy_solve_ivp_run_s']:.2f} s / {f['unrecorded_run_s']:.3f} s = "
            f"**{f['scipy_solve_ivp_over_fosc_mj_run']:.0f}x** (RMS z1 {f['scipy_e_rms_m'] * 1e3:.3f} / "
            f"{f['fosc_mj_e_rms_m'] * 1e3:.3f} mm)",
            ">= 3x",
        ),
        (
            f"sweep of 20 s ARC runs, serial / {f['sweep_workers']} workers",
            f"{f['sweep_serial_runs_per_s']:.1f} / **{f['sweep_parallel_runs_per_s']:.1f} runs/s** "
            f"(scaling {f['sweep_scaling']:.2f})",
            ">= 10 runs/s, >= 1.7x",
        ),
        (
            f"`fosc-mj benchmark`'s runs (every controller, soft and hard stiction), {f['sweep_workers']} workers",
            f"**{f['benchmark_runs_per_s']:.1f} runs/s**",
            "40 cases x 7 controllers x 2 in <= 3 min",
        ),
        (
            "the sweep's share of the bare-step limit: runs/s x 20,000 steps x bare step / workers",
            f"**{f['sweep_over_bare_step_limit']:.2f}**",
            "(goal >= 0.85)",
        ),
        (
            "that share = bare step / closed-loop step x loop / whole run x pool scaling / workers",
            f"{f['sweep_share_loop']:.2f} x {f['sweep_share_run_setup']:.2f} x {f['sweep_share_pool']:.2f}",
            "",
        ),
        (
            "a cold `fosc-mj run` of the default scenario, imports included (caches warm)",
            f"**{f['cold_fosc_mj_run_s']:.2f} s**",
            "< 3 s",
        ),
        (
            "recorded run / unrecorded run (whole run written at the end)",
            f"{f['recorded_over_unrecorded']:.2f} (the .rrd: {f['recording_size_bytes'] / 1e6:.1f} MB)",
            "<= 1.10x",
        ),
        (
            "`fosc-mj run --save` / unrecorded run (written in 10 s chunks while running)",
            f"{f['streamed_save_over_unrecorded']:.2f}",
            "",
        ),
        (
            "the same recorded / unrecorded, on the Python reference loop",
            f"{f['python_path_recorded_over_unrecorded']:.3f}",
            "",
        ),
        (
            "floor: the raw buffers alone through rerun-sdk's most direct writer / unrecorded run",
            f"{f['rerun_floor_buffers_over_unrecorded']:.2f}",
            "",
        ),
        (
            "floor: an empty recording carrying only the blueprint / unrecorded run",
            f"{f['rerun_floor_blueprint_over_unrecorded']:.2f}",
            "",
        ),
        (
            f"a {long_key.removesuffix('s')} s run's recording: its extra time over the floor's, written at the end"
            " / streamed",
            f"{long['write_at_end']:.2f} / {long['streamed_save']:.2f}",
            "<= 1.5x",
        ),
        (
            "cold `fosc-mj run --save` / cold `fosc-mj run`",
            f"{f['cli_run_save_over_cli_run']:.1f} "
            f"({f['cold_fosc_mj_run_save_s']:.2f} / {f['cold_fosc_mj_run_s']:.2f} s)",
            "",
        ),
    ]
    machine = f"{f['cpu_count']} cores, load average {f['load_average_start']:.1f} at the start"
    lines = [f"{f['duration_s']:g} s runs, median of {f['repeats']}; {machine}:", "", "| figure | value | target |"]
    lines.append("|---|---|---|")
    lines += [f"| {a} | {b} | {c} |" for a, b, c in rows]
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
