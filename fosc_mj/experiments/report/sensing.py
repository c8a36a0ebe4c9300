"""The tables of docs/sensing.md: the testbed beside the paper's experiment, its targets, the
voltage of one encoder count, friction, the state estimators and the encoder resolution."""

from __future__ import annotations

import dataclasses

from fosc_mj.experiments import stress
from fosc_mj.experiments.report.format import diverged, ef, mm, num, pct, stopped, table
from fosc_mj.experiments.report.table import ALL, BASELINES, TESTBED, Table, no_runs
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


TABLES = (
    Table("testbed", "testbed (encoders, Kalman estimate) beside paper (exact sensing)", _testbed_runs, _testbed),
    Table("testbed_targets", "ARC's targets on testbed, met or not", _targets_runs, _targets),
    Table("position_gain", "the voltage one encoder count moves, ARC and LQR-I", no_runs, _position_gain),
    Table("friction", "ARC, DIARC and LQR-I e_F on testbed against Coulomb friction", _friction_runs, _friction),
    Table("estimators", "ARC on testbed with each state estimator", _estimators_runs, _estimators),
    Table("resolution", "ARC on testbed against the encoder resolution", _resolution_runs, _resolution),
)
