"""Play an excitation open loop on a scenario's engine plant, and log any run as a rig would.

`play` runs the voltage table through the scenario's engine plant (its `mismatch` and effects) and
its sensing, exactly as `fosc-mj run` builds them; `log_of` turns a run's buffers into a `RigLog`:
the controller's command and the positions its sensing produced (counts where the scenario has
encoders), which is what the rig's real-time software records. `engine_warnings` counts MuJoCo's
own warnings (printed one by one by the engine, thousands of them on an unstable plant) and says
them in one line.
"""

from __future__ import annotations

import threading
import warnings
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager

import mujoco
import numpy as np

from fosc_mj.identify.excitation import Excitation
from fosc_mj.identify.rig_log import MIN_SAMPLES, RAIL_M, RigLog, from_arrays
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


def play(scenario: Scenario, excitation: Excitation) -> tuple[RigLog | None, SimulationResult]:
    """The log the rig would record playing `excitation` open loop, and the run's buffers. A run
    that diverged or was interrupted logs what it computed, noted as partial (None where that is
    under the `MIN_SAMPLES` a log holds)."""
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
    if result.diverged or result.interrupted:
        if _on_the_rail(_logged_positions(result)) < MIN_SAMPLES:
            return None, result
        notes = (*notes, f"partial: {result.samples * period:g} s of the excitation's {scenario.duration_s:g} s")
    return log_of(result, scenario, source=f"fosc-mj excite --play {scenario.name}", notes=notes), result


def log_of(result: SimulationResult, scenario: Scenario, *, source: str = "", notes: tuple[str, ...] = ()) -> RigLog:
    """What the rig logs of a run: time, the controller's command and the measured positions (the
    sensing's readings, counts per metre where both carts have encoders; else the positions the
    loop's effects let the controller measure, or the engine's)."""
    y = _logged_positions(result)
    n = _on_the_rail(y)
    y = y[:n]
    sensing = scenario.sensing
    encoders = result.y_measured is not None and sensing.sensor_cart1 == "encoder" and sensing.sensor_cart2 == "encoder"
    counts_per_m = (sensing.counts_per_m_cart1, sensing.counts_per_m_cart2) if encoders else None
    engine = ", ".join(f"{k} x{v:.6g}" for k, v in sorted(scenario.mismatch.items())) or "none"
    effects = ", ".join(sorted(scenario.effects)) or "none"
    synthetic = f"synthetic: simulated by {source or 'fosc-mj'}, not recorded on a rig"
    notes = (f"{synthetic} (engine mismatch: {engine}; effects: {effects})", *notes)
    if result.stop_reason:
        notes = (*notes, f"stopped: {result.stop_reason}")
    if n < result.samples:
        notes = (*notes, f"cut at t = {result.t_s[n]:.4f} s, where a cart left the rail (|y| > {RAIL_M:g} m)")
    # the engine's clock to the nanosecond: a rig's timestamps, not the sum of a million float steps
    return from_arrays(np.round(result.t_s[:n], 9), result.u_command_v[:n], y, counts_per_m, source=source, notes=notes)


def _logged_positions(result: SimulationResult) -> np.ndarray:
    """What the controller measured of both carts (n x 2, m): the sensing's readings, else the
    positions the loop's effects let it measure, else the engine's."""
    n = result.samples
    if result.y_measured is not None:
        return result.y_measured[:n]
    if result.x_estimated is not None:
        return result.x_estimated[:n][:, [0, 2]]
    return result.x[:n][:, [0, 2]]


def _on_the_rail(y_m: np.ndarray) -> int:
    """The samples before the first where a cart is past the rail's `RAIL_M` (a run that diverged
    under a divergence limit beyond the rail): a log holds positions on the rail only."""
    off = np.flatnonzero(~(np.abs(y_m) <= RAIL_M).all(axis=1))  # NaN too
    return int(off[0]) if off.size else len(y_m)


@contextmanager
def engine_warnings(during: str) -> Iterator[Counter]:
    """While the block runs, MuJoCo's warnings are counted instead of printed (the engine prints
    each, thousands on an unstable plant); then one warning line says how many and of what kind.
    The handler installed before is restored."""
    seen: Counter = Counter()
    lock = threading.Lock()  # rollouts warn from their worker threads

    def count(message: str) -> None:
        kind = message.split(" Time = ")[0].strip()  # the same warning at each step differs in its time only
        with lock:
            seen[kind] += 1

    previous = mujoco.get_mju_user_warning()
    mujoco.set_mju_user_warning(count)
    try:
        yield seen
    finally:
        mujoco.set_mju_user_warning(previous)
        if seen:
            total = sum(seen.values())
            kind, times = seen.most_common(1)[0]
            others = f", and {len(seen) - 1} other kinds" if len(seen) > 1 else ""
            times_said = "once" if total == 1 else f"{total} times"
            warnings.warn(
                f"MuJoCo warned {times_said} {during} ({times}x {kind!r}{others})",
                stacklevel=3,
            )
