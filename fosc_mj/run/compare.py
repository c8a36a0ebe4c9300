"""`fosc-mj compare`: several controllers on one scenario, as a table of Yao's indices."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np

from fosc_mj import outputs
from fosc_mj.catalog.controllers import CONTROLLERS
from fosc_mj.errors import ConfigError, unknown_name
from fosc_mj.run.single import Run, lyapunov_rate, run_scenario, theta_reference
from fosc_mj.scenario import Scenario
from fosc_mj.sim.metrics import Metrics

DEFAULT_CONTROLLERS = ("arc", "drc", "pid", "lqr")
# (metric key, column title, scale, format); lower is better for every one of them
COLUMNS = (
    ("e_rms_m", "L2[e] mm", 1e3, "{:.4f}"),
    ("e_max_m", "e_M mm", 1e3, "{:.4f}"),
    ("e_final_max_m", "e_F mm", 1e3, "{:.4f}"),
    ("u_rms_v", "L2[u] V", 1.0, "{:.3f}"),
    ("u_max_v", "u_M V", 1.0, "{:.3f}"),
    ("c_u", "c_u", 1.0, "{:.4f}"),
    ("saturation_fraction", "sat %", 100.0, "{:.1f}"),
    ("wall_time_s", "wall s", 1.0, "{:.2f}"),
)
# a run saturated longer than this share of its samples is flagged: its indices describe the limit
SATURATION_WARNING_FRACTION = 0.2


def metric_warnings(m: Metrics) -> list[str]:
    """Where an index of the metrics `m` misleads: e_F of a run no longer than its final window is
    e_M; a run saturated over SATURATION_WARNING_FRACTION of the time, or not tracking."""
    notes = []
    window, sim_time = m.e_final_window_s, m.sim_time_s
    if sim_time <= window:
        notes.append(f"e_F is e_M: the run ({sim_time:g} s) is not longer than the final window ({window:g} s)")
    saturation = m.saturation_fraction
    if saturation > SATURATION_WARNING_FRACTION:
        notes.append(
            f"saturated {100 * saturation:.0f} % of the time (over {100 * SATURATION_WARNING_FRACTION:.0f} %): "
            "the voltage limit, not the controller, shapes these indices"
        )
    if m.outcome in ("limit_cycle", "diverged"):
        notes.append(f"outcome {m.outcome}: the control did not settle into tracking")
    return notes


RANKED = {"e_rms_m", "e_max_m", "e_final_max_m", "u_rms_v", "c_u", "saturation_fraction"}


def parse_controllers(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise ConfigError(f"--controllers {text!r} is empty; allowed: a comma list of {', '.join(CONTROLLERS)}")
    for name in names:
        if name not in CONTROLLERS:
            raise unknown_name("controller", name, CONTROLLERS)
    twice = next((name for name in names if names.count(name) > 1), None)
    if twice is not None:
        raise ConfigError(f"--controllers {text!r} names {twice} twice; allowed: each controller once")
    return names


def compare(scenario: Scenario, controllers: tuple[str, ...], progress=None) -> dict[str, Run]:
    return {name: run_scenario(scenario, name, progress=progress) for name in controllers}


def rows(runs: dict[str, Run]) -> list[dict]:
    """One object per controller: `controller` plus the run metrics JSON keys."""
    return [{"controller": name, **run.metrics.to_dict()} for name, run in runs.items()]


def meets_spec(m: Metrics, spec_s: float) -> bool:
    """Settled (within the scenario's band, for good) no later than `spec_s` and did not diverge."""
    ts = m.settling_time_s if m.settling_time_s is not None else float("nan")
    return not m.diverged and ts == ts and ts <= spec_s


def markdown(runs: dict[str, Run], *, color: bool = False) -> str:
    table = rows(runs)
    first = next(iter(runs.values()), None)
    spec_s = first.scenario.settling_spec_s if first is not None and first.scenario.settling_spec_s > 0 else None
    window = table[0]["e_final_window_s"] if table else 0.0
    best = {key: min(r[key] for r in table) for key, *_ in COLUMNS if key in RANKED}
    titles = ["controller"] + [t.replace("e_F", f"e_F({window:g} s)") for _, t, _, _ in COLUMNS] + ["outcome"]
    settling = spec_s is not None and all("settling_time_s" in r for r in table)
    if settling:
        titles += ["settle s", f"<= {spec_s:g} s"]
    body = []
    for r, run in zip(table, runs.values(), strict=True):
        cells = [r["controller"]]
        for key, _, scale, fmt in COLUMNS:
            text = fmt.format(r[key] * scale)
            if color and key in best and r[key] == best[key]:
                text = f"\033[1;32m{text}\033[0m"
            cells.append(text)
        cells.append(r["outcome"])
        if settling:
            ts = r["settling_time_s"]
            cells += ["never" if ts != ts else f"{ts:.2f}", "yes" if meets_spec(run.metrics, spec_s) else "no"]
        body.append(cells)
    widths = [max(len(_plain(c)) for c in col) for col in zip(titles, *body, strict=True)]

    def line(cells):
        return "| " + " | ".join(c + " " * (w - len(_plain(c))) for c, w in zip(cells, widths, strict=True)) + " |"

    rule = "|" + "|".join("-" * (w + 2) for w in widths) + "|"
    return "\n".join([line(titles), rule, *(line(c) for c in body), *footer(runs)])


def footer(runs: dict[str, Run]) -> list[str]:
    """Below the table: each run's `metric_warnings`, one line each."""
    return [f"{name}: warning: {note}" for name, run in runs.items() for note in metric_warnings(run.metrics)]


def _plain(text: str) -> str:
    return text.replace("\033[1;32m", "").replace("\033[0m", "")


def write_table(runs: dict[str, Run], path: str | Path) -> Path:
    """CSV or JSON by the file's suffix, written whole or not at all (`fosc_mj.outputs`)."""
    path = Path(path)
    table = rows(runs)
    if path.suffix == ".json":
        text = json.dumps(table, indent=2) + "\n"
    elif path.suffix == ".csv":
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=list(table[0]))
        writer.writeheader()
        writer.writerows(table)
        text = buffer.getvalue()
    else:
        raise ConfigError(f"table file {str(path)!r} has an unknown type; allowed: a .csv or .json path")
    return outputs.write_text(path, text, label="table")


def save_recording(
    runs: dict[str, Run],
    path: str | Path,
    *,
    explanation: str | None = None,
    extra_views: tuple = (),
    properties: dict[str, dict] | None = None,
) -> Path:
    """All runs side by side in one .rrd, each under /<name>/ (a controller, or a variant's label);
    its blueprint (`viz.blueprint.comparison_blueprint`) draws the estimates of every run whose
    theta_hat moves beside the true values of each distinct plant among them."""
    from fosc_mj.viz import recording
    from fosc_mj.viz.blueprint import comparison_blueprint

    adaptive = [name for name, run in runs.items() if _adapts(run)]
    true_of, seen = [], set()
    for name in adaptive:
        true = tuple(theta_reference(runs[name].scenario)["true"])
        if true not in seen:
            seen.add(true)
            true_of.append(name)
    bp = comparison_blueprint(
        list(runs), adaptive=adaptive, true_of=true_of, explanation=bool(explanation), extra_views=extra_views
    )
    payload = {
        name: (run.result, run.provenance(), lyapunov_rate(run.scenario, run.controller), theta_reference(run.scenario))
        for name, run in runs.items()
    }
    return recording.write_many(payload, path, blueprint_override=bp, explanation=explanation, properties=properties)


def _adapts(run: Run) -> bool:
    """Whether the run's theta_hat changes (DRC records its estimates, frozen at their initial values)."""
    r = run.result
    cols = [i for i, n in enumerate(r.signal_names) if n.startswith("theta_hat_")]
    return bool(cols) and r.samples > 0 and bool(np.any(np.ptp(r.signals[:, cols], axis=0) > 0))


def save_figure(runs: dict[str, Run], path: str | Path, title: str) -> Path:
    """Every run's z1 and u overlaid, in the scenario's units (normalised where its plant is)."""
    import dataclasses

    from fosc_mj.viz import figures

    series = {name: (run.result.t_s, run.result.tracking_error_m, run.result.u_v) for name, run in runs.items()}
    first = next(iter(runs.values()), None)
    units = figures.units_of(dataclasses.asdict(first.scenario.plant)) if first is not None else figures.SI
    return figures.plot_comparison(path, series, title=title, units=units)
