"""Helpers shared by the test modules: the CLI as a user runs it, and Rerun's command line."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

# Rerun's usage analytics stay off in every process the tests start
ENV = dict(os.environ, RERUN_ANALYTICS="0")
RERUN = Path(sys.executable).with_name("rerun")


def fosc(*args: str, cwd: str | Path | None = None, env: dict | None = None) -> subprocess.CompletedProcess:
    """`python -m fosc_mj ARGS` in a fresh process, its output captured as text."""
    return subprocess.run(
        [sys.executable, "-m", "fosc_mj", *args],
        capture_output=True,
        text=True,
        env=ENV if env is None else env,
        timeout=300,
        cwd=cwd,
    )
