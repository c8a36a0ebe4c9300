"""Play an excitation open loop on a scenario's engine plant, and log any run as a rig would.

`play` runs the voltage table through the scenario's engine plant (its `mismatch` and effects) and
its sensing, exactly as `fosc-mj run` builds them; `log_of` turns a run's buffers into a `RigLog`:
the controller's command and the positions its sensing produced (counts where the scenario has
encoders), which is what the rig's real-time software records.
"""

from __future__ import annotations

import numpy as np

from fosc_mj.identify.excitation import Excitation
from fosc_mj.identify.rig_log import RigLog, from_arrays
from fosc_mj.plant.builder import build_plant
from fosc_mj.plant.effects import LoopEffects
from fosc_mj.scenario import Scenario
from fosc_mj.sim.result import SimulationResult
from fosc_mj.sim.sensing import SensingStage
from fosc_mj.sim.simulation import Simulation


class Playback:
    """A "controller" that plays a voltage table: u = table[k] at sample k, whatever it measures."""

    name = "excitation"
    signal_names: tuple[str, ...] = ()

    def __init__(self, u_v: np.ndarray, period_s: float):
        self.u_v, self.period_s = np.asarray(u_v, dtype=float), float(period_s)

    def reset(self) -> None:
        pass

    def sample(self, t: float, x, ref, period_s: float) -> tuple[float, tuple[float, ...]]:
        k = min(int(round(t / self.period_s)), len(self.u_v) - 1)
        return float(self.u_v[k]), ()


def _zero_reference(t: float) -> tuple[float, float, float, float, float]:
    return (0.0, 0.0, 0.0, 0.0, 0.0)


def play(scenario: Scenario, excitation: Excitation) -> tuple[RigLog, SimulationResult]:
    """The log the rig would record playing `excitation` open loop, and the run's buffers."""
    period = float(excitation.t_s[1] - excitation.t_s[0])
    scenario = scenario.replace(control_period_s=period, duration_s=float(excitation.t_s[-1] + period))
    plant = build_plant(scenario)
    loop = LoopEffects(scenario.effects, scenario.control_period_s, seed=scenario.seed)
    sensing = scenario.sensing
    stage = None if sensing.exact else SensingStage(sensing, scenario.plant, scenario.control_period_s, scenario.seed)
    sim = Simulation(
        plant,
        Playback(excitation.u_v, period),
        _zero_reference,
        duration_s=scenario.duration_s,
        control_period_s=period,
        initial_state=scenario.initial_state,
        position_limit_m=scenario.divergence_limit_m,
        loop=loop if loop.active else None,
        sensing=stage,
        plant_forces=loop.forces(),
        native=False,
    )
    result = sim.run()
    notes = tuple(f"excitation: {line}" for line in excitation.describe())
    return log_of(result, scenario, source=f"fosc-mj excite --play {scenario.name}", notes=notes), result


def log_of(result: SimulationResult, scenario: Scenario, *, source: str = "", notes: tuple[str, ...] = ()) -> RigLog:
    """What the rig logs of a run: time, the controller's command and the measured positions (the
    sensing's readings, counts per metre where both carts have encoders; else the positions the
    loop's effects let the controller measure, or the engine's)."""
    n = result.samples
    if result.y_measured is not None:
        y = result.y_measured[:n]
    elif result.x_estimated is not None:
        y = result.x_estimated[:n][:, [0, 2]]
    else:
        y = result.x[:n][:, [0, 2]]
    sensing = scenario.sensing
    encoders = result.y_measured is not None and sensing.sensor_cart1 == "encoder" and sensing.sensor_cart2 == "encoder"
    counts_per_m = (sensing.counts_per_m_cart1, sensing.counts_per_m_cart2) if encoders else None
    engine = ", ".join(f"{k} x{v:.6g}" for k, v in sorted(scenario.mismatch.items())) or "none"
    effects = ", ".join(sorted(scenario.effects)) or "none"
    synthetic = f"synthetic: simulated by {source or 'fosc-mj'}, not recorded on a rig"
    notes = (f"{synthetic} (engine mismatch: {engine}; effects: {effects})", *notes)
    if result.stop_reason:
        notes = (*notes, f"stopped: {result.stop_reason}")
    # the engine's clock to the nanosecond: a rig's timestamps, not the sum of a million float steps
    return from_arrays(np.round(result.t_s[:n], 9), result.u_command_v[:n], y, counts_per_m, source=source, notes=notes)
