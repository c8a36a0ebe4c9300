"""`fosc-mj stress`: grids or Monte-Carlo draws over effect magnitudes and parameter perturbations,
for several controllers, in parallel over the machine's cores.

An axis is `SECTION.KEY=RANGE`: SECTION is an effect name (`motor_lag.time_constant_s=0.001:0.05`),
`mismatch` (`mismatch.spring_stiffness_n_per_m=0.5:2`, a factor on the engine's plant), `engine`
(`engine.timestep_s`, `engine.noslip_iterations`, `engine.integrator=euler,implicitfast,rk4`) or
`scenario.control_period_s` (the ZOH period; the timestep is made to divide it) or `sensing`
(`sensing.resolution_m=11e-6:91e-6`, `sensing.estimator=difference,kalman`: `stress_sensing`). RANGE is
`LOW:HIGH` (uniform draws, `--samples` of them) or `A,B,C` (a grid). Draws come from `--seed` in
the parent process, so a sweep's table is the same whatever the worker count or backend. A run
that diverges or raises is a row saying so; it never stops the sweep.

Backends: "process" (a process pool over this machine's cores) or "ray" (a Ray cluster: a local
one by default, `address` for a running one; the `fosc-mj[ray]` extra). Tables: CSV or Parquet,
chosen by the file's suffix; each axis also gets its own numeric column. Rows are `Row` records
(typed) until `write_table` writes them; `read_rows` reads a table back for `--resume` and keeps
only rows that are runs of the same sweep.

Sizes are bounded before any work: `MAX_RUNS` runs (points x controllers), `MAX_WORKERS` workers,
resumed tables of at most `MAX_TABLE_BYTES` and one row per run. A local Ray cluster listens on
127.0.0.1 only, with token authentication and no dashboard (`_local_ray`).
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import ipaddress
import math
import multiprocessing
import os
import secrets
import socket
import sys
import tempfile
import threading
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fosc_mj import outputs
from fosc_mj.errors import ConfigError, FoscError, unknown_name
from fosc_mj.experiments import stress_sensing
from fosc_mj.orphans import exit_with_parent
from fosc_mj.plant.effects import EFFECTS
from fosc_mj.plant.model import INTEGRATORS, EngineOptions
from fosc_mj.plant.params import PlantParams
from fosc_mj.scenario import Scenario
from fosc_mj.scenario.assignments import parse_assignment
from fosc_mj.sim.metrics import OUTCOMES
from fosc_mj.sim.metrics import SCALAR_METRIC_KEYS as METRIC_KEYS  # a table column holds one value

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
BOOL_METRICS = ("theta_hat_in_bounds", "diverged")
INT_METRICS = ("steps",)
TEXT_METRICS = ("outcome",)  # one of OUTCOMES
FAILED_METRICS = {"diverged": True, "outcome": "diverged"}  # a run that raised: counted as the worst

# Bounds on what a command line or a resumed table may ask for, checked before any run:
MAX_RUNS = 100_000  # points x controllers: a day of 1 s runs on a 1-core machine... times a cluster
MAX_WORKERS = 1024  # processes of the pool, or CPUs of a local Ray cluster
MAX_TABLE_BYTES = 256 << 20  # a resumed table (MAX_RUNS rows of ~500 B fit in a tenth of it)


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
    invalid = f"--effect {text!r} is invalid; allowed: SECTION.KEY=LOW:HIGH or SECTION.KEY=A,B,C"
    assignment = parse_assignment(text, error=invalid, toml=False)  # LOW:HIGH and A,B,C are no TOML
    section, dot, key = assignment.key.partition(".")
    spec = assignment.text
    if not dot or not spec:
        raise ConfigError(invalid)
    if section == "sensing":
        allowed = stress_sensing.allowed(key)
        if isinstance(allowed[0], str):
            return Axis(section, key, _names(spec, f"sensing.{key}", allowed))
        low_allowed, high_allowed = allowed
    elif section in ("engine", "scenario"):
        label = f"{section}.{key}"
        if label not in SETTINGS:
            known = [k.split(".", 1)[1] for k in SETTINGS if k.startswith(section)]
            raise unknown_name(f"{section} setting", key, known)
        allowed = SETTINGS[label]
        if isinstance(allowed[0], str):
            return Axis(section, key, _names(spec, label.replace("engine.", ""), allowed))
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
        raise unknown_name("effect", section, [*EFFECTS, "mismatch", "engine", "scenario", "sensing"])
    try:
        if ":" in spec:
            low, high = (float(v) for v in spec.split(":", 1))
            numbers, axis = (low, high), Axis(section, key, None, low, high)
        else:
            numbers = tuple(float(v) for v in spec.split(","))
            axis = Axis(section, key, numbers)
    except ValueError:
        raise ConfigError(f"--effect {text!r}: {spec!r} is not LOW:HIGH or a comma list of numbers") from None
    if axis.values is None and not axis.low < axis.high:
        raise ConfigError(f"--effect {text!r}: LOW {axis.low:g} is not below HIGH {axis.high:g}; allowed: LOW < HIGH")
    for v in numbers:
        if not (math.isfinite(v) and low_allowed <= v <= high_allowed):
            raise ConfigError(f"--effect {text!r}: {v:g} is outside the allowed [{low_allowed:g}, {high_allowed:g}]")
    return axis


def _names(spec: str, kind: str, allowed: tuple[str, ...]) -> tuple[str, ...]:
    names = tuple(v.strip() for v in spec.split(","))
    for name in names:
        if name not in allowed:
            raise unknown_name(kind, name, allowed)
    return names


def plan(axes: list[Axis], samples: int, seed: int, *, controllers: int = 1) -> list[dict[str, float]]:
    """The points of the sweep: the grid's product, or `samples` uniform draws (grid axes cycle).
    Refused before anything is drawn: more than `MAX_RUNS` runs (points x `controllers`)."""
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ConfigError(f"--samples {samples} is invalid; allowed: an integer >= 1")
    grid = all(a.values is not None for a in axes)
    points = math.prod(len(a.values) for a in axes) if grid else samples
    if points * max(controllers, 1) > MAX_RUNS:
        what = " x ".join(str(len(a.values)) for a in axes) + " grid points" if grid else f"--samples {samples}"
        raise ConfigError(
            f"{what} x {controllers} controller(s) is {points * controllers} runs; allowed: at most {MAX_RUNS} "
            "runs in one sweep (fewer samples, grid values or controllers)"
        )
    rng = np.random.default_rng(seed)
    if grid:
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
    engine, changes, sensing = dataclasses.asdict(base.engine), {}, {}
    for label, value in point.items():
        section, key = label.split(".", 1)
        if section == "sensing":
            sensing[key] = value
        elif section == "mismatch":
            mismatch[key] = value
        elif section == "engine":
            engine[key] = int(value) if key == "noslip_iterations" else value
        elif section == "scenario":  # the control period; the timestep shrinks to divide it
            steps = max(1, math.ceil(value / engine["timestep_s"] - 1e-9))
            changes["control_period_s"], engine["timestep_s"] = value, value / steps
        else:
            effects.setdefault(section, {})[key] = value
    if sensing:
        changes["sensing"] = stress_sensing.apply(base.sensing, sensing)
    return base.replace(effects=effects, mismatch=mismatch, engine=EngineOptions(**engine), **changes)


def check_points(base: Scenario, points: list[dict]) -> None:
    """Build every point's scenario before any run: a value the scenario refuses (a cutoff above the
    loop's Nyquist frequency) or a sensing axis that changes nothing is one line, and nothing runs."""
    for point in points:
        scenario = scenario_at(base, point)
        sensing = {label.split(".", 1)[1]: v for label, v in point.items() if label.startswith("sensing.")}
        stress_sensing.check_effective(scenario.sensing, sensing, base.name)


@dataclass(frozen=True)
class Row:
    """One run of a sweep, typed: what ran (`run`, the index of its point; `controller`; `point`,
    axis label -> value) and what came out (`metrics`, METRIC_KEYS -> value, only `diverged` and
    `outcome` for a run that raised; `error`, what broke, "" for a run that finished). `write_table` turns rows
    into the table's text; `row[column]` reads one column's value."""

    run: int
    controller: str
    point: dict  # axis label -> a number, or a name (engine.integrator)
    error: str = ""
    metrics: dict = field(default_factory=dict)

    @property
    def axis_values(self) -> str:
        """The point as the table's `axis_values` column holds it."""
        return repr(self.point)

    @property
    def diverged(self) -> bool:
        return self.metrics.get("diverged") is True

    @property
    def failed(self) -> bool:
        """Raised or diverged: drawn on the divergence line, counted as worst."""
        return bool(self.error) or self.diverged

    @property
    def e_final_max_m(self) -> float | None:
        return self.metrics.get("e_final_max_m")

    def __getitem__(self, column: str):
        if column in ("run", "controller", "error", "axis_values"):
            return getattr(self, column)
        if column in METRIC_KEYS:
            return self.metrics.get(column)
        raise KeyError(column)

    def columns(self, labels: tuple[str, ...] = ()) -> dict:
        """The table's columns of this row (FIELDS, then one per axis label), typed; None: empty."""
        return {**{k: self[k] for k in FIELDS}, **{label: self.point.get(label) for label in labels}}


def _one(job: tuple) -> Row:
    from fosc_mj.run.single import run_scenario

    index, base, point, controller = job
    try:
        run = run_scenario(scenario_at(base, point), controller)
        if run.result.interrupted:  # Ctrl-C landed inside this run: stop the sweep, drop the partial row
            raise KeyboardInterrupt
        metrics = {k: run.metrics[k] for k in METRIC_KEYS if k in run.metrics}
        return Row(index, controller, dict(point), "", metrics)
    except FoscError as exc:
        return Row(index, controller, dict(point), str(exc), dict(FAILED_METRICS))
    except Exception as exc:  # a sweep records what broke and goes on
        return Row(index, controller, dict(point), f"{type(exc).__name__}: {exc}", dict(FAILED_METRICS))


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
) -> list[Row]:
    """Run every (point, controller) not in `done`; rows in a fixed order whatever `workers` is."""
    points = plan(axes, samples, seed, controllers=len(controllers))
    check_points(base, points)
    jobs = [(i, base, p, c) for i, p in enumerate(points) for c in controllers if (i, c) not in done]
    return run_jobs(jobs, workers=workers, on_row=on_row, backend=backend, address=address)


def pool_context():
    """How the worker processes start. A fork is fast (no imports) and needs no `if __name__ ==
    "__main__":` guard in a calling script, but it copies this process's threads' state: once
    rerun-sdk or Ray run their threads here (a recording written earlier in a notebook or a test
    session), a forked worker can die at start and break the pool. So: fork while neither is loaded
    and Python runs one thread, else a fresh interpreter (spawn; a script then needs the guard)."""
    threads = threading.active_count() > 1 or any(name in sys.modules for name in ("rerun", "ray"))
    method = "fork" if not threads and "fork" in multiprocessing.get_all_start_methods() else "spawn"
    return multiprocessing.get_context(method)


def run_jobs(jobs: list[tuple], *, workers: int | None, on_row=None, backend: str = "process", address=None):
    """`_one` over `jobs` (index, scenario, point, controller) on the backend; rows in job order."""
    if backend not in BACKENDS:
        raise unknown_name("backend", backend, BACKENDS)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)):
        raise ConfigError(f"--workers {workers!r} is invalid; allowed: an integer in [1, {MAX_WORKERS}]")
    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise ConfigError(f"--workers {workers} is invalid; allowed: an integer in [1, {MAX_WORKERS}]")
    if len(jobs) > MAX_RUNS:
        raise ConfigError(f"{len(jobs)} runs in one sweep; allowed: at most {MAX_RUNS}")
    workers = workers or os.cpu_count() or 1
    rows = []
    with contextlib.ExitStack() as stack:
        if backend == "ray":
            results = _ray_map(jobs, address, workers)
            stack.callback(results.close)  # shuts the local cluster down even if the caller stops early
        elif workers == 1:
            results = map(_one, jobs)
        else:
            pool = ProcessPoolExecutor(
                max_workers=workers, mp_context=pool_context(), initializer=exit_with_parent, initargs=(os.getpid(),)
            )
            results = stack.enter_context(pool).map(_one, jobs, chunksize=1)
        for row in results:
            rows.append(row)
            if on_row:
                on_row(row, len(rows), len(jobs))
    return rows


# --- Ray --------------------------------------------------------------------------------------
# A local cluster is this machine's only: its GCS, raylet and workers listen on 127.0.0.1 (Ray binds
# its gRPC servers to loopback when the node's address is 127.0.0.1, which Ray chooses when
# RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0), token authentication is on with a token made in this
# process (RAY_AUTH_TOKEN, inherited by the cluster's processes only; Ray keeps the first token it
# reads for the life of the process, so one token serves every local cluster of a process), and no
# dashboard. Results come back unpickled, so a cluster given by --address must be trusted.
_LOOPBACK_ENV = "RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"
_TOKEN: list[str] = []


def _local_ray_environment() -> dict[str, str | None]:
    if not _TOKEN:
        _TOKEN.append(secrets.token_hex(32))
    return {_LOOPBACK_ENV: "0", "RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": _TOKEN[0], "RAY_AUTH_TOKEN_PATH": None}


def _set_environment(values: dict[str, str | None]) -> None:
    """Set each variable to its value; None removes it."""
    for key, value in values.items():
        if value is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = value


@contextlib.contextmanager
def _local_ray():
    """The environment a local cluster starts in (see above), put back as it was afterwards."""
    wanted = _local_ray_environment()
    saved = {k: os.environ.get(k) for k in wanted}
    constants = sys.modules.get("ray._private.ray_constants")  # read at import: set it if Ray is loaded
    saved_flag = getattr(constants, "ENABLE_RAY_CLUSTER", None)
    _set_environment(wanted)
    if constants is not None:
        constants.ENABLE_RAY_CLUSTER = False
    try:
        yield
    finally:
        _set_environment(saved)
        if constants is not None:
            constants.ENABLE_RAY_CLUSTER = saved_flag


def _require_loopback(ray) -> None:
    """Refuse (one line) a local cluster whose node address is not 127.0.0.1: its servers would
    listen on every interface."""
    node_ip = ray.util.get_node_ip_address()
    if node_ip != "127.0.0.1":
        raise ConfigError(
            f"the local Ray cluster would listen on {node_ip}, not 127.0.0.1 only; allowed: a cluster on this "
            "machine's loopback (or --backend process); nothing ran"
        )


def _ray_map(jobs: list[tuple], address: str | None, workers: int):
    """`_one` over `jobs` on Ray, in order. A local cluster (`address` None or "local") gets
    `workers` CPUs, listens on loopback with a token and is shut down after; a given address must
    answer, or nothing runs."""
    local = address in (None, "local")
    with contextlib.ExitStack() as stack:
        if local:
            stack.enter_context(_local_ray())  # before `import ray`: Ray reads some of it at import
        try:
            import ray
        except ImportError:
            raise ConfigError("--backend ray needs Ray: pip install 'fosc-mj[ray]'; nothing ran") from None
        if not local:
            _require_ray_address(address)
        options = dict(include_dashboard=False, logging_level="ERROR", log_to_driver=False)
        started = not ray.is_initialized()
        if started and local:
            _require_token_mode()
        try:
            if started:
                if local:
                    # Ray's session files (sockets, logs) in a folder of this process's own, 0700, removed
                    # after the shutdown below (the stack unwinds in reverse): not /tmp/ray, mode 0777, kept
                    session = stack.enter_context(_ray_session_folder())
                    ray.init(num_cpus=workers, _temp_dir=session, **options)
                else:
                    ray.init(address=address, **options)
        except Exception as exc:  # Ray raises ConnectionError, RuntimeError, ValueError... for a bad cluster
            first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise ConfigError(f"cannot join the Ray cluster at {address or 'local'}: {first}; nothing ran") from None
        if started:
            stack.callback(ray.shutdown)
        if local:  # a cluster this process had already joined is held to the same rule
            _require_loopback(ray)
        remote = ray.remote(num_cpus=1)(_one)
        refs = [remote.remote(job) for job in jobs]
        for ref in refs:
            yield ray.get(ref)


# Ray's deepest socket, below its folder: /session_<date>_<time>_<pid>/sockets/plasma_store
_RAY_SOCKET_TAIL = 64
_AF_UNIX_PATH_MAX = 107


def _ray_session_folder() -> tempfile.TemporaryDirectory:
    """A 0700 folder of this process's own for a local cluster's session (sockets, logs), removed
    when it ends: in the temporary folder where a socket path there fits AF_UNIX's 107 bytes,
    else in /tmp."""
    base = tempfile.gettempdir()
    if len(base) + len("/fosc-mj-ray-xxxxxxxx") + _RAY_SOCKET_TAIL > _AF_UNIX_PATH_MAX and os.path.isdir("/tmp"):
        base = "/tmp"
    return tempfile.TemporaryDirectory(prefix="fosc-mj-ray-", dir=base, ignore_cleanup_errors=True)


def _require_token_mode() -> None:
    from ray._raylet import AuthenticationMode, get_authentication_mode

    if get_authentication_mode() != AuthenticationMode.TOKEN:
        raise ConfigError(
            "a local Ray cluster runs with token authentication only, and this process loaded Ray with it off "
            "(RAY_AUTH_MODE=disabled); allowed: RAY_AUTH_MODE unset or token; nothing ran"
        )


def address_host(address: str) -> str | None:
    """The host of HOST:PORT or ray://HOST:PORT (brackets of an IPv6 literal removed), or None."""
    host, sep, port = address.split("://", 1)[-1].rpartition(":")
    return host.strip("[]") if sep and host else None


def is_loopback_host(host: str | None) -> bool:
    if host == "localhost":
        return True
    try:
        return host is not None and ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def untrusted_cluster_warning(address: str | None) -> str | None:
    """A one-line warning for `--address` to a cluster that is not this machine's loopback (or
    `auto`, whatever cluster the address file names), else None."""
    if address in (None, "local") or is_loopback_host(address_host(address)):
        return None
    return (
        f"results are unpickled from the Ray cluster at {address}, which can run any code as you: "
        "use a cluster you trust (started by you, reachable only by you, with token authentication)"
    )


def _require_ray_address(address: str) -> None:
    """Fail at once, with one line, when nothing listens at HOST:PORT (Ray would retry for minutes)."""
    if address in ("auto", "local"):
        return
    target = address.split("://", 1)[-1]
    host, sep, port = target.rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise ConfigError(f"--address {address!r} is invalid; allowed: HOST:PORT, ray://HOST:PORT or auto")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=3.0).close()
    except OSError as exc:
        reason = exc.strerror or exc
        raise ConfigError(f"the Ray cluster at {address} does not answer ({reason}); nothing ran") from None
    except (ValueError, OverflowError):  # a port beyond 65535
        raise ConfigError(f"--address {address!r} is invalid; allowed: HOST:PORT with a port up to 65535") from None


# --- tables -----------------------------------------------------------------------------------


def table_format(path: Path) -> str:
    fmt = path.suffix.lstrip(".").lower()
    if fmt not in TABLE_FORMATS:
        raise unknown_name("table format", fmt or str(path), TABLE_FORMATS)
    return fmt


def write_table(rows: list[Row], path: Path, axes: list[Axis] = ()) -> Path:
    """One row per run: the inputs (the point as text and one column per axis), Yao's indices, the
    diverged flag and wall time; CSV or Parquet by the file's suffix, written whole or not at all."""
    fmt = table_format(path)
    labels = tuple(a.label for a in axes)
    table = [r.columns(labels) for r in sorted(rows, key=lambda r: (r.run, r.controller))]
    with outputs.atomic(path, label="results") as tmp:
        if fmt == "parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            pq.write_table(pa.Table.from_pylist([_parquet_row(row) for row in table]), tmp)
        else:
            with tmp.open("w", newline="") as f:
                writer = csv.DictWriter(f, fieldnames=[*FIELDS, *labels], extrasaction="ignore")
                writer.writeheader()
                writer.writerows(table)
    return path


def _parquet_row(row: dict) -> dict:
    """A row's columns as Parquet holds them: numbers as doubles (run and steps as integers),
    flags as booleans, names and text as strings, empty as null."""
    out = {}
    for key, value in row.items():
        if value is None or isinstance(value, (bool, str)):
            out[key] = value
        else:
            out[key] = int(value) if key in ("run", *INT_METRICS) else float(value)
    return out


class TableWriter:
    """The results table of a sweep in progress, rewritten whole as rows arrive (the first at
    once, then at most every `every_s` seconds, and never more than a tenth of the time), so that a
    sweep stopped by any means leaves the rows it finished; `write()` writes all of them."""

    def __init__(self, path: Path, axes: list[Axis], rows: list[Row] = (), *, every_s: float = 2.0):
        self.path, self.axes, self.rows, self.every_s = path, axes, list(rows), every_s
        self._next = 0.0

    def add(self, row: Row) -> None:
        self.rows.append(row)
        if time.monotonic() >= self._next:
            self.write()

    def write(self) -> Path:
        start = time.monotonic()
        write_table(self.rows, self.path, self.axes)
        now = time.monotonic()
        self._next = now + max(self.every_s, 10 * (now - start))
        return self.path


def read_rows(path: Path, points: list[dict], controllers: tuple[str, ...]) -> list[Row]:
    """The rows of an earlier run of this sweep (`points`, `controllers`) in the table at `path`,
    for --resume; none where there is no table. Each row is checked as the command line's input is:
    its run index names one of `points`, its controller is one of `controllers`, its
    `axis_values` is that point's text exactly, its metrics are numbers and flags, and no run
    appears twice. Anything else (a table of another sweep, edited or planted) is a one-line
    `ConfigError` and nothing runs."""
    if not path.is_file():
        return []
    size = path.stat().st_size
    if size > MAX_TABLE_BYTES:
        raise ConfigError(
            f"--resume: {str(path)!r} is {outputs.format_bytes(size)}; allowed: a results table of at most "
            f"{outputs.format_bytes(MAX_TABLE_BYTES)}"
        )
    limit = len(points) * len(controllers)
    records = _read_records(path, limit)
    rows, seen = [], set()
    for number, record in enumerate(records, start=1):
        row = _row_of(record, number, path, points, controllers)
        if (row.run, row.controller) in seen:
            raise ConfigError(f"--resume: {_where(path, number)} repeats run {row.run} of {row.controller}; {_SAME}")
        seen.add((row.run, row.controller))
        rows.append(row)
    return rows


_SAME = "allowed: a table this sweep wrote (same axes, seed and controllers; --samples no smaller)"


def _where(path: Path, number: int) -> str:
    return f"{str(path)!r} row {number}"


MAX_CELL_CHARS = 4096  # a results table's longest cell (axis_values of a few axes) is ~200 characters
MAX_ROW_BYTES = 16 * 1024  # a row is ~500 B


def _bounded_parquet(path: Path, limit: int, too_many: ConfigError):
    """The Parquet table at `path`, its size checked before it is decoded: at most `limit` rows, at
    most MAX_ROW_BYTES of pages per run of the sweep (from its metadata) and text cells of at most MAX_CELL_CHARS,
    measured on the dictionaries before any cell is expanded (a few KB of zstd can hold the same
    200 MiB string in every row)."""
    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    parquet = pq.ParquetFile(path)
    metadata = parquet.metadata
    if metadata.num_rows > limit:
        raise too_many
    decoded = sum(metadata.row_group(i).total_byte_size for i in range(metadata.num_row_groups))
    budget = min(MAX_TABLE_BYTES, max(limit, 1) * MAX_ROW_BYTES)
    if decoded > budget:
        raise ConfigError(
            f"--resume: {str(path)!r} decodes to {outputs.format_bytes(decoded)}; allowed: a results table "
            f"of this sweep's {limit} runs, at most {outputs.format_bytes(budget)}"
        )
    text = [f.name for f in parquet.schema_arrow if pa.types.is_string(f.type) or pa.types.is_binary(f.type)]
    table = pq.read_table(path, read_dictionary=text)
    for name in text:
        for chunk in table.column(name).chunks:
            values = chunk.dictionary if pa.types.is_dictionary(chunk.type) else chunk
            longest = pc.max(pc.binary_length(values)).as_py() or 0
            if longest > MAX_CELL_CHARS:
                raise ConfigError(
                    f"--resume: {str(path)!r} column {name!r} holds a cell of {longest} characters; allowed: a "
                    f"results table, cells of at most {MAX_CELL_CHARS}"
                )
    return table


def _read_records(path: Path, limit: int) -> list[dict[str, str]]:
    """The table's rows as text (as a CSV holds them), at most `limit` of them."""
    too_many = ConfigError(f"--resume: {str(path)!r} has more than {limit} rows, the runs of this sweep; {_SAME}")
    try:
        if table_format(path) == "parquet":
            table = _bounded_parquet(path, limit, too_many)
            return [{k: ("" if v is None else str(v)) for k, v in r.items()} for r in table.to_pylist()]
        records = []
        with path.open(newline="", encoding="utf-8") as f:
            reader = csv.DictReader(f)
            missing = [k for k in FIELDS if k not in (reader.fieldnames or ())]
            if missing:
                raise ConfigError(f"--resume: {str(path)!r} has no column {missing[0]!r}; {_SAME}")
            for record in reader:
                if len(records) == limit:
                    raise too_many
                records.append(record)
        return records
    except FoscError:
        raise
    except (OSError, ValueError, csv.Error) as exc:  # unreadable, not UTF-8, a field over csv's limit
        reason = getattr(exc, "strerror", None) or (str(exc).splitlines() or [type(exc).__name__])[0]
        raise ConfigError(f"--resume: cannot read {str(path)!r} ({reason}); {_SAME}") from None
    except Exception as exc:  # pyarrow's errors for a file that is no Parquet
        raise ConfigError(f"--resume: cannot read {str(path)!r} ({type(exc).__name__}); {_SAME}") from None


def _row_of(record: dict, number: int, path: Path, points: list[dict], controllers: tuple[str, ...]) -> Row:
    where = _where(path, number)
    for key in FIELDS:
        if record.get(key) is None:
            raise ConfigError(f"--resume: {where} has no {key!r}; {_SAME}")
    run_text, controller = record["run"], record["controller"]
    if not (run_text.isascii() and run_text.isdecimal() and len(run_text) <= 12 and int(run_text) < len(points)):
        raise ConfigError(
            f"--resume: {where}: run {run_text[:40]!r} is not one of this sweep's {len(points)} points; {_SAME}"
        )
    run = int(run_text)
    if controller not in controllers:
        raise ConfigError(
            f"--resume: {where}: controller {controller[:40]!r} is not one of {', '.join(controllers)}; {_SAME}"
        )
    if record["axis_values"] != repr(points[run]):
        raise ConfigError(f"--resume: {where}: run {run} is not at this sweep's point {run}; {_SAME}")
    metrics = {}
    for key in METRIC_KEYS:
        text = record[key]
        if text == "":
            continue
        try:
            if key in BOOL_METRICS:
                if text not in ("True", "False"):
                    raise ValueError(text)
                metrics[key] = text == "True"
            elif key in TEXT_METRICS:
                if text not in OUTCOMES:
                    raise ValueError(text)
                metrics[key] = text
            elif key in INT_METRICS:
                metrics[key] = int(text)
            else:
                metrics[key] = float(text)
        except ValueError:
            if key in BOOL_METRICS:
                kind = "True or False"
            else:
                kind = f"one of {', '.join(OUTCOMES)}" if key in TEXT_METRICS else "a number"
            raise ConfigError(f"--resume: {where}: {key} = {text[:40]!r} is invalid; allowed: {kind}") from None
    return Row(run, controller, dict(points[run]), record["error"], metrics)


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
            lines.append((controller, np.array([p[0] for p in pts]), np.array([p[1] for p in pts])))
        xs = np.array(sorted({x for _, xv, _ in lines for x in xv}))
        if xs.size:
            style = {"color": "0.5", "ls": "--", "marker": "none"}
            lines.append(("diverged or failed runs (drawn here)", xs, np.full(xs.size, ceiling), style))
        xlabel = f"{axis.label} [{_axis_unit(axis.label)}]"
        if axis.values and isinstance(axis.values[0], str):
            xlabel = f"{axis.label} [index: " + ", ".join(f"{i} = {v}" for i, v in enumerate(axis.values)) + "]"
        panel = (f"e_F against {axis.label}", "e_F [mm]", lines, xlabel)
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
