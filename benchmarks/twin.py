"""`make bench-twin`: identify a hidden rig from its log, tune on the twin, judge on the hidden rig.

    python -m benchmarks.twin [--smoke] [--trials N] [--json PATH] [--docs PAGE.md]

The hidden rig is `testbed` with its engine 20 % off the nominal (`HIDDEN`: both masses, the
spring, both Coulomb levels). Its 60 s `fosc-mj excite --play` log is identified with the
masses given (`fosc-mj identify --known`), and each controller is tuned three times with the same
budget and protocol (`fosc-mj tune --trials N --seed 0`: the scenario's nominal case and its
training cases, soft and hard stiction; `--training 0` with --smoke): on the
twin, on the hidden plant itself (the best a user could do, knowing it), and on the nominal
plant (what a user does without a twin). Each gain set then runs, with the plant model it was
tuned on, on the hidden rig's engine over held-out moves (`CASES` point-to-point references
drawn with the benchmark's test seed, each under soft and hard stiction), none of which any
study saw.

--smoke runs tiny sizes (the test suite uses it so the script cannot rot); its numbers mean
nothing. --docs rewrites the block of PAGE.md (docs/identify.md: between
`<!-- make bench: twin -->` and `<!-- end -->`) from this run.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.bench import replace_block, write_figures

HIDDEN = {  # the hidden rig's engine: factors on the nominal testbed
    "mass_cart1_kg": 1.2,
    "mass_cart2_kg": 0.8,
    "spring_stiffness_n_per_m": 0.8,
    "coulomb_cart1_n": 1.2,
    "coulomb_cart2_n": 1.2,
}
CONTROLLERS = ("arc", "lqr")
CASES = 10
TUNED_ON = ("twin", "hidden", "nominal")


def _hidden_scenarios(folder: Path):
    """The hidden rig (the nominal model, the hidden engine) and the hidden plant as a scenario."""
    import tomli_w

    from fosc_mj.plant.builder import engine_params
    from fosc_mj.scenario import SCENARIOS

    base = SCENARIOS["testbed"]
    truth = engine_params(base.plant, HIDDEN, {})
    path = folder / "hidden.toml"
    path.write_text(tomli_w.dumps({"base": "testbed", "name": "hidden", "plant": truth.as_dict()}))
    return base.replace(mismatch=dict(HIDDEN)), truth, path


def _held_out(scenario, truth, cases: int):
    """`scenario` (its gains and plant model) on the hidden engine over held-out moves, soft and hard."""
    from fosc_mj.scenario.cases import REFERENCE, TEST_SEED
    from fosc_mj.scenario.variants import stiction_variants

    mismatch = {k: v / getattr(scenario.plant, k) for k, v in truth.as_dict().items() if getattr(scenario.plant, k)}
    rng = np.random.default_rng(TEST_SEED)
    out = []
    for _ in range(cases):
        reference = {k: lo + (hi - lo) * float(rng.uniform()) for k, (lo, hi) in REFERENCE.items()}
        case = scenario.replace(
            mismatch=mismatch, reference=scenario.reference.__class__(**{**vars(scenario.reference), **reference})
        )
        out.extend(stiction_variants(case).values())
    return out


def measure(trials: int, log_s: float, cases: int, controllers=CONTROLLERS, training: tuple[str, ...] = ()) -> dict:
    """The figures; `training` adds `fosc-mj tune` arguments (the smoke run's `--training 0`)."""
    from fosc_mj import cli
    from fosc_mj.experiments.tune.study import PROTOCOL
    from fosc_mj.identify import excitation, playback, rig_log
    from fosc_mj.identify.unknowns import QUANTITIES, quantities_of
    from fosc_mj.run.single import run_scenario
    from fosc_mj.scenario import load_toml
    from fosc_mj.scenario.cases import TRAINING_SEED

    count = int(training[1]) if training else PROTOCOL.training
    drawn = f"{count} training cases (seed {TRAINING_SEED})"
    protocol = f"on the nominal case and {drawn}" if count else "on the nominal case alone"
    figures: dict = {"hidden": HIDDEN, "trials": trials, "training": protocol, "log_s": log_s, "cases": cases}
    figures["controllers"] = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        rig, truth, hidden_path = _hidden_scenarios(folder)
        log, _ = playback.play(rig, excitation.design(rig.plant, duration_s=log_s))
        log_path = rig_log.write(folder / "rig.csv", log)
        known = f"mass_cart1_kg={truth.mass_cart1_kg!r},mass_cart2_kg={truth.mass_cart2_kg!r}"
        twin_path = folder / "twin.toml"
        start = time.perf_counter()
        assert cli.main(["identify", str(log_path), "--known", known, "--out", str(twin_path), "--quiet"]) == 0
        figures["identify_s"] = time.perf_counter() - start
        twin = load_toml(str(twin_path))
        estimated, true = quantities_of(twin.plant), quantities_of(truth)
        figures["errors"] = {name: estimated[name] / true[name] - 1 for name in QUANTITIES}
        figures["twin_stiction"] = "hard" if "hard_stiction" in twin.effects else "soft"
        sources = {"twin": str(twin_path), "hidden": str(hidden_path), "nominal": "testbed"}
        for controller in controllers:
            rows = {}
            for label in TUNED_ON:
                fragment = folder / f"{controller}-{label}.toml"
                args = ["tune", controller, sources[label], "--trials", str(trials), "--seed", "0", *training]
                storage = f"sqlite:///{folder / 'studies.db'}"
                args += ["--storage", storage, "--study", f"{controller}-{label}", "--output", str(fragment), "--quiet"]
                assert cli.main([*args, "--plot", str(folder / f"{controller}-{label}.png")]) == 0
                tuned = load_toml(str(fragment))
                metrics = [run_scenario(case, controller).metrics for case in _held_out(tuned, truth, cases)]
                rms = [float(m.e_rms_m) for m in metrics]
                rows[label] = {
                    "median_rms_m": statistics.median(rms),
                    "worst_rms_m": max(rms),
                    "median_e_final_m": statistics.median(float(m.e_final_max_m) for m in metrics),
                    "tracking": sum(m.outcome == "tracking" for m in metrics) / len(metrics),
                }
            twin_rms, hidden_rms, nominal_rms = (rows[k]["median_rms_m"] for k in TUNED_ON)
            rows["twin_over_hidden"] = twin_rms / hidden_rms
            rows["within_10_percent_of_hidden"] = twin_rms <= 1.10 * hidden_rms
            rows["better_than_nominal"] = twin_rms < nominal_rms
            figures["controllers"][controller] = rows
    return figures


def docs_table(f: dict) -> str:
    from fosc_mj.identify.unknowns import LABELS

    errors = ", ".join(f"{LABELS[k].split(' (')[0]} {100 * v:+.2f} %" for k, v in f["errors"].items())
    lines = [
        f"Identified from a {f['log_s']:g} s log (masses given; {f['twin_stiction']} stiction chosen), the estimates' "
        f"errors: {errors}.",
        "",
        "| controller | tuned on | held-out median RMS z1 | worst RMS z1 | median e_F | tracking | verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for controller, rows in f["controllers"].items():
        for label in TUNED_ON:
            r = rows[label]
            verdict = ""
            if label == "twin":
                near = "within 10 %" if rows["within_10_percent_of_hidden"] else "NOT within 10 %"
                better = "better" if rows["better_than_nominal"] else "NOT better"
                verdict = f"{rows['twin_over_hidden']:.3f}x the hidden-tuned ({near}); {better} than nominal-tuned"
            lines.append(
                f"| {controller} | {label} | {1e3 * r['median_rms_m']:.4f} mm | {1e3 * r['worst_rms_m']:.4f} mm | "
                f"{1e3 * r['median_e_final_m']:.4f} mm | {100 * r['tracking']:.0f} % | {verdict} |"
            )
    lines += [
        "",
        f"Each study: {f['trials']} TPE trials (seed 0) {f['training']}, soft and hard stiction; "
        f"held out: {f['cases']} moves x 2 stictions on the hidden engine. Regenerate: `make bench-twin`.",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks.twin", description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="tiny sizes, to check the script runs")
    parser.add_argument("--trials", type=int, default=60, help="each study's trials (default 60)")
    parser.add_argument("--training", type=int, help="each study's training cases (default: the protocol's)")
    parser.add_argument("--json", metavar="PATH", default="runs/twin.json", help="where to write the figures")
    parser.add_argument("--docs", metavar="PAGE.md", help="also rewrite the twin block of this page")
    args = parser.parse_args(argv)
    page = Path(args.docs) if args.docs else None
    if page is not None:  # refused before anything runs: a page without the block
        replace_block(page.read_text(encoding="utf-8"), "", str(page), "twin")
    if args.smoke:
        figures = measure(2, 12.0, 1, controllers=("lqr",), training=("--training", "0"))
    else:
        training = () if args.training is None else ("--training", str(args.training))
        figures = measure(args.trials, 60.0, CASES, training=training)
    write_figures(figures, docs_table(figures), args.json, page, "twin")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
