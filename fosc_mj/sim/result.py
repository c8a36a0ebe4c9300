"""The result of one run: per-sample buffers in SI units and how the run ended.

Plain numpy data, so that everything downstream (metrics, recordings, figures) reads results
without importing the engine or the loop that produced them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from fosc_mj.errors import ConfigError


@dataclass
class SimulationResult:
    """Per-sample buffers (one row per control period, SI units) and how the run ended."""

    controller: str
    signal_names: tuple[str, ...]
    t_s: np.ndarray  # (n,)
    x: np.ndarray  # (n, 4): y1, y1dot, y2, y2dot
    ref: np.ndarray  # (n, 5): y_d and derivatives 1..4
    u_command_v: np.ndarray  # (n,) what the controller asked for
    u_v: np.ndarray  # (n,) what the motor got (saturated)
    signals: np.ndarray  # (n, len(signal_names))
    voltage_limit_v: float
    control_period_s: float
    steps: int = 0
    wall_time_s: float = 0.0
    diverged: bool = False
    interrupted: bool = False
    stop_reason: str = ""
    extras: dict = field(default_factory=dict)
    # what the controller received (n, 4) where a measurement stage stood between it and the engine
    # (None: it received x); the positions the sensors gave (n, 2) where a sensing stage ran
    x_estimated: np.ndarray | None = None
    y_measured: np.ndarray | None = None

    def signal(self, name: str) -> np.ndarray:
        if name not in self.signal_names:
            raise ConfigError(f"no signal {name!r}; recorded: {', '.join(self.signal_names)}")
        return self.signals[:, self.signal_names.index(name)]

    @property
    def samples(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def tracking_error_m(self) -> np.ndarray:
        """z1 = y1 - y_d at every sample."""
        return self.x[:, 0] - self.ref[:, 0]
