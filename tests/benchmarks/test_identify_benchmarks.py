"""The identification benchmarks run (smoke sizes: one held-out draw; one study per tuned-on plant)
and rewrite only their docs blocks; their numbers are not asserted."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
@pytest.mark.parametrize(("module", "block"), [("benchmarks.identify", "identify"), ("benchmarks.twin", "twin")])
def test_smoke_measures_every_figure_and_rewrites_only_its_docs_block(tmp_path, module, block):
    out, page = tmp_path / "figures.json", tmp_path / "page.md"
    page.write_text(f"# before\n\n<!-- make bench: {block} -->\nold\n<!-- end -->\n\nafter\n", encoding="utf-8")
    done = subprocess.run([sys.executable, "-m", module, "--smoke", "--json", str(out), "--docs", str(page)],
                          cwd=ROOT, capture_output=True, text=True, timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    figures = json.loads(out.read_text())
    text = page.read_text(encoding="utf-8")
    assert text.startswith(f"# before\n\n<!-- make bench: {block} -->\n") and "old" not in text
    assert text.endswith("<!-- end -->\n\nafter\n")
    if block == "identify":
        assert figures["draws"] == 1 and 0 <= figures["coverage"] <= 1 and figures["seconds"]["max"] > 0
    else:
        rows = figures["controllers"]["lqr"]
        assert set(rows) >= {"twin", "hidden", "nominal"} and rows["twin_over_hidden"] > 0
