"""The tables of docs/effects.md: each engine effect, where each controller's e_F doubles, the
control period and how firmly stuck carts stick."""

from __future__ import annotations

from fosc_mj.experiments import stress
from fosc_mj.experiments.report.format import ef, mm, rms_ef, table
from fosc_mj.experiments.report.table import PAPER, Table
from fosc_mj.plant.effects import EFFECTS
from fosc_mj.sim.metrics import Metrics

# --- effects, doubling, sampling, stiction stiffness ------------------------------------------


def _effect_label(name: str) -> str:
    params = EFFECTS[name].parameters
    return f"{name} (" + ", ".join(f"{k} {p.default:g}" for k, p in params.items()) + ")"


def _effects_runs() -> dict:
    runs = {("none", c): (PAPER, c) for c in ("arc", "lqr")}
    for name in EFFECTS:
        runs.update({(name, c): (PAPER.replace(effects={name: {}}), c) for c in ("arc", "lqr")})
    return runs


def _effects(m: dict) -> str:
    rows = [["none", rms_ef(m["none", "arc"]), rms_ef(m["none", "lqr"])]]
    rows += [[_effect_label(n), rms_ef(m[n, "arc"]), rms_ef(m[n, "lqr"])] for n in EFFECTS]
    return table(["effect (defaults)", "ARC", "LQR-I"], rows)


DOUBLING_CONTROLLERS = ("arc", "drc", "lqr")


def _doubling_points() -> list[dict]:
    axes = [stress.parse_axis(text) for text in stress.DOUBLING_AXES]
    return [{}] + [{a.label: v} for a in axes for v in a.values]


def _doubling_runs() -> dict:
    runs = {}
    for i, point in enumerate(_doubling_points()):
        for c in DOUBLING_CONTROLLERS:
            runs[i, c] = (stress.scenario_at(PAPER, point), c)
    return runs


def _row(run: int, controller: str, point: dict, metrics: Metrics) -> stress.Row:
    """A doubling run as the sweep's table holds it: its scalar metrics, or what it raised."""
    if metrics.error is not None:
        return stress.Row(run, controller, point, metrics.error, dict(stress.FAILED_METRICS))
    return stress.Row(run, controller, point, "", metrics.scalars())


def _doubling(m: dict) -> str:
    axes = [stress.parse_axis(text) for text in stress.DOUBLING_AXES]
    points = _doubling_points()
    rows = [
        _row(i, c, points[i], m[i, c])
        for i in range(len(points))
        for c in DOUBLING_CONTROLLERS
    ]
    entries = stress.doubling_table(axes, rows, DOUBLING_CONTROLLERS)
    body = table(
        ["effect axis", *DOUBLING_CONTROLLERS],
        [[f"`{e['axis']}`", *(e[c] for c in DOUBLING_CONTROLLERS)] for e in entries],
    )
    nominal = ", ".join(f"{c} {mm(m[0, c].e_final_max_m)}" for c in DOUBLING_CONTROLLERS)
    failed = ", ".join(
        f"{c} {sum(r.failed for r in rows if r.controller == c and r.point)}" for c in DOUBLING_CONTROLLERS
    )
    return (
        f"{body}\n\nNominal e_F (mm): {nominal}. Of the {len(points) - 1} grid points, the runs diverge at: {failed}."
    )


PERIODS_S = (0.0005, 0.001, 0.002, 0.005, 0.01)


def _sampling_runs() -> dict:
    return {
        (t, c): (stress.scenario_at(PAPER, {"scenario.control_period_s": t}), c)
        for t in PERIODS_S
        for c in DOUBLING_CONTROLLERS
    }


def _sampling(m: dict) -> str:
    rows = [[f"{t * 1e3:g}", *(ef(m[t, c]) for c in DOUBLING_CONTROLLERS)] for t in PERIODS_S]
    return table(["control period (ms)", *(f"{c} e_F" for c in DOUBLING_CONTROLLERS)], rows)


IMPEDANCES = (0.9, 0.99, 0.999, 0.9999)


def _impedance_runs() -> dict:
    return {
        (v, c): (PAPER.replace(effects={"stiction_stiffness": {"impedance": v}}), c)
        for v in IMPEDANCES
        for c in ("arc", "lqr")
    }


def _impedance(m: dict) -> str:
    rows = [[f"{v:g}", ef(m[v, "arc"]), ef(m[v, "lqr"])] for v in IMPEDANCES]
    return table(["frictionloss impedance", "ARC e_F", "LQR-I e_F"], rows)


TABLES = (
    Table("effects", "each engine effect at its defaults on the paper's experiment", _effects_runs, _effects),
    Table("doubling", "where each controller's e_F doubles, per effect axis", _doubling_runs, _doubling, slow=True),
    Table("sampling", "e_F against the control period", _sampling_runs, _sampling),
    Table("impedance", "e_F against how firmly stuck carts stick", _impedance_runs, _impedance),
)
