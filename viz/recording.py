"""Write a run's buffers into a self-describing Rerun recording (.rrd): signals, 3D scene,
blueprint and provenance. Reads the simulation buffers only; never steers a simulation.

Every time series goes out through `send_columns` (one call per entity for the whole run), so
recording costs a fraction of a millisecond per second of simulated time; see README "Recording".
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import rerun as rr

from fosc_mj.errors import ConfigError
from fosc_mj.simulation import SimulationResult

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
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        with open(path, "ab"):
            pass
    except OSError as exc:
        raise ConfigError(f"cannot write recording {str(path)!r}: {exc.strerror}; allowed: a writable path") from None
    rec = rr.RecordingStream("fosc_mj", recording_id=recording_id, send_properties=True)
    rec.save(path, default_blueprint=blueprint(result.signal_names))
    try:
        _send_properties(rec, properties)
        _send_series(rec, result, lyapunov, theta_reference)
        _send_scene(rec, result, geometry or {})
    finally:
        rec.flush()
        rec.disconnect()
    return path


def _send_properties(rec: rr.RecordingStream, properties: Mapping[str, Mapping[str, object]]) -> None:
    for group, values in properties.items():
        flat = {k: _property_value(v) for k, v in values.items()}
        rec.send_property(group, rr.AnyValues(**flat))
    text = "\n\n".join(
        f"## {group}\n\n```json\n{json.dumps(values, indent=2, default=str)}\n```"
        for group, values in properties.items()
    )
    rec.log(
        "/provenance", rr.TextDocument("# How this run was made\n\n" + text, media_type="text/markdown"), static=True
    )


def _property_value(value: object) -> object:
    if isinstance(value, (bool, int, float, str)):
        return value
    if isinstance(value, (list, tuple)) and all(isinstance(v, (int, float)) for v in value):
        return [float(v) for v in value]
    return json.dumps(value, default=str)


def _columns(rec, entity: str, t: np.ndarray, values: np.ndarray, names, colors=None) -> None:
    rec.log(entity, rr.SeriesLines(names=list(names), colors=colors), static=True)
    rec.send_columns(entity, indexes=[rr.TimeColumn(TIMELINE, duration=t)], columns=rr.Scalars.columns(scalars=values))


def _send_series(rec, result: SimulationResult, lyapunov, theta_reference) -> None:
    t, x, ref = result.t_s, result.x, result.ref
    blocks = {
        "/tracking/position": np.column_stack([ref[:, 0], x[:, 0], x[:, 2]]),
        "/tracking/error": result.tracking_error_m[:, None],
        "/states/velocity": x[:, [1, 3]],
        "/reference/derivatives": ref[:, 1:],
        "/control/voltage": np.column_stack([result.u_v, result.u_command_v]),
    }
    for entity, values in blocks.items():
        names, colors = SERIES[entity]
        _columns(rec, entity, t, values, names, colors)
    names = result.signal_names
    z = [n for n in ("z1", "z2", "z3", "z4") if n in names]
    if z:
        units = {"z1": "m", "z2": "m/s", "z3": "m", "z4": "m/s"}
        cols = np.column_stack([result.signal(n) for n in z])
        _columns(rec, "/backstepping/z", t, cols, [f"{n} [{units[n]}]" for n in z])
    if "alpha2" in names:
        cols = np.column_stack([result.signal("alpha2"), x[:, 2], result.signal("alpha3"), x[:, 3]])
        _columns(
            rec, "/backstepping/virtual_controls", t, cols, ["alpha2 [m]", "x3 = y2 [m]", "alpha3 [m/s]", "x4 [m/s]"]
        )
    if "ua" in names:
        cols = np.column_stack([result.signal("ua"), result.signal("us")])
        _columns(rec, "/control/parts", t, cols, ["ua (model compensation) [V]", "us (robust) [V]"])
    theta_cols = [n for n in names if n.startswith("theta_hat_")]
    if theta_cols:
        labels = [n.removeprefix("theta_hat_") for n in theta_cols]
        _columns(rec, "/adaptation/theta_hat", t, np.column_stack([result.signal(n) for n in theta_cols]), labels)
        ends = np.array([t[0], t[-1]]) if t.size else np.zeros(0)
        for key, values in (theta_reference or {}).items():
            flat = np.tile(np.asarray(values, float), (ends.size, 1))
            _columns(rec, f"/adaptation/{key}", ends, flat, [f"{label} {key}" for label in labels])
    if "V4" in names:
        v4 = result.signal("V4")
        cols = [v4]
        labels = ["V4"]
        if lyapunov is not None and v4.size:
            lam, eps_v = lyapunov
            tt = t - t[0]
            cols.append(np.exp(-lam * tt) * v4[0] + eps_v / lam * (1 - np.exp(-lam * tt)))
            labels.append("Theorem 1 bound")
        _columns(rec, "/lyapunov/V4", t, np.column_stack(cols), labels)


def _send_scene(rec, result: SimulationResult, geometry: Mapping[str, float]) -> None:
    cart1_x0 = geometry.get("cart1_x_m", 0.0)
    cart2_x0 = geometry.get("cart2_x_m", 0.2)
    rec.log(
        "/world/rail",
        rr.Boxes3D(half_sizes=[[0.6, 0.02, 0.01]], centers=[[0.1, 0, -0.01]], colors=[[140, 145, 153]]),
        static=True,
    )
    rec.log(
        "/world/cart1",
        rr.Boxes3D(half_sizes=[[0.04, 0.03, 0.02]], colors=[[38, 115, 217]], fill_mode="solid"),
        static=True,
    )
    rec.log(
        "/world/cart2",
        rr.Boxes3D(half_sizes=[[0.05, 0.035, 0.025]], colors=[[217, 89, 38]], fill_mode="solid"),
        static=True,
    )
    if not result.samples:
        return
    stride = max(1, round(1.0 / (SCENE_RATE_HZ * result.control_period_s)))
    t = result.t_s[::stride]
    y1, y2 = result.x[::stride, 0], result.x[::stride, 2]
    n = t.size
    p1 = np.column_stack([cart1_x0 + y1, np.zeros(n), np.full(n, 0.03)])
    p2 = np.column_stack([cart2_x0 + y2, np.zeros(n), np.full(n, 0.03)])
    index = [rr.TimeColumn(TIMELINE, duration=t)]
    rec.send_columns("/world/cart1", indexes=index, columns=rr.Transform3D.columns(translation=p1))
    rec.send_columns("/world/cart2", indexes=index, columns=rr.Transform3D.columns(translation=p2))
    strips = np.stack([p1 + [0.04, 0, 0], p2 - [0.05, 0, 0]], axis=1)  # (n, 2, 3): one strip per row
    rec.send_columns(
        "/world/spring",
        indexes=index,
        columns=rr.LineStrips3D.columns(strips=strips, colors=np.tile([51, 179, 77], (n, 1))).partition([1] * n),
    )
