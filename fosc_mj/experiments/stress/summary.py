"""What a sweep prints and draws: per-controller summary lines, one e_F figure per axis, and the
recording of each controller's worst run."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from fosc_mj.experiments.stress.axes import Axis, scenario_at
from fosc_mj.experiments.stress.table import Row
from fosc_mj.scenario import Scenario


def summary_lines(rows: list[Row], controllers: tuple[str, ...]) -> list[str]:
    """Per controller: its runs, how many diverged or failed, the median and largest e_F."""
    lines = []
    for c in controllers:
        mine = [r for r in rows if r.controller == c]
        bad = sum(1 for r in mine if r.failed)
        e_f = sorted(r.e_final_max_m * 1e3 for r in mine if r.e_final_max_m is not None)
        median = e_f[len(e_f) // 2] if e_f else float("nan")
        largest = e_f[-1] if e_f else float("nan")
        lines.append(
            f"  {c:9s} {len(mine)} runs, {bad} diverged or failed, e_F median {median:.4f} mm, max {largest:.4f} mm"
        )
    return lines


def summary_figures(rows: list[Row], axes: list[Axis], out: Path) -> list[Path]:
    """Per axis: e_F against the axis value, one series per controller; diverged runs on the
    divergence line (drawn at the largest finite e_F times 2). Rows without an e_F are left out."""
    from fosc_mj.viz import figures

    rows = [r for r in rows if r.e_final_max_m is not None]
    paths = []
    for axis in axes:
        lines = []
        finite = [r.e_final_max_m for r in rows if not r.failed]
        ceiling = 2 * max(finite) * 1e3 if finite else 1.0
        for controller in sorted({r.controller for r in rows}):
            pts = []
            for r in rows:
                if r.controller != controller:
                    continue
                x = r.point[axis.label]
                if isinstance(x, str):  # a named choice: plotted at its index in the axis
                    x = axis.values.index(x)
                pts.append((x, ceiling if r.failed else r.e_final_max_m * 1e3))
            pts.sort()
            lines.append(figures.Line(controller, np.array([p[0] for p in pts]), np.array([p[1] for p in pts])))
        xs = np.array(sorted({x for line in lines for x in line.x}))
        if xs.size:
            style = {"color": "0.5", "ls": "--", "marker": "none"}
            lines.append(figures.Line("diverged or failed runs (drawn here)", xs, np.full(xs.size, ceiling), style))
        xlabel = f"{axis.label} [{_axis_unit(axis.label)}]"
        if axis.values and isinstance(axis.values[0], str):
            xlabel = f"{axis.label} [index: " + ", ".join(f"{i} = {v}" for i, v in enumerate(axis.values)) + "]"
        panel = figures.Panel(f"e_F against {axis.label}", "e_F [mm]", lines, xlabel)
        paths.append(figures.plot_panels(out / f"stress_{axis.label}.png", [panel], title="stress sweep", markers=True))
    return paths


def _axis_unit(label: str) -> str:
    """A sweep axis's unit: a mismatch is a factor; a parameter says its unit in its name."""
    from fosc_mj.scenario.annotations import unit_of

    section, _, key = label.rpartition(".")
    return "factor" if section == "mismatch" else unit_of(key) or "dimensionless"


def worst_recordings(base: Scenario, rows: list[Row], out: Path) -> list[Path]:
    """The .rrd of the worst run (largest e_F, diverged counting as worst) of each controller."""
    from fosc_mj.run.single import run_scenario

    paths = []
    for controller in sorted({r.controller for r in rows}):
        mine = [r for r in rows if r.controller == controller and not r.error]
        if not mine:
            continue
        worst = max(mine, key=lambda r: (r.diverged, float(r.e_final_max_m or 0.0)))
        run = run_scenario(scenario_at(base, worst.point), controller)
        paths.append(run.save_recording(out / f"worst_{controller}.rrd"))
    return paths


