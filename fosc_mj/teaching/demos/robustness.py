"""`fosc-mj demo robustness`: Coulomb friction turned up (hard stiction) until ARC's final error doubles and more."""

from __future__ import annotations

import numpy as np

from fosc_mj.run.single import run_scenario
from fosc_mj.scenario.variants import with_stiction
from fosc_mj.teaching.demo import Built, Demo, register_demo
from fosc_mj.teaching.measures import (
    MM,
    errors_mm,
    paper_scenario,
)
from fosc_mj.viz.figures import Line, Panel

ROBUSTNESS_FACTORS = (1.0, 1.5, 2.0, 2.5, 3.0)


def _robustness(duration_s, progress) -> Built:
    s = with_stiction(paper_scenario(duration_s), "hard")
    runs = {}
    for f in ROBUSTNESS_FACTORS:
        p = s.plant.with_overrides(
            coulomb_cart1_n=s.plant.coulomb_cart1_n * f, coulomb_cart2_n=s.plant.coulomb_cart2_n * f
        )
        runs[f"friction_x{f:g}"] = run_scenario(s.replace(plant=p), "arc", progress=progress)
    e_f = [MM * r.metrics.e_final_max_m for r in runs.values()]
    doubled = [f for f, e in zip(ROBUSTNESS_FACTORS, e_f, strict=True) if e >= 2 * e_f[0]]
    facts = {
        "factors": list(ROBUSTNESS_FACTORS),
        "e_final_mm": e_f,
        "final_window_s": s.final_window_s,
        "first_doubled": doubled[0] if doubled else None,
        "outcomes": [r.metrics.outcome for r in runs.values()],
        "saturated": [r.metrics.saturation_fraction for r in runs.values()],
    }
    panels = [
        Panel(
            "ARC's tracking error as the Coulomb friction grows (hard stiction)",
            "z1 = y1 - y_d [mm]",
            errors_mm(runs),
        ),
        Panel(
            "final error e_F against the friction factor",
            "e_F [mm]",
            [
                Line("e_F [mm]", np.array(ROBUSTNESS_FACTORS), np.array(e_f)),
                Line("2 x e_F at factor 1 [mm]", np.array(ROBUSTNESS_FACTORS), np.full(len(e_f), 2 * e_f[0])),
            ],
            "Coulomb friction factor [1]",
        ),
    ]
    return Built(runs, panels, facts)


def _robustness_note(f: dict) -> str:
    rows = "\n".join(
        f"| {x:g} | {e:.4f} | {e / f['e_final_mm'][0]:.1f} | {100 * sat:.1f} | {o} |"
        for x, e, sat, o in zip(f["factors"], f["e_final_mm"], f["saturated"], f["outcomes"], strict=True)
    )
    e_f = f["e_final_mm"]
    steadily = all(a < b for a, b in zip(e_f, e_f[1:], strict=False))
    grows = "grows with the factor" if steadily else "does not grow steadily"
    doubled = (
        f"e_F {grows} and first reaches twice its nominal value at {f['first_doubled']:g}x."
        if f["first_doubled"] is not None
        else f"e_F {grows} and does not reach twice its nominal value."
    )
    return (
        "# Robustness\n\n"
        f"The Coulomb friction of both carts is multiplied by {', '.join(f'{x:g}' for x in f['factors'])} "
        "(hard stiction) while ARC's bounds and gains stay the same. "
        f"{doubled} e_F is the largest |z1| over the last {f['final_window_s']:g} s.\n\n"
        "| factor | e_F [mm] | e_F / e_F(1) | saturated [%] | outcome |\n|---|---|---|---|---|\n"
        f"{rows}\n"
    )


DEMO = register_demo(
    Demo(
        "robustness",
        "Coulomb friction turned up (hard stiction) until ARC's final error doubles and more",
        _robustness_note,
        _robustness,
    )
)
