"""The tables of docs/benchmark.md (`TABLES`): `fosc-mj benchmark` on `testbed` and on `paper`, its
default held-out set and every built-in controller, rendered as the command prints it; and the
README's digest of both (`benchmark_headline`), from the same runs."""

from __future__ import annotations

from collections.abc import Callable

from fosc_mj.experiments.benchmark import DEFAULT_CONTROLLERS, Result, cases_of, jobs_of, summarize
from fosc_mj.experiments.benchmark.summary import markdown, mm_text
from fosc_mj.experiments.report.table import Table
from fosc_mj.experiments.tune.study import PROTOCOL
from fosc_mj.scenario import SCENARIOS
from fosc_mj.scenario.cases import TEST_SEED
from fosc_mj.sim.metrics import Metrics

CASES = 40  # `fosc-mj benchmark`'s default


def _runs(name: str) -> Callable[[], dict]:
    def runs() -> dict:
        cases = cases_of(SCENARIOS[name], CASES, TEST_SEED)
        jobs = jobs_of(cases, DEFAULT_CONTROLLERS)
        return {(label, stiction, c): (scenario, c) for label, scenario, stiction, c in jobs}

    return runs


def _render(name: str) -> Callable[[dict], str]:
    def render(metrics: dict[tuple[str, str, str], Metrics]) -> str:
        results = [Result(*key, "", m.scalars()) for key, m in metrics.items()]
        cases = len(cases_of(SCENARIOS[name], CASES, TEST_SEED))
        head = f"`fosc-mj benchmark {name}`: {cases} held-out cases (seed {TEST_SEED}) x soft, hard stiction\n\n"
        return head + markdown(summarize(results, DEFAULT_CONTROLLERS))

    return render


BENCHMARKED = ("testbed", "paper")
# where each set's gains were tuned (docs/tuning.md, the studies table); the held-out cases are
# drawn around the same scenario with another seed
TUNED_ON = {
    "testbed": f"`testbed` and its {PROTOCOL.training} training cases, every controller",
    "paper": (
        "the six exact-sensing scenarios (`paper`, `sinusoid`, `multisine`, `filtered_step`, `p2p_slow`, "
        f"`p2p_fast`) and their {PROTOCOL.training} training cases each, every controller"
    ),
}


def _headline_runs() -> dict:
    return {(name, *key): job for name in BENCHMARKED for key, job in _runs(name)().items()}


def _headline(metrics: dict[tuple[str, str, str, str], Metrics]) -> str:
    """Per controller and scenario: the share of held-out runs that track, the median RMS z1 and
    e_F and the largest c_u."""
    lines = []
    summaries = {}
    for name in BENCHMARKED:
        results = [Result(*key[1:], "", m.scalars()) for key, m in metrics.items() if key[0] == name]
        summaries[name] = summarize(results, DEFAULT_CONTROLLERS)
        cases = len(cases_of(SCENARIOS[name], CASES, TEST_SEED))
        lines.append(f"- `{name}`: tuned on {TUNED_ON[name]}, tested on {cases} held-out cases x soft, hard stiction")
    head = " | ".join(f"{n}: tracks | {n}: RMS z1 / e_F median (mm) | {n}: c_u max" for n in BENCHMARKED)
    table = [f"| controller | {head} |", "|---|" + "---|" * 3 * len(BENCHMARKED)]
    for c in DEFAULT_CONTROLLERS:
        cells = []
        for name in BENCHMARKED:
            st = summaries[name].stats[c]
            rms, e_f = mm_text(st["e_rms_median_m"]), mm_text(st["e_final_median_m"])
            cells += [f"{st['tracking_share']:.1%}", f"{rms} / {e_f}", f"{st['c_u_max']:.3f}"]
        table.append(f"| {c} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n\n" + "\n".join(table) + "\n"


TABLES = (
    *(
        Table(f"benchmark_{name}", f"every controller on {name}'s held-out cases", _runs(name), _render(name), True)
        for name in BENCHMARKED
    ),
    Table("benchmark_headline", "the README's digest of both benchmarks", _headline_runs, _headline, slow=True),
)
