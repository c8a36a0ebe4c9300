"""Every report table by name (`TABLES`), gathered from the module of its docs page: `results`
(docs/results.md and README.md), `effects`, `sensing`, `diarc`, `tuning` and `benchmark`; `FIGURES`, the
tables that also draw a figure (`figures`)."""

from __future__ import annotations

from fosc_mj.experiments.report import benchmark, diarc, effects, results, sensing, tuning
from fosc_mj.experiments.report.figures import resolution_figure
from fosc_mj.experiments.report.table import Job, Table

# the order of `fosc-mj report`'s listing and of every run of all tables
ORDER = (
    "headline", "studies", "arc_paper", "margins", "scenarios", "wie_bernstein", "effects", "doubling",
    "sampling", "impedance", "testbed", "testbed_targets", "position_gain", "friction", "estimators",
    "diarc", "resolution", "benchmark_testbed", "benchmark_paper", "benchmark_headline",
)  # fmt: skip
_DECLARED = {t.name: t for page in (results, effects, sensing, diarc, tuning, benchmark) for t in page.TABLES}
TABLES: dict[str, Table] = {name: _DECLARED[name] for name in ORDER}
assert set(_DECLARED) == set(ORDER), "every declared table has its place in ORDER"
FIGURES = {"resolution": resolution_figure}

__all__ = ["FIGURES", "TABLES", "Job", "Table"]
