"""Every teaching demo runs headless, writes a recording that verifies (with its notes), a figure and
its note as Markdown; each demo's claims are asserted in tests/teaching/test_demo_NAME.py."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from fosc_mj.teaching.demos import DEMOS
from tests.demo_support import assert_runs_headless


@pytest.mark.parametrize("name", list(DEMOS))
def test_every_demo_runs_headless_and_leaves_a_recording_and_a_figure(name, tmp_path):
    assert_runs_headless(name, tmp_path)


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
