"""`fosc-mj tune`: the objective and constraints against the runs, the TOML fragment, the Optuna
storage (trial counts, resume, seeds) and one-line errors for bad input."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import tomllib

import numpy as np
import optuna
import pytest

from fosc_mj import cli
from fosc_mj.catalog.controllers import CONTROLLERS, ControllerSpec
from fosc_mj.catalog.search_space import CART2_GAMMA_DOWN, PAPER_STRUCTURE
from fosc_mj.controllers.linear import PidController, PidGains
from fosc_mj.errors import ConfigError
from fosc_mj.experiments.tune.objective import PENALTY_M, Objective
from fosc_mj.experiments.tune.study import TuneConfig, best_gains, evaluate
from fosc_mj.run.single import run_scenario
from fosc_mj.scenario import SCENARIOS, load_toml
from tests.support import make_metrics

DURATION_S = 1.0  # short runs: each trial is two 1 s simulations

NOMINAL_ONLY = ("--training", "0")  # tune the nominal cases alone: a trial in a fraction of the time


def _paper(duration_s: float = DURATION_S):
    return SCENARIOS["paper"].replace(duration_s=duration_s)


def _independent_score(result, window_s: float) -> float:
    """RMS z1 + e_F from the run's arrays, computed here rather than by fosc_mj.sim.metrics."""
    e = result.x[:, 0] - result.ref[:, 0]
    final = result.t_s > result.t_s[-1] - window_s
    return float(np.sqrt(np.mean(e**2)) + np.max(np.abs(e[final])))


def test_the_objective_is_the_worst_and_the_mean_over_cases_of_rms_plus_final_error():
    gains = PidGains(kp_v_per_m=150.0, ki_v_per_m_s=150.0, kd_v_s_per_m=25.0)
    config = TuneConfig("pid", (_paper(),))
    cases = evaluate(config, gains)
    assert list(cases) == ["paper/soft", "paper/hard"]
    soft = run_scenario(_paper().replace(pid=gains), "pid")
    hard = run_scenario(_paper().replace(pid=gains, effects={"hard_stiction": {}}), "pid")
    scores = [_independent_score(r.result, _paper().final_window_s) for r in (soft, hard)]
    assert scores[0] != scores[1]  # the two plants differ, so max and mean are distinct checks
    value, violation = config.objective.score(list(cases.values()))
    assert violation == 0
    assert value == pytest.approx(max(scores), rel=1e-12)
    mean, _ = Objective("mean").score(list(cases.values()))
    assert mean == pytest.approx(sum(scores) / 2, rel=1e-12)


FEASIBLE = make_metrics(e_rms_m=1e-4, e_final_max_m=2e-4, saturation_fraction=0.01, c_u=0.05, outcome="tracking")


@pytest.mark.parametrize(
    "change",
    [
        {"outcome": "limit_cycle"},
        {"outcome": "diverged"},
        {"saturation_fraction": 0.5},
        {"c_u": 0.9},
    ],
)
def test_a_limit_cycling_diverging_over_saturated_or_chattering_case_makes_the_trial_infeasible(change):
    objective = Objective(max_saturation=0.1, max_c_u=0.3)
    good, _ = objective.score([FEASIBLE, FEASIBLE])
    value, violation = objective.score([FEASIBLE, dataclasses.replace(FEASIBLE, **change)])
    assert violation > 0 and value >= PENALTY_M > good
    if "saturation_fraction" in change:  # graded: further over the limit is worse
        assert objective.violation([dataclasses.replace(FEASIBLE, saturation_fraction=0.9)]) > violation
    failed, _ = objective.score([FEASIBLE, None])  # a case that could not run
    assert failed >= PENALTY_M


def _toy_study(sampler, keep) -> optuna.Study:
    """40 trials on two log-scaled parameters, half the space infeasible by a graded saturation
    excess; `keep(trial, cases, score, violation)` is the value the storage keeps."""
    objective = Objective(max_saturation=0.1, max_c_u=0.3)

    def toy(trial) -> float:
        x, y = (math.log10(trial.suggest_float(k, 1e-3, 1e3, log=True)) for k in ("x", "y"))
        excess = max(0.0, x + y)  # > 0: saturated beyond the limit, by that many times its limit
        error_m = 1e-3 * (1 + (x - 1) ** 2 + y**2)
        case = dataclasses.replace(FEASIBLE, e_rms_m=error_m, saturation_fraction=0.1 * (1 + excess))
        score, violation = objective.score([case])
        trial.set_user_attr("violation", violation)
        trial.set_user_attr("feasible", violation == 0)
        return keep(trial, [case], score, violation)

    study = optuna.create_study(sampler=sampler)
    study.optimize(toy, n_trials=40)
    return study


def test_tpe_proposes_the_same_trials_when_infeasible_ones_keep_their_own_objective():
    """The storage keeps an infeasible trial's measured objective and its violation as Optuna's
    constraint (what optuna-dashboard plots on the feasible scale); TPE must propose what it
    proposed when the value was the penalty, and the best trial must stay the penalty's best."""
    from fosc_mj.experiments.tune.study import best_trial, make_sampler, stored_value

    objective = Objective(max_saturation=0.1, max_c_u=0.3)
    penalised = _toy_study(optuna.samplers.TPESampler(seed=3), lambda trial, cases, score, violation: score)
    stored = _toy_study(
        make_sampler("tpe", 3),
        lambda trial, cases, score, violation: stored_value(trial, objective, cases, score, violation),
    )
    assert [t.params for t in stored.trials] == [t.params for t in penalised.trials]
    infeasible = [t for t in stored.trials if not t.user_attrs["feasible"]]
    assert infeasible and all(t.constraints == {"0": t.user_attrs["violation"]} for t in infeasible)
    # the list form: what optuna-dashboard (0.21) reads to grey a trial out
    assert all(list(t.system_attrs["constraints"]) == [t.user_attrs["violation"]] for t in stored.trials)
    assert max(t.value for t in stored.trials) < 1.0 < PENALTY_M <= max(t.value for t in penalised.trials)
    best = best_trial(stored)
    assert best.number == min(penalised.trials, key=lambda t: (t.value, t.number)).number
    assert best.number == stored.best_trial.number  # Optuna's own best (feasible first) agrees
    # CMA-ES ignores constraints: an infeasible trial keeps the penalty that ranks it
    cmaes = _toy_study(
        optuna.samplers.CmaEsSampler(seed=3),
        lambda trial, cases, score, violation: stored_value(trial, objective, cases, score, violation),
    )
    assert all((t.value >= PENALTY_M) == (not t.user_attrs["feasible"]) for t in cmaes.trials)


def test_an_infeasible_trials_measured_objective_is_its_statistic_over_the_cases_that_ran():
    objective = Objective()
    limit_cycle = dataclasses.replace(FEASIBLE, outcome="limit_cycle", e_rms_m=0.02, e_final_max_m=0.03)
    assert objective.measured([FEASIBLE, limit_cycle, None]) == pytest.approx(0.05)
    assert Objective("mean").measured([FEASIBLE, limit_cycle]) == pytest.approx((3e-4 + 0.05) / 2)
    assert objective.measured([None]) == objective.measured([dataclasses.replace(FEASIBLE, e_rms_m=5.0)]) == 1.0


def test_the_papers_arc_limit_cycling_with_its_untuned_gains_is_infeasible():
    from fosc_mj.scenario.tuned import PAPER_ARC_UNTUNED

    config = TuneConfig("arc_paper", (SCENARIOS["paper"].replace(arc_paper=PAPER_ARC_UNTUNED),))
    cases = evaluate(config, config.space.apply(config.shipped, {}))
    assert {m.outcome for m in cases.values()} == {"limit_cycle"}
    value, violation = config.objective.score(list(cases.values()))
    assert value >= PENALTY_M and violation >= 2


def test_the_papers_arc_keeps_its_as_written_structure():
    config = TuneConfig("arc_paper", (_paper(),))
    gains = config.space.apply(config.shipped.__class__(w3=5.0, robust="tanh", anti_windup_rate_per_s=3.0), {"k1": 7.0})
    assert {k: getattr(gains, k) for k in PAPER_STRUCTURE} == PAPER_STRUCTURE and gains.k1 == 7.0
    assert not {"w3", "w4", "anti_windup_rate_per_s"} & set(config.space.keys)


def _tune(tmp_path, *extra: str) -> int:
    storage = f"sqlite:///{tmp_path / 't.db'}"
    args = ["tune", "lqr", *NOMINAL_ONLY, "--duration-s", str(DURATION_S), "--storage", storage, "--quiet"]
    return cli.main([*args, *extra])


def test_a_study_of_20_trials_is_stored_resumed_to_25_and_its_fragment_reproduces_the_best_trial(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "best.toml"
    assert _tune(tmp_path, "--trials", "20", "--study", "s", "--output", str(out), "--plot", "h.png") == 0
    storage = f"sqlite:///{tmp_path / 't.db'}"
    study = optuna.load_study(study_name="s", storage=storage)
    assert len(study.trials) == 20
    assert study.trials[0].user_attrs["shipped"]  # trial 0: the shipped weights
    assert study.trials[0].params["q_integral"] == SCENARIOS["paper"].lqr.q_integral
    assert (tmp_path / "h.png").stat().st_size > 0

    # the fragment: provenance as comments, loadable, the best trial's gains, and its runs repeat it
    text = out.read_text()
    assert "# study: s" in text and "# best value:" in text and "fosc-mj 0.1.0" in text
    # where it ran is named only as a local file; the rerun line repeats the study from its start
    assert "# storage: a SQLite file of the machine that ran it (not shipped)\n" in text and "t.db" not in text
    rerun = f"fosc-mj tune lqr --duration-s {DURATION_S!r} --training 0 --trials 20 --workers 1 --seed 0 --study s"
    assert f"# rerun: {rerun}\n" in text
    best = min((t for t in study.trials if t.value is not None), key=lambda t: t.value)
    config = TuneConfig("lqr", (_paper(),))
    scenario = load_toml(str(out))
    assert scenario.controller == "lqr" and scenario.duration_s == DURATION_S
    assert scenario.lqr == best_gains(config, best)
    assert tomllib.loads(text)["base"] == "paper"
    for plant, effect in (("soft", []), ("hard", ["--effect", "hard_stiction"])):
        capsys.readouterr()
        assert cli.main(["run", str(out), "--json", *effect]) == 0
        metrics = json.loads(capsys.readouterr().out)
        stored = best.user_attrs["cases"][f"paper/{plant}"]
        assert metrics["e_rms_m"] == stored["e_rms_m"] and metrics["e_final_max_m"] == stored["e_final_max_m"]
    worst = max(m["e_rms_m"] + m["e_final_max_m"] for m in best.user_attrs["cases"].values())
    assert best.value == worst

    assert _tune(tmp_path, "--trials", "5", "--study", "s", "--resume", "--output", str(out)) == 0
    assert len(optuna.load_study(study_name="s", storage=storage).trials) == 25
    assert "--training 0 --trials 25 --workers 1 --seed 0 --study s\n" in out.read_text()


def test_a_finished_study_says_how_to_look_at_it_without_a_password(tmp_path, monkeypatch, capsys):
    from fosc_mj.cli.tune import _dashboard_argument

    monkeypatch.chdir(tmp_path)
    storage = f"sqlite:///{tmp_path / 't.db'}"
    args = ["tune", "lqr", *NOMINAL_ONLY, "--duration-s", "0.2", "--storage", storage, "--trials", "1"]
    assert cli.main([*args, "--output", "b.toml", "--plot", "b.png"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last == f"look at every trial: optuna-dashboard {storage} (the fosc-mj[dashboard] extra)"
    assert _dashboard_argument("journal:my study.log") == "'my study.log'"
    assert _dashboard_argument("postgresql://me:secret@host/db") == "'postgresql://me:***@host/db'"


def test_the_same_seed_draws_the_same_trials_and_another_seed_others(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    storage = f"sqlite:///{tmp_path / 't.db'}"

    def params(name: str, seed: str) -> list[dict]:
        assert _tune(tmp_path, "--trials", "4", "--study", name, "--seed", seed) == 0
        return [t.params for t in optuna.load_study(study_name=name, storage=storage).trials]

    first, again, other = params("a", "3"), params("b", "3"), params("c", "4")
    assert first == again
    assert first[0] == other[0] and first[1:] != other[1:]  # trial 0 is the shipped gains in every study


@pytest.mark.slow  # two fresh interpreters import fosc-mj and Optuna: tens of seconds on a loaded machine
def test_workers_are_processes_that_share_the_study(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert _tune(tmp_path, "--trials", "5", "--study", "w", "--workers", "2") == 0
    trials = optuna.load_study(study_name="w", storage=f"sqlite:///{tmp_path / 't.db'}").trials
    assert len(trials) == 5 and all(t.state == optuna.trial.TrialState.COMPLETE for t in trials)


NO_SPACE = ControllerSpec(
    name="toy_untunable",
    description="a PID without a search space (test)",
    gains_field="pid",
    gains_type=PidGains,
    build=lambda scenario: PidController(scenario.design_model, scenario.pid),
)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["mpc"], "unknown controller 'mpc'"),
        (["lqr", "--trials", "0"], "--trials 0 is invalid; allowed: an integer > 0"),
        (["lqr", "--workers", "0"], "--workers 0 is invalid"),
        (["lqr", "--storage", "nosuchdb://x"], "--storage 'nosuchdb://x' is invalid"),
        (["lqr", "--storage", "t.db"], "--storage 't.db' is invalid"),
        (["lqr", "--sampler", "grid"], "unknown sampler 'grid'"),
        (["lqr", "--objective", "best"], "unknown objective 'best'"),
        (["lqr", "--stiction", "icy"], "unknown stiction 'icy'"),
        (["lqr", "--resume", "--study", "nosuch"], "--resume: study 'nosuch' in sqlite:///"),
        (["lqr", "nosuch"], "unknown scenario 'nosuch'"),
        (["lqr", "--set", "plant.mass_cart1_kg=-1"], "mass_cart1_kg = -1"),
        (["toy_untunable"], "controller 'toy_untunable' declares no search space; allowed: arc, drc, pid, lqr"),
        (["lqr", "--from-start", "--study", "mine"], "--from-start with --study 'mine' is invalid; allowed: a shipped"),
        (["lqr", "--from-start", "--study", "pid_ideal"], "--from-start: study 'pid_ideal' tuned pid"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, monkeypatch, capsys, args, message):
    monkeypatch.chdir(tmp_path)
    with CONTROLLERS.registered(NO_SPACE):
        storage = [] if "--storage" in args else ["--storage", f"sqlite:///{tmp_path / 't.db'}"]
        code = cli.main(["tune", *args, *storage])
    err = capsys.readouterr().err
    assert code == 2, err
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_a_stored_study_is_resumed_only_for_what_it_tunes(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert _tune(tmp_path, "--trials", "1", "--study", "s") == 0
    assert _tune(tmp_path, "--trials", "1", "--study", "s") == 2  # exists: needs --resume
    assert "exists; allowed: --resume" in capsys.readouterr().err
    storage = f"sqlite:///{tmp_path / 't.db'}"
    code = cli.main(
        ["tune", "lqr", "p2p_slow", *NOMINAL_ONLY, "--duration-s", "1.0", "--storage", storage]
        + ["--study", "s", "--resume"]
    )
    err = capsys.readouterr().err
    assert code == 2 and "tunes another setup (its scenarios differ)" in err and err.count("\n") == 1


def test_the_search_spaces_are_log_ranges_around_the_shipped_gains():
    paper = SCENARIOS["paper"]
    for name in ("arc", "drc", "arc_paper", "pid", "lqr"):
        config = TuneConfig(name, (paper,))
        shipped = config.space.values_of(config.shipped)
        for d in config.space.dimensions:
            # ARC's cart-2 rates reach down to 1e-4 of the shipped ones (space.CART2_GAMMA_DOWN)
            down = CART2_GAMMA_DOWN if name == "arc" and d.key in ("gamma[3]", "gamma[4]", "gamma[5]") else 10
            assert d.low == pytest.approx(shipped[d.key] / down) and d.high == pytest.approx(shipped[d.key] * 10)
    assert "gamma[0]" in TuneConfig("arc", (paper,)).space.keys
    assert "gamma[0]" not in TuneConfig("drc", (paper,)).space.keys  # theta_hat is held: Gamma does nothing
    lqr = TuneConfig("lqr", (paper,)).space
    q = paper.lqr.q_state
    assert lqr.apply(paper.lqr, {"q_state[2]": 7.0}) == dataclasses.replace(paper.lqr, q_state=(q[0], q[1], 7.0, q[3]))


def test_cma_es_is_remembered_by_the_study_and_a_journal_file_is_a_storage(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert _tune(tmp_path, "--trials", "3", "--study", "c", "--sampler", "cmaes") == 0
    assert _tune(tmp_path, "--trials", "2", "--study", "c", "--resume") == 0
    study = optuna.load_study(study_name="c", storage=f"sqlite:///{tmp_path / 't.db'}")
    assert study.user_attrs["sampler"] == "cmaes" and len(study.trials) == 5
    journal = tmp_path / "j.log"
    storage = ["--storage", f"journal:{journal}"]
    args = ["tune", "pid", *NOMINAL_ONLY, "--duration-s", "1.0", "--trials", "2", "--quiet", "--study", "j", *storage]
    assert cli.main(args) == 0
    from optuna.storages.journal import JournalFileBackend

    stored = optuna.load_study(study_name="j", storage=optuna.storages.JournalStorage(JournalFileBackend(str(journal))))
    assert len(stored.trials) == 2


def _wait_for_complete_trials(storage: str, study: str, count: int, timeout_s: float = 240.0) -> None:
    """Until the study another process runs holds `count` finished trials (or `timeout_s` passes)."""
    import time

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        time.sleep(1.0)
        try:
            trials = optuna.load_study(study_name=study, storage=storage).trials
        except KeyError:  # not created yet
            continue
        if sum(t.state == optuna.trial.TrialState.COMPLETE for t in trials) >= count:
            return


@pytest.mark.slow  # a fresh interpreter tunes until it is interrupted, then another resumes it
def test_ctrl_c_keeps_the_study_exits_130_and_prints_the_command_that_resumes_it(tmp_path):
    import shlex
    import signal
    import subprocess
    import sys

    from tests.support import ENV

    storage = f"sqlite:///{tmp_path / 't.db'}"
    command = [sys.executable, "-m", "fosc_mj", "tune", "lqr", *NOMINAL_ONLY, "--duration-s", "1.0"]
    command += ["--storage", storage]
    process = subprocess.Popen(
        [*command, "--study", "i", "--trials", "100000"], cwd=tmp_path, env=ENV, stderr=subprocess.PIPE, text=True
    )
    try:
        _wait_for_complete_trials(storage, "i", 3)
        process.send_signal(signal.SIGINT)
        _, err = process.communicate(timeout=120)
    finally:
        process.kill()
    assert process.returncode == 130, err
    assert "Traceback" not in err and "keeps its" in err
    complete = [t for t in optuna.load_study(study_name="i", storage=storage).trials if t.value is not None]
    resume = shlex.split(err.rsplit("continue it with: ", 1)[1])
    assert resume[:2] == ["fosc-mj", "tune"] and "--resume" in resume
    trials_at = resume.index("--trials") + 1
    resume[trials_at] = "2"
    again = subprocess.run([sys.executable, "-m", "fosc_mj", *resume[1:], "--quiet"], cwd=tmp_path, env=ENV)
    assert again.returncode == 0
    after = [t for t in optuna.load_study(study_name="i", storage=storage).trials if t.value is not None]
    assert len(after) == len(complete) + 2


@pytest.mark.slow  # a fresh interpreter and its two workers tune until the terminal's Ctrl-C
@pytest.mark.parametrize(("signum", "code"), [(2, 130), (15, 143)], ids=["ctrl_c_to_the_group", "sigterm_to_parent"])
def test_workers_stop_on_a_signal_with_every_trial_stored_whole(tmp_path, signum, code):
    """Ctrl-C reaches the command and its workers (the terminal's process group); SIGTERM reaches
    the command alone. Either way it exits with the signal's code, no worker outlives it and no
    trial is left running: each is complete or failed."""
    import os
    import subprocess
    import sys
    import time

    from tests.support import ENV

    storage = f"sqlite:///{tmp_path / 't.db'}"
    command = [sys.executable, "-m", "fosc_mj", "tune", "lqr", *NOMINAL_ONLY, "--duration-s", "1.0"]
    command += ["--storage", storage]
    process = subprocess.Popen(
        [*command, "--study", "w", "--trials", "100000", "--workers", "2"],
        cwd=tmp_path,
        env=ENV,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        _wait_for_complete_trials(storage, "w", 4)
        if signum == 2:
            os.killpg(process.pid, signum)
        else:
            process.send_signal(signum)
        _, err = process.communicate(timeout=120)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:  # the group is empty once every worker has ended
            try:
                os.killpg(process.pid, 0)
            except ProcessLookupError:
                break
            time.sleep(0.1)
        else:
            raise AssertionError("a worker outlived the command")
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, 9)
    assert process.returncode == code, err
    assert "Traceback" not in err
    states = {t.state for t in optuna.load_study(study_name="w", storage=storage).trials}
    assert states <= {optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL}, states


def test_a_signal_while_optuna_stores_a_trial_waits_for_the_write_then_stops_the_study(tmp_path, monkeypatch):
    """Ctrl-C that lands in Optuna's own bookkeeping (here: while it writes a finished trial's state
    to the storage) must not interrupt it: the write completes, the study stops after that trial,
    every trial is stored whole and the interrupt reaches the caller as before."""
    import os
    import signal

    from fosc_mj.experiments.tune import study as tuning

    config = TuneConfig("lqr", (_paper(1.0),))
    storage = f"sqlite:///{tmp_path / 't.db'}"
    study, seed, sampler = tuning.prepare(config, storage, "d", resume=False, sampler="tpe", seed=0)
    real, writes = study._storage.set_trial_state_values, []

    def set_trial_state_values(trial_id, state, values=None):
        writes.append(state)
        if writes.count(optuna.trial.TrialState.COMPLETE) == 2 and state == optuna.trial.TrialState.COMPLETE:
            os.kill(os.getpid(), signal.SIGINT)  # delivered in the middle of the second trial's write
        return real(trial_id, state, values)

    monkeypatch.setattr(study._storage, "set_trial_state_values", set_trial_state_values)
    with pytest.raises(KeyboardInterrupt):
        tuning.optimize(study, config, 10, storage_url=storage, sampler=sampler, seed=seed)
    trials = optuna.load_study(study_name="d", storage=storage).trials
    assert [t.state for t in trials] == [optuna.trial.TrialState.COMPLETE] * 2
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the caller's handler is back


def test_a_signal_while_the_simulations_run_stops_them_and_fails_that_trial_at_once(tmp_path, monkeypatch):
    import os
    import signal

    from fosc_mj.experiments.tune import study as tuning
    from fosc_mj.run import single as runner

    config = TuneConfig("lqr", (_paper(3.0),))
    storage = f"sqlite:///{tmp_path / 't.db'}"
    study, seed, sampler = tuning.prepare(config, storage, "r", resume=False, sampler="tpe", seed=0)
    real_run, runs = runner.run_scenario, []

    def run_scenario(scenario, controller=None, **kwargs):
        runs.append(None)

        def progress(result, rows):  # between two chunks of the second trial's first simulation
            if len(runs) == 3 and rows >= 1000:
                os.kill(os.getpid(), signal.SIGINT)

        run = real_run(scenario, controller, progress=progress, **kwargs)
        runs[-1] = run.result.interrupted
        return run

    monkeypatch.setattr(runner, "run_scenario", run_scenario)
    with pytest.raises(KeyboardInterrupt):
        tuning.optimize(study, config, 10, storage_url=storage, sampler=sampler, seed=seed)
    states = [t.state for t in optuna.load_study(study_name="r", storage=storage).trials]
    assert states == [optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL]
    assert runs == [False, False, True]  # trial 0's two runs, then the run the signal stopped short


def test_from_start_begins_a_shipped_study_where_it_began_not_at_the_gains_it_shipped(tmp_path, monkeypatch):
    from fosc_mj.scenario.tuned import IDEAL_PID

    monkeypatch.chdir(tmp_path)
    storage = f"sqlite:///{tmp_path / 't.db'}"
    base = ["tune", "pid", *NOMINAL_ONLY, "--duration-s", "0.5", "--storage", storage, "--quiet", "--trials", "1"]
    assert cli.main([*base, "--study", "pid_ideal", "--from-start", "--output", "a.toml", "--plot", "a.png"]) == 0
    assert cli.main([*base, "--study", "shipped", "--output", "b.toml", "--plot", "b.png"]) == 0
    started = optuna.load_study(study_name="pid_ideal", storage=storage).trials[0].params
    shipped = optuna.load_study(study_name="shipped", storage=storage).trials[0].params
    assert started == {k: getattr(PidGains(), k) for k in started}  # where pid_ideal began: the defaults
    assert shipped == {k: getattr(IDEAL_PID, k) for k in shipped} and shipped != started


def test_every_shipped_study_names_where_it_started():
    from fosc_mj.scenario.studied import shipped_studies
    from fosc_mj.scenario.tuned import STUDY_STARTS

    assert set(STUDY_STARTS) == set(shipped_studies())


def test_the_default_study_name_tells_setups_apart_and_stays_a_safe_name():
    from fosc_mj.names import is_safe_name

    paper = SCENARIOS["paper"]
    assert TuneConfig("lqr", (paper,)).default_study_name() == "lqr-paper"
    assert TuneConfig("arc", (paper,)).default_study_name() != TuneConfig("arc_paper", (paper,)).default_study_name()
    mine = TuneConfig("lqr", (paper,), settings=("--set plant.mass_cart1_kg=1.5",)).default_study_name()
    other = TuneConfig("lqr", (paper,), settings=("--set plant.mass_cart1_kg=2",)).default_study_name()
    assert mine.startswith("lqr-paper-") and mine != other
    assert TuneConfig("lqr", (paper,), objective=Objective("mean")).default_study_name() != "lqr-paper"
    every = TuneConfig("arc", tuple(SCENARIOS.values())).default_study_name()
    assert is_safe_name(every) and every.startswith("arc-paper-and-9-more-")


def test_a_study_for_your_own_plant_writes_a_fragment_that_runs_on_that_plant(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert _tune(tmp_path, "--trials", "3", "--set", "plant.mass_cart1_kg=1.5") == 0
    [fragment] = (tmp_path / "runs").glob("lqr-paper-*_best.toml")  # a study name of its own
    scenario = load_toml(str(fragment))
    assert scenario.plant.mass_cart1_kg == 1.5 and tomllib.loads(fragment.read_text())["plant"] == {
        "mass_cart1_kg": 1.5
    }
    study = optuna.load_study(
        study_name=fragment.name.removesuffix("_best.toml"), storage=f"sqlite:///{tmp_path / 't.db'}"
    )
    best = min(study.trials, key=lambda t: t.value)
    capsys.readouterr()
    assert cli.main(["run", str(fragment), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["e_rms_m"] == best.user_attrs["cases"]["paper/soft"]["e_rms_m"]


def test_values_the_gains_refuse_make_an_infeasible_trial_not_a_crash():
    """DIARC's P(0) may be sampled above its own trace limit: that trial is scored infeasible in
    every case (the penalty) and the study goes on."""
    from fosc_mj.experiments.tune.study import make_sampler, objective_function

    config = TuneConfig("diarc", (_paper(),))
    space = config.space
    refused = {d.key: d.high if d.key.startswith("covariance_initial") else d.low for d in space.dimensions}
    study = optuna.create_study(sampler=make_sampler("tpe", 0))
    study.enqueue_trial(refused)
    study.optimize(objective_function(config), n_trials=1)
    trial = study.trials[0]
    assert trial.state == optuna.trial.TrialState.COMPLETE
    assert trial.user_attrs["feasible"] is False and trial.constraints["0"] > 0 and trial.value <= 1.0
    assert all(case is None for case in trial.user_attrs["cases"].values())


def test_the_soft_case_of_a_scenario_with_hard_stiction_built_in_runs_without_it():
    cases = dict(TuneConfig("pid", (SCENARIOS["testbed"],)).cases())
    assert "hard_stiction" in SCENARIOS["testbed"].effects
    assert "hard_stiction" not in cases["testbed/soft"].effects and "hard_stiction" in cases["testbed/hard"].effects
    assert cases["testbed/soft"].sensing == SCENARIOS["testbed"].sensing  # everything else is kept


def test_the_training_set_is_the_nominal_case_plus_cases_drawn_with_the_training_seed():
    from fosc_mj.experiments.benchmark import cases_of
    from fosc_mj.scenario import cases as case_sets
    from fosc_mj.scenario.variants import with_stiction

    testbed = SCENARIOS["testbed"]
    config = TuneConfig("pid", (testbed,), training=3)
    labels = [label for label, _ in config.cases()]
    drawn = case_sets.drawn(testbed, 3, case_sets.TRAINING_SEED)
    assert labels == [f"{name}/{kind}" for name in ("testbed", *(c.label for c in drawn)) for kind in ("soft", "hard")]
    scenarios = dict(config.cases())
    assert scenarios[f"{drawn[1].label}/soft"] == with_stiction(drawn[1].scenario, "soft")  # the drawn case itself
    assert "hard_stiction" in scenarios[f"{drawn[1].label}/hard"].effects
    held_out = {c.label for c in cases_of(testbed, 40, case_sets.TEST_SEED)}
    assert not held_out & {c.label for c in drawn}  # nothing the benchmark judges on is trained on
    assert config.identity()["training"] == f"3 cases per scenario, seed {case_sets.TRAINING_SEED}"
    assert "training" not in TuneConfig("pid", (testbed,)).identity()  # a study of the nominal cases, as before
    assert config.default_study_name() == "pid-testbed-training3"
    with pytest.raises(ConfigError, match=r"--training -1 is invalid; allowed: an integer in \[0, 100\]"):
        TuneConfig("pid", (testbed,), training=-1)


def test_the_command_tunes_on_the_protocols_training_set_by_default(tmp_path, monkeypatch, capsys):
    from fosc_mj.experiments.tune.study import PROTOCOL

    monkeypatch.chdir(tmp_path)
    storage = f"sqlite:///{tmp_path / 't.db'}"
    args = ["tune", "pid", "--duration-s", "0.2", "--trials", "1", "--stiction", "soft", "--storage", storage]
    assert cli.main([*args, "--study", "p", "--output", str(tmp_path / "p.toml")]) == 0
    trial = optuna.load_study(study_name="p", storage=storage).trials[0]
    assert len(trial.user_attrs["cases"]) == 1 + PROTOCOL.training
    header = (tmp_path / "p.toml").read_text()
    assert f"# training: {PROTOCOL.training} cases per scenario (seed " in header
    code = cli.main([*args, *NOMINAL_ONLY, "--study", "p", "--resume"])
    assert code == 2 and "tunes another setup" in capsys.readouterr().err
