"""`fosc-mj tune`: search a controller's gains with Optuna; write the best as a scenario fragment."""

from __future__ import annotations

import argparse
import contextlib
import errno
import shlex
import sys
import time
from pathlib import Path

from fosc_mj.cli.common import AUTO, EXIT_OK, FIGURE_SUFFIXES, INTERRUPT_EXIT, output_path, received_signal
from fosc_mj.errors import ConfigError, FoscError

_FULL_ERRNOS = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)  # a full disk, a file-size limit, a quota


def add_parser(sub: argparse._SubParsersAction, raw: type[argparse.HelpFormatter]) -> None:
    from fosc_mj.experiments.tune.objective import DEFAULT_MAX_C_U, DEFAULT_MAX_SATURATION, OBJECTIVES
    from fosc_mj.experiments.tune.study import DEFAULT_STORAGE, PROTOCOL, SAMPLERS

    p = sub.add_parser(
        "tune",
        help="tune a controller's gains with Optuna (docs/tuning.md)",
        description=(
            "Search a controller's gains with Optuna on the given scenarios (default: paper), each under soft and "
            "hard stiction. Trial 0 is the shipped gains. The study lives in --storage: Ctrl-C keeps it, --resume "
            "continues it, optuna-dashboard shows it. The best gains are written as a scenario TOML fragment "
            "(`fosc-mj run FILE.toml`) beside a figure of the optimisation history."
        ),
        epilog=(
            "examples:\n  fosc-mj tune lqr --trials 300\n  fosc-mj tune arc paper sinusoid --workers 4\n"
            "  fosc-mj tune pid --set plant.mass_cart1_kg=1.5 --sampler cmaes\n"
            "  fosc-mj tune lqr --resume --trials 100\n  optuna-dashboard sqlite:///fosc-mj-tune.db"
        ),
        formatter_class=raw,
    )
    p.add_argument("controller", help="the controller to tune (`fosc-mj controllers`)")
    p.add_argument("scenarios", nargs="*", metavar="SCENARIO", help="scenario names or .toml files (default: paper)")
    p.add_argument(
        "--trials",
        metavar="N",
        type=int,
        default=PROTOCOL.trials,
        help=f"trials to run now (default: {PROTOCOL.trials}; trial 0 is the shipped gains)",
    )
    p.add_argument(
        "--workers",
        metavar="N",
        type=int,
        default=1,
        help="processes running trials at once on the storage (default 1)",
    )
    p.add_argument(
        "--seed",
        metavar="N",
        type=int,
        default=PROTOCOL.seed,
        help=f"the sampler's seed (default {PROTOCOL.seed}; reproducible with --workers 1)",
    )
    p.add_argument(
        "--sampler", metavar="NAME", help=f"{' or '.join(SAMPLERS)} (default: tpe; on --resume the study's own)"
    )
    p.add_argument(
        "--storage",
        metavar="URL",
        default=DEFAULT_STORAGE,
        help=f"an RDB URL or journal:FILE (default {DEFAULT_STORAGE})",
    )
    p.add_argument(
        "--study", metavar="NAME", help="the study's name (default: from the controller, scenarios and settings)"
    )
    p.add_argument("--resume", action="store_true", help="continue the stored study instead of starting one")
    p.add_argument(
        "--from-start",
        action="store_true",
        help="trial 0 and the search's centre: the gains the shipped study named by --study started from, not the"
        " ones it shipped (its fragment's # rerun line uses this)",
    )
    p.add_argument(
        "--objective",
        metavar="NAME",
        default=PROTOCOL.objective,
        help="; ".join(f"{k}: {v[0]}" for k, v in OBJECTIVES.items()) + f" (default: {PROTOCOL.objective})",
    )
    p.add_argument(
        "--max-saturation",
        type=float,
        default=DEFAULT_MAX_SATURATION,
        help=f"feasible: saturated share of samples at most this in every case (default {DEFAULT_MAX_SATURATION:g})",
    )
    p.add_argument(
        "--max-cu",
        type=float,
        default=DEFAULT_MAX_C_U,
        help=f"feasible: c_u (the noise margin) at most this in every case (default {DEFAULT_MAX_C_U:g})",
    )
    p.add_argument(
        "--training",
        metavar="N",
        type=int,
        default=PROTOCOL.training,
        help=f"cases drawn around each scenario beside its nominal one, the training set (default {PROTOCOL.training};"
        " 0: the nominal cases only)",
    )
    p.add_argument(
        "--stiction",
        metavar="PLANTS",
        default="soft,hard",
        help="the plants of every scenario: soft, hard or soft,hard",
    )
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="change every scenario, e.g. your plant: --set plant.mass_cart1_kg=1.5",
    )
    p.add_argument(
        "--effect", action="append", default=[], metavar="NAME[:KEY=VALUE,...]", help="add an effect to every case"
    )
    p.add_argument("--duration-s", type=float, help="simulated seconds of every run (default: each scenario's)")
    p.add_argument(
        "--output",
        nargs="?",
        const=AUTO,
        default=AUTO,
        metavar="PATH.toml",
        help="the best gains as a scenario fragment (default runs/<study>_best.toml)",
    )
    p.add_argument(
        "--plot",
        nargs="?",
        const=AUTO,
        default=AUTO,
        metavar="PATH.png",
        help="the optimisation history figure (default runs/<study>_history.png)",
    )
    p.add_argument("--quiet", action="store_true", help="print nothing but errors")


def config_from_args(args: argparse.Namespace):
    from fosc_mj.catalog.controllers import CONTROLLERS
    from fosc_mj.cli.common import parse_effects
    from fosc_mj.errors import unknown_name
    from fosc_mj.experiments.tune.objective import Objective
    from fosc_mj.experiments.tune.study import TuneConfig
    from fosc_mj.scenario import apply_settings, resolve

    if args.controller not in CONTROLLERS:
        raise unknown_name("controller", args.controller, CONTROLLERS)
    scenarios = []
    for name in args.scenarios or ["paper"]:
        scenario = apply_settings(resolve(name), args.set)
        if args.effect:
            scenario = scenario.replace(effects={**scenario.effects, **parse_effects(args.effect)})
        if args.duration_s is not None:
            scenario = scenario.replace(duration_s=args.duration_s)
        scenarios.append(scenario.replace(controller=args.controller))
    if len({s.name for s in scenarios}) != len(scenarios):
        raise ConfigError("a scenario given twice is invalid; allowed: each scenario once")
    if args.from_start:
        scenarios = _from_start(scenarios, args.controller, args.study)
    settings = [*(f"--set {s}" for s in args.set), *(f"--effect {e}" for e in args.effect)]
    if args.from_start:
        settings.append("--from-start")
    if args.duration_s is not None:
        settings.append(f"--duration-s {args.duration_s!r}")
    return TuneConfig(
        controller=args.controller,
        scenarios=tuple(scenarios),
        objective=Objective(args.objective, args.max_saturation, args.max_cu),
        stiction=tuple(k.strip() for k in args.stiction.split(",") if k.strip()),
        settings=tuple(settings),
        training=args.training,
    )


def _from_start(scenarios: list, controller: str, study: str | None) -> list:
    """`scenarios` with the tuned controller's gains where the shipped study `study` started."""
    from fosc_mj.catalog.controllers import CONTROLLERS
    from fosc_mj.scenario.studied import provenance, shipped_studies
    from fosc_mj.scenario.tuned import STUDY_STARTS

    if study not in STUDY_STARTS:  # every shipped study's start, and those of studies not run yet
        allowed = ", ".join(sorted(STUDY_STARTS))
        raise ConfigError(f"--from-start with --study {study!r} is invalid; allowed: a shipped study ({allowed})")
    spec = CONTROLLERS[controller]
    start = STUDY_STARTS[study]
    ran = study in shipped_studies()
    tuned = provenance(study).get("controller") if ran else None
    if ran and tuned != controller or not ran and not isinstance(start, spec.gains_type):
        shown = tuned or type(start).__name__
        raise ConfigError(f"--from-start: study {study!r} tuned {shown}; allowed: that controller")
    return [spec.with_gains(s, start) for s in scenarios]


class TrialProgress:
    """A one-line bar of the trials on stderr, for a terminal only."""

    def __init__(self, total: int, study):
        self.total, self.study, self.start = total, study, time.perf_counter()
        self.enabled = sys.stderr.isatty()

    def __call__(self, done: int) -> None:
        if not self.enabled:
            return
        from fosc_mj.experiments.tune.study import best_trial

        best = best_trial(self.study)
        shown = ""
        if best is not None:
            infeasible = "" if best.user_attrs.get("feasible") else ", infeasible"
            shown = f"best {best.value * 1e3:.4g} mm (trial {best.number}{infeasible})"
        elapsed = time.perf_counter() - self.start
        eta = elapsed * (self.total - done) / max(done, 1)
        bar = "#" * int(30 * done / self.total)
        sys.stderr.write(f"\rtune [{bar:30s}] {done}/{self.total}  {shown}  eta {eta:5.0f} s ")
        sys.stderr.flush()

    def close(self) -> None:
        if self.enabled:
            sys.stderr.write("\r" + " " * 100 + "\r")


def execute(args: argparse.Namespace) -> int:
    from fosc_mj.experiments.tune import study as tuning

    config = config_from_args(args)
    if not (isinstance(args.trials, int) and args.trials > 0):
        raise ConfigError(f"--trials {args.trials!r} is invalid; allowed: an integer > 0")
    if args.workers <= 0:
        raise ConfigError(f"--workers {args.workers!r} is invalid; allowed: an integer > 0")
    name = args.study or config.default_study_name()
    absent = _absent_folders(args.output, args.plot)
    output = output_path(args.output, "--output", "best gains", f"{name}_best", (".toml",))
    figure = output_path(args.plot, "--plot", "figure", f"{name}_history", FIGURE_SUFFIXES)
    try:
        study, seed, args.sampler = tuning.prepare(
            config, args.storage, name, resume=args.resume, sampler=args.sampler, seed=args.seed
        )
    except FoscError:  # a storage refused: nothing ran, so no folder made for the outputs stays behind
        _remove_empty(absent)
        raise
    quiet = args.quiet
    if not quiet:
        print(
            f"study {name!r} in {tuning.shown_storage(args.storage)}: {config.controller} on "
            f"{', '.join(label for label, _ in config.cases())}; {args.trials} trials, sampler {args.sampler}, "
            f"{args.workers} worker(s)"
        )
    before = len(tuning.finished_trials(study))
    bar = None if quiet else TrialProgress(args.trials, study)
    try:
        tuning.optimize(
            study,
            config,
            args.trials,
            storage_url=args.storage,
            workers=args.workers,
            sampler=args.sampler,
            seed=seed,
            progress=bar,
        )
    except KeyboardInterrupt:
        if bar is not None:
            bar.close()
        kept = len(tuning.finished_trials(study))
        left = _trials_left(args.trials, kept, before)
        print(
            f"fosc-mj: interrupted; study {name!r} keeps its {kept} finished trials in "
            f"{tuning.shown_storage(args.storage)}; continue it with: {resume_command(args, name, left)}",
            file=sys.stderr,
        )
        return INTERRUPT_EXIT.get(received_signal[0], 130)
    except Exception as exc:  # the storage refused a write (a full disk, a read-only file): one line
        refused = _storage_refusal(exc, args.storage)
        if refused is None:
            raise
        shown = tuning.shown_storage(args.storage)
        try:  # a storage that cannot even be read again owes them all
            left = _trials_left(args.trials, len(tuning.finished_trials(study)), before)
        except Exception:
            left = args.trials
        raise ConfigError(
            f"cannot write study {name!r} to {shown}: {refused}; allowed: free space and write access there "
            "(the finished trials stay)",
            whole=f"; continue with: {resume_command(args, name, left)}",
        ) from None
    finally:
        if bar is not None:
            bar.close()
    report(study, config, args, name, output, figure)
    return EXIT_OK


def _trials_left(trials: int, kept: int, before: int) -> int:
    """The trials a stopped study still owes of `trials`, given its finished trials `kept` now and
    `before` this command (at least 1: the resume command runs something)."""
    return max(1, trials - (kept - before))


def _absent_folders(*values: str | None) -> list[Path]:
    """The folders an output flag's value would create (`runs/` for one given without a path), deepest first."""
    folders: set[Path] = set()
    for value in values:
        if value is None:
            continue
        path = Path("runs" if value == AUTO else value)
        folders |= {p for p in (path, *path.parents) if str(p) not in ("", ".") and not p.exists()}
    return sorted(folders, key=lambda p: len(p.parts), reverse=True)


def _remove_empty(folders: list[Path]) -> None:
    for folder in folders:
        with contextlib.suppress(OSError):
            folder.rmdir()  # only an empty folder goes


def _storage_refusal(exc: BaseException, storage: str) -> str | None:
    """What the storage said, where `exc` is Optuna's database failing a write (its first line,
    from the innermost cause: "disk I/O error") or the journal file's own write refused (the OS
    error: "No space left on device"), else None (a fosc-mj error, or another file's)."""
    import optuna

    from fosc_mj.outputs import os_error_in

    if isinstance(exc, FoscError):
        return None
    refused = os_error_in(exc)
    journal = storage.removeprefix("journal:").removeprefix("//") if storage.startswith("journal:") else None
    if refused is not None and journal and refused.filename and Path(refused.filename) == Path(journal):
        return refused.strerror or type(refused).__name__
    if refused is not None and journal and refused.filename is None and refused.errno in _FULL_ERRNOS:
        return refused.strerror  # Optuna's journal write: the OS error carries no file name
    if not isinstance(exc, optuna.exceptions.StorageInternalError):
        return None
    while exc.__cause__ is not None or (exc.__context__ is not None and not exc.__suppress_context__):
        exc = exc.__cause__ or exc.__context__
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0][:160]


def _study_words(args: argparse.Namespace) -> list[str]:
    """The command line's words that define the study: controller, scenarios, settings, and the
    objective, constraints, plants and training set where they differ from the protocol's."""
    from fosc_mj.experiments.tune.objective import DEFAULT_MAX_C_U, DEFAULT_MAX_SATURATION
    from fosc_mj.experiments.tune.study import PROTOCOL

    words = ["fosc-mj", "tune", args.controller, *args.scenarios]
    words += [w for item in args.set for w in ("--set", item)] + [w for item in args.effect for w in ("--effect", item)]
    if args.duration_s is not None:
        words += ["--duration-s", repr(args.duration_s)]
    for flag, value, default in (
        ("--objective", args.objective, PROTOCOL.objective),
        ("--max-saturation", args.max_saturation, DEFAULT_MAX_SATURATION),
        ("--max-cu", args.max_cu, DEFAULT_MAX_C_U),
        ("--stiction", args.stiction, "soft,hard"),
        ("--training", args.training, PROTOCOL.training),
    ):
        if value != default:
            words += [flag, str(value)]
    return words


def resume_command(args: argparse.Namespace, name: str, trials: int) -> str:
    from fosc_mj.experiments.tune.storage import shown_storage

    # the storage without its password: the line is printed, and the user types the password back
    words = [*_study_words(args), "--study", name, "--storage", shown_storage(args.storage)]
    if args.workers != 1:
        words += ["--workers", str(args.workers)]
    return shlex.join([*words, "--resume", "--trials", str(trials)])


def rerun_command(args: argparse.Namespace, name: str, trials: int) -> str:
    """The command that runs the study again from its start, `trials` trials, in a storage of its
    own (a fragment's `# rerun:` line)."""
    words = [*_study_words(args), "--trials", str(trials), "--workers", str(args.workers), "--seed", str(args.seed)]
    if args.sampler and args.sampler != "tpe":  # the study's own sampler, set once the study is prepared
        words += ["--sampler", args.sampler]
    words += ["--study", name]
    if args.from_start:
        words.append("--from-start")
    return shlex.join(words)


def fragment_storage(url: str) -> str:
    """The storage as a fragment names it: a local file only as such (its path is of no use
    elsewhere), a server without its password."""
    from fosc_mj.experiments.tune.storage import shown_storage

    if url.startswith("sqlite:"):
        return "a SQLite file of the machine that ran it (not shipped)"
    if url.startswith("journal:"):
        return "a journal file of the machine that ran it (not shipped)"
    return shown_storage(url)


def _dashboard_argument(storage: str) -> str:
    """The storage as optuna-dashboard takes it, with no password: a journal as its file's path."""
    import shlex

    from fosc_mj.experiments.tune.study import shown_storage

    shown = shown_storage(storage)
    return shlex.quote(shown.removeprefix("journal:"))


def report(study, config, args, name: str, output: str | None, figure: str | None) -> None:
    import optuna

    from fosc_mj import __version__, outputs
    from fosc_mj.cli.common import report_written
    from fosc_mj.experiments.tune import fragment
    from fosc_mj.experiments.tune.figure import plot_history
    from fosc_mj.experiments.tune.objective import OBJECTIVES
    from fosc_mj.experiments.tune.study import best_gains, best_trial, finished_trials
    from fosc_mj.scenario.cases import TRAINING_SEED

    best = best_trial(study)
    trials = finished_trials(study)
    if best is None:
        raise ConfigError(f"study {name!r} has no finished trial; allowed: rerun with --resume")
    gains = best_gains(config, best)
    spec = config.spec
    provenance = {
        "study": name,
        "storage": fragment_storage(args.storage),
        "rerun": rerun_command(args, name, len(trials)),
        "controller": config.controller,
        "cases": ", ".join(label for label, _ in config.cases()),
        "training": f"{config.training} cases per scenario (seed {TRAINING_SEED})" if config.training else "none",
        "settings": " ".join(config.settings) or "none",
        "objective": config.objective.description,
        "sampler": f"{args.sampler} (seed {args.seed})",
        "trials": f"{len(trials)} finished",
        "best trial": best.number,
        "best value": f"{best.value!r} m" + ("" if best.user_attrs.get("feasible") else " (infeasible)"),
        "versions": f"fosc-mj {__version__}, optuna {optuna.__version__}",
    }
    if output:
        doc = fragment.document(config.scenarios[0], config.controller, spec.gains_field, gains)
        outputs.write_text(output, fragment.render(doc, provenance), label="best gains")
    if figure:
        label = OBJECTIVES[config.objective.name][0].split(" (m)")[0]
        plot_history(figure, trials, title=f"{name}: {len(trials)} trials", objective=label)
    if args.quiet:
        return
    feasible = "feasible" if best.user_attrs.get("feasible") else "INFEASIBLE: no trial met the constraints"
    value = f"{config.objective.name} = {best.value * 1e3:.4f} mm"
    print(f"best: trial {best.number} of {len(trials)}, {value} ({feasible})")
    for label, m in (best.user_attrs.get("cases") or {}).items():
        if m is None:
            print(f"  {label}: the controller could not run")
            continue
        print(
            f"  {label}: RMS {m['e_rms_m'] * 1e3:.4f} mm, e_F {m['e_final_max_m'] * 1e3:.4f} mm, "
            f"saturated {100 * m['saturation_fraction']:.1f} %, c_u {m['c_u']:.4f}, {m['outcome']}"
        )
    print("gains: " + fragment.set_arguments(spec.gains_field, gains, config.space.keys))
    report_written((("best gains", output), ("figure", figure)))
    print(f"look at every trial: optuna-dashboard {_dashboard_argument(args.storage)} (the fosc-mj[dashboard] extra)")
