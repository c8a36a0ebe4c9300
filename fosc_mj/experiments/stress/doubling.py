"""`fosc-mj stress --doubling`: where each effect doubles each controller's nominal e_F."""

from __future__ import annotations

import math

from fosc_mj.experiments.stress.axes import Axis, parse_axis
from fosc_mj.experiments.stress.jobs import run_jobs
from fosc_mj.experiments.stress.table import Row
from fosc_mj.scenario import Scenario

# `fosc-mj stress --doubling`: one grid per effect, mild to severe, on which the e_F of each
# controller is compared with its own nominal e_F (the same scenario without the effect).
DOUBLING_AXES = (
    "stiction_stiffness.impedance=0.9,0.95,0.99,0.999,0.9999",
    "mismatch.coulomb_cart1_n=1.25,1.5,2,3,4,6",
    "mismatch.coulomb_cart2_n=1.25,1.5,2,3,4,6",
    "asymmetric_friction.extra_n=0.1,0.25,0.5,1,2,3",
    "motor_lag.time_constant_s=0.001,0.002,0.005,0.01,0.02,0.05,0.1",
    "voltage_limit.volts=5,4,3,2.5,2,1.5",
    "flexible_mode.mass_kg=0.01,0.05,0.1,0.2,0.5,1",
    "mismatch.mass_cart1_kg=1.1,1.25,1.5,2,3",
    "mismatch.spring_stiffness_n_per_m=1.1,1.25,1.5,2,3",
    "encoder.resolution_m=1e-7,3e-7,1e-6,3e-6,1e-5,2.275e-5",
    "sensor_noise.std_m=1e-6,1e-5,3e-5,1e-4,3e-4,1e-3",
    "delay.periods=1,2,3,5,10,20",
    "disturbance.amplitude_n=0.5,1,2,5,10,20",
    "end_stops.range_m=0.1,0.05,0.03,0.025,0.021",
    "cart_collision.gap_m=0.1,0.02,0.01,0.005,0.002,0.001",
)


def doubling_sweep(
    base: Scenario,
    controllers: tuple[str, ...],
    *,
    workers: int | None = None,
    on_row=None,
    backend: str = "process",
    address: str | None = None,
):
    """Every axis of DOUBLING_AXES (one at a time) and the nominal run, for every controller."""
    axes = [parse_axis(text) for text in DOUBLING_AXES]
    points = [{}] + [{axis.label: v} for axis in axes for v in axis.values]
    jobs = [(i, base, p, c) for i, (p, c) in enumerate((p, c) for p in points for c in controllers)]
    return axes, run_jobs(jobs, workers=workers, on_row=on_row, backend=backend, address=address)


def doubling_table(axes: list[Axis], rows: list[Row], controllers: tuple[str, ...]) -> list[dict]:
    """Per axis and controller: where e_F reaches twice its nominal value, as text: the grid
    interval `a to b` from the last magnitude below it to the first at or above it. Not a point
    interpolated inside the interval: e_F between grid points is not linear in the magnitude, and
    near collisions or stiction its value at one grid point moves with a 1e-12 change of the gains,
    which moved an interpolated point in its second digit; the interval holds."""
    nominal = {r.controller: r.e_final_max_m for r in rows if r.point == {}}
    table = []
    for axis in axes:
        entry = {"axis": axis.label}
        for c in controllers:
            points = []
            for r in rows:
                if r.controller == c and axis.label in r.point:
                    points.append((r.point[axis.label], math.inf if r.failed else r.e_final_max_m))
            order = {v: i for i, v in enumerate(axis.values)}
            points.sort(key=lambda p: order[p[0]])
            entry[c] = _crossing(points, 2 * nominal[c])
        table.append(entry)
    return table


def _crossing(points: list[tuple[float, float]], threshold: float) -> str:
    previous = None
    for value, e_f in points:
        if e_f >= threshold:
            if math.isinf(e_f):
                return f"{value:g} (diverges)" if previous is None else f"{previous[0]:g} to {value:g} (diverges)"
            if previous is None:
                return f"<= {value:g}"
            return f"{previous[0]:g} to {value:g}"
        previous = (value, e_f)
    return f"> {points[-1][0]:g}" if points else "n/a"
