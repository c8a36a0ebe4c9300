"""What a sweep prints and draws: per-controller summary lines, one e_F figure per axis, and the
recording of each controller's worst run."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fosc_mj.experiments.stress.axes import Axis, scenario_at
from fosc_mj.experiments.stress.table import Row
from fosc_mj.scenario import Scenario


def summary_lines(rows: list[Row], controllers: tuple[str, ...]) -> list[str]:
    """Per controller: its runs, how many tracked, limit-cycled, diverged or failed (each run's
    `outcome`, computed from the run), the median and largest e_F."""
    lines = []
    for c in controllers:
        mine = [r for r in rows if r.controller == c]
        bad = sum(1 for r in mine if r.failed)
        cycling = sum(1 for r in mine if r.limit_cycle)
        e_f = sorted(r.e_final_max_m * 1e3 for r in mine if r.e_final_max_m is not None)
        median = e_f[len(e_f) // 2] if e_f else float("nan")
        largest = e_f[-1] if e_f else float("nan")
        lines.append(
            f"  {c:9s} {len(mine)} runs: {len(mine) - bad - cycling} tracking, {cycling} limit cycle, "
            f"{bad} diverged or failed; e_F median {median:.4f} mm, max {largest:.4f} mm"
        )
    return lines


def summary_figures(rows: list[Row], axes: list[Axis], out: Path) -> list[Path]:
    """Per axis, `axis_panel` drawn into `out/stress_<axis>.png`."""
    from fosc_mj.viz import figures

    paths = []
    for axis in axes:
        path = out / f"stress_{axis.label}.png"
        paths.append(figures.plot_panels(path, [axis_panel(rows, axis)], title="stress sweep", markers=True))
    return paths


def axis_panel(rows: list[Row], axis: Axis):
    """e_F against the axis value, one series per controller; diverged runs on the divergence
    line (drawn at the largest finite e_F times 2), limit-cycling ones ringed. Rows without an e_F
    are left out."""
    from fosc_mj.viz import figures

    rows = [r for r in rows if r.e_final_max_m is not None]
    lines = []
    finite = [r.e_final_max_m for r in rows if not r.failed]
    ceiling = 2 * max(finite) * 1e3 if finite else 1.0
    for controller in sorted({r.controller for r in rows}):
        mine = [r for r in rows if r.controller == controller]
        pts = sorted((_x(axis, r), ceiling if r.failed else r.e_final_max_m * 1e3) for r in mine)
        lines.append(figures.Line(controller, np.array([p[0] for p in pts]), np.array([p[1] for p in pts])))
    cycling = sorted((_x(axis, r), r.e_final_max_m * 1e3) for r in rows if r.limit_cycle)
    if cycling:  # ringed where they lie: a limit cycle can have a small e_F and still not track
        ring = {"color": "k", "ls": "none", "marker": "o", "mfc": "none", "ms": 11}
        x, y = (np.array(column) for column in zip(*cycling, strict=True))
        lines.append(figures.Line("limit cycle (ringed)", x, y, ring))
    xs = np.array(sorted({x for line in lines for x in line.x}))
    if xs.size:
        style = {"color": "0.5", "ls": "--", "marker": "none"}
        lines.append(figures.Line("diverged or failed runs (drawn here)", xs, np.full(xs.size, ceiling), style))
    xlabel = f"{axis.label} [{_axis_unit(axis.label)}]"
    if axis.values and isinstance(axis.values[0], str):
        xlabel = f"{axis.label} [index: " + ", ".join(f"{i} = {v}" for i, v in enumerate(axis.values)) + "]"
    return figures.Panel(f"e_F against {axis.label}", "e_F [mm]", lines, xlabel)


def _x(axis: Axis, row: Row) -> float:
    """Where a row lies on an axis: its value, or a named choice's index in the axis."""
    x = row.point[axis.label]
    return axis.values.index(x) if isinstance(x, str) else x


def _axis_unit(label: str) -> str:
    """A sweep axis's unit: a mismatch is a factor; a parameter says its unit in its name."""
    from fosc_mj.scenario.annotations import unit_of

    section, _, key = label.rpartition(".")
    return "factor" if section == "mismatch" else unit_of(key) or "dimensionless"


def worst_recordings(base: Scenario, rows: list[Row], out: Path) -> list[Path]:
    """The .rrd of the worst run of each controller: diverged before limit-cycling before the
    largest e_F."""
    from fosc_mj.run.single import run_scenario

    paths = []
    for controller in sorted({r.controller for r in rows}):
        mine = [r for r in rows if r.controller == controller and not r.error]
        if not mine:
            continue
        worst = max(mine, key=lambda r: (r.diverged, r.limit_cycle, float(r.e_final_max_m or 0.0)))
        run = run_scenario(scenario_at(base, worst.point), controller)
        paths.append(run.save_recording(out / f"worst_{controller}.rrd"))
    return paths


