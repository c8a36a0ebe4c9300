"""Shared fixtures; a guard that no test leaves MuJoCo's process-global control callback installed."""

from __future__ import annotations

import mujoco
import pytest


@pytest.fixture(autouse=True)
def no_control_callback_leaks():
    assert mujoco.get_mjcb_control() is None, "a control callback was installed before the test"
    yield
    leaked = mujoco.get_mjcb_control()
    mujoco.set_mjcb_control(None)
    assert leaked is None, f"the test left a control callback installed: {leaked!r}"
