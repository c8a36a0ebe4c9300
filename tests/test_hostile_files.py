"""Files a user names that are not what they seem: a FIFO, a page that is not UTF-8, a value of a
million characters. Each is one line and exit 2, without blocking and without a traceback."""

from __future__ import annotations

import os
import shutil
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
