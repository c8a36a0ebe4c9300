"""`Plant`: a compiled model, its data and named accessors for the signals of eq. (1)-(3)."""

from __future__ import annotations

import mujoco
import numpy as np

from fosc_mj.plant.model import EngineOptions, load
from fosc_mj.plant.params import PlantParams

DEFAULT_ENGINE_LOG = "MUJOCO_LOG.TXT"


def keep_engine_log_out_of_the_working_folder() -> None:
    """MuJoCo appends each warning (a bad state, a full buffer) to MUJOCO_LOG.TXT in the current
    folder, a file the user never asked for; a run's stop reason says what the warning said, and
    the console line stays. A log file the embedding program set itself is left as it is."""
    config = mujoco.MjLogConfig.get()
    if config.logfile == DEFAULT_ENGINE_LOG:
        config.logfile = ""
        config.set()


keep_engine_log_out_of_the_working_folder()


class Plant:
    """The floating oscillator in MuJoCo, with accessors named after the paper's symbols.

    The constant disturbances Delta_1n, Delta_2n of eq. (1) enter with a minus sign as applied
    joint forces (`qfrc_applied`), re-applied on every `reset()` (MuJoCo's reset zeroes them).
    """

    def __init__(self, params: PlantParams | None = None, engine: EngineOptions | None = None, *, edit=None, **kw):
        self.params = (params or PlantParams()).with_overrides(**kw)
        self.engine = engine or EngineOptions()
        self.model = load(self.params, self.engine, edit=edit)
        self.data = mujoco.MjData(self.model)
        self._dof1 = self.model.jnt_dofadr[self.model.joint("y1").id]
        self._dof2 = self.model.jnt_dofadr[self.model.joint("y2").id]
        self._q1 = self.model.jnt_qposadr[self.model.joint("y1").id]
        self._q2 = self.model.jnt_qposadr[self.model.joint("y2").id]
        self._motor = self.model.actuator("motor").id
        # where x = (y1, y1', y2, y2') and u live in qpos / qvel / ctrl: the loop reads them by index
        self.state_index = (self._q1, self._dof1, self._q2, self._dof2)
        self.motor_index = self._motor
        self._spring = self.model.tendon("spring").id
        self.reset()

    def reset(
        self, y1_m: float = 0.0, y1dot_m_per_s: float = 0.0, y2_m: float = 0.0, y2dot_m_per_s: float = 0.0
    ) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[self._q1], self.data.qpos[self._q2] = y1_m, y2_m
        self.data.qvel[self._dof1], self.data.qvel[self._dof2] = y1dot_m_per_s, y2dot_m_per_s
        self.apply_disturbances()
        mujoco.mj_forward(self.model, self.data)

    def apply_disturbances(self, extra_cart1_n: float = 0.0, extra_cart2_n: float = 0.0) -> None:
        """Set the applied forces to -Delta_in (eq. 1) plus any extra force on each cart."""
        self.data.qfrc_applied[self._dof1] = -self.params.disturbance_cart1_n + extra_cart1_n
        self.data.qfrc_applied[self._dof2] = -self.params.disturbance_cart2_n + extra_cart2_n

    @property
    def state(self) -> tuple[float, float, float, float]:
        """x = (y1, y1dot, y2, y2dot) of eq. (3), in m and m/s."""
        q, v = self.data.qpos, self.data.qvel
        return (float(q[self._q1]), float(v[self._dof1]), float(q[self._q2]), float(v[self._dof2]))

    @property
    def y1_m(self) -> float:
        return float(self.data.qpos[self._q1])

    @property
    def y2_m(self) -> float:
        return float(self.data.qpos[self._q2])

    @property
    def y1dot_m_per_s(self) -> float:
        return float(self.data.qvel[self._dof1])

    @property
    def y2dot_m_per_s(self) -> float:
        return float(self.data.qvel[self._dof2])

    @property
    def voltage_v(self) -> float:
        """The commanded voltage as the engine applies it (clamped to the limit)."""
        limit = self.params.voltage_limit_v
        return float(np.clip(self.data.ctrl[self._motor], -limit, limit))

    @voltage_v.setter
    def voltage_v(self, value: float) -> None:
        self.data.ctrl[self._motor] = value

    @property
    def motor_force_n(self) -> float:
        """F = a1 u - a2 y2dot of eq. (2), as the engine computed it at the last forward pass."""
        return float(self.data.actuator_force[self._motor])

    @property
    def spring_force_n(self) -> float:
        """Spring force on cart 1, k (y2 - y1), as the engine applied it (positive toward +x)."""
        return float(self.data.qfrc_spring[self._dof1])

    def step(self, nstep: int = 1) -> None:
        mujoco.mj_step(self.model, self.data, nstep)
