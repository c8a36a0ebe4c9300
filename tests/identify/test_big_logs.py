"""Logs of any size: every cap refused in one line before the file is decoded, the period and the
engine steps checked before the fit allocates, windows cut in one pass, the counts per metre of
the file never silently overridden, and the documented 1 % timer jitter accepted end to end."""

from __future__ import annotations

import resource
import struct
import subprocess
import sys
import tracemalloc
import zlib

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import scipy.io

from fosc_mj import cli
from fosc_mj.errors import ConfigError
from fosc_mj.identify import excitation, playback, rig_log
from fosc_mj.identify import fit as fitting
from fosc_mj.identify.unknowns import unknowns
from fosc_mj.scenario import SCENARIOS

CPM = 43956.043956043955  # the testbed's encoders
MEMORY_LIMIT = 2 * 2**30  # address space of a CLI run below: a file that expands past it must be refused first
KNOWN = "mass_cart1_kg=1.039,mass_cart2_kg=2.0911"


def _log(n: int = 500, period: float = 1e-3, t0: float = 0.0) -> rig_log.RigLog:
    t = t0 + np.arange(n) * period
    counts = np.column_stack([np.round(400 * np.sin(3 * t)), np.round(-250 * np.cos(2 * t))])
    return rig_log.from_arrays(t, np.sin(5 * t), counts / CPM, (CPM, CPM), source="made here")


def _limited_cli(tmp_path, *args: str) -> subprocess.CompletedProcess:
    """`fosc-mj identify ...` in a process whose address space is capped at MEMORY_LIMIT."""

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))

    command = [sys.executable, "-m", "fosc_mj", "identify", *args, "--known", KNOWN, "--out", str(tmp_path / "t.toml")]
    return subprocess.run(command, capture_output=True, text=True, preexec_fn=limit, timeout=120, cwd=tmp_path)


def _one_line(run: subprocess.CompletedProcess, message: str) -> None:
    assert run.returncode == 2, run.stderr[-2000:]
    assert run.stderr.count("\n") == 1 and "Traceback" not in run.stderr, run.stderr[-2000:]
    assert message in run.stderr, run.stderr


def _refuse(monkeypatch, module, name: str) -> None:
    """Make `module.name` fail the test if called: the refusal must come before it."""

    def called(*args, **kwargs):
        raise AssertionError(f"{name} was called before the caps were checked")

    monkeypatch.setattr(module, name, called)


# --- caps on the file, checked before decoding -------------------------------------------------------


def test_a_csv_of_more_rows_than_the_cap_is_refused_before_a_value_is_parsed(tmp_path, monkeypatch):
    path = tmp_path / "long.csv"
    path.write_bytes(b"t_s,u_v,y1_m,y2_m\n" + b"0,0,0,0\n" * (rig_log.MAX_ROWS + 1))
    _refuse(monkeypatch, np, "loadtxt")
    with pytest.raises(
        ConfigError, match=r"has 4000001 lines below its header; allowed: at most 512 MiB.*4000000 rows"
    ):
        rig_log.read(path)


def test_a_file_larger_than_the_cap_is_refused_by_its_size(tmp_path, monkeypatch):
    path = rig_log.write(tmp_path / "log.csv", _log())
    monkeypatch.setattr(rig_log, "MAX_FILE_BYTES", 1000)
    with pytest.raises(ConfigError, match=r"log '.*log.csv' is larger than 1000 bytes; allowed: a log file of"):
        rig_log.read(path)


def test_a_mat_whose_declared_shapes_exceed_the_cap_is_refused_before_loadmat(tmp_path, monkeypatch):
    path = tmp_path / "long.mat"
    column = np.zeros(rig_log.MAX_ROWS + 1, dtype=np.int8)  # 4 MB here, 32 MB decoded as floats
    scipy.io.savemat(path, {"t_s": column, "u_v": column, "y1_m": column, "y2_m": column}, do_compression=True)
    _refuse(monkeypatch, scipy.io, "loadmat")
    with pytest.raises(ConfigError, match="has 4000001 rows or more; allowed: at most 512 MiB"):
        rig_log.read(path)


def test_a_parquet_is_refused_by_its_metadata_a_timestamp_column_by_its_type(tmp_path, monkeypatch):
    """A timestamp column is not seconds: read as numbers it made a 1,000 s period."""
    stamps = pa.array((np.datetime64(0, "s") + np.arange(1000)).astype("datetime64[ms]"))
    zero = pa.array(np.zeros(1000))
    pq.write_table(pa.table({"t_s": stamps, "u_v": zero, "y1_m": zero, "y2_m": zero}), tmp_path / "stamped.parquet")
    with pytest.raises(ConfigError, match=r"column 't_s' is timestamp\[ms\]; allowed: numbers \(t_s in s"):
        rig_log.read(tmp_path / "stamped.parquet")
    many = pa.array(np.zeros(rig_log.MAX_ROWS + 1, dtype=np.int8))
    pq.write_table(pa.table({"t_s": many, "u_v": many, "y1_m": many, "y2_m": many}), tmp_path / "long.parquet")
    _refuse(monkeypatch, pq.ParquetFile, "read")
    with pytest.raises(ConfigError, match="has 4000001 rows or more; allowed: at most 512 MiB"):
        rig_log.read(tmp_path / "long.parquet")


def _mat_bomb(path, values: int) -> None:
    """A MAT 5 file whose one int8 vector `t_s` of `values` zeros compresses to a few hundred kB."""
    name = struct.pack("<HH4s", 1, 3, b"t_s")  # a small data element: miINT8, 3 bytes
    flags = struct.pack("<II", 6, 8) + struct.pack("<II", 8, 0)  # miUINT32: mxINT8_CLASS
    dims = struct.pack("<II", 5, 8) + struct.pack("<ii", values, 1)
    pad = -values % 8
    body_size = len(flags) + len(dims) + len(name) + 8 + values + pad
    z = zlib.compressobj(1)
    parts = [z.compress(struct.pack("<II", 14, body_size) + flags + dims + name + struct.pack("<II", 1, values))]
    block = bytes(2**24)
    for start in range(0, values, len(block)):
        parts.append(z.compress(block[: min(len(block), values - start)]))
    parts += [z.compress(bytes(pad)), z.flush()]
    compressed = b"".join(parts)
    header = b"MATLAB 5.0 MAT-file, a compressed vector".ljust(116) + bytes(8) + struct.pack("<H2s", 0x0100, b"IM")
    path.write_bytes(header + struct.pack("<II", 15, len(compressed)) + compressed)


def _parquet_bomb(path, values: int) -> None:
    schema = pa.schema([("t_s", pa.int8())])
    with pq.ParquetWriter(path, schema) as writer:
        batch = pa.table({"t_s": pa.array(np.zeros(10_000_000, dtype=np.int8))})
        for _ in range(values // 10_000_000):
            writer.write_table(batch)


@pytest.mark.parametrize(("suffix", "make"), [(".mat", _mat_bomb), (".parquet", _parquet_bomb)])
def test_a_compressed_log_that_expands_past_the_memory_is_refused_in_one_line(tmp_path, suffix, make):
    """300 million values: under a megabyte on disk, 2.4 GB as floats, past a 2 GiB address space."""
    path = tmp_path / f"bomb{suffix}"
    make(path, 300_000_000)
    assert path.stat().st_size < 2 * 2**20
    _one_line(_limited_cli(tmp_path, str(path)), "has 300000000 rows or more; allowed: at most 512 MiB")


def test_reading_a_csv_costs_memory_in_proportion_to_its_values(tmp_path):
    path = rig_log.write(tmp_path / "log.csv", _log(100_000))
    tracemalloc.start()
    try:
        rig_log.read(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    decoded = 100_000 * 4 * 8
    assert peak < 8 * decoded, f"{peak / 1e6:.1f} MB to read {decoded / 1e6:.1f} MB of values"


# --- the counts per metre ----------------------------------------------------------------------------


def test_counts_per_metre_given_that_differ_from_the_files_own_are_refused(tmp_path, capsys):
    path = rig_log.write(tmp_path / "log.csv", _log())
    with pytest.raises(ConfigError, match=r"--counts-per-m 87912.1 differs from the log's own counts_per_m_cart1"):
        rig_log.read(path, counts_per_m=(2 * CPM, 2 * CPM))
    assert rig_log.read(path, counts_per_m=(CPM, CPM)).counts_per_m == (CPM, CPM)  # the same value: no conflict
    args = ["identify", str(path), "--known", KNOWN, "--counts-per-m", "87912", "--out", str(tmp_path / "t.toml")]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "differs from the log's own" in err


# --- the period and the engine steps, before the fit allocates ---------------------------------------


def test_a_period_of_a_million_engine_steps_is_refused_before_the_fit_allocates(tmp_path):
    """120 rows 1,000 s apart: at the testbed's 1 ms timestep, a million engine steps per sample."""
    k = np.arange(120)
    log = rig_log.from_arrays(k * 1000.0, np.sin(k), -0.01 * np.column_stack([np.cos(k), np.cos(k)]), (CPM, CPM))
    path = rig_log.write(tmp_path / "slow.csv", log)
    message = "the logs' period 1000 s is 1e+06 engine timesteps of 0.001 s; allowed: at most 100 per sample"
    _one_line(_limited_cli(tmp_path, str(path)), message)


def test_a_base_scenario_at_the_smallest_timestep_is_refused_before_the_fit_allocates(tmp_path):
    """A 1 kHz log on a 1 us engine timestep: 1000 engine steps per sample."""
    path = rig_log.write(tmp_path / "log.csv", _log(2000))
    script = (
        "import dataclasses\n"
        "from fosc_mj.identify import fit, rig_log\nfrom fosc_mj.identify.unknowns import unknowns\n"
        "from fosc_mj.scenario import SCENARIOS\nfrom fosc_mj.errors import ConfigError\n"
        "s = SCENARIOS['testbed']\ns = s.replace(engine=dataclasses.replace(s.engine, timestep_s=1e-6))\n"
        f"log = rig_log.read({str(path)!r})\n"
        "try:\n    fit.fit([log], s, unknowns({'mass_cart1_kg': 1.039}, s.plant))\n"
        "except ConfigError as e:\n    print(e)\n"
    )

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))

    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, preexec_fn=limit, timeout=120)
    assert run.returncode == 0 and "Traceback" not in run.stderr, run.stderr[-2000:]
    assert "the logs' period 0.001 s is 1000 engine timesteps of 1e-06 s; allowed: at most 100" in run.stdout


def test_logs_beyond_the_engine_step_budget_are_refused_before_windows_are_cut(monkeypatch):
    logs = [_log(3000), _log(3000)]
    fitting.require_budget(logs, 500, 1)
    monkeypatch.setattr(fitting, "MAX_ENGINE_STEPS", 5000)
    with pytest.raises(ConfigError, match=r"need 6000 engine steps per replay \(6000 samples x 1 steps\); allowed: at"):
        fitting.require_budget(logs, 500, 1)
    _refuse(monkeypatch, fitting, "_windows")
    scenario = SCENARIOS["testbed"]
    with pytest.raises(ConfigError, match="engine steps per replay"):
        fitting.fit(logs, scenario, unknowns({"mass_cart1_kg": 1.039}, scenario.plant))


def test_windows_are_cut_in_one_pass_over_each_log(monkeypatch):
    """The positions (counts over counts per metre) are computed once per log, not once per window."""
    logs = [_log(5000), _log(3210, t0=7.0)]
    calls = []
    positions = rig_log.RigLog.y_m.fget
    monkeypatch.setattr(rig_log.RigLog, "y_m", property(lambda log: calls.append(1) or positions(log)))
    windows = fitting._windows(logs, 500, 2)
    assert len(calls) == len(logs)
    assert windows.starts == [(0, s) for s in range(0, 5000, 500)] + [(1, s) for s in range(0, 2501, 500)]
    np.testing.assert_array_equal(windows.y[11], positions(logs[1])[500:1000])
    np.testing.assert_array_equal(windows.u[3, :, 0], np.repeat(logs[0].u_v[1500:2000], 2))
    y, t = positions(logs[0]), logs[0].t_s
    np.testing.assert_allclose(windows.x0[1, 1], (y[510, 0] - y[490, 0]) / (t[510] - t[490]))


# --- timer jitter: the documented 1 % -----------------------------------------------------------------


@pytest.mark.parametrize(
    ("period", "timestep", "substeps"),
    [(1e-3, 1e-3, 1), (1.009e-3, 1e-3, 1), (0.991e-3, 1e-3, 1), (2e-3, 2.5e-4, 8), (0.1, 1e-3, 100)],
)
def test_a_period_within_one_percent_of_whole_engine_steps_is_accepted(period, timestep, substeps):
    assert fitting.engine_substeps([_log(200, period)], timestep) == substeps


@pytest.mark.parametrize(
    ("period", "timestep", "message"),
    [
        (1.02e-3, 1e-3, "is not a whole multiple of the engine's timestep 0.001 s; allowed: [engine] timestep_s"),
        (4e-4, 1e-3, "is not a whole multiple"),
        (0.2, 1e-3, "the logs' period 0.2 s is 200 engine timesteps of 0.001 s; allowed: at most 100 per sample"),
    ],
)
def test_a_period_off_whole_engine_steps_is_refused_in_one_line(period, timestep, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("(", r"\(")):
        fitting.engine_substeps([_log(200, period)], timestep)


def test_logs_of_one_rate_within_one_percent_are_fitted_together_and_others_refused():
    assert fitting.engine_substeps([_log(200), _log(200, 1.004e-3)], 1e-3) == 1
    with pytest.raises(ConfigError, match=r"has a period of 0.00102 s, the first 0.001 s; allowed: logs of one rate"):
        fitting.engine_substeps([_log(200), _log(200, 1.02e-3)], 1e-3)


def test_a_log_whose_timer_jitters_by_a_fraction_of_a_percent_identifies_as_its_steady_copy():
    """The rig samples at its rate, its timer stamps each sample up to 0.4 % of a period off."""
    scenario = SCENARIOS["testbed"]
    log, _ = playback.play(scenario, excitation.design(scenario.plant, duration_s=10.0, seed=1))
    jitter = np.random.default_rng(0).uniform(-2e-3, 2e-3, log.samples) * log.period_s  # steps vary by 0.4 %
    jittered = rig_log.from_readings(log.t_s + jitter, log.u_v, log.readings, log.counts_per_m, source="jittered")
    wanted = unknowns({"mass_cart1_kg": 1.039, "mass_cart2_kg": 2.0911}, scenario.plant)
    steady, shaky = (fitting.fit([x], scenario, wanted, max_iterations=2) for x in (log, jittered))
    for name in wanted.free:
        assert shaky.values[name] == pytest.approx(steady.values[name], rel=1e-3), name
