"""The tables of docs/results.md (and README.md): the paper's experiment, margins under hard
stiction, every scenario and Wie and Bernstein's benchmark."""

from __future__ import annotations

import dataclasses

from fosc_mj.experiments.report.format import diverged, ef, mm, pct, rms_ef, stopped, table
from fosc_mj.experiments.report.table import ALL, BASELINES, PAPER, Table
from fosc_mj.run.compare import meets_spec
from fosc_mj.scenario import SCENARIOS, Scenario
from fosc_mj.scenario.variants import (
    STICTIONS,
    rougher,
    stiction_variants,
)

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
        tracking = [c for c in ALL if m[n, c].outcome == "tracking"]
        best_rms = min(tracking, key=lambda c: m[n, c].e_rms_m, default="-")
        best_final = min(tracking, key=lambda c: m[n, c].e_final_max_m, default="-")
        rows.append([label, *(rms_ef(m[n, c]) for c in ALL), f"{best_rms} / {best_final}"])
    return table(["scenario", *ALL, "smallest RMS z1 / e_F"], rows)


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


TABLES = (
    Table("headline", "the paper's experiment, every controller, soft and hard stiction", _paper_runs, _headline),
    Table("arc_paper", "the sentence on the paper's ARC as written, from its outcome", _arc_paper_runs, _arc_paper),
    Table(
        "margins",
        "ARC and LQR-I e_F under hard stiction with friction, adaptation and supply changed",
        _margins_runs,
        _margins,
    ),
    Table("scenarios", "every controller on every scenario (RMS / e_F)", _scenarios_runs, _scenarios),
    Table("wie_bernstein", "settling times on Wie and Bernstein's benchmark", _wie_runs, _wie),
)
