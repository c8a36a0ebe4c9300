"""Report figures with matplotlib: the paper's Fig. 2 (reference and y1; tracking error), Fig. 3
(control voltage) and the parameter estimates beside their true values. Headless (Agg); reads
buffers only.

Every axis holds one quantity and says its unit in brackets; legends stand outside the data; a
panel whose positive values span a decade or more is drawn on a log scale, a series of few points
with markers. `*_figure` functions return the matplotlib figure, the others write it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fosc_mj import outputs
from fosc_mj.errors import ConfigError
from fosc_mj.theta import THETA_NAMES

from . import palette

# theta = (b1, Ff1, Delta1n, b2, Ff2, Delta2n): two quantities, so two axes
THETA_DAMPING, THETA_FORCES = (0, 3), (1, 2, 4, 5)
THETA_COLORS = tuple(palette.hex_color(c) for c in palette.THETA)  # tab10, as the recordings
SIZE_IN = (10.0, 12.0)
DPI = 100
FORMATS = ("png", "pdf", "svg")
SPARSE_POINTS = 40  # a series of at most this many points gets markers
LOG_DECADES = 1.0  # positive values spanning at least this many decades get a log y axis


@dataclass(frozen=True)
class Line:
    """One series of a panel: `label` in the legend, `x` and `y` in the panel's units, `style`
    keyword arguments of `Axes.plot` (e.g. {"ls": "--"}) over the defaults."""

    label: str
    x: np.ndarray
    y: np.ndarray
    style: Mapping[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class Panel:
    """One stacked plot: its title, the y axis's quantity with its unit in brackets, its lines and
    the x axis's quantity (time by default). `log_y` None draws a log axis where the positive values
    span a decade; `markers` marks every point; `xticklabels` names categorical x positions 0, 1, ..."""

    title: str
    ylabel: str
    lines: Sequence[Line]
    xlabel: str = "time [s]"
    log_y: bool | None = None
    markers: bool = False
    xticklabels: Sequence[str] = ()


@dataclass(frozen=True)
class Units:
    """Axis units: the position's (and the scale from metres), the control's, a force's, a damping's."""

    position: str = "mm"
    position_scale: float = 1e3
    control: str = "V"
    force: str = "N"
    damping: str = "N s/m"


SI = Units()
# the Wie-Bernstein benchmark is stated in dimensionless units (m1 = m2 = k = 1, |u| <= 1)
NORMALISED = Units("dimensionless", 1.0, "dimensionless", "dimensionless", "dimensionless")


def units_of(plant: Mapping[str, float]) -> Units:
    """NORMALISED for a plant whose masses, spring and motor constant are all 1 (a scenario stated
    in normalised units), else SI. `plant` holds PlantParams' fields (`dataclasses.asdict`)."""
    keys = ("mass_cart1_kg", "mass_cart2_kg", "spring_stiffness_n_per_m", "motor_force_per_volt_n_per_v")
    return NORMALISED if all(plant.get(k) == 1.0 for k in keys) else SI


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _legend_outside(ax) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, fontsize=8)


def _finish(fig, axes, title: str) -> None:
    for ax in axes:
        ax.grid(True, alpha=0.3)
        _legend_outside(ax)
    if title:
        fig.suptitle(title)


def run_figure(
    t_s: np.ndarray,
    y_d_m: np.ndarray,
    y1_m: np.ndarray,
    u_v: np.ndarray,
    theta_hat: np.ndarray | None = None,
    *,
    theta_true: tuple[float, ...] | None = None,
    title: str = "",
    units: Units = SI,
):
    """Fig. 2, Fig. 3 and, where the run has them, the estimates: damping and forces on their own
    axes, each true value a dashed line of its estimate's colour."""
    plt = _pyplot()
    theta = theta_hat is not None and theta_hat.size
    rows = 5 if theta else 3
    size = SIZE_IN if theta else (SIZE_IN[0], 7.5)
    fig, axes = plt.subplots(rows, 1, figsize=size, dpi=DPI, sharex=True, layout="constrained")
    p, scale = units.position, units.position_scale
    ax = axes[0]
    ax.plot(t_s, scale * y_d_m, color="0.45", lw=1.5, label=f"reference y_d [{p}]")
    ax.plot(t_s, scale * y1_m, color="tab:blue", lw=1.0, ls="--", label=f"free mass y1 [{p}]")
    ax.set_ylabel(f"position [{p}]")
    ax.set_title("Fig. 2 (top): reference and free-mass position")
    ax = axes[1]
    ax.plot(t_s, scale * (y1_m - y_d_m), color="tab:red", lw=0.8)
    ax.set_ylabel(f"z1 = y1 - y_d [{p}]")
    ax.set_title("Fig. 2 (bottom): tracking error")
    ax = axes[2]
    ax.plot(t_s, u_v, color="k", lw=0.8)
    ax.set_ylabel(f"u [{units.control}]")
    ax.set_title("Fig. 3: control input")
    if theta:
        for ax, group, unit, what in (
            (axes[3], THETA_DAMPING, units.damping, "viscous damping"),
            (axes[4], THETA_FORCES, units.force, "Coulomb friction and lumped disturbance"),
        ):
            for i in group:
                color = THETA_COLORS[i]
                ax.plot(t_s, theta_hat[:, i], lw=1.0, color=color, label=f"{THETA_NAMES[i]} estimate [{unit}]")
                if theta_true is not None:
                    ax.axhline(theta_true[i], color=color, lw=1.0, ls=":", label=f"{THETA_NAMES[i]} true [{unit}]")
            ax.set_ylabel(f"theta_hat [{unit}]")
            ax.set_title(f"estimates of the {what}")
    axes[-1].set_xlabel("time [s]")
    _finish(fig, axes, title)
    return fig


def plot(
    path: str | Path,
    t_s: np.ndarray,
    y_d_m: np.ndarray,
    y1_m: np.ndarray,
    u_v: np.ndarray,
    theta_hat: np.ndarray | None = None,
    *,
    theta_true: tuple[float, ...] | None = None,
    title: str = "",
    units: Units = SI,
) -> Path:
    """Write `run_figure` to `path` (PNG, or the format its suffix names) and return the path."""
    fig = run_figure(t_s, y_d_m, y1_m, u_v, theta_hat, theta_true=theta_true, title=title, units=units)
    return save(fig, path)


def comparison_figure(series: dict, *, title: str = "", units: Units = SI, extra_panels: Sequence[Panel] = ()):
    """Tracking error and control input of several runs overlaid; `series` maps a name to (t, z1, u).
    `extra_panels` go below."""
    plt = _pyplot()
    rows = 2 + len(extra_panels)
    fig, axes = plt.subplots(rows, 1, figsize=(10.0, 3.4 * rows + 0.6), dpi=DPI, layout="constrained")
    ax_e, ax_u = axes[0], axes[1]
    colors = palette.run_colors(series)  # each run in the colour its recording draws it in
    for name, (t, e, u) in series.items():
        color = palette.hex_color(colors[name])
        ax_e.plot(t, units.position_scale * e, lw=0.9, label=name, color=color)
        ax_u.plot(t, u, lw=0.7, label=name, color=color)
    ax_e.set_ylabel(f"z1 = y1 - y_d [{units.position}]")
    ax_e.set_title("tracking error")
    ax_u.set_ylabel(f"u [{units.control}]")
    ax_u.set_title("control input")
    for ax in (ax_e, ax_u):
        ax.set_xlabel("time [s]")
    for ax, panel in zip(axes[2:], extra_panels, strict=True):
        _draw_panel(ax, panel, markers=False)
    _finish(fig, axes, title)
    return fig


def plot_comparison(path: str | Path, series: dict, *, title: str = "", units: Units = SI) -> Path:
    """Write `comparison_figure` to `path`."""
    return save(comparison_figure(series, title=title, units=units), path)


def save(fig, path: str | Path) -> Path:
    """Write `fig` (PNG, or the format its suffix names: .pdf, .svg) whole under `path`, or a
    one-line error; free it either way."""
    plt = _pyplot()
    path = Path(path)
    fmt = path.suffix.lower().lstrip(".") or "png"
    if fmt not in FORMATS:
        plt.close(fig)
        raise ConfigError(f"figure {str(path)!r} has an unknown type; allowed: a path ending in .png, .pdf or .svg")
    try:
        if fig.get_layout_engine() is None:
            fig.tight_layout()
        with outputs.atomic(path, label="figure") as tmp:
            fig.savefig(tmp, format=fmt)
    finally:
        plt.close(fig)
    return path


def _spans_decades(lines: Sequence[Line]) -> bool:
    values = np.concatenate([np.ravel(np.asarray(line.y, float)) for line in lines]) if lines else np.zeros(0)
    values = values[np.isfinite(values)]
    if not values.size or np.any(values <= 0):
        return False
    return bool(np.log10(values.max() / values.min()) >= LOG_DECADES)


def _draw_panel(ax, panel: Panel, *, markers: bool) -> None:
    """One `Panel`; `markers` marks every point of every panel of the figure."""
    ax.set_xlabel(panel.xlabel)
    for line in panel.lines:
        sparse = markers or panel.markers or np.size(line.y) <= SPARSE_POINTS
        shown = line.label if len(panel.lines) > 1 else "_nolegend_"  # one series: the axis label names it
        kwargs = {"lw": 1.0, "ms": 4, "label": shown, **({"marker": "o"} if sparse else {})}
        kwargs.update(line.style)
        ax.plot(line.x, line.y, **kwargs)
    ticks = panel.xticklabels
    if ticks:
        ax.set_xticks(range(len(ticks)), ticks, rotation=20, fontsize=8)
        ax.set_xlim(-0.5, len(ticks) - 0.5)  # categories: none on the frame
    if panel.log_y or (panel.log_y is None and _spans_decades(panel.lines)):
        ax.set_yscale("log")
    ax.set_title(panel.title)
    ax.set_ylabel(panel.ylabel)


def panels_figure(panels: Sequence[Panel], *, title: str = "", markers: bool = False):
    """Stacked panels, one `Panel` each."""
    plt = _pyplot()
    size = (9.0, 2.8 * len(panels) + 0.8)
    fig, axes = plt.subplots(len(panels), 1, figsize=size, dpi=DPI, squeeze=False, layout="constrained")
    for ax, panel in zip(axes[:, 0], panels, strict=True):
        _draw_panel(ax, panel, markers=markers)
    _finish(fig, axes[:, 0], title)
    return fig


def plot_panels(path: str | Path, panels: Sequence[Panel], *, title: str = "", markers: bool = False) -> Path:
    """Stacked line plots, one `Panel` each, written to `path`."""
    return save(panels_figure(panels, title=title, markers=markers), path)


# the series `fosc-mj plot` draws, by the entity each run writes (viz/recording.py)
PLOTTED = (
    "/tracking/position",
    "/control/voltage",
    "/adaptation/theta_hat",
    "/adaptation/true",
    "/backstepping/z",
    "/backstepping/virtual_controls",
)


def recording_figure(rec, *, title: str = ""):
    """The figure of a fosc-mj recording (`viz.readback.Recording`, read with `PLOTTED`): a run's
    Fig. 2, Fig. 3 and estimates; for several runs (a comparison, a demo) every run's z1 and u,
    their e_F and the estimates of the first run that adapts them; a demo's recording (it holds
    the demo's note) or a single run under its own name adds the first run's backstepping errors
    and virtual controls."""
    runs = rec.runs()
    if not runs:
        raise ConfigError("the recording holds no tracking signals; allowed: a recording written by fosc-mj")
    units = units_of(rec.run_properties(runs[0], "plant"))
    if runs == [""]:
        _require_theta_columns(rec, "")
        t, (position, voltage, theta, true) = _aligned(rec, "", PLOTTED[:4])
        position = position / _length_scale(rec, "")
        true_values = tuple(true[0]) if true is not None else None
        return run_figure(
            t, position[:, 0], position[:, 1], voltage[:, 0], theta, theta_true=true_values, title=title, units=units
        )
    series, names = {}, {}
    for prefix in runs:
        name = prefix.strip("/")
        names[prefix] = name
        t, (position, voltage) = _aligned(rec, prefix, PLOTTED[:2])
        position = position / _length_scale(rec, prefix)
        series[name] = (t, position[:, 1] - position[:, 0], voltage[:, 0])
    extra = []
    if len(runs) > 1:
        e_f = [rec.run_properties(p, "metrics").get("e_final_max_m") for p in runs]
        if all(isinstance(v, (int, float)) for v in e_f):
            window = rec.run_properties(runs[0], "metrics").get("e_final_window_s")
            window = window if isinstance(window, (int, float)) and not isinstance(window, bool) else float("nan")
            extra.append(
                Panel(
                    f"final error e_F (max |z1| over the last {window:g} s) of each run",
                    f"e_F [{units.position}]",
                    [Line("e_F", np.arange(len(runs)), units.position_scale * np.array(e_f, float), {"ls": "none"})],
                    "run [name]",
                    markers=True,
                    xticklabels=[names[p] for p in runs],
                )
            )
    adapting = next((p for p in runs if _varies(rec, p + "/adaptation/theta_hat")), None)
    if adapting is not None:
        extra += _theta_panels(rec, adapting, names[adapting], units)
    demo = getattr(rec, "explanation", None) is not None  # a demo's recording holds its note
    if (demo or len(runs) == 1) and runs[0] + "/backstepping/z" in rec.series:
        extra += _backstepping_panels(rec, runs[0], names[runs[0]], units)
    return comparison_figure(series, title=title, units=units, extra_panels=extra)


def _length_scale(rec, prefix: str) -> float:
    """The recording's lengths per metre: 1000 where its legend says mm, 1 for one in metres."""
    names = rec.names.get(prefix + "/tracking/position") or []
    return 1e3 if names and names[0].endswith("[mm]") else 1.0


def _varies(rec, entity: str) -> bool:
    return entity in rec.series and bool(np.any(np.ptp(rec.series[entity][1], axis=0) > 0))


def _aligned(rec, prefix: str, entities: tuple[str, ...]):
    """(t, [values of each entity at t, or None where the run has no such series]) over the times
    every one of them holds (a recording cut short may end one series before another)."""
    present = [prefix + e for e in entities if prefix + e in rec.series and e != "/adaptation/true"]
    common = rec.series[prefix + entities[0]][0]
    for entity in present:
        common = np.intersect1d(common, rec.series[entity][0])
    values = []
    for e in entities:
        entity = prefix + e
        if entity not in rec.series:
            values.append(None)
        elif e == "/adaptation/true":  # flat lines: two samples, the run's first and last time
            values.append(rec.series[entity][1])
        else:
            t, v = rec.series[entity]
            values.append(v[np.isin(t, common)])
    return common, values


def _require_theta_columns(rec, prefix: str) -> None:
    """The figures draw theta as (b1, Ff1, Delta1n, b2, Ff2, Delta2n): a forged width is one line."""
    for entity in ("/adaptation/theta_hat", "/adaptation/true"):
        values = rec.series.get(prefix + entity)
        if values is not None and values[1].shape[1] != len(THETA_NAMES):
            raise ConfigError(
                f"the recording's {prefix}{entity} has {values[1].shape[1]} columns; "
                f"allowed: {len(THETA_NAMES)}, theta = ({', '.join(THETA_NAMES)})"
            )


def _theta_panels(rec, prefix: str, name: str, units: Units) -> list[Panel]:
    _require_theta_columns(rec, prefix)
    t, theta = rec.series[prefix + "/adaptation/theta_hat"]
    true = rec.series.get(prefix + "/adaptation/true")
    panels = []
    for group, unit, what in ((THETA_DAMPING, units.damping, "damping"), (THETA_FORCES, units.force, "forces")):
        lines = []
        for i in group:
            color = {"color": THETA_COLORS[i]}
            lines.append(Line(f"{THETA_NAMES[i]} estimate [{unit}]", t, theta[:, i], color))
            if true is not None:
                flat = np.full(2, true[1][0, i])
                dotted = {**color, "ls": ":", "marker": ""}
                lines.append(Line(f"{THETA_NAMES[i]} true [{unit}]", t[[0, -1]], flat, dotted))
        panels.append(Panel(f"{name}: estimates of the {what}", f"theta_hat [{unit}]", lines, log_y=False))
    return panels


def _backstepping_panels(rec, prefix: str, name: str, units: Units) -> list[Panel]:
    """z1..z4 and the virtual controls against the states they command, one unit per axis: the
    positions (m) on one, the velocities (m/s) on another, in mm and mm/s."""
    scale, p = units.position_scale, units.position
    speed = f"{p}/s" if p != "dimensionless" else p
    panels = []
    steps = (
        ("/backstepping/z", "errors of the backstepping steps"),
        ("/backstepping/virtual_controls", "virtual controls and the states they command"),
    )
    for entity, what in steps:
        if prefix + entity not in rec.series:
            continue
        t, values = rec.series[prefix + entity]
        labels = rec.names.get(prefix + entity) or [f"column {j}" for j in range(values.shape[1])]
        # a recording holds these in mm and mm/s (in m and m/s before)
        for unit, shown, per_m in (("[mm]", p, 1e3), ("[m]", p, 1.0), ("[mm/s]", speed, 1e3), ("[m/s]", speed, 1.0)):
            cols = [j for j, label in enumerate(labels) if label.endswith(unit)]
            if cols:
                lines = [Line(labels[j].replace(unit, f"[{shown}]"), t, scale / per_m * values[:, j]) for j in cols]
                quantity = "positions" if unit in ("[m]", "[mm]") else "velocities"
                panels.append(Panel(f"{name}: {what}", f"{quantity} [{shown}]", lines, log_y=False))
    return panels
