"""Helpers shared by the test modules: the CLI as a user runs it, Rerun's command line, and metrics
made by hand."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

from fosc_mj.sim.metrics import Metrics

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


def make_metrics(**values) -> Metrics:
    """The metrics of a tracking run with `values` (field name -> value) and every other index NaN."""
    tracking = {"diverged": False, "outcome": "tracking", "error": None}
    return dataclasses.replace(Metrics.failed(""), **{**tracking, **values})
