"""Write a run's buffers into a self-describing Rerun recording (.rrd): signals, 3D scene,
blueprint and provenance. Reads the simulation buffers only; never steers a simulation.

Every time series goes out through `send_columns` (one call per entity for the whole run), so
recording costs a fraction of a millisecond per second of simulated time; see README "Recording".
A whole-run file is written under a temporary name in its folder and moved into place at the end
(fosc_mj.outputs.atomic): a reader never sees half of one.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import rerun as rr

from fosc_mj import outputs
from fosc_mj.sim.result import SimulationResult

from .blueprint import blueprint

TIMELINE = "sim_time"
SCENE_RATE_HZ = 50.0  # the 3D scene is sampled at <= 60 Hz: a student sees the motion, the file stays small

# entity -> (signal names, colours); units are in the names shown in the legend
SERIES = {
    "/tracking/position": (("y_d [m]", "y1 [m]", "y2 [m]"), ((120, 120, 120), (31, 119, 180), (255, 127, 14))),
    "/tracking/error": (("z1 = y1 - y_d [m]",), ((214, 39, 40),)),
    "/states/velocity": (("y1' [m/s]", "y2' [m/s]"), ((31, 119, 180), (255, 127, 14))),
    "/reference/derivatives": (
        ("y_d' [m/s]", "y_d'' [m/s^2]", "y_d''' [m/s^3]", "y_d'''' [m/s^4]"),
        ((44, 160, 44), (148, 103, 189), (140, 86, 75), (227, 119, 194)),
    ),
    "/control/voltage": (("u applied [V]", "u commanded [V]"), ((0, 0, 0), (188, 189, 34))),
}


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
        rec.save(tmp, default_blueprint=blueprint(result.signal_names))
        try:
            send_static(rec, geometry or {})
            send_rows(rec, result, 0, result.samples, lyapunov=lyapunov, geometry=geometry or {}, first=True)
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
) -> None:
    """Send samples [start, end) of every series and of the 3D scene; `first` also sends the legends.
    `prefix` puts the run under its own entity subtree (several runs in one recording)."""
    if end <= start:
        return
    _send_series(rec, result, slice(start, end), lyapunov, first, prefix)
    _send_scene(rec, result, start, end, geometry, prefix)


def send_final(rec, result: SimulationResult, properties, theta_reference, prefix: str = "") -> None:
    """What is known only at the end: provenance with the metrics, the flat reference lines."""
    _send_properties(rec, properties, prefix)
    theta_cols = [n for n in result.signal_names if n.startswith("theta_hat_")]
    if theta_cols and result.samples:
        labels = [n.removeprefix("theta_hat_") for n in theta_cols]
        ends = np.array([result.t_s[0], result.t_s[-1]])
        for key, values in (theta_reference or {}).items():
            flat = np.tile(np.asarray(values, float), (ends.size, 1))
            _columns(rec, f"{prefix}/adaptation/{key}", ends, flat, [f"{label} {key}" for label in labels], first=True)


def _send_properties(rec: rr.RecordingStream, properties: Mapping[str, Mapping[str, object]], prefix: str = "") -> None:
    tag = prefix.strip("/").replace("/", "_")
    for group, values in properties.items():
        flat = {k: _property_value(v) for k, v in values.items()}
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


def _columns(rec, entity: str, t: np.ndarray, values: np.ndarray, names, colors=None, *, first: bool) -> None:
    if first:  # legends are static: logged once, never per chunk
        rec.log(entity, rr.SeriesLines(names=list(names), colors=colors), static=True)
    rec.send_columns(entity, indexes=[rr.TimeColumn(TIMELINE, duration=t)], columns=rr.Scalars.columns(scalars=values))


def _send_series(rec, result: SimulationResult, rows: slice, lyapunov, first: bool, prefix: str) -> None:
    t, x, ref = result.t_s[rows], result.x[rows], result.ref[rows]
    blocks = {
        "/tracking/position": np.column_stack([ref[:, 0], x[:, 0], x[:, 2]]),
        "/tracking/error": (x[:, 0] - ref[:, 0])[:, None],
        "/states/velocity": x[:, [1, 3]],
        "/reference/derivatives": ref[:, 1:],
        "/control/voltage": np.column_stack([result.u_v[rows], result.u_command_v[rows]]),
    }
    for entity, values in blocks.items():
        names, colors = SERIES[entity]
        _columns(rec, prefix + entity, t, values, names, colors, first=first)
    names = result.signal_names

    def sig(name: str) -> np.ndarray:
        return result.signal(name)[rows]

    z = [n for n in ("z1", "z2", "z3", "z4") if n in names]
    if z:
        units = {"z1": "m", "z2": "m/s", "z3": "m", "z4": "m/s"}
        cols = np.column_stack([sig(n) for n in z])
        _columns(rec, prefix + "/backstepping/z", t, cols, [f"{n} [{units[n]}]" for n in z], first=first)
    if "alpha2" in names:
        cols = np.column_stack([sig("alpha2"), x[:, 2], sig("alpha3"), x[:, 3]])
        labels = ["alpha2 [m]", "x3 = y2 [m]", "alpha3 [m/s]", "x4 [m/s]"]
        _columns(rec, prefix + "/backstepping/virtual_controls", t, cols, labels, first=first)
    if "ua" in names:
        cols = np.column_stack([sig("ua"), sig("us")])
        _columns(
            rec, prefix + "/control/parts", t, cols, ["ua (model compensation) [V]", "us (robust) [V]"], first=first
        )
    theta_cols = [n for n in names if n.startswith("theta_hat_")]
    if theta_cols:
        labels = [n.removeprefix("theta_hat_") for n in theta_cols]
        _columns(
            rec, prefix + "/adaptation/theta_hat", t, np.column_stack([sig(n) for n in theta_cols]), labels, first=first
        )
    if "V4" in names:
        cols = [sig("V4")]
        labels = ["V4"]
        if lyapunov is not None and result.samples:
            lam, eps_v = lyapunov
            v0, t0 = result.signal("V4")[0], result.t_s[0]
            tt = t - t0
            cols.append(np.exp(-lam * tt) * v0 + eps_v / lam * (1 - np.exp(-lam * tt)))
            labels.append("Theorem 1 bound")
        _columns(rec, prefix + "/lyapunov/V4", t, np.column_stack(cols), labels, first=first)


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
    y1, y2 = result.x[rows, 0], result.x[rows, 2]
    p1 = np.column_stack([geometry.get("cart1_x_m", 0.0) + y1, np.zeros(n), np.full(n, 0.03)])
    p2 = np.column_stack([geometry.get("cart2_x_m", 0.2) + y2, np.zeros(n), np.full(n, 0.03)])
    index = [rr.TimeColumn(TIMELINE, duration=t)]
    rec.send_columns(f"{prefix}/world/cart1", indexes=index, columns=rr.Transform3D.columns(translation=p1))
    rec.send_columns(f"{prefix}/world/cart2", indexes=index, columns=rr.Transform3D.columns(translation=p2))
    strips = np.stack([p1 + [0.04, 0, 0], p2 - [0.05, 0, 0]], axis=1)  # (n, 2, 3): one strip per row
    rec.send_columns(
        f"{prefix}/world/spring",
        indexes=index,
        columns=rr.LineStrips3D.columns(strips=strips, colors=np.tile([51, 179, 77], (n, 1))).partition([1] * n),
    )


def write_many(
    runs: Mapping[str, tuple], path: str | Path, *, blueprint_override=None, explanation: str | None = None
) -> Path:
    """Several runs side by side in one recording, each under `/<name>/...`.
    `runs` maps a name to (result, properties, lyapunov, theta_reference); `explanation` (markdown)
    becomes a static text document at /explanation."""
    path = Path(path)
    with outputs.atomic(path, label="recording") as tmp:
        rec = rr.RecordingStream("fosc_mj", send_properties=True)
        rec.save(tmp, default_blueprint=blueprint_override)
        try:
            if explanation:
                rec.log("/explanation", rr.TextDocument(explanation, media_type="text/markdown"), static=True)
            for name, (result, properties, lyapunov, theta_reference) in runs.items():
                prefix = f"/{name}"
                send_static(rec, {}, prefix)
                send_rows(rec, result, 0, result.samples, lyapunov=lyapunov, geometry={}, first=True, prefix=prefix)
                send_final(rec, result, properties, theta_reference, prefix)
        finally:
            rec.flush()
            rec.disconnect()
    return path

