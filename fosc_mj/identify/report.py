"""What `fosc-mj identify` hands back: the estimates' table, the fit's figure and the twin's TOML."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from fosc_mj import outputs
from fosc_mj.identify.fit import POSITION_SCALE, Fit
from fosc_mj.identify.rig_log import RigLog
from fosc_mj.identify.unknowns import LABELS, QUANTITIES, SUM, Unknowns
from fosc_mj.scenario import SCENARIOS, Scenario, to_dict

WEAK_SHARE = 0.05  # a 95 % half-width beyond 5 % of the estimate: the log hardly excites it
METHOD = "multiple shooting over the MJCF (mujoco.rollout), Levenberg-Marquardt, residuals in the log's unit"


def residual(fit: Fit, logs: Sequence[RigLog]) -> str:
    """The fit's RMS residual in the logs' own unit: counts for encoders' counts, mm for positions in
    m (the fit weighs those in micrometres)."""
    kinds = {log.counts_per_m is None for log in logs}
    if kinds == {False}:
        return f"{fit.rms_counts:.3g} counts RMS"
    if kinds == {True}:
        return f"{fit.rms_counts * 1e3 / POSITION_SCALE:.3g} mm RMS"
    return f"{fit.rms_counts:.3g} RMS (counts and micrometres: logs of counts and of positions)"


def status(fit: Fit, unknowns: Unknowns, name: str) -> str:
    if name in unknowns.fixed:
        return "known"
    return "weakly excited" if fit.half_width(name) > WEAK_SHARE else "identified"


def table(fit: Fit, unknowns: Unknowns) -> list[str]:
    """A Markdown table: each quantity, its estimate, 95 % interval and status."""
    rows = ["| quantity | estimate | 95 % interval | +- | status |", "|---|---|---|---|---|"]
    for name in QUANTITIES:
        v, lo, hi = fit.values[name], fit.low[name], fit.high[name]
        share = f"{100 * fit.half_width(name):.2g} %" if name not in unknowns.fixed else "-"
        rows.append(f"| {LABELS[name]} | {v:.5g} | [{lo:.5g}, {hi:.5g}] | {share} | {status(fit, unknowns, name)} |")
    part = unknowns.split_with[0]
    value = getattr(fit.plant, part)
    rows.append(f"| split of b2 + a2 | {part} = {value:.5g} | - | - | not identifiable apart (both multiply y2') |")
    return rows


def warnings_of(fit: Fit, unknowns: Unknowns) -> list[str]:
    return [
        f"the log hardly excites {LABELS[name]}: its 95 % interval is +-{100 * fit.half_width(name):.2g} %"
        for name in unknowns.free
        if fit.half_width(name) > WEAK_SHARE
    ]


def twin_document(scenario: Scenario, fit: Fit, logs: Sequence[RigLog]) -> dict:
    """The twin as a scenario document laid over `scenario`: the estimates in [plant], the logs'
    encoders in [sensing], the fitted stiction in [effects], no mismatch."""
    effects = {k: v for k, v in scenario.effects.items() if k != "hard_stiction"}
    if fit.stiction == "hard":
        effects["hard_stiction"] = dict(scenario.effects.get("hard_stiction", {}))
    mine = to_dict(scenario)
    doc: dict = {"base": scenario.name} if scenario.name in SCENARIOS else dict(mine)
    doc["name"] = f"{scenario.name}-twin"[:64]
    doc["description"] = f"A twin of the logged rig: [plant] fitted to {len(logs)} log(s) by fosc-mj identify"
    period = logs[0].period_s
    if abs(period - scenario.control_period_s) > 1e-9 * period:  # the controllers run at the rig's rate
        doc["control_period_s"] = period
    doc["plant"] = {k: float(v) for k, v in fit.plant.as_dict().items()}
    doc["mismatch"] = {}
    doc["effects"] = {k: dict(v) for k, v in effects.items()}
    counts = logs[0].counts_per_m
    if counts is not None:
        doc["sensing"] = {
            **mine["sensing"],
            "sensor_cart1": "encoder",
            "sensor_cart2": "encoder",
            "counts_per_m_cart1": counts[0],
            "counts_per_m_cart2": counts[1],
        }
    return doc


_QUANTISATION = " (a perfect twin leaves the quantisation's 0.29)"


def provenance(fit: Fit, unknowns: Unknowns, logs: Sequence[RigLog], versions: str) -> dict[str, str]:
    lines = {
        "logs": "; ".join(f"{log.source or 'log'} (sha256 {log.digest()[:16]}, {log.duration_s:g} s)" for log in logs),
        "method": f"{METHOD}; {fit.windows} windows of {fit.window_samples} samples; {fit.iterations} iterations",
        "stiction": fit.stiction,
        "known": unknowns.anchored_by,
        "residual": residual(fit, logs) + (_QUANTISATION if all(log.counts_per_m is not None for log in logs) else ""),
    }
    for name in QUANTITIES:
        if name not in unknowns.fixed:
            lines[LABELS[name]] = f"{fit.values[name]:.6g}, 95 % [{fit.low[name]:.6g}, {fit.high[name]:.6g}]"
    part = unknowns.split_with[0]
    value = getattr(fit.plant, part)  # the twin's: a split part is at most the identified sum
    lines["b2 + a2 split"] = f"{part} = {value:g} (the log identifies only {LABELS[SUM]})"
    lines["versions"] = versions
    return lines


def markdown(
    fit: Fit, unknowns: Unknowns, lines: dict[str, str], figure: str | None, notes: Sequence[str] | None = None
) -> str:
    """The fit report: its provenance, the estimates' table, the warnings (`notes`, by default
    `warnings_of`) and the figure."""
    out = ["# Fit report: fosc-mj identify", ""]
    out += [
        f"- {key}: {value}"
        for key, value in lines.items()
        if key in ("logs", "method", "stiction", "known", "residual")
    ]
    out += ["", *table(fit, unknowns), ""]
    out += [f"Warning: {line}." for line in (warnings_of(fit, unknowns) if notes is None else notes)]
    if figure:
        out += [
            "",
            f"![logged and twin positions over every window, and the residuals]({Path(figure).name})",
        ]
    return "\n".join(out) + "\n"


def interval(twin_text: str, name: str) -> tuple[float, float]:
    """The 95 % interval of quantity `name` as a twin's provenance states it."""
    line = next(line for line in twin_text.splitlines() if line.startswith(f"# {LABELS[name]}: "))
    low, high = line.split("95 % [")[1].rstrip("]").split(", ")
    return float(low), float(high)


def render_twin(doc: dict, lines: dict[str, str]) -> str:
    import tomli_w

    header = ["# fosc-mj identify: a twin of the logged rig; `fosc-mj run THIS_FILE.toml` runs it"]
    header += [f"# {key}: {value}" for key, value in lines.items()]
    return "\n".join(header) + "\n\n" + tomli_w.dumps(doc)


def plot_fit(path: str | Path, fit: Fit, logs: Sequence[RigLog]) -> Path:
    """Logged against twin positions over every window, and the residuals, per log: in counts for a
    log of counts, in mm for a log of positions."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        3, len(logs), figsize=(10 * len(logs), 7.5), squeeze=False, sharex="col", constrained_layout=True
    )
    for column, (log, predicted) in enumerate(zip(logs, fit.predicted, strict=True)):
        scale = np.asarray(log.counts_per_m) if log.counts_per_m is not None else np.array([1e3, 1e3])
        unit = "counts" if log.counts_per_m is not None else "mm"
        t = log.t_s - log.t_s[0]
        for cart in (0, 1):
            ax = axes[cart, column]
            ax.plot(t, log.y_m[:, cart] * scale[cart], color="0.3", lw=1.0, label="logged")
            ax.plot(
                t, predicted[:, cart] * scale[cart], color="tab:red", lw=0.8, label="twin (each window from its start)"
            )
            ax.set_ylabel(f"cart {cart + 1} ({unit})")
            ax.legend(loc="upper right", fontsize=8)
        error = (predicted - log.y_m) * scale
        ax = axes[2, column]
        for cart, color in ((0, "tab:blue"), (1, "tab:orange")):
            ax.plot(t, error[:, cart], color=color, lw=0.5, label=f"cart {cart + 1}")
        ax.set_ylabel(f"twin - logged ({unit})")
        ax.set_xlabel("t (s)")
        ax.legend(loc="upper right", fontsize=8)
        axes[0, column].set_title(
            f"{Path(log.source).name or 'log'}: {fit.windows} windows, residual {residual(fit, logs)}"
        )
    with outputs.atomic(path, label="figure") as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
    return Path(path)
