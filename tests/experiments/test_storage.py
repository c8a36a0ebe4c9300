"""A tuning study's storage follows the output rules: new or already Optuna's, never through a
link, a regular file, not in memory; a password never reaches a message."""

from __future__ import annotations

import os

import pytest

from fosc_mj.errors import ConfigError
from fosc_mj.experiments.tune.storage import open_storage, redacted, shown_storage
from tests.support import fosc

NOMINAL_ONLY = ("--training", "0")  # tune the nominal cases alone: a trial in a fraction of the time
TUNE = ("tune", "pid", *NOMINAL_ONLY, "--trials", "1", "--duration-s", "0.1", "--stiction", "soft", "--quiet")


def _refused(tmp_path, storage: str) -> str:
    done = fosc(*TUNE, "--storage", storage, cwd=tmp_path)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    return done.stderr


def test_a_file_that_is_not_optunas_is_refused_before_it_is_touched(tmp_path):
    notes, fake = tmp_path / "notes.txt", tmp_path / "fake.db"
    notes.write_text("my notes\n")
    fake.write_text("my notes\n")
    assert "holds something else than an Optuna journal" in _refused(tmp_path, "journal:notes.txt")
    assert "holds something else than an Optuna SQLite database" in _refused(tmp_path, "sqlite:///fake.db")
    assert notes.read_text() == fake.read_text() == "my notes\n"


def test_a_storage_reached_through_a_link_is_refused_and_its_target_never_created(tmp_path):
    outside = tmp_path / "outside"
    outside.mkdir()
    work = tmp_path / "work"
    work.mkdir()
    os.symlink(outside / "x.db", work / "fosc-mj-tune.db")  # the default storage's name
    os.symlink(outside / "j.log", work / "link.log")
    assert "is a symbolic link" in _refused(work, "sqlite:///fosc-mj-tune.db")
    assert "is a symbolic link" in _refused(work, "journal:link.log")
    assert list(outside.iterdir()) == []


@pytest.mark.parametrize(
    ("storage", "words"),
    [
        ("journal:/dev/null", "is not a regular file"),
        ("sqlite:///:memory:", "keeps the study in memory"),
        ("sqlite://", "keeps the study in memory"),
    ],
)
def test_special_files_and_memory_are_refused(storage, words):
    with pytest.raises(ConfigError, match=words):
        open_storage(storage)


@pytest.mark.slow
def test_a_new_or_optunas_own_file_opens_and_resumes(tmp_path):
    for storage in ("journal:j.log", "sqlite:///s.db"):
        first = fosc(*TUNE, "--storage", storage, cwd=tmp_path)
        assert first.returncode == 0, first.stderr
        again = fosc(*TUNE, "--storage", storage, "--resume", cwd=tmp_path)
        assert again.returncode == 0, again.stderr


def test_a_password_never_reaches_a_message():
    url = "postgresql://bob:s3cret@127.0.0.1:1/db"
    with pytest.raises(ConfigError) as refused:
        open_storage(url)
    assert "s3cret" not in str(refused.value) and "bob:***@127.0.0.1" in str(refused.value)
    assert shown_storage("sqlite:///:memory:") == "sqlite:///:memory:"  # nothing to hide: as typed


@pytest.mark.parametrize(
    "url, shown",
    [
        ("postgresql://bob:s3cret@h:5432/db", "postgresql://bob:***@h:5432/db"),
        ("postgresql://bob:s3c@ret@h/db", "postgresql://bob:***@h/db"),  # an @ in the password
        ("postgresql+psycopg://fosc@127.0.0.1:1/optuna?password=s3cret", "postgresql+psycopg://fosc@127.0.0.1:1/optuna?password=***"),
        ("postgresql:///db?host=/tmp&PassWord=s3cret&port=5", "postgresql:///db?host=/tmp&PassWord=***&port=5"),
        ("postgresql://h/db?passfile=/home/me/s3cret.pgpass", "postgresql://h/db?passfile=***"),
        ("postgresql://h/db?sslmode=require&sslpassword=s3cret&sslkey=/k/s3cret.key", "postgresql://h/db?sslmode=require&sslpassword=***&sslkey=***"),
        ("mysql+pymysql://u@h/db?passwd=s3cret#x", "mysql+pymysql://u@h/db?passwd=***#x"),
        ("postgresql://h/db?password=s3c;ret", "postgresql://h/db?password=***"),  # ; is not a separator
        ("postgresql://h/db?pass%77ord=s3cret", "postgresql://h/db?pass%77ord=***"),  # an encoded name
        ("postgresql://h/db?application_name=s3cret", "postgresql://h/db?application_name=s3cret"),  # not a secret
        ("sqlite:///:memory:", "sqlite:///:memory:"),
        ("journal:s3cret.log", "journal:s3cret.log"),  # a file name, no credential
    ],
)
def test_every_credential_of_a_url_is_hidden_and_nothing_else(url, shown):
    assert shown_storage(url) == shown


def test_a_drivers_message_loses_the_credentials_as_typed_and_as_decoded():
    url = "postgresql://bob:p%40ss@h/db?password=s3cr%26t"
    said = f"connection to {url} failed for bob with p@ss (password s3cr&t)"
    hidden = "connection to postgresql://bob:***@h/db?password=*** failed for bob with *** (password ***)"
    assert redacted(said, url) == hidden


def test_a_refused_storage_with_a_query_password_never_prints_it(tmp_path):
    stderr = _refused(tmp_path, "postgresql://127.0.0.1:1/db?password=s3cret&connect_timeout=1")
    assert "s3cret" not in stderr and "password=***" in stderr


def _journal_study(tmp_path, name: str = "s"):
    import optuna

    storage = open_storage(f"journal:{tmp_path / 'j.log'}")
    return optuna.create_study(study_name=name, storage=storage)


def test_a_journal_trial_beats_while_it_runs_and_an_sqlite_one_leaves_it_to_optuna(tmp_path):
    import time

    import optuna

    from fosc_mj.experiments.tune import heartbeat

    study = _journal_study(tmp_path)
    trial = study.ask()
    before = time.time()
    with heartbeat.beating(trial, every_s=0.05):
        time.sleep(0.3)
        first = study.trials[0].user_attrs[heartbeat.BEAT_ATTR]
        time.sleep(0.2)
    last = study.trials[0].user_attrs[heartbeat.BEAT_ATTR]
    assert before <= first < last <= time.time()  # it beat again while the block ran
    sqlite = optuna.create_study(study_name="q", storage=open_storage(f"sqlite:///{tmp_path / 'q.db'}"))
    other = sqlite.ask()
    with heartbeat.beating(other, every_s=0.05):
        time.sleep(0.1)
    assert heartbeat.BEAT_ATTR not in sqlite.trials[0].user_attrs


def test_a_journal_trial_of_a_worker_killed_outright_is_failed_on_resume_and_a_live_one_is_not(tmp_path):
    """A `tune` process killed with SIGKILL mid-trial leaves its trial RUNNING in the journal; once
    silent for longer than STALE_AFTER_S, the next start or --resume of the study fails it."""
    import signal
    import subprocess
    import sys
    import time

    import optuna

    from fosc_mj.experiments.tune import heartbeat
    from fosc_mj.experiments.tune.storage import STALE_AFTER_S

    journal = tmp_path / "j.log"
    args = [sys.executable, "-m", "fosc_mj", "tune", "pid", *NOMINAL_ONLY, "--trials", "50", "--duration-s", "20",
            "--stiction", "soft", "--quiet", "--storage", f"journal:{journal}", "--study", "k"]  # fmt: skip
    worker = subprocess.Popen(args, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    storage = None
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        time.sleep(0.2)
        if journal.exists() and journal.stat().st_size:
            storage = open_storage(f"journal:{journal}")
            names = [s.study_name for s in optuna.get_all_study_summaries(storage)]
            running = names and optuna.load_study(study_name="k", storage=storage).get_trials(
                states=(optuna.trial.TrialState.RUNNING,))  # fmt: skip
            if running and heartbeat.BEAT_ATTR in running[0].user_attrs:
                break
    worker.send_signal(signal.SIGKILL)
    worker.communicate(timeout=30)
    study = optuna.load_study(study_name="k", storage=open_storage(f"journal:{journal}"))
    (killed,) = study.get_trials(states=(optuna.trial.TrialState.RUNNING,))
    live = study.ask()  # a trial another worker runs now: its start is its last sign of life
    assert heartbeat.fail_stale(study, now_s=time.time() + 1) == []  # not silent long enough yet
    beat = killed.user_attrs[heartbeat.BEAT_ATTR]
    study._storage.set_trial_user_attr(live._trial_id, heartbeat.BEAT_ATTR, beat + STALE_AFTER_S)
    assert heartbeat.fail_stale(study, now_s=beat + STALE_AFTER_S + 1) == [killed.number]
    states = {t.number: t.state for t in study.trials}
    assert states[killed.number] == optuna.trial.TrialState.FAIL
    assert states[live.number] == optuna.trial.TrialState.RUNNING
    assert study.trials[killed.number].user_attrs[heartbeat.STALE_ATTR] is True
