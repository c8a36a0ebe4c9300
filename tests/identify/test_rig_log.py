"""The rig log: what `run --log` and `excite --play` write is what a rig records, every container
reads back the same counts, another format's names map, and a bad log is one line."""

from __future__ import annotations

import numpy as np
import pytest

from fosc_mj import cli
from fosc_mj.errors import ConfigError
from fosc_mj.identify import rig_log
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import SCENARIOS

CPM = 43956.043956043955  # the testbed's encoders: 22.75 um per count


def _log(n: int = 500, period: float = 1e-3) -> rig_log.RigLog:
    t = np.arange(n) * period
    counts = np.column_stack([np.round(400 * np.sin(3 * t)), np.round(-250 * np.cos(2 * t))])
    return rig_log.from_arrays(t, np.sin(5 * t), counts / CPM, (CPM, CPM), source="made here")


@pytest.mark.parametrize("suffix", rig_log.SUFFIXES)
def test_every_container_reads_back_the_same_counts(tmp_path, suffix):
    log = _log()
    back = rig_log.read(rig_log.write(tmp_path / f"log{suffix}", log))
    assert back.counts_per_m == (CPM, CPM)
    np.testing.assert_array_equal(back.counts(), np.round(log.counts()))  # whole counts, as written
    np.testing.assert_array_equal(back.t_s, log.t_s)
    np.testing.assert_array_equal(back.u_v, log.u_v)


def test_another_formats_column_names_map_and_the_counts_per_metre_may_come_from_the_command_line(tmp_path):
    path = tmp_path / "theirs.csv"
    rows = "\n".join(f"{k * 0.002},{0.5 * k},{k},{-k}" for k in range(200))
    path.write_text("time,Volt,enc1,enc2\n" + rows + "\n")
    columns = rig_log.parse_columns("t_s=time,u_v=Volt,counts_cart1=enc1,counts_cart2=enc2")
    log = rig_log.read(path, columns=columns, counts_per_m=(1000.0, 2000.0))
    assert log.period_s == pytest.approx(0.002)
    assert log.y_m[10].tolist() == pytest.approx([10 / 1000.0, -10 / 2000.0])
    with pytest.raises(ConfigError, match="counts_per_m_cart1; allowed: it in the file, or --counts-per-m"):
        rig_log.read(path, columns=columns)
    with pytest.raises(ConfigError, match="--columns 'when=time' is invalid"):
        rig_log.parse_columns("when=time")


def _csv(tmp_path, t, y1, name="bad.csv"):
    path = tmp_path / name
    body = "\n".join(f"{float(a)!r},0,{float(b)!r},0" for a, b in zip(t, y1, strict=True))
    path.write_text(
        f"# counts_per_m_cart1 = {CPM}\n# counts_per_m_cart2 = {CPM}\nt_s,u_v,counts_cart1,counts_cart2\n{body}\n"
    )
    return path


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda t, y: (np.r_[t[:50], t[49], t[51:]], y), "time does not increase at row 51"),
        (lambda t, y: (np.r_[t[:50], t[50:] + 0.01], y), "a gap at row 51"),
        (lambda t, y: (np.r_[t[:150], t[149] + 0.5 * (t[150:] - t[149])], y), "a second rate at row 151"),
        (lambda t, y: (t, np.r_[y[:70], 2 * CPM, y[71:]]), "cart 1 is at 2 m at row 71, off the rail"),
        (lambda t, y: (t, np.r_[y[:80], np.nan, y[81:]]), "positions is not finite at row 81"),
        (lambda t, y: (t[:60], y[:60]), "has 60 rows; allowed: at least 100 samples"),
    ],
)
def test_a_log_that_is_not_one_experiment_is_refused_in_one_line_naming_the_row(tmp_path, capsys, change, message):
    t, y = np.arange(300) * 1e-3, np.zeros(300)
    path = _csv(tmp_path, *change(t, y))
    with pytest.raises(ConfigError, match=message):
        rig_log.read(path)
    assert cli.main(["identify", str(path), "--known", "mass_cart1_kg=1", "--out", str(tmp_path / "t.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message.split(" at ")[0] in err and "Traceback" not in err
    assert not (tmp_path / "t.toml").exists()


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("t_s,u_v\n" + "0,0\n" * 3, "neither counts nor positions"),
        ("t_s,u_v,counts_cart1,counts_cart2\n0,0,x,1\n", "not a number"),
        ("t_s,u_v,counts_cart1\n0,0\n", "row 2 has 2 values, the header 3"),
        ("", "no header row"),
    ],
)
def test_a_file_that_is_not_a_log_is_one_line(tmp_path, text, message):
    path = tmp_path / "x.csv"
    path.write_text(text)
    with pytest.raises(ConfigError, match=message):
        rig_log.read(path)
    (tmp_path / "x.mat").write_bytes(b"MATLAB 5.0 MAT-file, cut short")
    with pytest.raises(ConfigError, match="cannot be read"):
        rig_log.read(tmp_path / "x.mat")
    with pytest.raises(ConfigError, match="unknown type; allowed: a .csv, .mat, .parquet file"):
        rig_log.read(tmp_path / "x.txt")


def test_run_log_holds_the_command_and_the_counts_the_encoders_produced(tmp_path, capsys):
    """The counts are the engine's positions rounded to the encoder's grid (computed here), the
    voltage the controller's command (not what the engine's limit made of it)."""
    scenario = SCENARIOS["testbed"].replace(duration_s=2.0)
    path = tmp_path / "run.csv"
    assert cli.main(["run", "testbed", "--duration-s", "2", "--log", str(path), "--quiet"]) == 0
    log = rig_log.read(path)
    run = run_scenario(scenario)
    assert log.counts_per_m == (CPM, CPM) and log.samples == run.result.samples
    np.testing.assert_array_equal(log.counts(), np.round(run.result.x[:, [0, 2]] * CPM))
    np.testing.assert_array_equal(log.u_v, run.result.u_command_v)
    assert np.abs(run.result.u_command_v).max() > 6.0 >= np.abs(run.result.u_v).max()  # the command, unsaturated
    # exact sensing: the positions themselves
    assert cli.main(["run", "paper", "--duration-s", "1", "--log", str(tmp_path / "p.parquet"), "--quiet"]) == 0
    exact = rig_log.read(tmp_path / "p.parquet")
    assert exact.counts_per_m is None
    np.testing.assert_array_equal(
        exact.y_m, run_scenario(SCENARIOS["paper"].replace(duration_s=1.0)).result.x[:, [0, 2]]
    )
