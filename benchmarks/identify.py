"""`make bench-identify`: `fosc-mj identify` on held-out engine plants, its accuracy, intervals and time.

    python -m benchmarks.identify [--smoke] [--draws N] [--json PATH] [--docs PAGE.md]

Each draw is a testbed whose engine is drawn within +-30 % of the nominal
(`fosc_mj.identify.validation`: 22.75 um encoders, sensor noise, hard stiction), logged for 60 s
with `fosc-mj excite --play` and identified with the masses given, as a user runs it (the CLI,
stiction chosen by the fit). Reported: each quantity's worst error over the draws against its
tolerance, the share of 95 % intervals that cover the truth, and the seconds each identification
took on this machine.

--smoke runs tiny sizes (the test suite uses it so the script cannot rot); its numbers mean
nothing. --docs rewrites the block of PAGE.md (docs/identify.md: between
`<!-- make bench: identify -->` and `<!-- end -->`) from this run.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from benchmarks.bench import replace_block, write_figures


def measure(draws: int, log_s: float) -> dict:
    from fosc_mj import cli
    from fosc_mj.identify import excitation, playback, report, rig_log
    from fosc_mj.identify.unknowns import quantities_of
    from fosc_mj.identify.validation import TOLERANCE, held_out, known_masses
    from fosc_mj.scenario import load_toml

    errors: dict[str, list[float]] = {name: [] for name in TOLERANCE}
    covered, seconds, stictions = 0, [], []
    with tempfile.TemporaryDirectory() as tmp:
        for draw in range(draws):
            scenario, truth = held_out(draw)
            log, _ = playback.play(scenario, excitation.design(scenario.plant, duration_s=log_s, seed=draw))
            path = rig_log.write(Path(tmp) / f"rig{draw}.csv", log)
            out = Path(tmp) / f"twin{draw}.toml"
            start = time.perf_counter()
            assert cli.main(["identify", str(path), "--known", known_masses(truth), "--out", str(out), "--quiet"]) == 0
            seconds.append(time.perf_counter() - start)
            text = out.read_text()
            twin = load_toml(str(out))
            stictions.append("hard" if "hard_stiction" in twin.effects else "soft")
            estimated, true = quantities_of(twin.plant), quantities_of(truth)
            for name in TOLERANCE:
                errors[name].append(estimated[name] / true[name] - 1)
                low, high = report.interval(text, name)
                covered += low <= true[name] <= high
    return {
        "draws": draws,
        "log_s": log_s,
        "cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        "worst_error": {name: max(abs(e) for e in values) for name, values in errors.items()},
        "tolerance": TOLERANCE,
        "coverage": covered / (draws * len(TOLERANCE)),
        "seconds": {"median": sorted(seconds)[len(seconds) // 2], "max": max(seconds), "each": seconds},
        "hard_stiction_chosen": stictions.count("hard"),
    }


def docs_table(f: dict) -> str:
    from fosc_mj.identify.unknowns import LABELS

    lines = ["| quantity | worst error over the draws | tolerance | within |", "|---|---|---|---|"]
    for name, worst in f["worst_error"].items():
        tolerance = f["tolerance"][name]
        within = "yes" if worst <= tolerance else "NO"
        lines.append(f"| {LABELS[name]} | {100 * worst:.3f} % | {100 * tolerance:g} % | {within} |")
    lines += [
        "",
        f"{f['draws']} draws, {f['log_s']:g} s logs; the 95 % intervals cover the truth in "
        f"{100 * f['coverage']:.0f} % of the {f['draws'] * len(f['tolerance'])} (quantity, draw) pairs; hard stiction "
        f"chosen in {f['hard_stiction_chosen']} of {f['draws']}. One identification (both stiction models fitted) took "
        f"{f['seconds']['median']:.1f} s median, {f['seconds']['max']:.1f} s at most, on {f['cores']} cores. "
        "Regenerate: `make bench-identify`.",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.identify", description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="tiny sizes, to check the script runs")
    parser.add_argument("--draws", type=int, default=20, help="held-out plants (default 20)")
    parser.add_argument("--json", metavar="PATH", default="runs/identify.json", help="where to write the figures")
    parser.add_argument("--docs", metavar="PAGE.md", help="also rewrite the identify block of this page")
    args = parser.parse_args(argv)
    page = Path(args.docs) if args.docs else None
    if page is not None:  # refused before anything runs: a page without the block
        replace_block(page.read_text(encoding="utf-8"), "", str(page), "identify")
    figures = measure(1, 12.0) if args.smoke else measure(args.draws, 60.0)
    write_figures(figures, docs_table(figures), args.json, page, "identify")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
