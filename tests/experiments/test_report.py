"""`fosc-mj report`: every results table of the docs is what fresh runs give, so no typed number can
drift; the blocks are found, replaced and checked as the command line does it."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import pytest

from fosc_mj.errors import ConfigError
from fosc_mj.experiments import report
from fosc_mj.experiments.report import format as fmt
from fosc_mj.experiments.report import results
from tests.support import ENV, fosc, make_metrics

ROOT = Path(__file__).resolve().parents[2]
FAST = [name for name, t in report.TABLES.items() if not t.slow]
SLOW = [name for name, t in report.TABLES.items() if t.slow]


def shown() -> dict[str, list[str]]:
    """Table name -> the block bodies the pages hold for it."""
    bodies: dict[str, list[str]] = {}
    for path in report.documents(ROOT):
        for block in report.find_blocks(path.read_text(encoding="utf-8"), str(path)):
            bodies.setdefault(block.name, []).append(block.body)
    return bodies


@pytest.fixture(scope="module")
def fast_tables() -> dict[str, str]:
    return report.generate(FAST, workers=1)  # each distinct run once, shared between tables


def test_every_table_is_shown_in_the_docs_and_every_block_names_a_table():
    bodies = shown()
    assert set(bodies) == set(report.TABLES)
    assert "headline" in {b.name for b in report.find_blocks((ROOT / "README.md").read_text())}


@pytest.mark.parametrize("name", FAST)
def test_the_docs_show_what_the_runs_give(fast_tables, name):
    for body in shown()[name]:
        assert body == fast_tables[name], f"docs differ from `fosc-mj report {name}`: run fosc-mj report --write"


@pytest.mark.slow
@pytest.mark.parametrize("name", SLOW)
def test_the_docs_show_what_the_slow_tables_give(name):
    text = report.generate([name], workers=1)[name]
    for body in shown()[name]:
        assert body == text, f"docs differ from `fosc-mj report {name}`: run fosc-mj report --write"


def test_the_paper_arc_sentence_comes_from_the_outcome():
    base = make_metrics(e_rms_m=2e-4, e_final_max_m=3e-4, saturation_fraction=0.5, sim_time_s=20.0)
    cycle = results._arc_paper({p: dataclasses.replace(base, outcome="limit_cycle") for p in ("soft", "hard")})
    assert "falls into a +-6 V saturation limit cycle (50.0 % saturated) with soft and hard stiction" in cycle
    soft, hard = (dataclasses.replace(base, outcome=o) for o in ("tracking", "diverged"))
    mixed = results._arc_paper({"soft": soft, "hard": hard})
    assert "tracks (RMS z1 0.200 mm, e_F 0.300 mm) with soft stiction and diverged at 20 s with hard" in mixed
    assert "limit cycle" not in mixed


def test_cells_write_three_digits_and_label_outcomes():
    assert [fmt.num(v) for v in (0.0899, 0.1071, 1.0081, 48.73, 1040.4, 0.0)] == [
        "0.090",
        "0.107",
        "1.01",
        "48.7",
        "1040",
        "0",
    ]
    m = make_metrics(e_rms_m=1e-4, e_final_max_m=9e-5, saturation_fraction=0.2, sim_time_s=14.46)
    assert fmt.rms_ef(dataclasses.replace(m, outcome="tracking")) == "0.100 / 0.090 (20 % saturated)"
    assert fmt.rms_ef(dataclasses.replace(m, outcome="limit_cycle")) == "0.100 / 0.090 (limit cycle)"
    assert fmt.rms_ef(dataclasses.replace(m, outcome="diverged")) == "diverged at 14.5 s"
    assert fmt.rms_ef(dataclasses.replace(m.failed("a fault"), outcome="diverged")) == "failed: a fault"


def test_blocks_are_replaced_in_place_and_a_broken_block_is_one_line():
    text = "a\n<!-- fosc-mj report: x -->\nold\n<!-- end -->\nb\n<!-- fosc-mj report: y -->\n<!-- end -->\n"
    assert [(b.name, b.body) for b in report.find_blocks(text)] == [("x", "old"), ("y", "")]
    new = report.replace_blocks(text, {"x": "| 1 |\n| 2 |", "y": "z"})
    assert (
        new
        == "a\n<!-- fosc-mj report: x -->\n| 1 |\n| 2 |\n<!-- end -->\nb\n<!-- fosc-mj report: y -->\nz\n<!-- end -->\n"
    )
    with pytest.raises(ConfigError, match="has no <!-- end -->"):
        report.find_blocks("<!-- fosc-mj report: x -->\nold\n")
    with pytest.raises(ConfigError, match="opens inside 'x'"):
        report.find_blocks("<!-- fosc-mj report: x -->\n<!-- fosc-mj report: y -->\n<!-- end -->")


def test_check_finds_a_stale_block_and_write_refreshes_it(tmp_path):
    (tmp_path / "docs").mkdir()
    page = tmp_path / "docs" / "page.md"
    page.write_text("# page\n\n<!-- fosc-mj report: arc_paper -->\ntyped by hand\n<!-- end -->\n")
    check = fosc("report", "--check", "--workers", "1", "--root", str(tmp_path))
    assert check.returncode == 1 and f"differs: {page}: arc_paper" in check.stdout
    assert len(check.stderr.strip().splitlines()) == 1 and "fosc-mj report --write" in check.stderr
    write = fosc("report", "--write", "--workers", "1", "--root", str(tmp_path))
    assert write.returncode == 0 and f"rewritten: {page}: arc_paper" in write.stdout
    blocks = report.find_blocks(page.read_text())
    assert blocks[0].body == report.generate(["arc_paper"])["arc_paper"]
    assert (
        page.read_text().startswith("# page\n\n") and fosc("report", "--check", "--root", str(tmp_path)).returncode == 0
    )


def test_bad_names_and_blocks_are_one_line_errors(tmp_path):
    unknown = fosc("report", "headlin")
    assert unknown.returncode == 2 and "unknown report table 'headlin' (did you mean 'headline'?)" in unknown.stderr
    (tmp_path / "README.md").write_text("<!-- fosc-mj report: nope -->\n<!-- end -->\n")
    bad = fosc("report", "--check", "--root", str(tmp_path))
    assert bad.returncode == 2 and "report block 'nope' names no table" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1
    empty = fosc("report", "--check", "--root", str(tmp_path / "none"))
    assert empty.returncode == 2 and "holds no README.md" in empty.stderr


@pytest.mark.slow
def test_the_docs_hold_under_the_blas_kernels_of_another_cpu():
    """Every block of the docs, regenerated in a process whose OpenBLAS runs another CPU's kernels
    (Sandybridge where this one was told Prescott), reads the same: no table depends on them."""
    core = "Sandybridge" if os.environ.get("OPENBLAS_CORETYPE") == "Prescott" else "Prescott"
    check = fosc("report", "--check", "--workers", "2", "--root", str(ROOT), env={**ENV, "OPENBLAS_CORETYPE": core})
    assert check.returncode == 0, check.stdout[-3000:] + check.stderr[-2000:]
    assert "every report block matches the runs" in check.stdout
