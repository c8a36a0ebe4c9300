"""Every teaching demo runs headless, writes a recording that verifies (with its notes), a figure and
its note as Markdown; each demo's claims are asserted in tests/test_demo_NAME.py."""

from __future__ import annotations

import os
import subprocess
import sys

import matplotlib.image
import pytest

from fosc_mj.teaching.demos import DEMOS, run_demo
from fosc_mj.viz import readback
from tests.support import RERUN


@pytest.mark.parametrize("name", list(DEMOS))
def test_every_demo_runs_headless_and_leaves_a_recording_and_a_figure(name, tmp_path):
    output = run_demo(name, out_dir=tmp_path, duration_s=1.0)
    env = dict(os.environ, RERUN_ANALYTICS="0")
    assert subprocess.run([str(RERUN), "rrd", "verify", str(output.recording)], env=env).returncode == 0
    stats = subprocess.run(
        [str(RERUN), "rrd", "stats", str(output.recording)], env=env, capture_output=True, text=True
    ).stdout
    assert "/explanation" in stats
    labels = list(output.runs)
    series = readback.read(output.recording, [f"/{labels[0]}/tracking/error"]).series
    assert series[f"/{labels[0]}/tracking/error"][1].shape == (1000, 1)
    assert matplotlib.image.imread(output.figure).shape[1] == 900
    assert output.note_file.read_text() == output.note  # its note, as Markdown beside the figure


def test_demo_list_and_unknown_demo():
    listed = subprocess.run([sys.executable, "-m", "fosc_mj", "demo", "--list"], capture_output=True, text=True)
    assert [line.split()[0] for line in listed.stdout.splitlines()] == list(DEMOS)
    bad = subprocess.run([sys.executable, "-m", "fosc_mj", "demo", "why_adpt"], capture_output=True, text=True)
    assert bad.returncode == 2 and "(did you mean 'why_adapt'?)" in bad.stderr


def test_viewer_without_a_display_is_a_one_line_error():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    result = subprocess.run(
        [sys.executable, "-m", "fosc_mj", "demo", "friction", "--viewer"], capture_output=True, text=True, env=env
    )
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "fosc-mj: error: --viewer needs a display (DISPLAY is not set); run the demo without it for headless use"
    ]
