"""How well DIARC's indirect estimator identifies the carts' viscous and Coulomb terms, measured
over the benchmark's held-out cases (docs/diarc.md, "Estimates over the benchmark's cases").

`python -m research.diarc_estimates [--cases N]` prints the table of docs/diarc.md. For `paper` and
`testbed`, under soft and hard stiction, DIARC runs on the benchmark's held-out plants (the cases
`fosc-mj benchmark` draws with `TEST_SEED`) along three references:

- `point_to_point`: each case as drawn (distance, move and hold drawn with the plant);
- `sinusoid`, `multisine`: the same drawn plants, tracking the `sinusoid` / `multisine`
  scenarios' references, which keep both carts sliding most of the time.

A final estimate's error is relative to that case's engine value (the mismatch included). The
estimator's model (`controllers.estimators`) has cart 2's viscous force as (a2 + b2) y2' with the
design's back-EMF term a2, so what it can identify is b2 plus the engine's back-EMF mismatch: b2 is
compared with b2 + a2_engine - a2_design. Each cell gives the median |error| over the cases and
the share of cases within 20 %; `nominal` runs the scenario's own plant along each reference (the
signed error of one run), which separates what the excitation does from what the mismatch does.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np

from fosc_mj.experiments.parallel import collect
from fosc_mj.scenario import SCENARIOS, Scenario
from fosc_mj.scenario.cases import TEST_SEED, drawn
from fosc_mj.scenario.variants import STICTIONS, with_stiction
from fosc_mj.theta import THETA_NAMES

IDENTIFIED = ("b1", "Ff1", "b2", "Ff2")  # the terms with a nonzero engine value
WITHIN = 0.20  # an estimate "identified": within 20 % of the engine's value
REFERENCES = ("point_to_point", "sinusoid", "multisine")
CASES = 40  # the benchmark's drawn count


@dataclass(frozen=True)
class Row:
    scenario: str
    stiction: str
    reference: str
    cases: int
    tracking: int
    median_error: dict[str, float]  # |relative error| of the final estimate, median over the cases
    within: dict[str, float]  # share of the cases within WITHIN


def _truth(s: Scenario) -> dict[str, float]:
    """The engine's values the estimates should reach (b2 with the back-EMF mismatch, see above)."""
    from fosc_mj.run.single import true_theta

    theta = dict(zip(THETA_NAMES, true_theta(s), strict=True))
    theta["b2"] += s.engine_plant.motor_back_emf_damping_n_s_per_m - s.plant.motor_back_emf_damping_n_s_per_m
    return {n: theta[n] for n in IDENTIFIED}


def _one(scenario: Scenario) -> tuple[str, dict[str, float]]:
    from fosc_mj.run.single import run_scenario

    m = run_scenario(scenario, "diarc").metrics
    final = dict(zip(THETA_NAMES, m.theta_hat_final, strict=True))
    return m.outcome, {n: (final[n] - v) / v for n, v in _truth(scenario).items()}


def along(s: Scenario, reference: str) -> Scenario:
    """`s` tracking the reference (and running the duration) of the scenario `reference`, or its
    own point-to-point move."""
    if reference == "point_to_point":
        return s
    return s.replace(reference=SCENARIOS[reference].reference, duration_s=SCENARIOS[reference].duration_s)


def scenarios_of(name: str, reference: str, count: int) -> list[Scenario]:
    """The held-out plants of `name` (its benchmark cases as drawn) along `reference`."""
    return [along(c.scenario, reference) for c in drawn(SCENARIOS[name], count, TEST_SEED)]


def measure(
    names: tuple[str, ...] = ("paper", "testbed"), count: int = CASES, workers: int | None = None
) -> tuple[list[Row], dict[tuple[str, str, str], dict[str, float]]]:
    """One row per scenario, stiction and reference over the held-out plants, and the signed errors
    of the nominal plant's run per scenario, stiction and reference."""
    groups = [(n, st, ref) for n in names for st in STICTIONS for ref in REFERENCES]
    jobs = [(g, with_stiction(s, g[1])) for g in groups for s in scenarios_of(g[0], g[2], count)]
    jobs += [((*g, "nominal"), with_stiction(along(SCENARIOS[g[0]], g[2]), g[1])) for g in groups]
    results = collect(_one, [s for _, s in jobs], workers=workers)
    nominal = {key[:3]: errors for (key, _), (_, errors) in zip(jobs, results, strict=True) if len(key) == 4}
    rows = []
    for g in groups:
        mine = [r for (key, _), r in zip(jobs, results, strict=True) if key == g]
        errors = {n: np.abs([e[n] for _, e in mine]) for n in IDENTIFIED}
        rows.append(
            Row(
                *g,
                cases=len(mine),
                tracking=sum(outcome == "tracking" for outcome, _ in mine),
                median_error={n: float(np.median(v)) for n, v in errors.items()},
                within={n: float(np.mean(v <= WITHIN)) for n, v in errors.items()},
            )
        )
    return rows, nominal


def table(rows: list[Row], nominal: dict[tuple[str, str, str], dict[str, float]]) -> str:
    """The rows as Markdown: per estimate, the median |error| over the held-out plants (%), the
    share of them within 20 % (%) in brackets, then the nominal plant's signed error (%)."""
    head = "| scenario | stiction | reference | tracking | " + " | ".join(IDENTIFIED) + " |"
    lines = [head, "|" + "---|" * (4 + len(IDENTIFIED))]
    for r in rows:
        own = nominal[(r.scenario, r.stiction, r.reference)]
        cells = " | ".join(
            f"{100 * r.median_error[n]:.0f} ({100 * r.within[n]:.0f}); {100 * own[n]:+.0f}" for n in IDENTIFIED
        )
        lines.append(f"| {r.scenario} | {r.stiction} | {r.reference} | {r.tracking}/{r.cases} | {cells} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m research.diarc_estimates", description=__doc__.split("\n")[0])
    parser.add_argument("--cases", type=int, default=CASES, help=f"held-out plants per scenario (default {CASES})")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: the CPU count)")
    args = parser.parse_args(argv)
    print(table(*measure(count=args.cases, workers=args.workers)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
