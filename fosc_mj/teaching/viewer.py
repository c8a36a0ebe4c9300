"""`fosc-mj demo --viewer`: MuJoCo's passive viewer beside a demo's runs."""

from __future__ import annotations

from fosc_mj.plant.builder import build_plant
from fosc_mj.scenario import SCENARIOS, Scenario


class PassiveViewer:
    """MuJoCo's passive viewer replaying each run as it is computed (a display is needed).

    It shows its own copy of the scenario's model (built as `fosc-mj run` builds it, every model
    effect included; default: the paper's experiment, the demos' base), posed from the buffers
    every 0.1 s of simulated time and paced to real time; it never touches the simulated MjData."""

    def __init__(self, scenario: Scenario | None = None):
        import os

        from fosc_mj.errors import ConfigError

        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            raise ConfigError("--viewer needs a display (DISPLAY is not set); run the demo without it for headless use")
        import mujoco
        import mujoco.viewer

        self._mujoco = mujoco
        plant = build_plant(scenario or SCENARIOS["paper"])
        self.model, self.data = plant.model, plant.data
        self._q1, _, self._q2, _ = plant.state_index
        self.viewer = mujoco.viewer.launch_passive(self.model, self.data)
        self._wall0 = None

    def __call__(self, result, rows: int) -> None:
        import time

        if self._wall0 is None or rows <= 100:
            self._wall0 = time.perf_counter() - rows * result.control_period_s
        self.data.qpos[self._q1] = result.x[rows - 1, 0]
        self.data.qpos[self._q2] = result.x[rows - 1, 2]
        self._mujoco.mj_kinematics(self.model, self.data)
        self.viewer.sync()
        lag = rows * result.control_period_s - (time.perf_counter() - self._wall0)
        if lag > 0:
            time.sleep(lag)
