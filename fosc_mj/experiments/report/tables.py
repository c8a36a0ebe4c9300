"""The report's tables: each declares its runs (key -> (scenario, controller)) and renders their metrics.

Every scenario here is a registered one (`SCENARIOS`) changed as its row says, so gains retuned in
`fosc_mj.scenario` reach every table at the next `fosc-mj report --write`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass

from fosc_mj.experiments import stress
from fosc_mj.experiments.report import diarc
from fosc_mj.experiments.report.format import diverged, ef, mm, num, pct, rms_ef, stopped, table
from fosc_mj.experiments.tune.objective import PENALTY_M
from fosc_mj.plant.effects import EFFECTS
from fosc_mj.run.compare import meets_spec
from fosc_mj.scenario import SCENARIOS, Scenario
from fosc_mj.scenario.variants import (
    COARSE_RESOLUTION_M,
    FRICTION_FACTOR,
    STICTIONS,
    coarser,
    rougher,
    stiction_variants,
)
from fosc_mj.scenario.variants import TESTBED_TARGETS as TARGETS
from fosc_mj.sim.metrics import SCALAR_METRIC_KEYS, Metrics

Job = tuple[Scenario, str]  # a scenario and the controller to run on it
ALL = ("arc", "drc", "pid", "lqr", "arc_paper", "diarc")
BASELINES = ("arc", "drc", "pid", "lqr")
PAPER = SCENARIOS["paper"]
TESTBED = SCENARIOS["testbed"]


@dataclass(frozen=True)
class Table:
    name: str
    description: str
    runs: Callable[[], dict]  # key -> Job
    render: Callable[[dict], str]  # key -> metrics  ->  Markdown
    slow: bool = False  # more than a minute of CPU: its test is marked slow


# --- the paper's experiment ------------------------------------------------------------------


def _paper_runs() -> dict:
    return {(c, p): (s, c) for c in ALL for p, s in stiction_variants(PAPER).items()}


def _headline(m: dict) -> str:
    columns = [
        ("soft", "e_rms_m", "RMS z1 soft"),
        ("soft", "e_final_max_m", "e_F soft"),
        ("hard", "e_rms_m", "RMS z1 hard"),
        ("hard", "e_final_max_m", "e_F hard"),
        ("hard", "e_max_m", "max z1 hard"),
    ]
    best = {
        (p, k): min(getattr(m[c, p], k) for c in ALL if not diverged(m[c, p])) for p, k, _ in columns
    }  # the best of each column is bold
    rows = []
    for c in ALL:
        row = [c]
        for p, k, _ in columns:
            text = "diverged" if diverged(m[c, p]) else f"{mm(getattr(m[c, p], k))} mm"
            row.append(f"**{text}**" if getattr(m[c, p], k) == best[p, k] and not diverged(m[c, p]) else text)
        row.append(f"{pct(m[c, 'soft'].saturation_fraction)} / {pct(m[c, 'hard'].saturation_fraction)}")
        row.append(" / ".join(m[c, p].outcome for p in STICTIONS))
        rows.append(row)
    header = ["controller", *(t for _, _, t in columns), "saturated % soft / hard", "outcome soft / hard"]
    return table(header, rows)


def _verdict(m: dict, volts: float) -> str:
    if m.outcome == "limit_cycle":
        return f"falls into a +-{volts:g} V saturation limit cycle ({pct(m.saturation_fraction)} % saturated)"
    if m.outcome == "diverged":
        return stopped(m)
    return f"tracks (RMS z1 {mm(m.e_rms_m)} mm, e_F {mm(m.e_final_max_m)} mm)"


def _arc_paper_runs() -> dict:
    return {p: (s, "arc_paper") for p, s in stiction_variants(PAPER).items()}


def _arc_paper(m: dict) -> str:
    volts = PAPER.plant.voltage_limit_v
    soft, hard = _verdict(m["soft"], volts), _verdict(m["hard"], volts)
    said = f"{soft} with soft and hard stiction" if soft == hard else f"{soft} with soft stiction and {hard} with hard"
    return (
        "`arc_paper` is the paper's ARC with its structure as written (w3 = w4 = 1, measured-state "
        "compensation, constant-gain robust terms, no anti-windup) and the gains of its `fosc-mj tune` "
        f"study, the same budget as every controller's (the paper gives no gains); on the paper's experiment it {said}."
    )


# --- margins under hard stiction -------------------------------------------------------------


def _hard_paper() -> Scenario:
    return stiction_variants(PAPER)["hard"]


def _margin_rows() -> list[tuple[str, Scenario, bool]]:
    """(label, scenario, whether LQR-I runs it too) of the margins table."""
    base = _hard_paper()
    rows: list[tuple[str, Scenario, bool]] = [("nominal", base, True)]
    for f in (1.5, 2.0, 2.5):
        rows.append((f"Coulomb friction x{f:g}", rougher(base, f), True))
    for f in (2, 3, 4, 5):
        gains = dataclasses.replace(base.arc, gamma=tuple(f * g for g in base.arc.gamma))
        rows.append((f"adaptation gains x{f:g}", base.replace(arc=gains), False))
    for volts in (4.0, 3.0, 2.5):
        effects = {**base.effects, "voltage_limit": {"volts": volts}}
        rows.append((f"voltage limit {volts:g} V", base.replace(effects=effects), True))
    return rows


def _margins_runs() -> dict:
    runs = {}
    for label, scenario, lqr in _margin_rows():
        for c in ("arc", "lqr") if lqr else ("arc",):
            runs[label, c] = (scenario, c)
    return runs


def _margins(m: dict) -> str:
    rows = [
        [label, ef(m[label, "arc"]), ef(m[label, "lqr"]) if (label, "lqr") in m else "-"]
        for label, *_ in _margin_rows()
    ]
    return table(["change", "ARC e_F", "LQR-I e_F"], rows)


# --- every scenario, Wie-Bernstein -----------------------------------------------------------

SCENARIO_NAMES = ("paper", "sinusoid", "multisine", "filtered_step", "p2p_slow", "p2p_fast")


def _scenarios_runs() -> dict:
    return {(n, c): (SCENARIOS[n], c) for n in SCENARIO_NAMES for c in ALL}


def _scenarios(m: dict) -> str:
    rows = []
    for n in SCENARIO_NAMES:
        duration = SCENARIOS[n].duration_s
        label = n if duration == 20.0 else f"{n} ({duration:g} s)"
        rows.append([label, *(rms_ef(m[n, c]) for c in ALL)])
    return table(["scenario", *ALL], rows)


WIE = ("wie_bernstein", "wie_bernstein_soft", "wie_bernstein_stiff")


def _wie_runs() -> dict:
    return {(n, c): (SCENARIOS[n], c) for n in WIE for c in BASELINES}


def _settling(m: dict) -> str:
    if diverged(m):
        return stopped(m)
    ts = m.settling_time_s
    return "never" if ts != ts else f"{ts:.2f} s"


def _wie(m: dict) -> str:
    rows = [
        [f"{SCENARIOS[n].engine_plant.spring_stiffness_n_per_m:g}"] + [_settling(m[n, c]) for c in BASELINES]
        for n in WIE
    ]
    spec = SCENARIOS[WIE[0]].settling_spec_s
    rows.append(
        [f"settled within {spec:g} s for every k"]
        + ["yes" if all(meets_spec(m[n, c], spec) for n in WIE) else "no" for c in BASELINES]
    )
    return table(["true k (N/m)", *BASELINES], rows)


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
    scalars = {k: v for k, v in metrics.to_dict().items() if k in SCALAR_METRIC_KEYS}
    return stress.Row(run, controller, point, "", scalars)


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


# --- sensing: testbed beside paper, targets, estimators, encoder resolution ------------------


def _sensing_cells(m: dict) -> list[str]:
    if diverged(m):
        return [stopped(m), "", "", "", "", "diverged"]
    return [
        mm(m.e_rms_m),
        mm(m.e_final_max_m),
        f"{m.c_u:.3f}",
        pct(m.saturation_fraction),
        f"{m.v_est_rms_cart1_m_per_s * 1e3:.3f} / {m.v_est_rms_cart2_m_per_s * 1e3:.3f}",
        m.outcome,
    ]


SENSING_HEADER = ["RMS z1 (mm)", "e_F (mm)", "c_u", "saturated (%)", "v_est rms 1 / 2 (mm/s)", "outcome"]


def _testbed_runs() -> dict:
    variants = {n: stiction_variants(SCENARIOS[n]) for n in ("paper", "testbed")}
    return {(n, p, c): (s, c) for n, by_stiction in variants.items() for p, s in by_stiction.items() for c in ALL}


def _testbed(m: dict) -> str:
    rows = [[n, p, c, *_sensing_cells(m[n, p, c])] for n, p, c in _testbed_runs()]
    return table(["scenario", "stiction", "controller", *SENSING_HEADER], rows)


def position_gain_v_per_m(scenario: Scenario, controller: str) -> float:
    """du/dy1 (V/m) of `controller` linearised at rest on a resting reference, theta_hat at its
    initial value: ARC's by a central difference of its kernel, LQR-I's its gain's y1 entry."""
    from fosc_mj.catalog.controllers import build_controller

    c = build_controller(scenario, controller)
    if controller == "lqr":
        return -c.gain[0]
    h, rest = 1e-7, (0.0,) * 5  # m; the reference and its four derivatives
    return (c.evaluate((h, 0.0, 0.0, 0.0), rest)["u"] - c.evaluate((-h, 0.0, 0.0, 0.0), rest)["u"]) / (2 * h)


def _position_gain(_: dict) -> str:
    from fosc_mj.plant.sensing import TESTBED_RESOLUTION_M

    rows = []
    for name in ("paper", "testbed"):
        for c in ("arc", "lqr"):
            gain = position_gain_v_per_m(SCENARIOS[name], c)
            rows.append([name, c, f"{gain:.2g}", f"{abs(gain) * TESTBED_RESOLUTION_M:.2g}"])
    header = ["scenario", "controller", "du/dy1 at rest (V/m)", f"one {TESTBED_RESOLUTION_M * 1e6:g} um count (V)"]
    return table(header, rows)


FRICTION_FACTORS = (1.0, 1.25, 1.5, 1.6, 1.75, 2.0)
FRICTION_CONTROLLERS = ("arc", "diarc", "lqr")


def _friction_runs() -> dict:
    """Each controller on testbed with both carts' Coulomb friction times each factor."""
    return {
        (f, p, c): (rougher(s, f), c)
        for f in FRICTION_FACTORS
        for p, s in stiction_variants(TESTBED).items()
        for c in FRICTION_CONTROLLERS
    }


def _friction(m: dict) -> str:
    rows = []
    for f in FRICTION_FACTORS:
        row = [f"{f:g}"]
        for p in STICTIONS:
            for c in FRICTION_CONTROLLERS:
                run, nominal = m[f, p, c], m[1.0, p, c]
                ratio = "" if diverged(run) else f" ({run.e_final_max_m / nominal.e_final_max_m:.2f}x)"
                row.append(ef(run) + ratio)
        rows.append(row)
    header = ["Coulomb friction factor", *(f"{c} e_F, {p}" for p in STICTIONS for c in FRICTION_CONTROLLERS)]
    return table(header, rows)


def _targets_runs() -> dict:
    runs = {}
    for p, s in stiction_variants(TESTBED).items():
        runs.update({(p, c): (s, c) for c in BASELINES})
        runs[p, "coarse"] = (coarser(s), "arc")
        runs[p, "rough"] = (rougher(s), "arc")
    return runs


TARGET_LABELS = {
    "e_rms_m": ("RMS z1 <= {} mm", 1e3),
    "e_final_max_m": ("e_F <= {} mm", 1e3),
    "c_u": ("c_u <= {}", 1.0),
    "saturation_fraction": ("saturated <= {} %", 100.0),
}


def _ahead(m: dict, p: str) -> tuple[str, bool]:
    arc, notes, ok = m[p, "arc"], [], True
    for c in ("drc", "pid", "lqr"):
        other = m[p, c]
        if diverged(other):
            notes.append(f"{c} diverges")
            continue
        ok = ok and arc.e_rms_m < other.e_rms_m and arc.e_final_max_m < other.e_final_max_m
    text = ("yes" if ok else "no") + (f" ({', '.join(notes)})" if notes else "")
    return text, ok and not diverged(arc)


def _targets(m: dict) -> str:
    rows, stiction = [], STICTIONS
    for key, limit in TARGETS.items():
        label, scale = TARGET_LABELS[key]
        values = [getattr(m[p, "arc"], key) for p in stiction]
        met = all(v <= limit and not diverged(m[p, "arc"]) for v, p in zip(values, stiction, strict=True))
        rows.append([label.format(f"{limit * scale:g}"), *(num(v * scale) for v in values), "yes" if met else "**no**"])
    ahead = [_ahead(m, p) for p in stiction]
    rows.append(
        [
            "ahead of DRC, PID, LQR-I on RMS and e_F",
            *(t for t, _ in ahead),
            "yes" if all(ok for _, ok in ahead) else "**no**",
        ]
    )
    for key, label in (
        ("coarse", f"e_F at most doubles at {COARSE_RESOLUTION_M * 1e6:g} um per count"),
        ("rough", f"e_F at most doubles with {FRICTION_FACTOR:g}x Coulomb friction"),
    ):
        ratios = [m[p, key].e_final_max_m / m[p, "arc"].e_final_max_m for p in stiction]
        cells = [f"{mm(m[p, key].e_final_max_m)} ({r:.2f}x)" for p, r in zip(stiction, ratios, strict=True)]
        met = all(r <= 2 and not diverged(m[p, key]) for r, p in zip(ratios, stiction, strict=True))
        rows.append([label, *cells, "yes" if met else "**no**"])
    return table(["target (ARC on testbed)", "soft", "hard", "met"], rows)


ESTIMATORS = {
    "exact velocities (ideal)": dict(estimator="ideal"),
    "backward difference": dict(estimator="difference", filter_order=0),
    "difference + 2nd-order 50 Hz low-pass": dict(estimator="difference", filter_order=2, cutoff_hz=50.0),
    "Kalman, friction as disturbance states": dict(estimator="kalman", kalman_friction="disturbance"),
    "Kalman, friction as a sign term": dict(estimator="kalman", kalman_friction="sign"),
}


def _estimators_runs() -> dict:
    return {
        label: (TESTBED.replace(sensing=dataclasses.replace(TESTBED.sensing, **changes)), "arc")
        for label, changes in ESTIMATORS.items()
    }


def _estimators(m: dict) -> str:
    rows = []
    for label, changes in ESTIMATORS.items():
        same = all(getattr(TESTBED.sensing, k) == v for k, v in changes.items())
        rows.append([label + (" (testbed)" if same else ""), *_sensing_cells(m[label])])
    return table(["estimator (ARC, testbed, hard stiction)", *SENSING_HEADER], rows)


RESOLUTIONS_M = (5e-6, 11e-6, 22.75e-6, 45.5e-6, 91e-6, 182e-6, 364e-6)
RESOLUTION_AXIS = "sensing.resolution_m=" + ",".join(f"{r:g}" for r in RESOLUTIONS_M)


def _resolution_runs() -> dict:
    """ARC on testbed at each resolution, as `fosc-mj stress testbed --effect RESOLUTION_AXIS` runs it."""
    axis = stress.parse_axis(RESOLUTION_AXIS)
    return {
        (r, p): (stress.scenario_at(s, {axis.label: r}), "arc")
        for r in axis.values
        for p, s in stiction_variants(TESTBED).items()
    }


def _resolution(m: dict) -> str:
    rows = [[f"{r * 1e6:g}", p, *_sensing_cells(m[r, p])] for r, p in _resolution_runs()]
    return table(["resolution (um per count)", "stiction", *SENSING_HEADER], rows)


def resolution_figure(m: dict, path) -> object:
    """RMS z1, e_F and the cart-1 velocity error of the estimate against the resolution (log x)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from fosc_mj import outputs

    x = [r * 1e6 for r in RESOLUTIONS_M]
    panels = [
        ("RMS z1 [mm]", "e_rms_m"),
        ("e_F [mm]", "e_final_max_m"),
        ("v_est error, cart 1 [mm/s]", "v_est_rms_cart1_m_per_s"),
    ]
    fig, axes = plt.subplots(len(panels), 1, figsize=(8.0, 8.0), dpi=100, sharex=True)
    for ax, (ylabel, key) in zip(axes, panels, strict=True):
        for p in STICTIONS:
            ax.plot(x, [getattr(m[r, p], key) * 1e3 for r in RESOLUTIONS_M], "o-", ms=4, lw=1.0, label=f"{p} stiction")
        ax.set_xscale("log")
        ax.set_ylabel(ylabel, fontsize=9)
        ax.set_ylim(bottom=0)
        ax.grid(True, which="both", alpha=0.3)
        ax.axvline(TESTBED.sensing.resolution_m(1) * 1e6, color="grey", ls=":", lw=1.0)
        ax.legend(loc="upper left", fontsize=8)
    axes[-1].set_xlabel("encoder resolution [um per count], both carts (dotted: the testbed's)")
    fig.suptitle("ARC on testbed against the encoder resolution (fosc-mj report resolution)")
    fig.tight_layout()
    try:
        with outputs.atomic(path, label="figure") as tmp:
            fig.savefig(tmp, format="png")
    finally:
        plt.close(fig)
    return path


# --- the shipped tuning studies -------------------------------------------------------------------


def _no_runs() -> dict:
    return {}


def _studies(m: dict) -> str:
    """Each study's provenance, read from its fragment's header (no runs), applied ones first."""
    from fosc_mj.scenario.studied import provenance, shipped_studies, unapplied_studies

    rows = []
    for name, applied in [*((n, True) for n in shipped_studies()), *((n, False) for n in unapplied_studies())]:
        p = provenance(name)
        value = float(p["best value"].split()[0])
        labels = [case.split("/") for case in p["cases"].split(", ")]
        scenarios = ", ".join(dict.fromkeys(s for s, _ in labels))
        plants = ", ".join(dict.fromkeys(k for _, k in labels))
        feasible = value < PENALTY_M
        # Wie-Bernstein is normalised (m1 = m2 = k = 1): its lengths have no unit
        best = f"{num(value)} (normalised)" if "wie_bernstein" in scenarios else f"{mm(value)} mm"
        rows.append(
            [
                f"`{name}`",
                p["controller"],
                f"{scenarios} ({plants})",
                p["trials"].split()[0],
                p["best trial"],
                best if feasible else "none feasible",
                "yes" if applied else f"no: {p['not applied']}",
            ]
        )
    header = ["study", "controller", "cases", "trials", "best trial", "best worst-case RMS z1 + e_F", "applied"]
    return table(header, rows)


TABLES: dict[str, Table] = {
    t.name: t
    for t in (
        Table("headline", "the paper's experiment, every controller, soft and hard stiction", _paper_runs, _headline),
        Table("studies", "the shipped tuning studies: cases, trials, best trial and value", _no_runs, _studies),
        Table("arc_paper", "the sentence on the paper's ARC as written, from its outcome", _arc_paper_runs, _arc_paper),
        Table(
            "margins",
            "ARC and LQR-I e_F under hard stiction with friction, adaptation and supply changed",
            _margins_runs,
            _margins,
        ),
        Table("scenarios", "every controller on every scenario (RMS / e_F)", _scenarios_runs, _scenarios),
        Table("wie_bernstein", "settling times on Wie and Bernstein's benchmark", _wie_runs, _wie),
        Table("effects", "each engine effect at its defaults on the paper's experiment", _effects_runs, _effects),
        Table("doubling", "where each controller's e_F doubles, per effect axis", _doubling_runs, _doubling, slow=True),
        Table("sampling", "e_F against the control period", _sampling_runs, _sampling),
        Table("impedance", "e_F against how firmly stuck carts stick", _impedance_runs, _impedance),
        Table("testbed", "testbed (encoders, Kalman estimate) beside paper (exact sensing)", _testbed_runs, _testbed),
        Table("testbed_targets", "ARC's targets on testbed, met or not", _targets_runs, _targets),
        Table("position_gain", "the voltage one encoder count moves, ARC and LQR-I", _no_runs, _position_gain),
        Table("friction", "ARC, DIARC and LQR-I e_F on testbed against Coulomb friction", _friction_runs, _friction),
        Table("estimators", "ARC on testbed with each state estimator", _estimators_runs, _estimators),
        Table(
            "diarc",
            "ARC's and DIARC's final estimates against the engine's, and their tracking",
            diarc.runs,
            diarc.markdown,
        ),
        Table("resolution", "ARC on testbed against the encoder resolution", _resolution_runs, _resolution),
    )
}
FIGURES = {"resolution": resolution_figure}  # tables that also draw a figure (`fosc-mj report --figures DIR`)
