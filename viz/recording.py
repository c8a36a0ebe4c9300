"""Write a run's buffers into a self-describing Rerun recording (.rrd): signals, 3D scene,
blueprint and provenance. Reads the simulation buffers only; never steers a simulation.

Every time series goes out through `send_columns` (one call per entity per chunk of CHUNK_ROWS rows), so
recording costs a fraction of a millisecond per second of simulated time; see docs/recording.md.
A whole-run file is written under a temporary name in its folder and moved into place at the end
(fosc_mj.outputs.atomic): a reader never sees half of one.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
import rerun as rr

from fosc_mj import outputs
from fosc_mj.sim.result import SimulationResult

from . import palette
from .blueprint import blueprint

TIMELINE = "sim_time"
SCENE_RATE_HZ = 50.0  # the 3D scene is sampled at <= 60 Hz: a student sees the motion, the file stays small
# a whole-run file is sent in chunks of at most this many rows: rerun-sdk's encoder costs grow faster
# than the rows beyond about 10^5 rows per chunk, and the chunks are encoded while the next is built
CHUNK_ROWS = 20_000

MM = 1e3  # lengths go out in mm (and speeds of the backstepping steps in mm/s), as the PNGs draw them

# entity -> (signal names, colours); units are in the names shown in the legend
SERIES = {
    "/tracking/position": (("y_d [mm]", "y1 [mm]", "y2 [mm]"), (palette.REFERENCE, *palette.TAB10[:2])),
    "/tracking/error": (("z1 = y1 - y_d [mm]",), (palette.TAB10[3],)),
    "/states/velocity": (("y1' [m/s]", "y2' [m/s]"), palette.TAB10[:2]),
    "/reference/derivatives": (
        ("y_d' [m/s]", "y_d'' [m/s^2]", "y_d''' [m/s^3]", "y_d'''' [m/s^4]"),
        (palette.TAB10[2], *palette.TAB10[4:7]),
    ),
    "/control/voltage": (("u applied [V]", "u commanded [V]"), (palette.BLACK, palette.lighter(palette.TAB10[8], 0.2))),
}
# the applied voltage is drawn wide, the commanded one thin on top in a lighter shade: where they
# agree both stay visible, and where the limit cuts the command the thin line leaves the wide one
VOLTAGE_WIDTHS = (3.0, 1.0)


def write(
    result: SimulationResult,
    path: str | Path,
    *,
    properties: Mapping[str, Mapping[str, object]],
    geometry: Mapping[str, float] | None = None,
    lyapunov: tuple[float, float] | None = None,
    theta_reference: Mapping[str, tuple[float, ...]] | None = None,
    recording_id: str | None = None,
) -> Path:
    """Write `result` to `path`. `properties` groups (scenario, plant, gains, versions, metrics) become
    recording properties and a static text document; `lyapunov` = (lambda, eps_V) draws Theorem 1's
    bound beside V4; `theta_reference` maps 'true', 'lower', 'upper' to 6 values drawn as flat series."""
    path = Path(path)
    with outputs.atomic(path, label="recording") as tmp:
        rec = rr.RecordingStream("fosc_mj", recording_id=recording_id, send_properties=True)
        rec.save(tmp, default_blueprint=blueprint(result.signal_names, sensing=result.x_estimated is not None))
        try:
            send_static(rec, geometry or {})
            send_all(rec, result, lyapunov=lyapunov, geometry=geometry or {})
            send_final(rec, result, properties, theta_reference)
        finally:
            rec.flush()
            rec.disconnect()
    return path


def send_static(rec: rr.RecordingStream, geometry: Mapping[str, float], prefix: str = "") -> None:
    """The parts of the 3D scene that do not move."""
    rec.log(
        f"{prefix}/world/rail",
        rr.Boxes3D(half_sizes=[[0.6, 0.02, 0.01]], centers=[[0.1, 0, -0.01]], colors=[[140, 145, 153]]),
        static=True,
    )
    rec.log(
        f"{prefix}/world/cart1",
        rr.Boxes3D(half_sizes=[[0.04, 0.03, 0.02]], colors=[[38, 115, 217]], fill_mode="solid"),
        static=True,
    )
    rec.log(
        f"{prefix}/world/cart2",
        rr.Boxes3D(half_sizes=[[0.05, 0.035, 0.025]], colors=[[217, 89, 38]], fill_mode="solid"),
        static=True,
    )


def send_rows(
    rec: rr.RecordingStream,
    result: SimulationResult,
    start: int,
    end: int,
    *,
    lyapunov: tuple[float, float] | None,
    geometry: Mapping[str, float],
    first: bool,
    prefix: str = "",
    color: palette.RGB | None = None,
) -> None:
    """Send samples [start, end) of every series and of the 3D scene; `first` also sends the legends.
    `prefix` puts the run under its own entity subtree (several runs in one recording), drawn in
    `color` with its name in the legend of the panels that hold every run."""
    if end <= start:
        return
    _send_series(rec, result, slice(start, end), lyapunov, first, prefix, color)
    _send_scene(rec, result, start, end, geometry, prefix)


def send_all(
    rec: rr.RecordingStream, result: SimulationResult, *, lyapunov, geometry, prefix: str = "", color=None
) -> None:
    """Send every sample of `result`, legends included, in chunks of at most CHUNK_ROWS rows."""
    for start in range(0, result.samples, CHUNK_ROWS):
        end = min(start + CHUNK_ROWS, result.samples)
        options = dict(lyapunov=lyapunov, geometry=geometry, first=start == 0, prefix=prefix, color=color)
        send_rows(rec, result, start, end, **options)


def send_final(rec, result: SimulationResult, properties, theta_reference, prefix: str = "") -> None:
    """What is known only at the end: provenance with the metrics, the flat reference lines."""
    _send_properties(rec, properties, prefix)
    theta_cols = [n for n in result.signal_names if n.startswith("theta_hat_")]
    if theta_cols and result.samples:
        labels = [n.removeprefix("theta_hat_") for n in theta_cols]
        ends = np.array([result.t_s[0], result.t_s[-1]])
        run = prefix.strip("/")
        for key, values in (theta_reference or {}).items():
            flat = np.tile(np.asarray(values, float), (ends.size, 1))
            columns = [flat[:, j] for j in range(flat.shape[1])]
            # the true value in its component's colour, the bounds grey
            colors = list(palette.THETA[: len(labels)]) if key == "true" else [palette.REFERENCE] * len(labels)
            names = [f"{run} {label} {key}".strip() for label in labels]
            _columns(rec, f"{prefix}/adaptation/{key}", _Times(ends), columns, names, colors, first=True)


def _send_properties(rec: rr.RecordingStream, properties: Mapping[str, Mapping[str, object]], prefix: str = "") -> None:
    tag = prefix.strip("/").replace("/", "_")
    for group, values in properties.items():
        # a value that does not exist (None: e.g. a PID's theta_hat_final) is left out: Rerun types
        # each field by its first value, and the provenance document below still shows it as null
        flat = {k: _property_value(v) for k, v in values.items() if v is not None}
        rec.send_property(f"{tag}_{group}" if tag else group, rr.AnyValues(**flat))
    text = "\n\n".join(
        f"## {group}\n\n```json\n{json.dumps(values, indent=2, default=str)}\n```"
        for group, values in properties.items()
    )
    rec.log(
        f"{prefix}/provenance",
        rr.TextDocument("# How this run was made\n\n" + text, media_type="text/markdown"),
        static=True,
    )


def _property_value(value: object) -> object:
    if isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (list, tuple)) and all(isinstance(v, (int, float)) for v in value):
        return [float(v) for v in value]
    return json.dumps(value, default=str)


class Series:
    """One time-series entity: its legend (`names`, `colors`) and how its columns come from the
    run's buffers (`columns(result, rows)`: a sequence of (n,) arrays, one per legend entry).

    `series(result, lyapunov)` lists the entities a run has; an entity added there is written by
    both writers (whole file and streamed) with one `send_columns` per chunk."""

    __slots__ = ("entity", "names", "colors", "columns", "widths")

    Columns = Callable[[SimulationResult, slice], Sequence[np.ndarray]]

    def __init__(self, entity: str, names, colors, columns: Columns, widths=None):
        self.entity, self.names, self.colors, self.columns = entity, tuple(names), colors, columns
        self.widths = widths


def sensing_series(result: SimulationResult) -> list[Series]:
    """The measured, estimated and true states side by side; errors in millimetres (a count is
    22.75 um: on axes in metres it reads as 0)."""
    out = []
    if result.y_measured is not None:
        out.append(
            Series(
                "/sensing/position_error",
                [
                    "y1 measured - true [mm]",
                    "y1 estimated - true [mm]",
                    "y2 measured - true [mm]",
                    "y2 estimated - true [mm]",
                ],
                None,
                lambda r, s: (
                    1e3 * (r.y_measured[s, 0] - r.x[s, 0]),
                    1e3 * (r.x_estimated[s, 0] - r.x[s, 0]),
                    1e3 * (r.y_measured[s, 1] - r.x[s, 2]),
                    1e3 * (r.x_estimated[s, 2] - r.x[s, 2]),
                ),
            )
        )
    out.append(
        Series(
            "/sensing/velocity",
            ["y1' true [m/s]", "y1' estimated [m/s]", "y2' true [m/s]", "y2' estimated [m/s]"],
            None,
            lambda r, s: (r.x[s, 1], r.x_estimated[s, 1], r.x[s, 3], r.x_estimated[s, 3]),
        )
    )
    out.append(
        Series(
            "/sensing/velocity_error",
            ["y1' estimated - true [mm/s]", "y2' estimated - true [mm/s]"],
            None,
            lambda r, s: (1e3 * (r.x_estimated[s, 1] - r.x[s, 1]), 1e3 * (r.x_estimated[s, 3] - r.x[s, 3])),
        )
    )
    return out


def series(
    result: SimulationResult, lyapunov: tuple[float, float] | None, run: str = "", color: palette.RGB | None = None
) -> list[Series]:
    """Every time-series entity of `result`'s recording, in the order they are written. A run of
    several (`run`, its name, drawn in `color`) names itself in the legends of its z1, u and
    theta_hat, the panels that hold every run."""

    def fixed(entity: str, columns) -> Series:
        names, colors = SERIES[entity]
        return Series(entity, names, colors, columns)

    out = [
        fixed("/tracking/position", lambda r, s: (MM * r.ref[s, 0], MM * r.x[s, 0], MM * r.x[s, 2])),
        fixed("/tracking/error", lambda r, s: (MM * (r.x[s, 0] - r.ref[s, 0]),)),
        fixed("/states/velocity", lambda r, s: (r.x[s, 1], r.x[s, 3])),
        fixed("/reference/derivatives", lambda r, s: tuple(r.ref[s, j] for j in range(1, 5))),
        fixed("/control/voltage", lambda r, s: (r.u_v[s], r.u_command_v[s])),
    ]
    out[-1].widths = VOLTAGE_WIDTHS
    if color is not None:
        out[1].names, out[1].colors = (f"z1 {run} [mm]",), (color,)
        out[-1].names = (f"u applied {run} [V]", f"u commanded {run} [V]")
        out[-1].colors = (color, palette.lighter(color))
    names = result.signal_names

    def signals(*wanted: str):
        index = [names.index(n) for n in wanted]
        return lambda r, s: tuple(r.signals[s, j] for j in index)

    z = [n for n in ("z1", "z2", "z3", "z4") if n in names]
    if z:
        units = {"z1": "mm", "z2": "mm/s", "z3": "mm", "z4": "mm/s"}
        in_mm = signals(*z)
        out.append(
            Series(
                "/backstepping/z",
                [f"{n} [{units[n]}]" for n in z],
                palette.TAB10[: len(z)],
                lambda r, s: tuple(MM * c for c in in_mm(r, s)),
            )
        )
    if "alpha2" in names:
        a2, a3 = names.index("alpha2"), names.index("alpha3")
        out.append(
            Series(
                "/backstepping/virtual_controls",
                ["alpha2 [mm]", "x3 = y2 [mm]", "alpha3 [mm/s]", "x4 [mm/s]"],
                palette.TAB10[:4],
                lambda r, s: (MM * r.signals[s, a2], MM * r.x[s, 2], MM * r.signals[s, a3], MM * r.x[s, 3]),
            )
        )
    if "ua" in names:
        out.append(
            Series("/control/parts", ["ua (model compensation) [V]", "us (robust) [V]"], None, signals("ua", "us"))
        )
    if result.x_estimated is not None:  # a measurement stage stood before the controller
        out += sensing_series(result)
    theta_cols = [n for n in names if n.startswith("theta_hat_")]
    if theta_cols:
        labels = [f"{run} {n.removeprefix('theta_hat_')}".strip() for n in theta_cols]
        out.append(Series("/adaptation/theta_hat", labels, palette.THETA[: len(labels)], signals(*theta_cols)))
    if "V4" in names:
        v4 = names.index("V4")
        if lyapunov is not None and result.samples:
            lam, eps_v = lyapunov
            v0, t0 = result.signals[0, v4], result.t_s[0]

            def bound(r, s):
                # math.exp, not np.exp: numpy's has one SIMD version per CPU family (AVX-512, AVX2),
                # whose last bits differ, and the recording should read the same on every machine
                decay = np.array([math.exp(-lam * (t - t0)) for t in r.t_s[s].tolist()])
                return r.signals[s, v4], decay * v0 + eps_v / lam * (1 - decay)

            out.append(Series("/lyapunov/V4", ["V4", "Theorem 1 bound"], (palette.TAB10[0], palette.REFERENCE), bound))
        else:
            out.append(Series("/lyapunov/V4", ["V4"], (palette.TAB10[0],), lambda r, s: (r.signals[s, v4],)))
    return out


class _Arrow:
    """An arrow array as rerun-sdk's `ComponentBatchLike` (what `ComponentColumn` partitions)."""

    __slots__ = ("array",)

    def __init__(self, array: pa.Array):
        self.array = array

    def as_arrow_array(self) -> pa.Array:
        return self.array


class _Times:
    """`rr.TimeColumn(TIMELINE, duration=t)` (the same nanoseconds), converted once per chunk and
    shared by every entity of the chunk."""

    __slots__ = ("array", "rows")

    def __init__(self, t_s: np.ndarray):
        self.rows = t_s.size
        ns = (t_s * 1e9).astype("timedelta64[ns]").view(np.int64)  # rr.TimeColumn's conversion
        self.array = _arrow(ns, pa.duration("ns"))

    def timeline_name(self) -> str:
        return TIMELINE

    def as_arrow_array(self) -> pa.Array:
        return self.array


def _owned(shape: tuple[int, ...], dtype) -> tuple[pa.Buffer, np.ndarray]:
    """A buffer that arrow allocated and a writable numpy view of it. Rerun's writer thread frees
    such a buffer without Python; a numpy-backed one makes it wait for the GIL, once per buffer."""
    dtype = np.dtype(dtype)
    buffer = pa.allocate_buffer(int(np.prod(shape)) * dtype.itemsize)
    return buffer, np.frombuffer(buffer, dtype=dtype).reshape(shape)


def _arrow(values: np.ndarray, type: pa.DataType) -> pa.Array:
    """`values` (any shape) flattened into an arrow-owned primitive array of `type`."""
    buffer, view = _owned(values.shape, values.dtype)
    view[...] = values
    return pa.Array.from_buffers(type, values.size, [None, buffer])


_OFFSETS: dict[tuple[int, int], pa.Array] = {}


def _offsets(rows: int, width: int) -> pa.Array:
    """int32 offsets of `rows` lists of `width` items each (the chunks of a run share a few sizes)."""
    key = (rows, width)
    found = _OFFSETS.get(key)
    if found is None:
        if len(_OFFSETS) > 64:
            _OFFSETS.clear()
        found = _OFFSETS[key] = _arrow(np.arange(0, rows * width + 1, width, dtype=np.int32), pa.int32())
    return found


def _scalars(columns: Sequence[np.ndarray], rows: int) -> rr.ComponentColumn:
    """What `rr.Scalars.columns(scalars=np.column_stack(columns))` gives, built with one copy of
    each value (into an arrow-owned buffer) and without the SDK's per-row partition sums."""
    width = len(columns)
    buffer, block = _owned((rows, width), np.float64)
    for j, column in enumerate(columns):
        block[:, j] = column
    flat = pa.Array.from_buffers(pa.float64(), rows * width, [None, buffer])
    return rr.ComponentColumn(rr.Scalars.descriptor_scalars(), _Arrow(flat), offsets=_offsets(rows, width))


def _columns(
    rec, entity: str, times: _Times, columns: Sequence[np.ndarray], names, colors=None, widths=None, *, first: bool
):
    if first:  # legends are static: logged once, never per chunk
        rec.log(entity, rr.SeriesLines(names=list(names), colors=colors, widths=widths), static=True)
    rec.send_columns(entity, indexes=[times], columns=[_scalars(columns, times.rows)])


def _send_series(rec, result: SimulationResult, rows: slice, lyapunov, first: bool, prefix: str, color=None) -> None:
    times = _Times(result.t_s[rows])  # converted once, shared by every entity
    for s in series(result, lyapunov, prefix.strip("/"), color):
        columns = s.columns(result, rows)
        _columns(rec, prefix + s.entity, times, columns, s.names, s.colors, s.widths, first=first)


_SPRING_RGBA = 0x33B34DFF  # (51, 179, 77), opaque: the packing of rerun's Color component


def _points(positions: np.ndarray) -> pa.Array:
    """(m, 3) float64 positions as rerun's 3D vectors (float32 triples, rounded as the SDK does)."""
    return pa.FixedSizeListArray.from_arrays(_arrow(positions.astype(np.float32), pa.float32()), type=_VEC3)


_VEC3 = pa.list_(pa.field("item", pa.float32(), nullable=False), 3)
_STRIP = pa.list_(pa.field("item", _VEC3, nullable=False))


def _send_scene(
    rec, result: SimulationResult, start: int, end: int, geometry: Mapping[str, float], prefix: str = ""
) -> None:
    stride = max(1, round(1.0 / (SCENE_RATE_HZ * result.control_period_s)))
    first = -(-start // stride) * stride  # the first multiple of stride at or after start
    rows = slice(first, end, stride)
    t = result.t_s[rows]
    n = t.size
    if n == 0:
        return
    p1 = np.empty((n, 3))
    p1[:, 0], p1[:, 1], p1[:, 2] = geometry.get("cart1_x_m", 0.0) + result.x[rows, 0], 0.0, 0.03
    p2 = np.empty((n, 3))
    p2[:, 0], p2[:, 1], p2[:, 2] = geometry.get("cart2_x_m", 0.2) + result.x[rows, 2], 0.0, 0.03
    index = [_Times(t)]
    unit = _offsets(n, 1)  # one instance per row
    for entity, p in ((f"{prefix}/world/cart1", p1), (f"{prefix}/world/cart2", p2)):
        translation = rr.ComponentColumn(rr.Transform3D.descriptor_translation(), _Arrow(_points(p)), offsets=unit)
        rec.send_columns(entity, indexes=index, columns=[translation])
    strips = np.stack([p1 + [0.04, 0, 0], p2 - [0.05, 0, 0]], axis=1)  # (n, 2, 3): one strip per row
    strip_array = pa.ListArray.from_arrays(_offsets(n, 2), _points(strips.reshape(-1, 3)), type=_STRIP)
    colors = _arrow(np.full(n, _SPRING_RGBA, dtype=np.uint32), pa.uint32())
    rec.send_columns(
        f"{prefix}/world/spring",
        indexes=index,
        columns=[
            rr.ComponentColumn(rr.LineStrips3D.descriptor_strips(), _Arrow(strip_array), offsets=unit),
            rr.ComponentColumn(rr.LineStrips3D.descriptor_colors(), _Arrow(colors), offsets=unit),
        ],
    )


def write_many(
    runs: Mapping[str, tuple],
    path: str | Path,
    *,
    blueprint_override=None,
    explanation: str | None = None,
    properties: Mapping[str, Mapping[str, object]] | None = None,
) -> Path:
    """Several runs side by side in one recording, each under `/<name>/...`.
    `runs` maps a name to (result, properties, lyapunov, theta_reference); `explanation` (markdown)
    becomes a static text document at /explanation; `properties` (group -> values) describe the
    whole recording (a demo's name)."""
    path = Path(path)
    with outputs.atomic(path, label="recording") as tmp:
        rec = rr.RecordingStream("fosc_mj", send_properties=True)
        rec.save(tmp, default_blueprint=blueprint_override)
        try:
            if explanation:
                rec.log("/explanation", rr.TextDocument(explanation, media_type="text/markdown"), static=True)
            for group, values in (properties or {}).items():
                rec.send_property(group, rr.AnyValues(**{k: _property_value(v) for k, v in values.items()}))
            colors = palette.run_colors(runs)
            for name, (result, properties, lyapunov, theta_reference) in runs.items():
                prefix = f"/{name}"
                send_static(rec, {}, prefix)
                send_all(rec, result, lyapunov=lyapunov, geometry={}, prefix=prefix, color=colors[name])
                send_final(rec, result, properties, theta_reference, prefix)
        finally:
            rec.flush()
            rec.disconnect()
    return path
