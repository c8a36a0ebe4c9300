"""The scale benchmark runs (smoke sizes: a sweep on the pool and on a two-node Ray cluster, one
study shared by 1, 2 and 4 processes) and rewrites only its docs block; its numbers are not asserted."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_scale_smoke_measures_every_figure_and_rewrites_only_its_docs_block(tmp_path):
    pytest.importorskip("ray", reason="the fosc-mj[ray] extra (installed by make test)")
    out, page = tmp_path / "scale.json", tmp_path / "scale.md"
    page.write_text("# before\n\n<!-- make bench: scale -->\nold\n<!-- end -->\n\nafter\n", encoding="utf-8")
    done = subprocess.run([sys.executable, "-m", "benchmarks.scale", "--smoke", "--json", str(out), "--docs",
                           str(page)], cwd=ROOT, capture_output=True, text=True, timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    figures = json.loads(out.read_text())
    rates = [*(figures["sweep"][f"pool_{n}_runs_per_s"] for n in (1, 2)), figures["sweep"]["ray_2_nodes_runs_per_s"],
             *(figures["study"][f"{n}_processes_trials_per_s"] for n in (1, 2, 4))]  # fmt: skip
    assert all(rate > 0 for rate in rates) and figures["sweep"]["ray_join_s"] >= 0
    text = page.read_text(encoding="utf-8")
    assert text.startswith("# before\n\n<!-- make bench: scale -->\nMeasured by")
    assert text.endswith("<!-- end -->\n\nafter\n")
    assert "old" not in text and "| one SQLite study, 4 tune process(es) |" in text


def test_the_scale_page_holds_the_block_the_benchmark_rewrites():
    text = (ROOT / "docs" / "scale.md").read_text(encoding="utf-8")
    assert "<!-- make bench: scale -->" in text and "| Ray, two one-CPU nodes on loopback |" in text
