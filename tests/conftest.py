"""Shared fixtures: guards that no test leaves MuJoCo's process-global control callback installed,
that no process started by the suite (viewer, server, Ray, worker pool) outlives it, and that no
test leaves files outside its temporary folders (the kernel cache included: the suite has its own)."""

from __future__ import annotations

import os
import shutil
import signal
import tempfile
import time
import uuid
from pathlib import Path

import mujoco
import pytest

# Every process the suite starts inherits this mark (set before any test module copies os.environ),
# so one that outlives its parent and is re-parented to init is still found at the end.
SESSION_MARK = "FOSC_MJ_TEST_SESSION"
os.environ[SESSION_MARK] = uuid.uuid4().hex
# The suite's own kernel and compiled-loop cache, so that no test writes into the user's
# ~/.cache (set here, before any test module copies os.environ for its subprocesses).
SUITE_CACHE = tempfile.mkdtemp(prefix="fosc-mj-test-cache-")
os.environ["FOSC_MJ_CACHE"] = SUITE_CACHE
# A suite started in the background by a shell without job control (`cmd &` in a script) inherits
# SIGINT and SIGQUIT ignored, and so would every command it starts: the Ctrl-C tests could not
# interrupt anything. Python's own handler here makes the children start with the default again.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
REPO = Path(__file__).resolve().parents[1]
# what the tooling itself writes in the checkout: environments, build output, tool caches
_TOOLING = {".git", ".venv", ".uv", "build", "site", ".cache", ".pytest_cache", ".hypothesis", ".ruff_cache"}
# helpers that end with this interpreter by design (they exit when its pipe to them closes)
_ENDS_WITH_US = ("multiprocessing.resource_tracker", "multiprocessing.forkserver")


def _marked_processes() -> dict[int, str]:
    """pid -> command line of every other process carrying this session's mark (or our child)."""
    mark = f"{SESSION_MARK}={os.environ[SESSION_MARK]}".encode()
    me, found = os.getpid(), {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == me:
            continue
        try:
            environ = (entry / "environ").read_bytes()
            status = (entry / "status").read_text()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
        except OSError:  # gone meanwhile, or not ours to read
            continue
        ppid = next((int(line.split()[1]) for line in status.splitlines() if line.startswith("PPid:")), 0)
        zombie = any(line.startswith("State:") and "Z" in line.split()[1] for line in status.splitlines())
        if zombie or any(helper in cmdline for helper in _ENDS_WITH_US):
            continue
        if mark in environ.split(b"\0") or ppid == me:
            found[int(entry.name)] = cmdline or entry.name
    return found


@pytest.fixture(scope="session", autouse=True)
def no_process_outlives_the_suite():
    if not Path("/proc/self/environ").exists():  # the check reads /proc (Linux)
        yield
        return
    before = set(_marked_processes())
    yield
    deadline = time.monotonic() + 10.0  # a pool or a cluster shutting down gets a moment
    left = {p: c for p, c in _marked_processes().items() if p not in before}
    while left and time.monotonic() < deadline:
        time.sleep(0.2)
        left = {p: c for p, c in _marked_processes().items() if p not in before}
    for pid in left:  # stop them, then fail: the next run starts clean
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    assert not left, "processes started by the tests outlived the suite: " + "; ".join(
        f"{pid}: {cmd[:120]}" for pid, cmd in sorted(left.items())
    )


def _checkout_files() -> dict[str, int]:
    """Every file of the checkout outside the tooling's folders, with its modification time (ns)."""
    found = {}
    for folder, dirs, files in os.walk(REPO):
        dirs[:] = [d for d in dirs if d not in _TOOLING and d != "__pycache__" and not d.endswith(".egg-info")]
        for name in files:
            path = Path(folder) / name
            try:
                found[str(path.relative_to(REPO))] = path.stat().st_mtime_ns
            except OSError:
                continue
    return found


@pytest.fixture(scope="session", autouse=True)
def no_files_outside_temporary_folders():
    before = _checkout_files()
    yield
    after = _checkout_files()
    shutil.rmtree(SUITE_CACHE, ignore_errors=True)
    written = sorted(path for path, mtime in after.items() if before.get(path) != mtime)
    assert not written, f"tests wrote into the checkout instead of a temporary folder: {written[:10]}"


@pytest.fixture(autouse=True)
def no_control_callback_leaks():
    assert mujoco.get_mjcb_control() is None, "a control callback was installed before the test"
    yield
    leaked = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(None)
    assert leaked is None, f"the test left a control callback installed: {leaked!r}"
