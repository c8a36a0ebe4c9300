"""`fosc-mj stress`: grids or Monte-Carlo draws over effect magnitudes and parameter perturbations,
for several controllers, in parallel over the machine's cores.

An axis is `SECTION.KEY=RANGE`: SECTION is an effect name (`motor_lag.time_constant_s=0.001:0.05`),
`mismatch` (`mismatch.spring_stiffness_n_per_m=0.5:2`, a factor on the engine's plant), `engine`
(`engine.timestep_s`, `engine.noslip_iterations`, `engine.integrator=euler,implicitfast,rk4`) or
`scenario.control_period_s` (the ZOH period; the timestep is made to divide it). RANGE is
`LOW:HIGH` (uniform draws, `--samples` of them) or `A,B,C` (a grid). Draws come from `--seed` in
the parent process, so a sweep's table is the same whatever the worker count or backend. A run
that diverges or raises is a row saying so; it never stops the sweep.

Backends: "process" (a process pool over this machine's cores) or "ray" (a Ray cluster: a local
one by default, `address` for a running one; the `fosc-mj[ray]` extra). Tables: CSV or Parquet,
chosen by the file's suffix; each axis also gets its own numeric column.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import math
import os
import socket
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fosc_mj.errors import ConfigError, FoscError, unknown_name
from fosc_mj.plant.effects import EFFECTS
from fosc_mj.plant.model import INTEGRATORS, EngineOptions
from fosc_mj.plant.params import PlantParams
from fosc_mj.sim.metrics import METRIC_KEYS
from fosc_mj.study.scenario import Scenario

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
BACKENDS = ("process", "ray")
TABLE_FORMATS = ("csv", "parquet")


# Scenario settings a sweep may walk besides effects and mismatch: (low, high) or the allowed names
SETTINGS = {
    "engine.timestep_s": (1e-5, 0.01),
    "engine.noslip_iterations": (0, 100),
    "engine.integrator": tuple(INTEGRATORS),
    "scenario.control_period_s": (1e-4, 0.05),
}


@dataclass(frozen=True)
class Axis:
    section: str
    key: str
    values: tuple | None  # a grid (numbers, or names for engine.integrator)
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
    if section in ("engine", "scenario"):
        label = f"{section}.{key}"
        if label not in SETTINGS:
            known = [k.split(".", 1)[1] for k in SETTINGS if k.startswith(section)]
            raise unknown_name(f"{section} setting", key, known)
        allowed = SETTINGS[label]
        if isinstance(allowed[0], str):
            names = tuple(v.strip() for v in spec.split(","))
            for name in names:
                if name not in allowed:
                    raise unknown_name(label.replace("engine.", ""), name, allowed)
            return Axis(section, key, names)
        low_allowed, high_allowed = allowed
    elif section == "mismatch":
        if key not in PlantParams.field_names():
            raise unknown_name("mismatch parameter", key, PlantParams.field_names())
        low_allowed, high_allowed = 0.05, 20.0
    elif section in EFFECTS:  # an effect's parameter, within its declared range
        params = EFFECTS[section].parameters
        if key not in params:
            raise unknown_name(f"parameter of effect {section}", key, params)
        low_allowed, high_allowed = params[key].low, params[key].high
    else:
        raise unknown_name("effect", section, [*EFFECTS, "mismatch", "engine", "scenario"])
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


def scenario_at(base: Scenario, point: dict) -> Scenario:
    effects = {k: dict(v) for k, v in base.effects.items()}
    mismatch = dict(base.mismatch)
    engine, changes = dataclasses.asdict(base.engine), {}
    for label, value in point.items():
        section, key = label.split(".", 1)
        if section == "mismatch":
            mismatch[key] = value
        elif section == "engine":
            engine[key] = int(value) if key == "noslip_iterations" else value
        elif section == "scenario":  # the control period; the timestep shrinks to divide it
            steps = max(1, math.ceil(value / engine["timestep_s"] - 1e-9))
            changes["control_period_s"], engine["timestep_s"] = value, value / steps
        else:
            effects.setdefault(section, {})[key] = value
    return base.replace(effects=effects, mismatch=mismatch, engine=EngineOptions(**engine), **changes)


def _one(job: tuple) -> dict:
    from fosc_mj.study.runner import run_scenario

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
    backend: str = "process",
    address: str | None = None,
) -> list[dict]:
    """Run every (point, controller) not in `done`; rows in a fixed order whatever `workers` is."""
    points = plan(axes, samples, seed)
    jobs = [(i, base, p, c) for i, p in enumerate(points) for c in controllers if (i, c) not in done]
    return run_jobs(jobs, workers=workers, on_row=on_row, backend=backend, address=address)


def run_jobs(jobs: list[tuple], *, workers: int | None, on_row=None, backend: str = "process", address=None):
    """`_one` over `jobs` (index, scenario, point, controller) on the backend; rows in job order."""
    if backend not in BACKENDS:
        raise unknown_name("backend", backend, BACKENDS)
    workers = workers or os.cpu_count() or 1
    rows = []
    with contextlib.ExitStack() as stack:
        if backend == "ray":
            results = _ray_map(jobs, address, workers)
            stack.callback(results.close)  # shuts the local cluster down even if the caller stops early
        elif workers == 1:
            results = map(_one, jobs)
        else:
            results = stack.enter_context(ProcessPoolExecutor(max_workers=workers)).map(_one, jobs, chunksize=1)
        for row in results:
            rows.append(row)
            if on_row:
                on_row(row, len(rows), len(jobs))
    return rows


def _ray_map(jobs: list[tuple], address: str | None, workers: int):
    """`_one` over `jobs` on Ray, in order. A local cluster (`address` None) gets `workers` CPUs and
    is shut down after; a given address must answer, or nothing runs."""
    try:
        import ray
    except ImportError:
        raise ConfigError("--backend ray needs Ray: pip install 'fosc-mj[ray]'; nothing ran") from None
    if address is not None:
        _require_ray_address(address)
    options = dict(include_dashboard=False, logging_level="ERROR", log_to_driver=False)
    started = not ray.is_initialized()
    try:
        if started:
            if address is None:
                ray.init(num_cpus=workers, **options)
            else:
                ray.init(address=address, **options)
    except Exception as exc:  # Ray raises ConnectionError, RuntimeError, ValueError... for a bad cluster
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise ConfigError(f"cannot join the Ray cluster at {address or 'local'}: {first}; nothing ran") from None
    try:
        remote = ray.remote(num_cpus=1)(_one)
        refs = [remote.remote(job) for job in jobs]
        for ref in refs:
            yield ray.get(ref)
    finally:
        if started:
            ray.shutdown()


def _require_ray_address(address: str) -> None:
    """Fail at once, with one line, when nothing listens at HOST:PORT (Ray would retry for minutes)."""
    if address in ("auto", "local"):
        return
    target = address.split("://", 1)[-1]
    host, sep, port = target.rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise ConfigError(f"--address {address!r} is invalid; allowed: HOST:PORT, ray://HOST:PORT or auto")
    try:
        socket.create_connection((host, int(port)), timeout=3.0).close()
    except OSError as exc:
        reason = exc.strerror or exc
        raise ConfigError(f"the Ray cluster at {address} does not answer ({reason}); nothing ran") from None


def table_format(path: Path) -> str:
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in TABLE_FORMATS:
        raise unknown_name("table format", fmt or str(path), TABLE_FORMATS)
    return fmt


def read_done(path: Path) -> tuple[list[dict], set[tuple[int, str]]]:
    """The rows of an earlier sweep's table (as strings, as a CSV holds them) and their keys."""
    if not path.is_file():
        return [], set()
    if table_format(path) == "parquet":
        import pyarrow.parquet as pq

        rows = [{k: ("" if v is None else str(v)) for k, v in r.items()} for r in pq.read_table(path).to_pylist()]
    else:
        with path.open() as f:
            rows = list(csv.DictReader(f))
    return rows, {(int(r["run"]), r["controller"]) for r in rows}


def write_table(rows: list[dict], path: Path, axes: list[Axis] = ()) -> Path:
    """One row per run: the inputs (the point as text and one column per axis), Yao's indices, the
    diverged flag and wall time; CSV or Parquet by the file's suffix."""
    import ast

    fmt = table_format(path)
    labels = [a.label for a in axes]
    ordered = sorted(rows, key=lambda r: (int(r["run"]), str(r["controller"])))
    table = []
    for r in ordered:
        point = ast.literal_eval(r["axis_values"]) if isinstance(r["axis_values"], str) else r["axis_values"]
        row = {k: r.get(k) for k in FIELDS}
        row.update({label: point.get(label) for label in labels})
        table.append(row)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        if fmt == "parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            pq.write_table(pa.Table.from_pylist([_typed(row) for row in table]), path)
        else:
            with path.open("w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=[*FIELDS, *labels], extrasaction="ignore")
                writer.writeheader()
                writer.writerows(table)
    except OSError as exc:
        raise ConfigError(f"cannot write results {str(path)!r}: {exc.strerror}; allowed: a writable folder") from None
    return path


def _typed(row: dict) -> dict:
    """A row with numbers and flags as such (rows read back from a CSV for --resume are strings)."""
    out = {}
    for key, value in row.items():
        if key in ("controller", "axis_values", "error"):
            out[key] = "" if value is None else str(value)
        elif value in ("", None):
            out[key] = None
        elif isinstance(value, bool) or value in ("True", "False"):
            out[key] = value is True or value == "True"
        elif isinstance(value, str) and value in INTEGRATORS:  # a categorical axis
            out[key] = value
        else:
            out[key] = float(value) if key != "run" and key != "steps" else int(float(value))
    return out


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
                if isinstance(x, str):  # a named choice: plotted at its index in the axis
                    x = axis.values.index(x)
                bad = r["error"] != "" or str(r["diverged"]) == "True"
                pts.append((x, ceiling if bad else float(r["e_final_max_m"]) * 1e3))
            pts.sort()
            lines.append((controller, np.array([p[0] for p in pts]), np.array([p[1] for p in pts])))
        xs = np.array(sorted({x for _, xv, _ in lines for x in xv}))
        if xs.size:
            lines.append(("diverged (drawn here)", xs, np.full(xs.size, ceiling)))
        xlabel = axis.label
        if axis.values and isinstance(axis.values[0], str):
            xlabel += " (" + ", ".join(f"{i} = {v}" for i, v in enumerate(axis.values)) + ")"
        panel = (f"e_F against {axis.label}", "e_F [mm]", lines, xlabel)
        paths.append(figures.plot_panels(out / f"stress_{axis.label}.png", [panel], title="stress sweep", markers=True))
    return paths


def worst_recordings(base: Scenario, rows: list[dict], out: Path) -> list[Path]:
    """The .rrd of the worst run (largest e_F, diverged counting as worst) of each controller."""
    import ast

    from fosc_mj.study.runner import run_scenario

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
    jobs = [(0, base, {}, c) for c in controllers]
    for axis in axes:
        jobs += [(0, base, {axis.label: v}, c) for v in axis.values for c in controllers]
    return axes, run_jobs(jobs, workers=workers, on_row=on_row, backend=backend, address=address)


def doubling_table(axes: list[Axis], rows: list[dict], controllers: tuple[str, ...]) -> list[dict]:
    """Per axis and controller: the magnitude at which e_F reaches twice its nominal value
    (interpolated linearly between the grid points that bracket it), as text."""
    import ast

    def bad(r):
        return bool(r["error"]) or str(r["diverged"]) == "True"

    nominal = {r["controller"]: float(r["e_final_max_m"]) for r in rows if ast.literal_eval(r["axis_values"]) == {}}
    table = []
    for axis in axes:
        entry = {"axis": axis.label}
        for c in controllers:
            points = []
            for r in rows:
                point = ast.literal_eval(r["axis_values"])
                if r["controller"] == c and axis.label in point:
                    points.append((point[axis.label], math.inf if bad(r) else float(r["e_final_max_m"])))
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
                return f"{value:g} (diverges)" if previous is None else f"{previous[0]:g}-{value:g} (diverges)"
            if previous is None:
                return f"<= {value:g}"
            (v0, e0), (v1, e1) = previous, (value, e_f)
            return f"{v0 + (threshold - e0) / (e1 - e0) * (v1 - v0):.3g}"
        previous = (value, e_f)
    return f"> {points[-1][0]:g}" if points else "n/a"
