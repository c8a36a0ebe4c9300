"""Stress sweeps: plans from a seed, identical tables whatever the worker count, failures recorded,
--resume runs only what is missing."""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import pytest

from fosc_mj.controllers.linear import LqrWeights
from fosc_mj.errors import ConfigError
from fosc_mj.experiments import stress
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import SCENARIOS

BASE = SCENARIOS["paper"].replace(duration_s=0.5)


def without_wall_time(rows):
    """Rows with the one value that differs from run to run (wall time) left out."""
    return [dataclasses.replace(r, metrics={k: v for k, v in r.metrics.items() if k != "wall_time_s"}) for r in rows]


def fosc(*args, cwd, env=None):
    return subprocess.run(
        [sys.executable, "-m", "fosc_mj", *args], capture_output=True, text=True, cwd=cwd, timeout=600, env=env
    )


def test_plans_grid_products_and_seeded_uniform_draws():
    grid = stress.plan(
        [stress.parse_axis("motor_lag.time_constant_s=0.001,0.01"), stress.parse_axis("delay.periods=1,2,3")], 1, 0
    )
    assert len(grid) == 6 and {p["delay.periods"] for p in grid} == {1.0, 2.0, 3.0}
    axis = stress.parse_axis("mismatch.spring_stiffness_n_per_m=0.5:2")
    a, b = stress.plan([axis], 50, 7), stress.plan([axis], 50, 7)
    assert a == b and all(0.5 <= p[axis.label] <= 2 for p in a) and len({p[axis.label] for p in a}) == 50


def test_serial_and_parallel_sweeps_give_identical_rows():
    axes = [stress.parse_axis("mismatch.coulomb_cart1_n=0.8:1.5")]
    serial = stress.sweep(BASE, axes, ("arc", "lqr"), samples=3, seed=2, workers=1)
    parallel = stress.sweep(BASE, axes, ("arc", "lqr"), samples=3, seed=2, workers=2)
    assert all(isinstance(r, stress.Row) and isinstance(r.metrics["diverged"], bool) for r in serial)
    assert without_wall_time(serial) == without_wall_time(parallel)


def test_a_run_that_raises_is_a_row_and_the_sweep_goes_on(monkeypatch):
    import fosc_mj.run.single as runner

    real = runner.run_scenario

    def flaky(scenario, controller=None, **kw):
        if controller == "lqr":
            raise RuntimeError("solver exploded")
        return real(scenario, controller, **kw)

    monkeypatch.setattr(runner, "run_scenario", flaky)
    rows = stress.sweep(BASE, [stress.parse_axis("delay.periods=1,2")], ("arc", "lqr"), samples=1, seed=0, workers=1)
    assert [r["controller"] for r in rows] == ["arc", "lqr", "arc", "lqr"]
    assert all(
        r["error"] == "RuntimeError: solver exploded" and r["diverged"] for r in rows if r["controller"] == "lqr"
    )
    assert all(r["error"] == "" and r["steps"] == 500 for r in rows if r["controller"] == "arc")


def test_cli_sweep_writes_table_figures_worst_runs_and_resumes(tmp_path):
    args = ["stress", "--effect", "mismatch.spring_stiffness_n_per_m=0.7:1.3", "--duration-s", "0.5"]
    args += ["--controllers", "arc,drc", "--out", "out"]
    first = fosc(*args, "--samples", "2", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    table = tmp_path / "out" / "stress_results.csv"
    assert len(list(csv.DictReader(table.open()))) == 4
    assert (tmp_path / "out" / "stress_mismatch.spring_stiffness_n_per_m.png").is_file()
    assert (tmp_path / "out" / "worst_arc.rrd").is_file() and (tmp_path / "out" / "worst_drc.rrd").is_file()
    again = fosc(*args, "--samples", "3", "--resume", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert again.stdout.startswith("2 runs in")  # only run 2 of each controller was missing
    rows = list(csv.DictReader(table.open()))
    assert sorted((int(r["run"]), r["controller"]) for r in rows) == [(i, c) for i in range(3) for c in ("arc", "drc")]
    assert all(0.7 <= float(r["mismatch.spring_stiffness_n_per_m"]) <= 1.3 for r in rows)  # the axis, as a column


def test_parquet_table_holds_the_same_rows_typed_and_resumes(tmp_path):
    import pyarrow.parquet as pq

    args = ["stress", "--effect", "delay.periods=1,3", "--duration-s", "0.3", "--controllers", "arc,lqr"]
    args += ["--format", "parquet", "--out", "pq"]
    first = fosc(*args, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    table = pq.read_table(tmp_path / "pq" / "stress_results.parquet")
    assert table.num_rows == 4 and table.schema.field("e_final_max_m").type == "double"
    assert table.schema.field("diverged").type == "bool" and table.column("delay.periods").to_pylist() == [1, 1, 3, 3]
    direct = stress.sweep(BASE.replace(duration_s=0.3), [stress.parse_axis("delay.periods=1,3")], ("arc", "lqr"),
                          samples=1, seed=BASE.seed, workers=1)  # fmt: skip
    assert table.column("e_rms_m").to_pylist() == [r["e_rms_m"] for r in direct]
    again = fosc(*args, "--resume", cwd=tmp_path)
    assert again.returncode == 0 and again.stdout.startswith("0 runs in"), again.stderr
    assert pq.read_table(tmp_path / "pq" / "stress_results.parquet").num_rows == 4


@pytest.mark.parametrize(
    ("cell", "words"),
    [
        ("x" * (64 << 20), "decodes to 64 MiB; allowed: a results table of this sweep's"),
        ("x" * 10_000, "a cell of 10000"),
    ],
    ids=["zstd-bomb", "long-cell"],
)
def test_a_planted_parquet_table_is_refused_before_its_cells_are_expanded(cell, words, tmp_path):
    """A few KB of zstd whose every row holds the same huge string (one dictionary entry) used to
    be decoded whole, gigabytes, before the refusal."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    (tmp_path / "out").mkdir()
    table = tmp_path / "out" / "stress_results.parquet"
    pq.write_table(pa.table({"run": [cell] * 3, "controller": ["arc"] * 3}), table, compression="zstd")
    assert table.stat().st_size < 100_000
    args = ["stress", "--samples", "2", "--duration-s", "0.1", "--out", "out", "--format", "parquet", "--resume"]
    done = fosc(*args, cwd=tmp_path)
    assert done.returncode == 2 and words in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr


@pytest.mark.slow
def test_a_local_ray_cluster_gives_the_rows_of_the_process_pool():
    pytest.importorskip("ray", reason="the fosc-mj[ray] extra (installed by make test)")
    axes = [stress.parse_axis("mismatch.coulomb_cart1_n=0.8:1.5")]
    pool = stress.sweep(BASE, axes, ("arc", "lqr"), samples=3, seed=4, workers=2)
    ray = stress.sweep(BASE, axes, ("arc", "lqr"), samples=3, seed=4, workers=2, backend="ray")
    assert without_wall_time(pool) == without_wall_time(ray)


LOOPBACK = {"127.0.0.1", "::1", "::ffff:127.0.0.1"}


@pytest.mark.slow
def test_a_local_ray_cluster_listens_on_loopback_only_with_token_authentication():
    pytest.importorskip("ray", reason="the fosc-mj[ray] extra (installed by make test)")
    psutil = pytest.importorskip("psutil")
    from ray._raylet import AuthenticationMode, get_authentication_mode

    seen = {}

    def look(row, n, total):  # while the cluster runs: every listening socket of every Ray process
        if seen:
            return
        for proc in (psutil.Process(), *psutil.Process().children(recursive=True)):  # the driver too
            with contextlib.suppress(psutil.Error):
                listening = [c.laddr for c in proc.net_connections(kind="inet") if c.status == psutil.CONN_LISTEN]
                seen[(proc.pid, proc.name())] = (listening, proc.environ())
        seen["mode"] = get_authentication_mode()

    rows = stress.sweep(BASE.replace(duration_s=0.1), [stress.parse_axis("delay.periods=1,2")], ("arc",),
                        samples=1, seed=0, workers=1, backend="ray", on_row=look)  # fmt: skip
    assert [r.error for r in rows] == ["", ""]
    assert seen.pop("mode") == AuthenticationMode.TOKEN
    names = {name for _, name in seen}
    assert {"gcs_server", "raylet"} <= names, names
    sockets = [(name, addr) for (_, name), (listening, _) in seen.items() for addr in listening]
    assert sockets and all(addr.ip in LOOPBACK for _, addr in sockets), sockets
    gcs_env = next(env for (_, name), (_, env) in seen.items() if name == "gcs_server")
    assert gcs_env["RAY_AUTH_MODE"] == "token" and len(gcs_env["RAY_AUTH_TOKEN"]) == 64
    assert "dashboard" not in " ".join(names)


@pytest.mark.parametrize(
    ("address", "warned"),
    [(None, False), ("local", False), ("127.0.0.1:6379", False), ("localhost:6379", False),
     ("ray://[::1]:10001", False), ("10.0.0.5:6379", True), ("ray://cluster.example:10001", True), ("auto", True)],
)  # fmt: skip
def test_a_ray_address_beyond_loopback_is_warned_about(address, warned):
    warning = stress.untrusted_cluster_warning(address)
    assert (warning is not None) == warned
    if warned:
        assert "unpickled" in warning and "trust" in warning and "\n" not in warning


def test_a_ray_address_that_does_not_answer_is_one_line_and_nothing_runs(tmp_path):
    result = fosc("stress", "--backend", "ray", "--address", "127.0.0.1:9", "--out", "x", cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert "the Ray cluster at 127.0.0.1:9 does not answer" in result.stderr and "nothing ran" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and not (tmp_path / "x" / "stress_results.csv").exists()
    wrong = fosc("stress", "--address", "127.0.0.1:9", cwd=tmp_path)
    assert wrong.returncode == 2 and "needs --backend ray" in wrong.stderr


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("warp.x=1:2", "unknown effect 'warp'"),
        ("motor_lag.tau=1:2", "unknown parameter of effect motor_lag 'tau'"),
        ("motor_lag.time_constant_s=0:5", "outside the allowed [0.0001, 0.2]"),
        ("mismatch.masss=1:2", "unknown mismatch parameter 'masss'"),
        ("motor_lag.time_constant_s", "allowed: SECTION.KEY=LOW:HIGH"),
        ("delay.periods=a,b", "is not LOW:HIGH or a comma list"),
    ],
)
def test_bad_axes_are_one_line_errors(text, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("(", r"\(")):
        stress.parse_axis(text)


def test_zero_samples_is_refused(tmp_path):
    result = fosc("stress", "--samples", "0", cwd=tmp_path)
    assert result.returncode == 2 and "--samples 0 is invalid" in result.stderr


@pytest.mark.parametrize("workers", ["1", "2"])
def test_sigint_during_a_sweep_keeps_the_finished_rows_and_resume_completes_it(tmp_path, workers):
    """Ctrl-C as a terminal sends it: to the command and, with a pool, to its workers too."""
    import os
    import signal

    args = [sys.executable, "-m", "fosc_mj", "stress", "--effect", "delay.periods=1,2,3,4,5,6,7,8,9,10,11,12"]
    args += ["--duration-s", "30", "--controllers", "arc", "--workers", workers, "--out", "out"]  # ~1 s a run
    proc = subprocess.Popen(args, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=dict(os.environ, RERUN_ANALYTICS="0"), start_new_session=True)  # fmt: skip
    table = tmp_path / "out" / "stress_results.csv"
    deadline = time.monotonic() + 240
    while not (table.is_file() and len(table.read_text().splitlines()) > 1):  # rewritten as runs finish
        assert proc.poll() is None and time.monotonic() < deadline, "no run finished"
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=300)
    assert proc.returncode == 130, err
    assert "stopped: interrupted after" in out and "Traceback" not in err
    kept = list(csv.DictReader((tmp_path / "out" / "stress_results.csv").open()))
    assert 1 <= len(kept) < 12
    again = fosc(*args[3:], "--resume", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    assert again.stdout.startswith(f"{12 - len(kept)} runs in")
    assert len(list(csv.DictReader((tmp_path / "out" / "stress_results.csv").open()))) == 12


def test_workers_fork_from_a_plain_process_and_start_fresh_once_rerun_or_threads_run_here():
    code = (
        "from fosc_mj.experiments.parallel import pool_context\n"
        "print(pool_context().get_start_method())\n"
        "import rerun\n"
        "print(pool_context().get_start_method())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["fork", "spawn"]
    threaded = (
        "import threading, time\n"
        "from fosc_mj.experiments.parallel import pool_context\n"
        "threading.Thread(target=time.sleep, args=(1,), daemon=True).start()\n"
        "print(pool_context().get_start_method())\n"
    )
    started = subprocess.run([sys.executable, "-c", threaded], capture_output=True, text=True, check=True)
    assert started.stdout.split() == ["spawn"]


def test_the_soft_versus_hard_stiction_verdict_flips_for_lqr_and_not_for_arc():
    """A 1 mm e_F specification on the paper's experiment: LQR-I with its hand-set weights (tuned on
    the paper's experiment alone) meets it on MuJoCo's default soft frictionloss (impedance 0.9) and
    fails it once stuck carts stick firmly (0.99); ARC meets both."""
    axis = stress.parse_axis("stiction_stiffness.impedance=0.9,0.99")
    paper = SCENARIOS["paper"].replace(lqr=LqrWeights())
    rows = stress.sweep(paper, [axis], ("arc", "lqr"), samples=1, seed=0)
    verdict = {(r["controller"], r["run"]): r["e_final_max_m"] <= 1e-3 for r in rows}
    assert verdict == {("arc", 0): True, ("arc", 1): True, ("lqr", 0): True, ("lqr", 1): False}


def test_doubling_gives_the_grid_interval_where_e_f_first_reaches_twice_nominal():
    axis = stress.parse_axis("motor_lag.time_constant_s=0.001,0.01,0.1")

    def row(controller, point, e_f, diverged=False):
        return stress.Row(0, controller, point, "", {"diverged": diverged, "e_final_max_m": e_f})

    label = axis.label
    rows = [row("arc", {}, 1.0), row("lqr", {}, 1.0), row("pid", {}, 1.0)]
    rows += [row("arc", {label: 0.001}, 1.2), row("arc", {label: 0.01}, 1.6), row("arc", {label: 0.1}, 3.6)]
    rows += [row("lqr", {label: 0.001}, 1.1), row("lqr", {label: 0.01}, 0.0, True), row("lqr", {label: 0.1}, 0.0, True)]
    rows += [row("pid", {label: v}, 1.5) for v in (0.001, 0.01, 0.1)]
    (entry,) = stress.doubling_table([axis], rows, ("arc", "lqr", "pid"))
    assert entry["arc"] == "0.01 to 0.1"  # 1.6 below twice nominal at 0.01, 3.6 above it at 0.1
    assert entry["lqr"] == "0.001 to 0.01 (diverges)" and entry["pid"] == "> 0.1"


def test_cli_doubling_prints_a_row_for_every_effect_axis(tmp_path):
    result = fosc("stress", "--doubling", "--duration-s", "1.0", "--controllers", "arc,lqr", "--out", "d", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    lines = [line for line in result.stdout.splitlines() if line.startswith("| `")]
    assert [line.split("`")[1] for line in lines] == [text.split("=")[0] for text in stress.DOUBLING_AXES]
    assert all(len(line.strip("|").split("|")) == 3 for line in lines)
    assert (tmp_path / "d" / "stress_doubling.csv").is_file()


def test_engine_and_control_period_axes_reach_the_scenario():
    integrator = stress.parse_axis("engine.integrator=euler,rk4")
    period = stress.parse_axis("scenario.control_period_s=0.0005,0.002")
    assert integrator.values == ("euler", "rk4")
    points = stress.plan([integrator, period], 1, 0)
    assert len(points) == 4
    s = stress.scenario_at(BASE, {"engine.integrator": "rk4", "scenario.control_period_s": 0.0005})
    assert s.engine.integrator == "rk4" and s.control_period_s == 0.0005 and s.engine.timestep_s == 0.0005
    s = stress.scenario_at(BASE, {"scenario.control_period_s": 0.002, "engine.noslip_iterations": 2.0})
    assert s.engine.timestep_s == 0.001 and s.engine.noslip_iterations == 2  # the period keeps 2 steps
    rows = stress.sweep(BASE.replace(duration_s=0.2), [period], ("arc",), samples=1, seed=0, workers=1)
    assert [r["steps"] for r in rows] == [400, 200] and all(not r["error"] for r in rows)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("engine.integrator=rk5", "unknown integrator 'rk5'"),
        ("engine.gravity=1:2", "unknown engine setting 'gravity'"),
        ("scenario.control_period_s=0:0.01", "outside the allowed [0.0001, 0.05]"),
    ],
)
def test_bad_engine_axes_are_one_line_errors(text, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[")):
        stress.parse_axis(text)


def test_a_sensing_axis_sweep_gives_the_single_runs_of_the_same_settings():
    testbed = SCENARIOS["testbed"].replace(duration_s=2.0)
    axis = stress.parse_axis("sensing.resolution_m=11e-6,91e-6")
    rows = stress.sweep(testbed, [axis], ("arc",), samples=1, seed=0, workers=1)
    assert [r.point["sensing.resolution_m"] for r in rows] == [11e-6, 91e-6] and not any(r.error for r in rows)
    for row in rows:
        res = row.point["sensing.resolution_m"]
        sensing = dataclasses.replace(testbed.sensing, counts_per_m_cart1=1 / res, counts_per_m_cart2=1 / res)
        single = run_scenario(testbed.replace(sensing=sensing), "arc").metrics
        assert {k: v for k, v in row.metrics.items() if k != "wall_time_s"} == {
            k: single.to_dict()[k] for k in row.metrics if k != "wall_time_s"
        }
    # a coarser count reaches the estimate: its velocity error grows, and so does the tracking error
    coarse, fine = rows[1].metrics, rows[0].metrics
    assert coarse["v_est_rms_cart1_m_per_s"] > fine["v_est_rms_cart1_m_per_s"]
    assert coarse["e_rms_m"] != fine["e_rms_m"]


def test_sensing_axes_set_both_carts_round_integers_and_take_names():
    testbed = SCENARIOS["testbed"]
    s = stress.scenario_at(testbed, {"sensing.counts_per_m": 2e4, "sensing.delay_periods_cart2": 1.6})
    assert (s.sensing.counts_per_m_cart1, s.sensing.counts_per_m_cart2) == (2e4, 2e4)
    assert (s.sensing.delay_periods_cart1, s.sensing.delay_periods_cart2) == (0, 2)
    names = stress.parse_axis("sensing.estimator=difference,kalman")
    assert names.values == ("difference", "kalman")
    assert stress.scenario_at(testbed, {"sensing.estimator": "difference"}).sensing.estimator == "difference"
    assert testbed.sensing.estimator == "kalman"  # the base scenario is left as it was


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("sensing.resolution=1e-5:2e-5", "unknown sensing setting 'resolution' (did you mean 'resolution_m'?)"),
        ("sensing.resolution_m=1e-5:1", "1 is outside the allowed [1e-09, 0.01]"),
        ("sensing.noise_std_m_cart1=-1e-6,1e-6", "-1e-06 is outside the allowed [0, 0.001]"),
        ("sensing.estimator=kalmn", "unknown sensing.estimator 'kalmn' (did you mean 'kalman'?)"),
    ],
)
def test_bad_sensing_axes_are_one_line_errors(text, message):
    with pytest.raises(ConfigError, match=re.escape(message)):
        stress.parse_axis(text)


@pytest.mark.parametrize(
    ("scenario", "text", "message"),
    [
        ("paper", "sensing.resolution_m=1e-5,2e-5", "changes nothing on scenario paper (its sensing.sensor_cart1"),
        ("testbed", "sensing.cutoff_hz=10,20", "changes nothing on scenario testbed (its sensing.estimator"),
    ],
)
def test_a_sensing_axis_that_changes_nothing_is_refused_before_any_run(tmp_path, scenario, text, message):
    result = fosc("stress", scenario, "--effect", text, "--controllers", "arc", cwd=tmp_path)
    assert result.returncode == 2 and message in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and not (tmp_path / "stress_results.csv").exists()


def test_a_sensing_value_the_scenario_refuses_is_one_line_before_any_run(tmp_path):
    args = ("stress", "testbed", "--set", "sensing.estimator=difference", "--controllers", "arc")
    result = fosc(*args, "--effect", "sensing.cutoff_hz=50,600", cwd=tmp_path)
    assert result.returncode == 2 and "sensing.cutoff_hz = 600.0 is invalid" in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1 and not (tmp_path / "stress_results.csv").exists()


@pytest.mark.slow
def test_a_local_ray_cluster_leaves_no_session_folder_behind(tmp_path):
    """Ray's session files go to a 0700 folder of the sweep's own, removed at its end (they were
    left in the system's temporary folder, mode 0777, one per sweep)."""
    pytest.importorskip("ray", reason="the fosc-mj[ray] extra (installed by make test)")
    temporary = tmp_path / "tmp"
    temporary.mkdir()
    args = ["stress", "paper", "--samples", "2", "--duration-s", "0.2", "--controllers", "arc", "--backend", "ray"]
    env = {**os.environ, "RERUN_ANALYTICS": "0", "TMPDIR": str(temporary)}
    before = set(Path("/tmp").glob("fosc-mj-ray-*"))  # where a temporary folder this long sends it
    done = fosc(*args, "--out", "o", cwd=tmp_path, env=env)
    assert done.returncode == 0, done.stderr
    assert list(temporary.iterdir()) == [] and set(Path("/tmp").glob("fosc-mj-ray-*")) == before


def _row(run, controller, lag_s, outcome, e_final_m):
    metrics = {"outcome": outcome, "diverged": outcome == "diverged", "e_final_max_m": e_final_m}
    return stress.Row(run, controller, {"motor_lag.time_constant_s": lag_s}, metrics=metrics)


def test_summary_and_figure_count_and_mark_limit_cycles_beside_divergence():
    from fosc_mj.experiments.stress.summary import axis_panel

    rows = [
        _row(0, "arc", 0.001, "tracking", 1e-4),
        _row(1, "arc", 0.03, "limit_cycle", 2e-3),
        _row(0, "lqr", 0.001, "tracking", 3e-4),
        _row(1, "lqr", 0.03, "diverged", 5.0),
    ]
    lines = stress.summary_lines(rows, ("arc", "lqr"))
    assert "2 runs: 1 tracking, 1 limit cycle, 0 diverged or failed" in lines[0]
    assert "2 runs: 1 tracking, 0 limit cycle, 1 diverged or failed" in lines[1]

    panel = axis_panel(rows, stress.parse_axis("motor_lag.time_constant_s=0.001,0.03"))
    by_label = {line.label: line for line in panel.lines}
    ring = by_label["limit cycle (ringed)"]
    assert ring.x.tolist() == [0.03] and ring.y.tolist() == [2.0]  # arc's cycling run, at its e_F in mm
    # the diverged run is drawn on the divergence line, at twice the largest finite e_F
    assert by_label["lqr"].y.tolist() == [0.3, 4.0]
    assert by_label["diverged or failed runs (drawn here)"].y.tolist() == [4.0, 4.0]
