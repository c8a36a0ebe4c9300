"""`fosc-mj stress`: grids or Monte-Carlo draws over effect magnitudes and parameter perturbations,
for several controllers, in parallel over the machine's cores.

An axis is `SECTION.KEY=RANGE`: SECTION is an effect name (`motor_lag.time_constant_s=0.001:0.05`)
or `mismatch` (`mismatch.spring_stiffness_n_per_m=0.5:2`, a factor on the engine's plant). RANGE
is `LOW:HIGH` (uniform draws, `--samples` of them) or `A,B,C` (a grid). Draws come from `--seed` in
the parent process, so a sweep's table is the same whatever the worker count. A run that diverges
or raises is a row saying so; it never stops the sweep.
"""

from __future__ import annotations

import csv
import math
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fosc_mj.effects import EFFECTS
from fosc_mj.errors import ConfigError, FoscError, unknown_name
from fosc_mj.metrics import METRIC_KEYS
from fosc_mj.params import PlantParams
from fosc_mj.scenario import Scenario

# The default sweep (no scenario, no axis): the paper's experiment over +-20 % on the plant's
# masses, spring and Coulomb levels, the uncertainty a testbed's identification leaves.
DEFAULT_AXES = (
    "mismatch.mass_cart1_kg=0.8:1.2",
    "mismatch.mass_cart2_kg=0.8:1.2",
    "mismatch.spring_stiffness_n_per_m=0.8:1.2",
    "mismatch.coulomb_cart1_n=0.8:1.2",
    "mismatch.coulomb_cart2_n=0.8:1.2",
)
FIELDS = ("run", "controller", "axis_values", "error", *METRIC_KEYS)


@dataclass(frozen=True)
class Axis:
    section: str
    key: str
    values: tuple[float, ...] | None  # a grid
    low: float | None = None  # or uniform draws in [low, high]
    high: float | None = None

    @property
    def label(self) -> str:
        return f"{self.section}.{self.key}"


def parse_axis(text: str) -> Axis:
    name, sep, spec = text.partition("=")
    section, dot, key = name.strip().partition(".")
    if not sep or not dot or not spec:
        raise ConfigError(f"--effect {text!r} is invalid; allowed: SECTION.KEY=LOW:HIGH or SECTION.KEY=A,B,C")
    if section == "mismatch":
        if key not in PlantParams.field_names():
            raise unknown_name("mismatch parameter", key, PlantParams.field_names())
        low_allowed, high_allowed = 0.05, 20.0
    elif section in EFFECTS:
        params = EFFECTS[section].parameters
        if key not in params:
            raise unknown_name(f"parameter of effect {section}", key, params)
        low_allowed, high_allowed = params[key].low, params[key].high
    else:
        raise unknown_name("effect", section, [*EFFECTS, "mismatch"])
    try:
        if ":" in spec:
            low, high = (float(v) for v in spec.split(":", 1))
            numbers, axis = (low, high), Axis(section, key, None, low, high)
        else:
            numbers = tuple(float(v) for v in spec.split(","))
            axis = Axis(section, key, numbers)
    except ValueError:
        raise ConfigError(f"--effect {text!r}: {spec!r} is not LOW:HIGH or a comma list of numbers") from None
    for v in numbers:
        if not (math.isfinite(v) and low_allowed <= v <= high_allowed):
            raise ConfigError(f"--effect {text!r}: {v:g} is outside the allowed [{low_allowed:g}, {high_allowed:g}]")
    return axis


def plan(axes: list[Axis], samples: int, seed: int) -> list[dict[str, float]]:
    """The points of the sweep: the grid's product, or `samples` uniform draws (grid axes cycle)."""
    if samples < 1:
        raise ConfigError(f"--samples {samples} is invalid; allowed: an integer >= 1")
    rng = np.random.default_rng(seed)
    if all(a.values is not None for a in axes):
        points = [{}]
        for a in axes:
            points = [{**p, a.label: v} for p in points for v in a.values]
        return points
    points = []
    for i in range(samples):
        point = {}
        for a in axes:
            point[a.label] = a.values[i % len(a.values)] if a.values is not None else float(rng.uniform(a.low, a.high))
        points.append(point)
    return points


def scenario_at(base: Scenario, point: dict[str, float]) -> Scenario:
    effects = {k: dict(v) for k, v in base.effects.items()}
    mismatch = dict(base.mismatch)
    for label, value in point.items():
        section, key = label.split(".", 1)
        if section == "mismatch":
            mismatch[key] = value
        else:
            effects.setdefault(section, {})[key] = value
    return base.replace(effects=effects, mismatch=mismatch)


def _one(job: tuple) -> dict:
    from fosc_mj.runner import run_scenario

    index, base, point, controller = job
    row = {"run": index, "controller": controller, "axis_values": repr(point), "error": ""}
    try:
        run = run_scenario(scenario_at(base, point), controller)
        if run.result.interrupted:  # Ctrl-C landed inside this run: stop the sweep, drop the partial row
            raise KeyboardInterrupt
        row.update(run.metrics)
    except FoscError as exc:
        row.update(error=str(exc), diverged=True)
    except Exception as exc:  # a sweep records what broke and goes on
        row.update(error=f"{type(exc).__name__}: {exc}", diverged=True)
    return row


def sweep(
    base: Scenario,
    axes: list[Axis],
    controllers: tuple[str, ...],
    *,
    samples: int,
    seed: int,
    workers: int | None = None,
    done: set[tuple[int, str]] = frozenset(),
    on_row=None,
) -> list[dict]:
    """Run every (point, controller) not in `done`; rows in a fixed order whatever `workers` is."""
    points = plan(axes, samples, seed)
    jobs = [(i, base, p, c) for i, p in enumerate(points) for c in controllers if (i, c) not in done]
    workers = workers or os.cpu_count() or 1
    rows = []
    if workers == 1:
        for job in jobs:
            rows.append(_one(job))
            if on_row:
                on_row(rows[-1], len(rows), len(jobs))
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            for row in pool.map(_one, jobs, chunksize=1):
                rows.append(row)
                if on_row:
                    on_row(row, len(rows), len(jobs))
    return rows


def read_done(path: Path) -> tuple[list[dict], set[tuple[int, str]]]:
    if not path.is_file():
        return [], set()
    with path.open() as f:
        rows = list(csv.DictReader(f))
    return rows, {(int(r["run"]), r["controller"]) for r in rows}


def write_table(rows: list[dict], path: Path) -> Path:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        ordered = sorted(rows, key=lambda r: (int(r["run"]), str(r["controller"])))
        with path.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=FIELDS, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(ordered)
    except OSError as exc:
        raise ConfigError(f"cannot write results {str(path)!r}: {exc.strerror}; allowed: a writable folder") from None
    return path


def summary_figures(rows: list[dict], axes: list[Axis], out: Path) -> list[Path]:
    """Per axis: e_F against the axis value, one series per controller; diverged runs on the
    divergence line (drawn at the largest finite e_F times 2)."""
    import ast

    from fosc_mj.viz import figures

    paths = []
    for axis in axes:
        lines = []
        finite = [float(r["e_final_max_m"]) for r in rows if r["error"] == "" and str(r["diverged"]) == "False"]
        ceiling = 2 * max(finite) * 1e3 if finite else 1.0
        for controller in sorted({r["controller"] for r in rows}):
            pts = []
            for r in rows:
                if r["controller"] != controller:
                    continue
                x = ast.literal_eval(r["axis_values"])[axis.label]
                bad = r["error"] != "" or str(r["diverged"]) == "True"
                pts.append((x, ceiling if bad else float(r["e_final_max_m"]) * 1e3))
            pts.sort()
            lines.append((controller, np.array([p[0] for p in pts]), np.array([p[1] for p in pts])))
        xs = np.array(sorted({x for _, xv, _ in lines for x in xv}))
        if xs.size:
            lines.append(("diverged (drawn here)", xs, np.full(xs.size, ceiling)))
        panel = (f"e_F against {axis.label}", "e_F [mm]", lines, axis.label)
        paths.append(figures.plot_panels(out / f"stress_{axis.label}.png", [panel], title="stress sweep", markers=True))
    return paths


def worst_recordings(base: Scenario, rows: list[dict], out: Path) -> list[Path]:
    """The .rrd of the worst run (largest e_F, diverged counting as worst) of each controller."""
    import ast

    from fosc_mj.runner import run_scenario

    paths = []
    for controller in sorted({r["controller"] for r in rows}):
        mine = [r for r in rows if r["controller"] == controller and not r["error"]]
        if not mine:
            continue

        def badness(r):
            return (str(r["diverged"]) == "True", float(r["e_final_max_m"] or "nan") if r["e_final_max_m"] else 0.0)

        worst = max(mine, key=badness)
        run = run_scenario(scenario_at(base, ast.literal_eval(worst["axis_values"])), controller)
        paths.append(run.save_recording(out / f"worst_{controller}.rrd"))
    return paths
