"""The Optuna study behind `fosc-mj tune`: sampler, trials, worker processes (its storage: `storage`).

Storage: an RDB URL (default `sqlite:///fosc-mj-tune.db` in the current folder) or
`journal:PATH` (Optuna's JournalStorage on a file). Every finished trial is committed as it ends,
so a study survives Ctrl-C and `--resume` continues it; optuna-dashboard reads either kind; a
server database (postgresql://, mysql://) lets processes on several machines share one study.

Workers are processes, not threads (a trial is CPU-bound Python and C under the GIL): with more
than one, each trial is a job of the experiments' parallel map (`fosc_mj.experiments.parallel`)
that loads the study from the storage, draws with a sampler seeded for that trial and runs it
under the same signal rule as a trial here (`_optimize_here`). SQLite serialises the writes with
its file lock, which is enough here: a trial takes a fraction of a second to seconds and writes a
few rows, and SQLAlchemy waits `storage.SQLITE_TIMEOUT_S` for the lock. Optuna hands an enqueued
trial to one worker only on a server database, not on SQLite (optuna#4002), so trial 0, the
shipped gains, is run by the parent before any worker starts.
"""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import json
import math
import signal
import threading
import warnings
from collections.abc import Callable
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass

from fosc_mj import __version__
from fosc_mj.catalog.controllers import CONTROLLERS
from fosc_mj.catalog.search_space import SearchSpace
from fosc_mj.errors import ConfigError, FoscError, unknown_name
from fosc_mj.experiments.parallel import parallel_map
from fosc_mj.experiments.tune import heartbeat
from fosc_mj.experiments.tune.objective import PENALTY_M, Objective
from fosc_mj.experiments.tune.storage import open_storage, shown_storage
from fosc_mj.names import NAME_MAX_CHARS, require_name
from fosc_mj.scenario import Scenario
from fosc_mj.scenario import cases as case_sets
from fosc_mj.scenario.cases import TRAINING_SEED
from fosc_mj.scenario.variants import STICTIONS, with_stiction
from fosc_mj.sim.metrics import Metrics

DEFAULT_STORAGE = "sqlite:///fosc-mj-tune.db"
SAMPLERS = ("tpe", "cmaes")
STICTION = STICTIONS  # MuJoCo's frictionloss; the hard_stiction effect (fosc_mj.scenario.variants)
IDENTITY_ATTR = "fosc_mj_tune"  # the study's user attribute that says what it tunes, checked on --resume
CASE_KEYS = ("e_rms_m", "e_final_max_m", "saturation_fraction", "c_u", "outcome")


@dataclass(frozen=True)
class Protocol:
    """The one tuning protocol every shipped gain set comes from (docs/tuning.md): the budget, the
    sampler and its seed, the objective and its constraints, and the training set."""

    trials: int = 100
    sampler: str = "tpe"
    seed: int = 0
    workers: int = 2
    training: int = 8  # drawn cases per scenario, beside the nominal one, each under soft and hard stiction
    objective: str = "worst"


PROTOCOL = Protocol()


@dataclass(frozen=True)
class TuneConfig:
    """What a study tunes: one controller on `scenarios` x `stiction`, scored by `objective`.
    `settings` are the `--set`/`--effect`/`--duration-s` items already applied to the scenarios
    (kept to tell one study from another)."""

    controller: str
    scenarios: tuple[Scenario, ...]
    objective: Objective = dataclasses.field(default_factory=Objective)
    stiction: tuple[str, ...] = STICTION
    settings: tuple[str, ...] = ()
    # cases drawn around each scenario besides its nominal one (fosc_mj.scenario.cases, with
    # TRAINING_SEED): the training set a trial is scored over
    training: int = 0

    def __post_init__(self) -> None:
        if self.controller not in CONTROLLERS:
            raise unknown_name("controller", self.controller, CONTROLLERS)
        if not self.scenarios:
            raise ConfigError("no scenario is invalid; allowed: one or more scenario names or .toml files")
        for kind in self.stiction:
            if kind not in STICTION:
                raise unknown_name("stiction", kind, STICTION)
        if not self.stiction:
            raise ConfigError("--stiction '' is invalid; allowed: soft, hard or soft,hard")
        if isinstance(self.training, bool) or not isinstance(self.training, int) or not 0 <= self.training <= 100:
            raise ConfigError(f"--training {self.training!r} is invalid; allowed: an integer in [0, 100]")
        _ = self.space  # a controller without a search space is refused here, in one line

    @property
    def spec(self):
        return CONTROLLERS[self.controller]

    @property
    def shipped(self) -> object:
        """The gains the first scenario holds: the centre of the search and trial 0."""
        return self.spec.gains(self.scenarios[0])

    @property
    def space(self) -> SearchSpace:
        spec = self.spec
        if spec.search_space is None:
            tunable = ", ".join(name for name, s in CONTROLLERS.items() if s.search_space is not None)
            raise ConfigError(f"controller {spec.name!r} declares no search space; allowed: {tunable}")
        return spec.search_space(self.shipped)

    def cases(self) -> list[tuple[str, Scenario]]:
        """(label, scenario) for each scenario and each of its `training` cases, under each
        stiction: ("paper/hard", ...), then ("paper-20240601-000/hard", ...) and so on."""
        out = []
        for scenario in self.scenarios:
            drawn = case_sets.drawn(scenario, self.training, TRAINING_SEED) if self.training else []
            for label, case in ((scenario.name, scenario), *((c.label, c.scenario) for c in drawn)):
                for kind in self.stiction:
                    out.append((f"{label}/{kind}", with_stiction(case, kind)))
        return out

    def identity(self) -> dict:
        """What a stored study must match to be resumed (JSON-able)."""
        return {
            "controller": self.controller,
            "scenarios": [s.name for s in self.scenarios],
            "stiction": list(self.stiction),
            "settings": list(self.settings),
            "objective": self.objective.description,
            **({"training": f"{self.training} cases per scenario, seed {TRAINING_SEED}"} if self.training else {}),
        }

    def default_study_name(self) -> str:
        """`<controller>-<scenario>-...` ("-" apart: controllers and scenarios have "_" in their
        names), with a digest of the settings and objective where they are not the defaults (so a
        retuned plant gets a study of its own)."""
        names = [s.name for s in self.scenarios]
        name = "-".join([self.controller, *names, *([f"training{self.training}"] if self.training else [])])
        default = not self.settings and self.objective == Objective() and self.stiction == STICTION
        digest = hashlib.sha256(json.dumps(self.identity(), sort_keys=True).encode()).hexdigest()[:8]
        if not default:
            name = f"{name}-{digest}"
        if len(name) > NAME_MAX_CHARS:
            name = f"{self.controller}-{names[0]}-and-{len(names) - 1}-more-{digest}"
        return name


def evaluate(config: TuneConfig, gains: object) -> dict[str, Metrics | None]:
    """The metrics of every case run with `gains` (None for a case whose controller cannot run)."""
    from fosc_mj.run.single import run_scenario

    out: dict[str, Metrics | None] = {}
    for label, scenario in config.cases():
        try:
            run = run_scenario(config.spec.with_gains(scenario, gains), config.controller)
        except FoscError:  # bad gains (validation) or a controller fault: an infeasible case, not a crash
            out[label] = None
            continue
        if run.result.interrupted:  # the simulation stops short on Ctrl-C: the trial must not score it
            raise KeyboardInterrupt
        out[label] = run.metrics
    return out


def objective_function(config: TuneConfig, running: Callable = contextlib.nullcontext) -> Callable:
    """The Optuna objective: suggest the space's values, run every case, score them; the runs
    happen inside the context `running()` gives (what may interrupt them, `_optimize_here`)."""
    space, shipped = config.space, config.shipped

    def objective(trial) -> float:
        values = {d.key: trial.suggest_float(d.key, d.low, d.high, log=True) for d in space.dimensions}
        try:
            gains = space.apply(shipped, values)
        except FoscError:  # values the gains' own validation refuses (e.g. P(0) above its trace limit)
            cases = dict.fromkeys((label for label, _ in config.cases()))
        else:
            with running(), heartbeat.beating(trial):
                cases = evaluate(config, gains)
        value, violation = config.objective.score(list(cases.values()))
        trial.set_user_attr("violation", violation)
        trial.set_user_attr("feasible", violation == 0)
        trial.set_user_attr("cases", {label: _summary(m) for label, m in cases.items()})
        return stored_value(trial, config.objective, list(cases.values()), value, violation)

    return objective


def trial_violation(trial) -> tuple[float]:
    """A finished trial's constraint, as TPE's `constraints_func`: its violation (feasible at 0)."""
    return (float(trial.user_attrs["violation"]),)


def stored_value(trial, objective: Objective, cases: list, score: float, violation: float) -> float:
    """What the storage keeps as a trial's value, given its `score` (rank) and violation.

    TPE with constraints (`make_sampler`) ranks a trial with a positive constraint after every
    feasible one, and infeasible ones by that constraint: with the violation as the constraint,
    the order of `score`, so it proposes the same trials as with the penalty. An infeasible trial
    then keeps its own measured objective as its value, and optuna-dashboard plots it in grey on
    the feasible trials' scale. CMA-ES ignores constraints: it keeps the penalty (`score`)."""
    constrained = getattr(trial.study.sampler, "_constraints_func", None) is trial_violation
    return score if violation == 0 or not constrained else objective.measured(cases)


def rank(trial) -> float:
    """A finished trial's place (smaller first): its value when feasible, `PENALTY_M` plus its
    violation otherwise, whichever value its storage holds (see `stored_value`)."""
    violation = trial.user_attrs.get("violation", 0.0)
    return trial.value if violation == 0 else PENALTY_M + violation


def _summary(m: Metrics | None) -> dict | None:
    """A case's metrics as the trial stores them (JSON: NaN as null)."""
    if m is None:
        return None
    values = m.to_dict()
    return {k: (values[k] if isinstance(values[k], str) or math.isfinite(values[k]) else None) for k in CASE_KEYS}


# --- sampler -----------------------------------------------------------------------------------------


def make_sampler(name: str, seed: int):
    import optuna

    if name == "tpe":
        with warnings.catch_warnings():
            # Optuna 5 deprecates `constraints_func` for `Trial.set_constraint`, whose keyed form
            # optuna-dashboard 0.21 does not read; this stores the list form that both read
            warnings.simplefilter("ignore", FutureWarning)
            return optuna.samplers.TPESampler(seed=seed, constraints_func=trial_violation)
    if name == "cmaes":  # its mean starts at the centre of the log-scaled ranges: the shipped gains
        return optuna.samplers.CmaEsSampler(seed=seed)
    raise unknown_name("sampler", str(name), SAMPLERS)


def _quiet_optuna() -> None:
    import optuna

    # ERROR: Optuna logs each trial at INFO and an interrupted one with its traceback at WARNING;
    # the command prints its own one-line progress and messages
    optuna.logging.set_verbosity(optuna.logging.ERROR)


def finished_trials(study) -> list:
    import optuna

    return study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))


def prepare(
    config: TuneConfig, storage_url: str, study_name: str, *, resume: bool, sampler: str | None, seed: int
) -> tuple[object, int, str]:
    """Create the study (trial 0: the shipped gains, enqueued), or load it for `resume` after
    checking it tunes what `config` says. Returns (study, seed, sampler): the sampler's seed is
    `seed` moved on by the trials a resumed study holds (the workers' samplers are seeded from it);
    the sampler is `sampler`, or for a resumed study without one the sampler it was made with."""
    import optuna

    _quiet_optuna()
    require_name("study", study_name)
    if sampler is not None and sampler not in SAMPLERS:
        raise unknown_name("sampler", str(sampler), SAMPLERS)
    storage = open_storage(storage_url)
    summaries = {s.study_name: s for s in optuna.get_all_study_summaries(storage, include_best_trial=False)}
    exists = study_name in summaries
    where = f"study {study_name!r} in {shown_storage(storage_url)}"
    if resume and not exists:
        raise ConfigError(f"--resume: {where} does not exist; allowed: a study this storage holds, or no --resume")
    if exists and not resume:
        raise ConfigError(f"{where} exists; allowed: --resume to continue it, or --study NAME for a new one")
    space = config.space
    if exists:
        study = optuna.load_study(study_name=study_name, storage=storage)
        stored = study.user_attrs.get(IDENTITY_ATTR)
        wanted = config.identity()
        if stored != wanted:
            differ = sorted(k for k in wanted if not isinstance(stored, dict) or stored.get(k) != wanted[k])
            raise ConfigError(
                f"--resume: {where} tunes another setup (its {', '.join(differ)} differ); "
                "allowed: the same controller, scenarios, settings and objective, or --study NAME for a new one"
            )
        heartbeat.fail_stale(study)  # a journal's trials of a worker killed outright (its storage has no heartbeat)
        sampler = sampler or study.user_attrs.get("sampler", "tpe")
        seed += summaries[study_name].n_trials  # a resumed sampler draws anew
        study.sampler = make_sampler(sampler, seed)
        return study, seed, sampler
    sampler = sampler or "tpe"
    study = optuna.create_study(
        study_name=study_name,
        storage=storage,
        sampler=make_sampler(sampler, seed),
        direction="minimize",
    )
    study.set_user_attr(IDENTITY_ATTR, config.identity())
    study.set_user_attr("sampler", sampler)
    study.set_user_attr("fosc_mj_version", __version__)
    study.set_user_attr("search_space", {d.key: [d.low, d.high] for d in space.dimensions})
    study.enqueue_trial(space.values_of(space.apply(config.shipped, {})), user_attrs={"shipped": True})
    return study, seed, sampler


# --- running trials -------------------------------------------------------------------------------------


def _one_trial(job: tuple) -> None:
    """One trial of a shared study, as a job of the parallel map: the study loaded from its
    storage, a sampler seeded for this trial alone, and the signal rule of `_optimize_here`."""
    config, storage_url, study_name, sampler, seed = job
    import optuna

    _quiet_optuna()
    study = optuna.load_study(
        study_name=study_name, storage=open_storage(storage_url), sampler=make_sampler(sampler, seed)
    )
    _optimize_here(study, config, 1, lambda study, trial: None)


def optimize(
    study,
    config: TuneConfig,
    trials: int,
    *,
    storage_url: str,
    workers: int = 1,
    sampler: str = "tpe",
    seed: int = 0,
    progress: Callable[[int], None] | None = None,
) -> None:
    """Run `trials` more trials of `study`, in this process (`workers` 1) or on `workers`
    processes sharing its storage; `progress(done)` after each one. Ctrl-C stops the simulations
    that run (their trials are marked failed) and is raised here; SIGTERM to this process alone
    lets the running trials end. The finished trials stay stored."""
    if not (isinstance(trials, int) and trials > 0):
        raise ConfigError(f"--trials {trials!r} is invalid; allowed: an integer > 0")
    if not (isinstance(workers, int) and workers > 0):
        raise ConfigError(f"--workers {workers!r} is invalid; allowed: an integer > 0")
    done = [0]

    def callback(study, trial) -> None:
        done[0] += 1
        if progress is not None:
            progress(done[0])

    pending = _waiting(study)
    if workers == 1 or trials <= pending:
        _optimize_here(study, config, trials, callback)
        return
    if pending:  # the enqueued trial 0, here first (see the module doc)
        _optimize_here(study, config, pending, callback)
    left = trials - pending
    jobs = [(config, storage_url, study.study_name, sampler, seed + 1 + i) for i in range(left)]
    try:
        with contextlib.closing(parallel_map(_one_trial, jobs, workers=workers)) as trials_done:
            for _ in trials_done:
                done[0] += 1
                if progress is not None:
                    progress(done[0])
    except BrokenProcessPool as exc:  # a worker killed outright (its trial goes stale: storage.HEARTBEAT_S)
        raise ConfigError("a tuning worker stopped before its trial ended; allowed: rerun with --resume") from exc


def _optimize_here(study, config: TuneConfig, trials: int, callback: Callable) -> None:
    """`study.optimize` in this process, with Ctrl-C and SIGTERM acting at once only while a trial's
    simulations run (they stop short and fail that trial). A signal that arrives while Optuna
    suggests values or writes a trial to its storage waits until that is done, then stops the study
    and acts as it would have: interrupted there, Optuna's own bookkeeping breaks and the storage
    could keep a trial half-written. A second signal acts at once (a storage that hangs); a signal
    the caller ignores stays ignored."""
    if threading.current_thread() is not threading.main_thread():  # handlers are the main thread's
        study.optimize(objective_function(config), n_trials=trials, callbacks=[callback])
        return
    inside, deferred = [False], []
    previous = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    previous = {k: v for k, v in previous.items() if v not in (signal.SIG_IGN, None)}  # ignored stays so

    def act(signum: int, frame) -> None:  # what the caller's handler does with the signal
        handler = previous[signum]
        if callable(handler):
            handler(signum, frame)
        else:  # SIG_DFL: the signal's own default, as if no handler had been here
            signal.signal(signum, handler)
            signal.raise_signal(signum)

    def on_signal(signum: int, frame) -> None:
        if inside[0] or deferred:  # during the runs, or a second signal: act at once
            act(signum, frame)
        else:
            deferred.append(signum)

    @contextlib.contextmanager
    def running():
        if deferred:  # a signal came while Optuna suggested this trial's values
            act(deferred.pop(0), None)
        inside[0] = True
        try:
            yield
        finally:
            inside[0] = False

    def after_trial(study, trial) -> None:
        callback(study, trial)
        if deferred:
            study.stop()

    for signum in previous:
        signal.signal(signum, on_signal)
    try:
        study.optimize(objective_function(config, running), n_trials=trials, callbacks=[after_trial])
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    if deferred:
        act(deferred[0], None)


def _waiting(study) -> int:
    import optuna

    return len(study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.WAITING,)))


def best_trial(study):
    """The finished trial with the smallest value (feasible before infeasible: see objective), or None."""
    trials = finished_trials(study)
    return min(trials, key=lambda t: (rank(t), t.number)) if trials else None


def best_gains(config: TuneConfig, trial) -> object:
    space = config.space
    return space.apply(config.shipped, {key: trial.params[key] for key in space.keys})
