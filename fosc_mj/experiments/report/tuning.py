"""The table of docs/tuning.md: the shipped tuning studies, their cases, trials and best values."""

from __future__ import annotations

from fosc_mj.experiments.report.format import mm, num, table
from fosc_mj.experiments.report.table import Table, no_runs
from fosc_mj.experiments.tune.objective import PENALTY_M
from fosc_mj.scenario.cases import TRAINING_SEED


def _drawn(label: str) -> bool:
    """A case label of the training set (`<scenario>-<TRAINING_SEED>-NNN`)."""
    return f"-{TRAINING_SEED}-" in label


def _infeasible(value: float, best: str) -> str:
    """The cell of a study whose best trial met no constraint: its own objective where the fragment
    holds it, nothing where it holds the penalty."""
    return "none feasible" if value >= PENALTY_M else f"none feasible; least violating: {best}"


def _studies(m: dict) -> str:
    """Each shipped study's provenance, read from its fragment's header (no runs)."""
    from fosc_mj.scenario.studied import provenance, shipped_studies

    rows = []
    for name in shipped_studies():
        p = provenance(name)
        value = float(p["best value"].split()[0])
        labels = [case.split("/") for case in p["cases"].split(", ")]
        labels = [(s, k) for s, k in labels if not _drawn(s)]  # the training cases: their own column
        scenarios = ", ".join(dict.fromkeys(s for s, _ in labels))
        plants = ", ".join(dict.fromkeys(k for _, k in labels))
        # a fragment marks an infeasible best trial; before infeasible trials kept their own
        # objective, the penalty said it
        feasible = not p["best value"].endswith("(infeasible)") and value < PENALTY_M
        # Wie-Bernstein is normalised (m1 = m2 = k = 1): its lengths have no unit
        best = f"{num(value)} (normalised)" if "wie_bernstein" in scenarios else f"{mm(value)} mm"
        rows.append(
            [
                f"`{name}`",
                p["controller"],
                f"{scenarios} ({plants})",
                p.get("training", "none").split(" (seed")[0],
                p["trials"].split()[0],
                p["best trial"],
                best if feasible else _infeasible(value, best),
            ]
        )
    header = ["study", "controller", "cases", "training cases", "trials", "best trial", "best worst-case RMS z1 + e_F"]
    return table(header, rows)


TABLES = (Table("studies", "the shipped tuning studies: cases, trials, best trial and value", no_runs, _studies),)
