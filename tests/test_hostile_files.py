"""Files a user names that are not what they seem: a FIFO, a page that is not UTF-8, a value of a
million characters. Each is one line and exit 2, without blocking and without a traceback."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from fosc_mj import cli
from fosc_mj.errors import MAX_SHOWN_VALUE_CHARS

ROOT = Path(__file__).resolve().parents[1]


def _one_line_error(args: list[str], capsys) -> str:
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("fosc-mj: error: "), err
    return err


@pytest.mark.parametrize(
    ("args", "name"),
    [(["run", "{path}"], "s.toml"), (["plot", "{path}"], "r.rrd"), (["run", "--from-recording", "{path}"], "r.rrd")],
    ids=["scenario-file", "plot", "from-recording"],
)
def test_a_fifo_is_refused_without_waiting_for_a_writer(args, name, tmp_path, capsys):
    fifo = tmp_path / name
    os.mkfifo(fifo)
    err = _one_line_error([a.format(path=fifo) for a in args], capsys)
    assert "it is a FIFO, not a file" in err


def test_a_report_page_that_is_not_utf8_is_one_line(tmp_path, capsys):
    (tmp_path / "docs").mkdir()
    shutil.copy(ROOT / "README.md", tmp_path / "README.md")
    (tmp_path / "docs" / "bad.md").write_bytes(b"\xff\xfe not text\n")
    for mode in ("--check", "--list"):
        err = _one_line_error(["report", mode, "--root", str(tmp_path)], capsys)
        assert "is not UTF-8 text" in err


def test_a_huge_value_is_quoted_short_in_its_message(tmp_path, capsys):
    scenario = tmp_path / "big.toml"
    scenario.write_text("initial_state = [" + ", ".join(["0.0"] * 200_000) + "]\n")
    err = _one_line_error(["run", str(scenario), "--duration-s", "0.1"], capsys)
    assert "initial_state = (0.0, 0.0" in err and "characters) is invalid" in err
    assert len(err) < 3 * MAX_SHOWN_VALUE_CHARS + 100


def _forge(path: Path, widths: dict[str, list[int]], properties: dict | None = None) -> Path:
    """A recording laid out as fosc-mj's (the sim_time timeline, scalar series) whose series have
    the widths given, chunk by chunk, with the property groups `properties` (group -> values)."""
    import numpy as np
    import rerun as rr

    rec = rr.RecordingStream("fosc_mj")
    rec.save(path)
    for entity, chunks in widths.items():
        for i, width in enumerate(chunks):
            t = (np.arange(5) + 5 * i) * 1e-3
            columns = rr.Scalars.columns(scalars=np.ones((5, width)).ravel()).partition([width] * 5)
            rec.send_columns(entity, indexes=[rr.TimeColumn("sim_time", duration=t)], columns=columns)
    for group, values in (properties or {}).items():
        rec.send_property(group, rr.AnyValues(**values))
    rec.flush()
    rec.disconnect()
    return path


GOOD = {"/tracking/position": [3], "/control/voltage": [2]}


@pytest.mark.parametrize(
    ("widths", "words"),
    [
        ({**GOOD, "/tracking/position": [1]}, "series /tracking/position has 1 columns where fosc-mj writes 3"),
        ({**GOOD, "/control/voltage": [2, 3]}, "series /control/voltage has rows of 2 and 3 columns"),
        ({**GOOD, "/adaptation/theta_hat": [2]}, "/adaptation/theta_hat has 2 columns; allowed: 6"),
    ],
    ids=["position-1-column", "chunks-2-then-3", "theta-2-columns"],
)
def test_a_forged_recording_is_one_line_for_plot(widths, words, tmp_path, capsys):
    path = _forge(tmp_path / "forged.rrd", widths)
    err = _one_line_error(["plot", str(path), "--out", str(tmp_path / "f.png")], capsys)
    assert words in err


def test_a_forged_metric_of_the_wrong_type_does_not_break_the_figure(tmp_path):
    from fosc_mj.viz import figures, readback

    runs = ("arc", "drc")
    widths = {f"/{r}{e}": w for r in runs for e, w in GOOD.items()}
    rec = readback.read(_forge(tmp_path / "forged.rrd", widths), list(widths))
    for run in runs:  # set here: rerun-sdk keeps the first type a property name had in this process
        rec.properties |= {f"{run}_metrics:e_final_max_m": 1e-4, f"{run}_metrics:e_final_window_s": "five"}
    fig = figures.recording_figure(rec)  # the window reads "nan s"
    assert any("nan s" in ax.get_title() for ax in fig.axes)


def test_plot_draws_a_recording_whose_metric_has_the_wrong_type(tmp_path):
    """The same forgery through the command: the file is forged in a process of its own (a
    property's first type sticks for a process), then `fosc-mj plot` draws it, exit 0."""
    forge = (
        "import sys; from pathlib import Path; from tests.test_hostile_files import GOOD, _forge; "
        "w = {f'/{r}{e}': c for r in ('arc', 'drc') for e, c in GOOD.items()}; "
        "_forge(Path(sys.argv[1]), w, {f'{r}_metrics': {'e_final_max_m': 1e-4, 'e_final_window_s': 'five'} "
        "for r in ('arc', 'drc')})"
    )
    root = Path(__file__).resolve().parents[1]
    forged = tmp_path / "forged.rrd"
    subprocess.run([sys.executable, "-c", forge, str(forged)], check=True, cwd=root, timeout=120)
    done = subprocess.run([sys.executable, "-m", "fosc_mj", "plot", str(forged), "--out", str(tmp_path / "f.png")],
                          capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 0 and "Traceback" not in done.stderr, done.stderr
    assert (tmp_path / "f.png").stat().st_size > 10_000


def test_a_recordings_embedded_scenario_is_bounded_like_a_scenario_file(tmp_path, capsys):
    from fosc_mj.scenario.files import MAX_SCENARIO_FILE_BYTES

    huge = '{"controller": "arc", "scenario": {"description": "' + "x" * (20 << 20) + '"}}'
    path = _forge(tmp_path / "r.rrd", GOOD, {"scenario": {"json": huge}})
    err = _one_line_error(["run", "--from-recording", str(path)], capsys)
    assert f"holds a scenario of {len(huge)} characters, over {MAX_SCENARIO_FILE_BYTES}" in err


def test_a_recording_that_only_claims_a_long_demo_is_refused_before_any_run(tmp_path, capsys):
    """`plot` draws a demo's figure by running the demo again at its recorded duration: a 5 KB file
    claiming 2,000 s of why_adapt would cost minutes and gigabytes. The duration must be what the
    recording's runs span."""
    widths = {f"/{r}{e}": w for r in ("arc", "drc") for e, w in GOOD.items()}
    forged = _forge(tmp_path / "forged.rrd", widths, {"demo": {"name": "why_adapt", "duration_s": 2000.0}})
    assert forged.stat().st_size < 20_000
    err = _one_line_error(["plot", str(forged), "--out", str(tmp_path / "f.png")], capsys)
    assert "claims a demo of 2000 s but holds 0.004 s of its runs; allowed:" in err
    assert not (tmp_path / "f.png").exists()


def test_a_demos_own_recording_at_its_duration_is_drawn_again(tmp_path):
    from fosc_mj import cli

    assert cli.main(["demo", "why_adapt", "--duration-s", "1.5", "--out", str(tmp_path), "--quiet"]) == 0
    assert cli.main(["plot", str(tmp_path / "demo_why_adapt.rrd"), "--out", str(tmp_path / "again.png")]) == 0
    assert (tmp_path / "again.png").stat().st_size > 10_000
