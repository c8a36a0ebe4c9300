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


def fosc_here(*args: str, cwd: str | Path) -> subprocess.CompletedProcess:
    """`fosc-mj ARGS` in this process (`cli.main`, in `cwd`), as `fosc` reports it: argparse's exit
    is the return code, stdout and stderr captured. About a second faster a call than `fosc`;
    `fosc` stays the check of the console script itself."""
    import contextlib
    import io
    import os

    from fosc_mj import cli

    out, err, before = io.StringIO(), io.StringIO(), os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = cli.main(list(args))
            except SystemExit as exit_:
                code = exit_.code if isinstance(exit_.code, int) else 2
    finally:
        os.chdir(before)
    return subprocess.CompletedProcess(["fosc-mj", *args], code, out.getvalue(), err.getvalue())


def make_metrics(**values) -> Metrics:
    """The metrics of a tracking run with `values` (field name -> value) and every other index NaN."""
    tracking = {"diverged": False, "outcome": "tracking", "error": None}
    return dataclasses.replace(Metrics.failed(""), **{**tracking, **values})
